"""Speed model: steady speed V [m/s] as a function of the control signal u1, eqs. (4.1)–(4.2).

V = 0                       u1 < 0.10
V = exp(A1 + A2 u1)         0.10 ≤ u1 ≤ 0.29        (4.1)–(4.2)
V = exp(A1 + A2 · 0.29)     u1 > 0.29
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import float64, njit, vectorize

from trax_gym.config import check, check_finite


@njit(cache=True)
def steady_speed_core(u1: float, a1: float, a2: float, u1_stop: float, u1_sat: float) -> float:
    """Scalar core of eq. (4.2): V [m/s] for control signal u1 [-]."""
    if not u1 >= u1_stop:  # also NaN → 0: a non-finite command never moves the chair
        return 0.0
    return math.exp(a1 + a2 * min(u1, u1_sat))


@vectorize([float64(float64, float64, float64, float64, float64)], cache=True)
def steady_speed_ufunc(u1, a1, a2, u1_stop, u1_sat):  # pragma: no cover - compiled
    return steady_speed_core(u1, a1, a2, u1_stop, u1_sat)


@dataclass(frozen=True)
class SpeedModel:
    """Parameters of the speed model (4.1)–(4.2); the thresholds are the thesis's."""

    a1: float
    """A1 [ln(m/s)], offset of the exponential."""
    a2: float
    """A2 [ln(m/s) per unit u1], slope of the exponential."""
    u1_stop: float = 0.10
    """Below this u1 the chair barely moves and V = 0 [-] (thesis §4.2.1)."""
    u1_sat: float = 0.29
    """Above this u1 the speed saturates [-] (thesis §4.2.1)."""

    def __post_init__(self) -> None:
        check_finite("a1", self.a1)
        check_finite("a2", self.a2, positive=True)
        check_finite("u1_stop", self.u1_stop, nonneg=True)
        check_finite("u1_sat", self.u1_sat)
        check(self.u1_sat > self.u1_stop, "u1_sat", self.u1_sat, "must be > u1_stop")

    def steady_speed(self, u1: np.ndarray | float) -> np.ndarray:
        """Steady speed V [m/s] for u1 [-], eq. (4.2); broadcasts over any shape."""
        return steady_speed_ufunc(u1, self.a1, self.a2, self.u1_stop, self.u1_sat)

    @property
    def max_speed(self) -> float:
        """Saturated speed exp(A1 + A2 · u1_sat) [m/s]."""
        return math.exp(self.a1 + self.a2 * self.u1_sat)

    @property
    def min_speed(self) -> float:
        """Slowest non-zero speed exp(A1 + A2 · u1_stop) [m/s]."""
        return math.exp(self.a1 + self.a2 * self.u1_stop)

    def u1_for_speed(self, v: float) -> float:
        """Inverse of (4.2) on its exponential piece: the u1 [-] that gives speed v [m/s]."""
        check(
            self.min_speed <= v <= self.max_speed,
            "v",
            v,
            f"must lie in [{self.min_speed:.3f}, {self.max_speed:.3f}] m/s",
        )
        return (math.log(v) - self.a1) / self.a2
