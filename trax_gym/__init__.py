"""trax-gym: a simulator and benchmark for the Permobil Trax UGV in narrow passages."""

__version__ = "0.1.0"
