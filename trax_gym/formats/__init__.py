"""Robotics log formats: drive logs to MCAP for Foxglove (:mod:`.mcap_export`), a benchmark
run's episodes to MCAP (:mod:`.mcap_run`) and ROS 1 / ROS 2 bags into drive logs
(:mod:`.rosbag_import`).

Their libraries are the ``formats`` extra (``pip install 'trax-gym[formats]'``); each module
imports them lazily through :func:`require_formats`, which names the extra when one is missing.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from trax_gym.extras import MissingExtra


def require_formats(module: str, feature: str) -> ModuleType:
    """Import ``module`` or raise :class:`~trax_gym.extras.MissingExtra` naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra("formats", feature, module) from None
