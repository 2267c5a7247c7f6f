"""Identification of the controller's dynamics (thesis §4.2.2, §4.3.1, §5.3): the lags the speed
and steering curves leave out.

The drives: :func:`~trax_gym.calibration.drives.steering_step_drive` (at constant u1, u2 stepped
from straight to full lock and back, each side in turn) and the final stop (u1 → 0) that ends
every speed, acceleration and steering drive. From the logged odometry (speed V and turn rate ω
per frame, each the mean over the control period P ending at the frame):

- **Steering delay τ_s and slew rate σ per side** (§4.3.1, §5.3): each step of u2 is fitted with
  the front wheels turning at σ from the old angle φ0 to the new φ1 after τ_s,

      φ(t) = φ0 + sign(φ1 − φ0) · min(σ · max(t − τ_s, 0), |φ1 − φ0|)        t from the step,

  against the measured tan φ = ω L / V (4.3), the model averaged over each frame's period like the
  measurement. φ0 and φ1 are the means over the last 1 s before the step and of the hold. A side's
  steps are those into and out of its lock.
- **Slow-down in turns** (§4.3.1): at full lock the target speed drops by ``max_drop``:
  ``max_drop = 1 − V1 / V0`` with V0, V1 the steady speeds before the step into lock and at lock.
  After the drive's own delay τ_t the speed falls to V1 first-order with the drive's τ:
  V(t) = V1 + (V0 − V1) exp(−max(t − τ_t, 0) / τ), fitted frame-averaged.
- **Braking** (the stop at u1 = 0): V(t) = V0 exp(−t / τ_b), frame-averaged; in the controller
  model braking is the same first-order lag as the acceleration phase (one τ per drive).

Intervals: per-drive quantities (τ_t, τ, τ_b) vary from drive to drive; their interval is the range
of the drives' values widened by (n + 1)/(n − 1), as for the speed spread. The steering delay, the
slew rate and max_drop are constants of the chair; their interval is the range over the steps.
Nothing here reads the simulator's ground truth.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from trax_gym.calibration.identification import Hold, Signals, _spread_range, holds
from trax_gym.calibration.odometry import CalibrationError

STEADY_WINDOW = 1.0
"""Seconds at the end of a hold (and before a step) averaged for a steady value."""
LOCK_STEP = 0.2
"""A step counts as one into (or out of) lock when |Δφ| exceeds this [rad]."""
MOVING = 0.05
"""Slowest speed [m/s] at which a step's steering angle is measured."""
SUBSAMPLES = 40
"""Points per control period at which the models are averaged like the measurement."""


def _frame_means(f: Callable[[np.ndarray], np.ndarray], t: np.ndarray, period: float):
    """The mean of f over each period (t_k − P, t_k]."""
    s = (np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES
    return f(t[:, None] - period * (1.0 - s)[None, :]).mean(axis=1)


@dataclass(frozen=True)
class SteeringStep:
    """One fitted step of u2: side ``left``/``right``, φ0 → φ1 [rad], delay [s], slew [rad/s]."""

    side: str
    u2: float
    phi0: float
    phi1: float
    delay: float
    slew: float
    rms: float
    """RMS residual of tan φ [-]."""


@dataclass(frozen=True)
class SlowdownStep:
    """One step into full lock: the speeds [m/s] before and at lock, the drop, delay and τ."""

    side: str
    v0: float
    v1: float
    max_drop: float
    delay: float
    time_constant: float


@dataclass(frozen=True)
class BrakeFit:
    """The final stop of one drive: speed at the stop [m/s] and τ_b [s]."""

    drive: str
    path: str
    v0: float
    time_constant: float
    rms: float


@dataclass(frozen=True)
class Interval:
    """A value with its interval [low, high] and the number of samples behind it."""

    value: float
    low: float
    high: float
    samples: int

    @classmethod
    def of(cls, values: Sequence[float], *, spread: bool) -> Interval:
        v = np.asarray(values, float)
        lo, hi = _spread_range(v.tolist()) if spread else (float(v.min()), float(v.max()))
        return cls(float(v.mean()), lo, hi, len(v))

    def describe(self, unit: str, digits: int = 3) -> str:
        return (
            f"{self.value:.{digits}f} {unit} [{self.low:.{digits}f}, {self.high:.{digits}f}] "
            f"(n = {self.samples})"
        )


@dataclass(frozen=True)
class DynamicsFit:
    """The controller's dynamics: per side delay and slew, the slow-down, the braking lag."""

    steps: tuple[SteeringStep, ...]
    slowdowns: tuple[SlowdownStep, ...]
    brakes: tuple[BrakeFit, ...]
    delay: dict[str, Interval]
    """Steering delay [s] per side (``left``, ``right``)."""
    slew: dict[str, Interval]
    """Slew rate [rad/s] per side."""
    max_drop: Interval | None
    turn_delay: Interval | None
    """The slow-down's delay [s], one value per drive."""
    turn_time_constant: Interval | None
    """τ of the slow-down [s] (the drive's τ), one value per drive."""
    braking: Interval | None
    """τ_b of the stops [s], one value per drive."""

    def overrides(self) -> dict:
        """The profile sections these fits set (``steering``, ``turn_slowdown``).

        ``steering.delay`` and ``slew_rate`` are the means over every step (what a consumer
        of one value per chair reads); with both sides fitted, ``steering.sides`` holds each
        side's value and interval, which the simulator's controller then models per side."""
        out: dict = {}
        if self.delay and self.slew:
            n = sum(i.samples for i in self.delay.values())
            out["steering"] = {
                "delay": sum(i.value * i.samples for i in self.delay.values()) / n,
                "slew_rate": sum(i.value * i.samples for i in self.slew.values()) / n,
            }
            if set(self.delay) == set(self.slew) == {"left", "right"}:
                out["steering"]["sides"] = {
                    side: {
                        "delay": self.delay[side].value,
                        "slew_rate": self.slew[side].value,
                        "delay_interval": [self.delay[side].low, self.delay[side].high],
                        "slew_interval": [self.slew[side].low, self.slew[side].high],
                    }
                    for side in ("left", "right")
                }
        if self.max_drop is not None and self.turn_delay is not None:
            out["turn_slowdown"] = {
                "max_drop": self.max_drop.value,
                "delay": [max(self.turn_delay.low, 0.0), max(self.turn_delay.high, 0.0)],
            }
        return out


def _steady(sig: Signals, rows: slice, wheelbase: float) -> tuple[float, float]:
    """Mean speed [m/s] and steering angle φ = arctan(ωL/V) [rad] over ``rows``."""
    v = sig.vel[rows, 0]
    w = sig.vel[rows, 1]
    return float(v.mean()), float(math.atan(wheelbase * w.mean() / v.mean()))


def _before(sig: Signals, hold: Hold, seconds: float) -> slice:
    period = float(sig.log.header.control_period)
    return slice(max(1, hold.start - round(seconds / period)), hold.start)


def fit_steering_step(
    sig: Signals, hold: Hold, wheelbase: float
) -> tuple[SteeringStep, SlowdownStep | None]:
    """Fit the delay and slew of the step of u2 that begins ``hold`` (and, for a step into
    lock, the slow-down)."""
    period = float(sig.log.header.control_period)
    v0, phi0 = _steady(sig, _before(sig, hold, STEADY_WINDOW), wheelbase)
    v1, phi1 = _steady(sig, hold.window(sig, STEADY_WINDOW), wheelbase)
    rows = slice(hold.start, hold.end)
    t = sig.t[rows] - sig.t[hold.start - 1]
    v, w = sig.vel[rows, 0], sig.vel[rows, 1]
    tan_meas = wheelbase * w / v
    dphi = phi1 - phi0
    side = "left" if max(phi0, phi1) > -min(phi0, phi1) else "right"

    def phi(tt: np.ndarray, delay: float, slew: float) -> np.ndarray:
        return phi0 + math.copysign(1.0, dphi) * np.minimum(
            slew * np.maximum(tt - delay, 0.0), abs(dphi)
        )

    def residual(x: np.ndarray) -> np.ndarray:
        return _frame_means(lambda tt: np.tan(phi(tt, x[0], x[1])), t, period) - tan_meas

    # a coarse grid first: the model is piecewise linear and its kinks trap a local search
    grid = [(d, s) for d in np.arange(0.0, 1.01, 0.05) for s in np.geomspace(0.1, 8.0, 25).tolist()]
    start = min(grid, key=lambda x: float(np.sum(residual(np.array(x)) ** 2)))
    fit = least_squares(residual, start, bounds=([0.0, 0.02], [2.0, 20.0]), x_scale=[0.1, 0.5])
    step = SteeringStep(
        side,
        hold.u2,
        phi0,
        phi1,
        float(fit.x[0]),
        float(fit.x[1]),
        float(np.sqrt(np.mean(fit.fun**2))),
    )
    slow = None
    if abs(phi1) > abs(phi0) and v1 < v0:
        # into lock: the speed falls after the turn delay, first order with the drive's τ, toward
        # V1 (fitted too: with τ near 1 s the hold's end is not yet quite steady)
        def vres(x: np.ndarray) -> np.ndarray:
            def model(tt: np.ndarray) -> np.ndarray:
                return x[2] + (v0 - x[2]) * np.exp(-np.maximum(tt - x[0], 0.0) / x[1])

            return _frame_means(model, t, period) - v

        grid2 = [
            (d, tau, v1) for d in np.arange(0.0, 1.51, 0.05) for tau in np.arange(0.1, 2.0, 0.1)
        ]
        start2 = min(grid2, key=lambda x: float(np.sum(vres(np.array(x)) ** 2)))
        f2 = least_squares(
            vres, start2, bounds=([0.0, 0.01, 0.0], [3.0, 5.0, v0]), x_scale=[0.1, 0.1, 0.01]
        )
        d, tau, v_lock = (float(x) for x in f2.x)
        slow = SlowdownStep(side, v0, v_lock, 1.0 - v_lock / v0, d, tau)
    return step, slow


def fit_brake(sig: Signals) -> BrakeFit | None:
    """τ_b of the log's last stop (the final hold with u1 = 0 after moving), or None."""
    hs = holds(sig)
    if len(hs) < 2 or hs[-1].u1 != 0.0 or hs[-2].u1 <= 0.0:
        return None
    stop = hs[-1]
    period = float(sig.log.header.control_period)
    rows = slice(stop.start, stop.end)
    t = sig.t[rows] - sig.t[stop.start - 1]
    v = sig.vel[rows, 0]
    if len(v) < 4 or v[0] < 0.05:
        return None

    def shape(tau: float) -> np.ndarray:
        # the mean over (t − P, t] of exp(−t/τ), in closed form
        return tau / period * (np.exp(-(t - period) / tau) - np.exp(-t / tau))

    def residual(x: np.ndarray) -> np.ndarray:
        return x[0] * shape(x[1]) - v

    fit = least_squares(residual, [v[0], 0.5], bounds=([0.0, 0.01], [np.inf, 10.0]))
    return BrakeFit(
        str(sig.log.header.meta.get("drive", "")),
        str(sig.log.path),
        float(fit.x[0]),
        float(fit.x[1]),
        float(np.sqrt(np.mean(fit.fun**2))),
    )


def fit_dynamics(
    step_sigs: Sequence[Signals], stop_sigs: Sequence[Signals], wheelbase: float
) -> DynamicsFit:
    """Fit every step of the steering-step drives and every final stop (see the module)."""
    steps: list[SteeringStep] = []
    slowdowns: list[SlowdownStep] = []
    per_drive_delay, per_drive_tau = [], []
    for sig in step_sigs:
        mine: list[SlowdownStep] = []
        hs = holds(sig)
        for prev, hold in itertools.pairwise(hs):
            if hold.u1 != prev.u1 or hold.u2 == prev.u2 or hold.u1 <= 0:
                continue
            around = slice(_before(sig, hold, STEADY_WINDOW).start, hold.end)
            if sig.vel[around, 0].min() < MOVING:
                continue  # φ = arctan(ωL/V) needs the chair moving throughout
            step, slow = fit_steering_step(sig, hold, wheelbase)
            if abs(step.phi1 - step.phi0) < LOCK_STEP:
                continue
            steps.append(step)
            if slow is not None:
                mine.append(slow)
        slowdowns += mine
        if mine:  # one turn delay and one τ per drive
            per_drive_delay.append(float(np.mean([s.delay for s in mine])))
            per_drive_tau.append(float(np.mean([s.time_constant for s in mine])))
    brakes = [b for b in (fit_brake(s) for s in stop_sigs) if b is not None]
    if step_sigs and not steps:
        raise CalibrationError(
            f"{step_sigs[0].log.path}: no step of u2 larger than {LOCK_STEP} rad in the "
            "steering_step drives"
        )
    sides = {side: [s for s in steps if s.side == side] for side in ("left", "right")}
    return DynamicsFit(
        tuple(steps),
        tuple(slowdowns),
        tuple(brakes),
        {k: Interval.of([s.delay for s in v], spread=False) for k, v in sides.items() if v},
        {k: Interval.of([s.slew for s in v], spread=False) for k, v in sides.items() if v},
        Interval.of([s.max_drop for s in slowdowns], spread=False) if slowdowns else None,
        Interval.of(per_drive_delay, spread=True) if per_drive_delay else None,
        Interval.of(per_drive_tau, spread=True) if per_drive_tau else None,
        Interval.of([b.time_constant for b in brakes], spread=True) if brakes else None,
    )
