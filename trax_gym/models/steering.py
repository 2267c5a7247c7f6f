"""Steering model: steering angle φ [rad] as a function of the control signal u2, eqs. (4.4)–(4.6).

A modified tansig (4.4) fits each side with its own constants (4.5); a dead band around u2 = 0
and saturation beyond the thesis's thresholds complete the piecewise model (4.6)::

    φ = φ_r,max                                        u2 ≤ −0.11
    φ = 2 C_r1 / (1 + exp(−2 C_r2 (u2 − C_r3))) + C_r4  −0.11 < u2 ≤ −0.01
    φ = 0                                              −0.01 < u2 < 0.01
    φ = 2 C_l1 / (1 + exp(−2 C_l2 (u2 − C_l3))) + C_l4   0.01 ≤ u2 < 0.09
    φ = φ_l,max                                        u2 ≥ 0.09

Negative u2 and φ turn right (clockwise). The saturation angles φ_r,max and φ_l,max are the
tansig pieces' values at the saturation thresholds, so φ is continuous there by construction.

The thesis identified the model at u1 = 0.15 and observed a cross-coupling: at higher u1 more u2
is needed for the same angle (§4.3.1). It is modelled as an effective control
``u2_eff = u2 · g(u1)``, ``g(u1) = max(0.25, 1 − k (u1 − u1_ref))`` (assumed form), which is the
identity for k = 0 or u1 = u1_ref.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import guvectorize, njit

from trax_gym.config import check, check_finite

# Layout of the parameter vector the compiled cores take (built once by SteeringModel.vector).
P_CR1, P_CR2, P_CR3, P_CR4, P_CL1, P_CL2, P_CL3, P_CL4 = range(8)
P_DEAD, P_UR_SAT, P_UL_SAT, P_COUPLING, P_U1_REF = range(8, 13)
N_PARAMS = 13
_EDGE = 1.0 + 1e-6
"""The inverse answers just outside the dead band's edge, so that a command rounded to float32
(the env's action dtype) still leaves the dead band."""


@njit(cache=True)
def tansig_piece(u2: float, c1: float, c2: float, c3: float, c4: float) -> float:
    """Modified tansig, eq. (4.5): 2 C1 / (1 + exp(−2 C2 (u2 − C3))) + C4 [rad]."""
    return 2.0 * c1 / (1.0 + math.exp(-2.0 * c2 * (u2 - c3))) + c4


@njit(cache=True)
def tansig_piece_inverse(phi: float, c1: float, c2: float, c3: float, c4: float) -> float:
    """Inverse of (4.5): the u2 [-] at which the tansig piece equals φ [rad]."""
    return c3 - math.log(2.0 * c1 / (phi - c4) - 1.0) / (2.0 * c2)


@njit(cache=True)
def coupling_gain(u1: float, p: np.ndarray) -> float:
    """g(u1) of the u1 cross-coupling (assumed form, see module docstring) [-]."""
    return max(0.25, 1.0 - p[P_COUPLING] * (u1 - p[P_U1_REF]))


@njit(cache=True)
def steering_angle_core(u2: float, u1: float, p: np.ndarray) -> float:
    """Scalar core of eq. (4.6) with cross-coupling: φ [rad] for u2 [-] at speed command u1 [-]."""
    if not math.isfinite(u2):  # a non-finite command never turns the wheels
        return 0.0
    u = u2 * coupling_gain(u1, p)
    if u <= p[P_UR_SAT]:
        u = p[P_UR_SAT]
    elif u >= p[P_UL_SAT]:
        u = p[P_UL_SAT]
    right = u <= -p[P_DEAD]
    if not (right or u >= p[P_DEAD]):  # the dead band (and a NaN u)
        return 0.0
    # the side's constants picked, not branched to: one tansig call, no guess of the side
    c = P_CR1 if right else P_CL1
    return tansig_piece(u, p[c], p[c + 1], p[c + 2], p[c + 3])


@njit(cache=True)
def steering_u2_core(phi: float, u1: float, p: np.ndarray) -> float:
    """Scalar core of the inverse of (4.6): the u2 [-] that commands φ [rad] at u1 [-].

    Angles beyond full lock map to the saturation threshold; angles between 0 and the tansig's
    value at the dead-band edge map to the edge. φ = 0 maps to u2 = 0.
    """
    if phi > 0.0:
        lo = tansig_piece(p[P_DEAD], p[P_CL1], p[P_CL2], p[P_CL3], p[P_CL4])
        hi = tansig_piece(p[P_UL_SAT], p[P_CL1], p[P_CL2], p[P_CL3], p[P_CL4])
        if phi >= hi:
            u = p[P_UL_SAT]
        elif phi <= lo:
            u = p[P_DEAD] * _EDGE
        else:
            u = tansig_piece_inverse(phi, p[P_CL1], p[P_CL2], p[P_CL3], p[P_CL4])
    elif phi < 0.0:
        lo = tansig_piece(p[P_UR_SAT], p[P_CR1], p[P_CR2], p[P_CR3], p[P_CR4])
        hi = tansig_piece(-p[P_DEAD], p[P_CR1], p[P_CR2], p[P_CR3], p[P_CR4])
        if phi <= lo:
            u = p[P_UR_SAT]
        elif phi >= hi:
            u = -p[P_DEAD] * _EDGE
        else:
            u = tansig_piece_inverse(phi, p[P_CR1], p[P_CR2], p[P_CR3], p[P_CR4])
    else:
        return 0.0
    return u / coupling_gain(u1, p)


@guvectorize(["void(f8, f8, f8[:], f8[:])"], "(),(),(k)->()", cache=True)
def _steering_angle_gufunc(u2, u1, p, out):  # pragma: no cover - compiled
    out[0] = steering_angle_core(u2, u1, p)


@guvectorize(["void(f8, f8, f8[:], f8[:])"], "(),(),(k)->()", cache=True)
def _steering_u2_gufunc(phi, u1, p, out):  # pragma: no cover - compiled
    out[0] = steering_u2_core(phi, u1, p)


@dataclass(frozen=True)
class TansigSide:
    """Constants C1..C4 of one side's tansig piece, eq. (4.5); angles in rad."""

    c1: float
    c2: float
    c3: float
    c4: float

    def __post_init__(self) -> None:
        for name in ("c1", "c2", "c3", "c4"):
            check_finite(name, getattr(self, name))
        check(self.c1 > 0, "c1", self.c1, "must be > 0 (φ increases with u2)")
        check(self.c2 > 0, "c2", self.c2, "must be > 0 (φ increases with u2)")

    def angle(self, u2: float) -> float:
        """The piece's φ [rad] at u2 [-], eq. (4.5)."""
        return float(tansig_piece(u2, self.c1, self.c2, self.c3, self.c4))

    @classmethod
    def through(
        cls, *, u2_zero: float, u2_sat: float, phi_sat: float, steepness: float, centre: float
    ) -> TansigSide:
        """The piece with given C2 (steepness) and C3 (centre) that passes through φ = 0 at
        ``u2_zero`` (the dead-band edge) and φ = ``phi_sat`` at ``u2_sat`` — continuous at both
        joins of (4.6). Used to build profiles where the fitted constants are not known."""

        def s(u: float) -> float:
            return 1.0 / (1.0 + math.exp(-2.0 * steepness * (u - centre)))

        c1 = phi_sat / (2.0 * (s(u2_sat) - s(u2_zero)))
        return cls(c1=c1, c2=steepness, c3=centre, c4=-2.0 * c1 * s(u2_zero))


SIDE_KEEP = {"omit_when_default": True}
"""Field metadata: left out of a profile's written form and of a scenario's identity while it
holds its default, so that adding such a field changes neither old files nor old seeds."""


@dataclass(frozen=True)
class SideDynamics:
    """The steering dynamics of one side (§4.3.1, §5.3): a step of u2 into or out of that side's
    lock waits ``delay`` and then turns the wheels at ``slew_rate``."""

    delay: float
    """Delay from a change of u2 to the wheels starting to move [s]."""
    slew_rate: float
    """Largest rate of change of the steering angle [rad/s]."""
    delay_interval: tuple[float, float] | None = None
    """Interval [low, high] of the identified delay [s] (kept for the record; not simulated)."""
    slew_interval: tuple[float, float] | None = None
    """Interval [low, high] of the identified slew rate [rad/s] (for the record)."""

    def __post_init__(self) -> None:
        check_finite("delay", self.delay, nonneg=True)
        check(self.slew_rate > 0, "slew_rate", self.slew_rate, "must be > 0 (.inf for instant)")
        for name in ("delay_interval", "slew_interval"):
            iv = getattr(self, name)
            if iv is not None:
                check(
                    all(math.isfinite(v) for v in iv) and iv[0] <= iv[1],
                    name,
                    list(iv),
                    "must be [low, high] with low <= high",
                )


@dataclass(frozen=True)
class SteeringSides:
    """Per-side steering dynamics: which side a movement of the wheels belongs to is decided as
    the identification decides it for a step (:mod:`trax_gym.calibration.dynamics`): the side
    of the larger of |φ| and |φ_target|, ties to the right."""

    left: SideDynamics
    right: SideDynamics


@dataclass(frozen=True)
class SteeringModel:
    """Steering model (4.6) with its dynamics as the chair shows them (§4.3, §5.3)."""

    right: TansigSide
    """Tansig constants for right turns (u2 < 0)."""
    left: TansigSide
    """Tansig constants for left turns (u2 > 0)."""
    dead_band: float
    """Half-width of the dead band around u2 = 0 [-] (thesis: 0.01)."""
    u2_right_sat: float
    """u2 at and below which the right lock is reached [-] (thesis: −0.11)."""
    u2_left_sat: float
    """u2 at and above which the left lock is reached [-] (thesis: 0.09)."""
    u1_coupling: float
    """k of the cross-coupling g(u1) = 1 − k (u1 − u1_ref) [-]; 0 switches it off."""
    u1_reference: float
    """u1 at which the model was identified [-] (thesis: 0.15)."""
    delay: float
    """Delay from a change of u2 to the wheels starting to move [s]."""
    slew_rate: float
    """Largest rate of change of the steering angle [rad/s]; .inf for instantaneous."""
    drift_std: float
    """Std of the straight-line drift angle inside the dead band [rad]; redrawn each entry."""
    sides: SteeringSides | None = field(default=None, metadata=SIDE_KEEP)
    """Delay and slew per side (left for φ > 0), as ``identify`` writes them; None: ``delay``
    and ``slew_rate`` for both sides (symmetric)."""

    def __post_init__(self) -> None:
        check_finite("dead_band", self.dead_band, nonneg=True)
        check_finite("u2_right_sat", self.u2_right_sat)
        check_finite("u2_left_sat", self.u2_left_sat)
        check(
            self.u2_right_sat < -self.dead_band,
            "u2_right_sat",
            self.u2_right_sat,
            "must be < -dead_band",
        )
        check(
            self.u2_left_sat > self.dead_band,
            "u2_left_sat",
            self.u2_left_sat,
            "must be > dead_band",
        )
        check_finite("u1_coupling", self.u1_coupling, nonneg=True)
        check_finite("u1_reference", self.u1_reference)
        check_finite("delay", self.delay, nonneg=True)
        check(self.slew_rate > 0, "slew_rate", self.slew_rate, "must be > 0 (.inf for instant)")
        check_finite("drift_std", self.drift_std, nonneg=True)
        check(self.phi_left_max > 0, "left", self.left, "gives no left turn at u2_left_sat")
        check(self.phi_right_max < 0, "right", self.right, "gives no right turn at u2_right_sat")

    def side_delay(self, side: str) -> float:
        """The steering delay [s] of ``side`` (``left``: φ > 0, ``right``)."""
        return self.delay if self.sides is None else getattr(self.sides, side).delay

    def side_slew(self, side: str) -> float:
        """The slew rate [rad/s] of ``side``."""
        return self.slew_rate if self.sides is None else getattr(self.sides, side).slew_rate

    @property
    def symmetric(self) -> bool:
        """Whether both sides have the same delay and slew rate (the model of ``delay`` and
        ``slew_rate`` alone)."""
        return self.side_delay("left") == self.side_delay("right") and self.side_slew(
            "left"
        ) == self.side_slew("right")

    @cached_property
    def vector(self) -> np.ndarray:
        """The static parameters as the compiled cores take them (layout P_* above)."""
        v = np.empty(N_PARAMS)
        v[P_CR1 : P_CR4 + 1] = (self.right.c1, self.right.c2, self.right.c3, self.right.c4)
        v[P_CL1 : P_CL4 + 1] = (self.left.c1, self.left.c2, self.left.c3, self.left.c4)
        v[P_DEAD], v[P_UR_SAT], v[P_UL_SAT] = self.dead_band, self.u2_right_sat, self.u2_left_sat
        v[P_COUPLING], v[P_U1_REF] = self.u1_coupling, self.u1_reference
        v.setflags(write=False)
        return v

    @cached_property
    def phi_left_max(self) -> float:
        """Full left lock φ_l,max [rad]: the left piece at u2_left_sat."""
        return self.left.angle(self.u2_left_sat)

    @cached_property
    def phi_right_max(self) -> float:
        """Full right lock φ_r,max [rad] (negative): the right piece at u2_right_sat."""
        return self.right.angle(self.u2_right_sat)

    def angle(self, u2: np.ndarray | float, u1: np.ndarray | float | None = None) -> np.ndarray:
        """Steering angle φ [rad] for u2 [-], eq. (4.6); u1 [-] defaults to the reference."""
        u1 = self.u1_reference if u1 is None else u1
        return _steering_angle_gufunc(u2, u1, self.vector)

    def u2_for_angle(
        self, phi: np.ndarray | float, u1: np.ndarray | float | None = None
    ) -> np.ndarray:
        """Inverse steering model: the u2 [-] that commands φ [rad] at u1 [-]."""
        u1 = self.u1_reference if u1 is None else u1
        return _steering_u2_gufunc(phi, u1, self.vector)
