"""Identification of the chair's motion models from its drives (thesis §4).

The logs' speeds and turn rates are recomputed from their encoder counts with the profile's
(calibrated) odometry parameters where the counts are there, so the drives need not be repeated
after ``trax-gym calibrate``. Nothing here reads the simulator's ground truth.

**Speed model (4.1)–(4.2).** Every hold of constant u1 with u2 = 0 that lasts ≥ 2 s gives a steady
speed: the mean measured speed over its last 1.5 s. Holds at which the chair does not move
(< 0.02 m/s) bound the dead band: u1_stop is the lowest level at which it moves (resolution: the
sweep's step). The moving ones are fitted by nonlinear least squares on V (the thesis used fsolve)
with one speed factor per drive — the drive-to-drive spread (§4.2.1, Fig. 4.4) the chair shows:

    V_i = f_d(i) · exp(A1 + A2 · min(u1_i, u1_sat)),   Σ_d ln f_d = 0

so the slope A2 and the saturation point u1_sat come from the variation within drives, untouched
by the spread, and A1 is the mean over the drives. The spread's interval is the range of the f_d,
widened by (n + 1)/(n − 1) (the unbiased range of n uniform draws).

Biases, and how they are kept small: the acceleration phase (first order with τ up to ~1 s for
large u1) would pull a steady speed low if its window started early — the holds are 4 s and the
window is the last 1.5 s, leaving < 0.5 % of a step's jump; the turn slow-down does not act
(u2 = 0); the drift in the dead band curves the path but does not change the speed. A1 keeps the
sample mean of the drives' ln f: its error is std(ln f)/√n, the floor of any identification from n
drives.

**Acceleration phase (§4.2.2).** Each step from rest is fitted twice — a first-order response
V = V∞(1 − e^(−t/τ)) and a linear ramp V = min(V∞, a t) — and called by the better fit; the
profile's ``time_constant`` and ``ramp_rate`` intervals are the (widened) ranges of τ and a, and
``linear_below_u1`` lies between the largest linear and the smallest first-order step.

**Steering model (4.3)–(4.6).** Every hold of the steering sweeps gives φ = arctan(ω L / V) (4.3),
averaged over its last 1 s (after the steering delay and the slew of the front wheels). The sweep
goes out and back, so a lag left in the window biases the two passes oppositely and their mean
cancels it. The turn slow-down changes V and ω together and leaves φ alone. Per side, at the
reference u1: the saturation point is the smallest |u2| from which φ stays within
max(0.01 rad, 3 %) of full lock (resolution: the step); the tansig (4.5) is fitted by least squares
to the levels between the noise floor (three times the drift seen at u2 = 0, at least 0.02 rad) and
saturation; the dead band is where the fitted pieces reach φ = 0. The drift's std is that of φ over
the straight (u2 = 0) holds. The cross-coupling k of g(u1) = 1 − k (u1 − u1_ref) is fitted on the
other u1's sweep with the reference constants.

**Dynamics** (:mod:`trax_gym.calibration.dynamics`): from the steering-step drives, the steering
delay and slew rate per side and the slow-down in turns (its drop at full lock and its per-drive
delay); from the final stop of every speed, acceleration and steering drive, the braking time
constant. The controller model has one delay and one slew for both sides (the profile gets the
mean of the sides) and one first-order τ per drive for speeding up and braking: the profile's
``time_constant`` interval is taken over every drive's τ, from its stop where it has one, else from
its first-order step. Without steering-step drives, the delay, slew and slow-down stay as in the
base profile.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from trax_gym.calibration.odometry import (
    CalibrationError,
    OdometryParameters,
    odometry_poses,
    split_logs,
)
from trax_gym.chair.drive_log import DriveLog
from trax_gym.models.kinematics import tricycle_step
from trax_gym.models.speed import SpeedModel
from trax_gym.models.steering import SteeringModel, TansigSide, tansig_piece_inverse
from trax_gym.vehicle.profile import VehicleProfile

if TYPE_CHECKING:
    from trax_gym.calibration.dynamics import DynamicsFit

V_MOVING = 0.02
"""Below this steady speed [m/s] the chair is taken as standing (the u1 dead band)."""
SPEED_HOLD, SPEED_WINDOW = 2.0, 1.5
"""Shortest u1 hold [s] that gives a steady speed, and the window at its end [s]."""
STEER_HOLD, STEER_WINDOW = 1.5, 1.0
"""Shortest u2 hold [s] that gives a steering angle, and the window at its end [s]."""
MIN_SPEED_LEVELS = 3
MIN_STEER_LEVELS = 4


# -- measured signals --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Signals:
    """One log's time [N], commands [N, 2], odometry poses [N, 3] and (V, ω) [N, 2]."""

    log: DriveLog
    t: np.ndarray
    u: np.ndarray
    pose: np.ndarray
    vel: np.ndarray


def signals(log: DriveLog, params: OdometryParameters | None) -> Signals:
    """The log's motion, recomputed from its counts with ``params`` where it has counts."""
    if params is None or log.counts is None or len(log) < 2:
        return Signals(log, log.t, log.u, log.pose, log.vel)
    d_r, d_l = params.travel(np.diff(log.counts, axis=0))
    dt = np.diff(log.t)
    dt = np.where(dt > 0, dt, np.nan)
    vel = np.vstack(
        [log.vel[:1], np.column_stack([0.5 * (d_r + d_l) / dt, (d_r - d_l) / params.track / dt])]
    )
    return Signals(log, log.t, log.u, odometry_poses(log, params), np.nan_to_num(vel))


@dataclass(frozen=True)
class Hold:
    """Rows [start, end) of a log over which the command (u1, u2) was constant."""

    start: int
    end: int
    u1: float
    u2: float

    def window(self, sig: Signals, seconds: float) -> slice:
        """The rows of the last ``seconds`` of the hold."""
        period = float(sig.log.header.control_period)
        return slice(max(self.start, self.end - round(seconds / period)), self.end)

    def seconds(self, sig: Signals) -> float:
        return (self.end - self.start) * float(sig.log.header.control_period)


def holds(sig: Signals) -> list[Hold]:
    """The runs of constant command in a log (the first frame, before any command, is skipped)."""
    u = sig.u
    out: list[Hold] = []
    k = 1
    while k < len(u):
        j = k + 1
        while j < len(u) and np.array_equal(u[j], u[k]):
            j += 1
        if np.isfinite(u[k]).all():
            out.append(Hold(k, j, float(u[k, 0]), float(u[k, 1])))
        k = j
    return out


# -- speed model ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedPoint:
    """A steady speed [m/s] (mean, std over the window) at u1 in drive ``drive``."""

    u1: float
    speed: float
    std: float
    drive: int


@dataclass(frozen=True)
class SpeedFit:
    """The speed model (4.2) and the drive-to-drive spread."""

    model: SpeedModel
    a1_std: float
    """Statistical std of A1 from the fit (excludes the std(ln f)/√n of the drives' mean)."""
    a2_std: float
    factors: tuple[float, ...]
    """Per-drive speed factor f_d [-] (geometric mean 1)."""
    spread: tuple[float, float]
    """The speed-factor interval for the profile [-]."""
    saturated: bool
    """Whether the sweeps reached the saturation (else u1_sat is the highest level driven)."""
    points: tuple[SpeedPoint, ...]
    drive_names: tuple[str, ...]


def speed_points(sigs: Sequence[Signals]) -> list[SpeedPoint]:
    """Steady speeds of every hold with u1 > 0, u2 = 0 lasting ≥ SPEED_HOLD."""
    out = []
    for d, sig in enumerate(sigs):
        for h in holds(sig):
            if h.u2 == 0 and h.u1 > 0 and h.seconds(sig) >= SPEED_HOLD:
                v = sig.vel[h.window(sig, SPEED_WINDOW), 0]
                out.append(SpeedPoint(h.u1, float(v.mean()), float(v.std()), d))
    return out


def _spread_range(values: Sequence[float]) -> tuple[float, float]:
    """An interval for uniform draws from their sample: the range widened by (n+1)/(n−1)."""
    v = np.asarray(values, float)
    if len(v) < 2:
        return float(v.min()), float(v.max())
    centre, half = (
        0.5 * (v.max() + v.min()),
        0.5 * (v.max() - v.min()) * (len(v) + 1) / (len(v) - 1),
    )
    return float(centre - half), float(centre + half)


def fit_speed(sigs: Sequence[Signals], base: SpeedModel) -> SpeedFit:
    """Nonlinear least squares of (4.2) with per-drive factors (see the module docstring)."""
    pts = speed_points(sigs)
    names = tuple(str(s.log.path) for s in sigs)
    moving = [p for p in pts if p.speed > V_MOVING]
    levels = sorted({round(p.u1, 6) for p in moving})
    if len(levels) < MIN_SPEED_LEVELS:
        raise CalibrationError(
            f"{', '.join(names) or '(no speed logs)'}: too few samples for the speed model: "
            f"{len(levels)} u1 levels held ≥ {SPEED_HOLD} s with the chair moving "
            f"(need ≥ {MIN_SPEED_LEVELS}; drive a speed sweep)"
        )
    u1_stop = min(levels)
    drives = sorted({p.drive for p in moving})
    index = {d: i for i, d in enumerate(drives)}
    u = np.array([p.u1 for p in moving])
    v = np.array([p.speed for p in moving])
    di = np.array([index[p.drive] for p in moving])
    # Saturation reached if the top levels' mean speeds level off.
    top = [np.mean([p.speed for p in moving if round(p.u1, 6) == lv]) for lv in levels[-2:]]
    saturated = len(levels) >= 4 and top[1] < 1.02 * top[0]
    below = u < (levels[-3] if saturated else levels[-1] + 1)
    a2_0, a1_0 = np.polyfit(u[below], np.log(v[below]), 1)
    n_d = len(drives)

    def unpack(x):
        lnf = np.zeros(n_d)
        lnf[:-1] = x[3:]
        lnf[-1] = -lnf[:-1].sum()
        return x[0], x[1], x[2], lnf

    def residual(x):
        a1, a2, sat, lnf = unpack(x)
        return np.exp(lnf[di] + a1 + a2 * np.minimum(u, sat)) - v

    sat0 = levels[-2] if saturated else levels[-1]
    x0 = np.concatenate([[a1_0, a2_0, sat0], np.zeros(n_d - 1)])
    lo = np.concatenate([[-np.inf, 1e-3, levels[0]], np.full(n_d - 1, -1.0)])
    hi = np.concatenate(
        [[np.inf, np.inf, levels[-1] + (0.0 if not saturated else 0.05)], np.full(n_d - 1, 1.0)]
    )
    if not saturated:  # u1_sat is not identifiable: hold it at the highest level driven
        lo[2], hi[2] = levels[-1] - 1e-9, levels[-1] + 1e-9
        x0[2] = levels[-1]
    fit = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac")
    a1, a2, sat, lnf = unpack(fit.x)
    dof = max(len(v) - len(fit.x), 1)
    s2 = float(fit.fun @ fit.fun) / dof
    try:
        cov = np.linalg.pinv(fit.jac.T @ fit.jac) * s2
        a1_std, a2_std = float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1]))
    except np.linalg.LinAlgError:  # pragma: no cover - degenerate Jacobian
        a1_std = a2_std = math.nan
    factors = tuple(float(f) for f in np.exp(lnf))
    model = SpeedModel(a1=float(a1), a2=float(a2), u1_stop=float(u1_stop), u1_sat=float(sat))
    return SpeedFit(
        model, a1_std, a2_std, factors, _spread_range(factors), saturated, tuple(pts), names
    )


# -- acceleration phase ----------------------------------------------------------------------------


@dataclass(frozen=True)
class AccelerationFit:
    """One step from rest to u1: the better of a first-order and a linear-ramp fit."""

    u1: float
    kind: str
    """'first order' or 'linear'."""
    time_constant: float
    """τ of the first-order fit [s]."""
    ramp_rate: float
    """a of the ramp fit [m/s²]."""
    final_speed: float
    rms: tuple[float, float]
    """RMS residuals [m/s] of the (first-order, linear) fits."""
    t: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)


def fit_acceleration(sig: Signals) -> AccelerationFit:
    """Fit the first hold with u1 > 0 of an acceleration drive (a step from rest, §4.2.2)."""
    step = next((h for h in holds(sig) if h.u1 > 0), None)
    period = float(sig.log.header.control_period)
    if step is None or step.end - step.start < round(2.0 / period):
        raise CalibrationError(
            f"{sig.log.path}: too few samples for the acceleration phase "
            "(need a step from rest to u1 > 0 held ≥ 2 s)"
        )
    rows = slice(step.start, step.end)
    t = sig.t[rows] - sig.t[step.start - 1] - 0.5 * period  # mid-period of each frame's average
    v = sig.vel[rows, 0]
    v_end = float(v[-round(SPEED_WINDOW / period) :].mean())
    first = least_squares(
        lambda x: x[0] * (1 - np.exp(-t / x[1])) - v, [v_end, 0.5], bounds=([0, 1e-3], [np.inf, 20])
    )
    ramp = least_squares(
        lambda x: np.minimum(x[0], x[1] * t) - v,
        [v_end, max(v_end, 0.1)],
        bounds=([0, 1e-3], [np.inf, 100]),
    )
    rms = (float(np.sqrt(np.mean(first.fun**2))), float(np.sqrt(np.mean(ramp.fun**2))))
    kind = "first order" if rms[0] <= rms[1] else "linear"
    return AccelerationFit(
        step.u1, kind, float(first.x[1]), float(ramp.x[1]), v_end, rms, t.copy(), v.copy()
    )


# -- steering model --------------------------------------------------------------------------------


@dataclass(frozen=True)
class SteerPoint:
    """A steady steering angle φ [rad] (4.3) at (u1, u2); ``outward`` on the way to full lock."""

    u1: float
    u2: float
    phi: float
    outward: bool


@dataclass(frozen=True)
class SteeringFit:
    """The steering model (4.6) and what it was fitted to."""

    model: SteeringModel
    points: tuple[SteerPoint, ...]
    noise_floor: float
    """|φ| below which a level counts as not steering [rad]."""
    coupling_fitted: bool


def steer_points(sigs: Sequence[Signals], wheelbase: float) -> tuple[list[SteerPoint], list[float]]:
    """φ of every hold of the steering sweeps, and the straight holds' drift angles."""
    out, drift = [], []
    for sig in sigs:
        prev = 0.0
        for h in holds(sig):
            if h.u1 <= 0 or h.seconds(sig) < STEER_HOLD:
                continue
            w = h.window(sig, STEER_WINDOW)
            v, om = sig.vel[w, 0], sig.vel[w, 1]
            ok = v > 0.05
            if ok.sum() < 3:
                continue
            phi = float(np.mean(np.arctan(om[ok] * wheelbase / v[ok])))  # (4.3)
            if h.u2 == 0:
                drift.append(phi)
            else:
                out.append(SteerPoint(h.u1, h.u2, phi, abs(h.u2) >= abs(prev)))
            prev = h.u2
    return out, drift


def _side(points: list[SteerPoint], sign: float, floor: float, where: str):
    """Saturation point, lock angle and the fitted tansig of one side (sign +1 left, −1 right)."""
    side = [p for p in points if p.u2 * sign > 0]
    levels = sorted({round(abs(p.u2), 6) for p in side})
    mean = {lv: float(np.mean([p.phi for p in side if round(abs(p.u2), 6) == lv])) for lv in levels}
    if len(levels) < MIN_STEER_LEVELS:
        raise CalibrationError(
            f"{where}: too few samples for the {'left' if sign > 0 else 'right'} steering: "
            f"{len(levels)} u2 levels (need ≥ {MIN_STEER_LEVELS}; drive a steering sweep)"
        )
    lock = mean[levels[-1]]
    tol = max(0.01, 0.03 * abs(lock))
    sat = levels[-1]
    for lv in reversed(levels):
        if abs(mean[lv] - lock) > tol:
            break
        sat = lv
    lock = float(np.mean([mean[lv] for lv in levels if lv >= sat]))
    use = [p for p in side if abs(p.phi) > floor and round(abs(p.u2), 6) <= sat]
    if len({round(abs(p.u2), 6) for p in use}) < MIN_STEER_LEVELS:
        raise CalibrationError(
            f"{where}: too few steering levels between the dead band and saturation on the "
            f"{'left' if sign > 0 else 'right'} side (need ≥ {MIN_STEER_LEVELS}; "
            "use smaller u2 steps)"
        )
    u = np.array([p.u2 for p in use])
    phi = np.array([p.phi for p in use])
    start = TansigSide.through(
        u2_zero=sign * 0.01,
        u2_sat=sign * sat,
        phi_sat=lock,
        steepness=20.0,
        centre=sign * 0.5 * sat,
    )
    x0 = [start.c1, start.c2, start.c3, start.c4]
    fit = least_squares(
        lambda x: 2 * x[0] / (1 + np.exp(-2 * x[1] * (u - x[2]))) + x[3] - phi,
        x0,
        bounds=([1e-3, 1.0, -0.5, -5.0], [5.0, 500.0, 0.5, 5.0]),
        x_scale="jac",
    )
    piece = TansigSide(*(float(c) for c in fit.x))
    try:
        zero = abs(float(tansig_piece_inverse(0.0, piece.c1, piece.c2, piece.c3, piece.c4)))
    except (ValueError, ZeroDivisionError):
        zero = math.nan
    if not math.isfinite(zero):
        zero = min(levels)
    return sat, piece, zero


def fit_steering(sigs: Sequence[Signals], base: SteeringModel, wheelbase: float) -> SteeringFit:
    """Fit (4.6) per side at the reference u1, then the u1 cross-coupling (see the docstring)."""
    where = ", ".join(str(s.log.path) for s in sigs) or "(no steering logs)"
    points, drift = steer_points(sigs, wheelbase)
    if not points:
        raise CalibrationError(f"{where}: too few samples for the steering model: no u2 holds")
    u1s = sorted({round(p.u1, 6) for p in points})
    u1_ref = min(u1s, key=lambda v: abs(v - base.u1_reference))
    ref = [p for p in points if round(p.u1, 6) == u1_ref]
    drift_std = float(np.sqrt(np.mean(np.square(drift)))) if drift else base.drift_std
    floor = max(0.02, 3.0 * drift_std)
    sat_l, left, zero_l = _side(ref, 1.0, floor, where)
    sat_r, right, zero_r = _side(ref, -1.0, floor, where)
    dead = min(max(zero_l, zero_r), 0.9 * min(sat_l, sat_r))

    def model(k: float) -> SteeringModel:
        return SteeringModel(
            right=right,
            left=left,
            dead_band=dead,
            u2_right_sat=-sat_r,
            u2_left_sat=sat_l,
            u1_coupling=k,
            u1_reference=u1_ref,
            delay=base.delay,
            slew_rate=base.slew_rate,
            drift_std=drift_std,
            sides=base.sides,
        )

    others = [p for p in points if round(p.u1, 6) != u1_ref and abs(p.phi) > floor]
    k = base.u1_coupling
    if others:
        u2o = np.array([p.u2 for p in others])
        u1o = np.array([p.u1 for p in others])
        phio = np.array([p.phi for p in others])
        res = minimize_scalar(
            lambda kk: float(np.sum((model(kk).angle(u2o, u1o) - phio) ** 2)),
            bounds=(0.0, 15.0),
            method="bounded",
        )
        k = float(res.x)
    return SteeringFit(model(k), tuple(points), floor, bool(others))


# -- the whole identification, and its check ------------------------------------------------------


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`."""

    speed: SpeedFit
    acceleration: tuple[AccelerationFit, ...]
    steering: SteeringFit
    profile: VehicleProfile
    dynamics: DynamicsFit | None = None


def identify(logs: Sequence[DriveLog], profile: VehicleProfile) -> Identification:
    """Fit the speed, acceleration, spread and steering models; ``profile`` supplies the odometry
    parameters (calibrate first) and everything not identified."""
    params = OdometryParameters.of(profile)
    kinds = split_logs(logs)
    speed_logs = kinds.get("speed_sweep", []) + kinds.get("acceleration", [])
    if not speed_logs:
        raise CalibrationError("no speed_sweep or acceleration drive among the logs")
    if not kinds.get("steering_sweep"):
        raise CalibrationError("no steering_sweep drive among the logs")
    speed = fit_speed([signals(log, params) for log in speed_logs], profile.speed)
    accel = tuple(fit_acceleration(signals(log, params)) for log in kinds.get("acceleration", []))
    steering = fit_steering(
        [signals(log, params) for log in kinds["steering_sweep"]],
        profile.steering,
        profile.geometry.wheelbase,
    )
    overrides: dict = {
        "name": f"{profile.name}_identified",
        "description": f"{profile.description} Speed and steering identified (thesis §4).",
        "speed": {
            "a1": speed.model.a1,
            "a2": speed.model.a2,
            "u1_stop": speed.model.u1_stop,
            "u1_sat": speed.model.u1_sat,
        },
        "speed_spread": {"steady_speed_factor": list(speed.spread)},
        "steering": _steering_mapping(steering.model),
    }
    from trax_gym.calibration.dynamics import fit_dynamics

    stop_logs = speed_logs + kinds.get("steering_sweep", []) + kinds.get("steering_step", [])
    dynamics = fit_dynamics(
        [signals(log, params) for log in kinds.get("steering_step", [])],
        [signals(log, params) for log in stop_logs],
        profile.geometry.wheelbase,
    )
    for section, values in dynamics.overrides().items():
        overrides[section] = {**overrides.get(section, {}), **values}
    acc = _acceleration_overrides(accel)
    # one τ per drive: from its stop where it has one, else from its first-order step
    taus = {
        str(log.path): f.time_constant
        for log, f in zip(kinds.get("acceleration", []), accel)
        if f.kind == "first order"
    }
    taus.update({b.path: b.time_constant for b in dynamics.brakes})
    if len(taus) >= 2:
        lo, hi = _spread_range(list(taus.values()))
        acc["time_constant"] = [max(lo, 0.0), hi]
    if acc:
        overrides["acceleration"] = acc
    return Identification(speed, accel, steering, profile.with_overrides(overrides), dynamics)


def _steering_mapping(m: SteeringModel) -> dict:
    side = lambda s: {"c1": s.c1, "c2": s.c2, "c3": s.c3, "c4": s.c4}  # noqa: E731
    return {
        "right": side(m.right),
        "left": side(m.left),
        "dead_band": m.dead_band,
        "u2_right_sat": m.u2_right_sat,
        "u2_left_sat": m.u2_left_sat,
        "u1_coupling": m.u1_coupling,
        "u1_reference": m.u1_reference,
        "drift_std": m.drift_std,
    }


def _acceleration_overrides(fits: Sequence[AccelerationFit]) -> dict:
    out: dict = {}
    first = [f for f in fits if f.kind == "first order"]
    linear = [f for f in fits if f.kind == "linear"]
    if first:
        lo, hi = _spread_range([f.time_constant for f in first])
        out["time_constant"] = [max(lo, 0.0), hi]
    if linear:
        lo, hi = _spread_range([f.ramp_rate for f in linear])
        out["ramp_rate"] = [max(lo, 1e-3), hi]
    if first and linear and max(f.u1 for f in linear) < min(f.u1 for f in first):
        out["linear_below_u1"] = 0.5 * (max(f.u1 for f in linear) + min(f.u1 for f in first))
    return out


def prediction_errors(
    logs: Sequence[DriveLog],
    profile: VehicleProfile,
    *,
    odometry: OdometryParameters | None = None,
    horizon: float = 3.0,
    every: float = 1.0,
) -> np.ndarray:
    """Position errors [m] of open-loop predictions ``horizon`` [s] ahead, planner-style.

    From each start (every ``every`` s, the chair moving, u1 ≥ u1_stop over the horizon) the
    logged commands are run through the profile's speed model (4.2), steering model (4.6) and the
    tricycle (2.15) — as the planner's rollouts use them — and compared with the odometry pose
    (recomputed with ``odometry`` where given) ``horizon`` later.
    """
    errs = []
    L = profile.geometry.wheelbase
    for log in logs:
        sig = signals(log, odometry)
        period = float(log.header.control_period)
        n_h, n_e = round(horizon / period), max(1, round(every / period))
        for k in range(1, len(log) - n_h, n_e):
            u = sig.u[k + 1 : k + 1 + n_h]
            if sig.vel[k, 0] < 0.05 or not (u[:, 0] >= profile.speed.u1_stop).all():
                continue
            v = profile.speed.steady_speed(u[:, 0])
            phi = profile.steering.angle(u[:, 1], u[:, 0])
            pose = sig.pose[k].copy()
            for vj, pj in zip(v, phi):
                pose = tricycle_step(pose, float(vj), float(pj), L, period)
            errs.append(float(np.hypot(*(pose[:2] - sig.pose[k + n_h, :2]))))
    return np.array(errs)


def rms(values: np.ndarray) -> float:
    """Root mean square (NaN for none)."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan
