"""Calibration and identification of the chair from its drives (thesis §3–§4).

drive (:mod:`.drives`, in the rooms of :mod:`.rooms`) → drive log → :mod:`.odometry`
(``trax-gym calibrate``: wheel radii, wheel base, twist validation) → :mod:`.identification`
(``trax-gym identify``: speed, acceleration, spread, steering) → a vehicle profile.
"""
