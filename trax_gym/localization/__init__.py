"""Localisation: the odometry pose corrected against the known map by the laser
(:mod:`trax_gym.localization.scan_match`); from the observation and the prior only, the same code
on the real chair."""

from trax_gym.localization.scan_match import LocalizerParams, MapLocalizer

__all__ = ["LocalizerParams", "MapLocalizer"]
