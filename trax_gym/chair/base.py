"""The one interface under everything: a :class:`Chair`, simulated or real.

A chair takes the two control signals (u1, u2), advances one control period, and returns a
:class:`SensorFrame` — what the real chair knows and nothing more: the time, the odometry pose and
velocity, the encoder counts where the chair reports them (a robot whose driver reports only an
odometry pose leaves them ``None``), and the laser ranges.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np


class ControlError(ValueError):
    """A control command that must never reach an actuator (non-finite, or not a number)."""


def validate_controls(u1: object, u2: object) -> tuple[float, float]:
    """(u1, u2) as floats, or ControlError naming the bad value; nothing is applied on error."""
    if type(u1) is float and type(u2) is float and math.isfinite(u1) and math.isfinite(u2):
        return u1, u2  # the common case, without the loop
    out = []
    for name, value in (("u1", u1), ("u2", u2)):
        try:
            f = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ControlError(f"control {name} must be a number (got {value!r})") from None
        if isinstance(value, bool) or not math.isfinite(f):
            raise ControlError(f"control {name} must be finite (got {value!r}); not applied")
        out.append(f)
    return out[0], out[1]


@dataclass(frozen=True, eq=False)
class SensorFrame:
    """One control period's sensor data.

    time [s] since reset; odom_pose (x [m], y [m], θ [rad]) estimated by odometry; odom_velocity
    (V [m/s], ω [rad/s]) measured over the last period; encoder_counts (right, left) cumulative
    counts, or None where the chair does not report them; laser_ranges [beams] [m];
    laser_time [s] when the scan was taken.
    """

    time: float
    odom_pose: np.ndarray
    odom_velocity: np.ndarray
    encoder_counts: np.ndarray | None
    laser_ranges: np.ndarray
    laser_time: float

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SensorFrame):
            return NotImplemented
        counts_equal = (self.encoder_counts is None and other.encoder_counts is None) or (
            self.encoder_counts is not None
            and other.encoder_counts is not None
            and np.array_equal(self.encoder_counts, other.encoder_counts)
        )
        return (
            self.time == other.time
            and self.laser_time == other.laser_time
            and np.array_equal(self.odom_pose, other.odom_pose)
            and np.array_equal(self.odom_velocity, other.odom_velocity)
            and np.array_equal(self.laser_ranges, other.laser_ranges)
            and counts_equal
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def curvature(self) -> float:
        """Measured curvature κ = ω / V [1/m] (0 when standing)."""
        v, w = self.odom_velocity
        return float(w / v) if abs(v) > 1e-6 else 0.0


class Chair(abc.ABC):
    """A chair driven by (u1, u2): :class:`~trax_gym.chair.sim.SimChair` or a hardware backend.

    Construction does no I/O and moves nothing. The loop is::

        frame = chair.reset(seed=0)
        while ...:
            chair.apply_controls(u1, u2)   # validated; non-finite commands are never applied
            frame = chair.advance()        # one control period later
        chair.close()                      # leaves the chair stopped
    """

    @property
    @abc.abstractmethod
    def control_period(self) -> float:
        """Seconds between frames."""

    @abc.abstractmethod
    def reset(self, *, seed: int | None = None, pose=None) -> SensorFrame:
        """Start a drive (at ``pose`` where the chair can be placed) and return the first frame."""

    @abc.abstractmethod
    def apply_controls(self, u1: float, u2: float) -> None:
        """Set the controls held over the next period; raises ControlError and keeps the old
        ones for a non-finite command."""

    @abc.abstractmethod
    def advance(self) -> SensorFrame:
        """Run one control period and return its frame."""

    def step(self, u1: float, u2: float) -> SensorFrame:
        """``apply_controls`` then ``advance``."""
        self.apply_controls(u1, u2)
        return self.advance()

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources and leave the chair in its neutral state."""

    def __enter__(self) -> Chair:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
