"""The Chair interface and its simulated implementation."""

from trax_gym.chair.base import Chair, ControlError, SensorFrame, validate_controls
from trax_gym.chair.sim import GroundTruth, SimChair

__all__ = ["Chair", "ControlError", "GroundTruth", "SensorFrame", "SimChair", "validate_controls"]
