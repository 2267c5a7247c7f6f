"""Odometry calibration (thesis §3): wheel radii (3.1)–(3.2), wheel base (3.3), validation §3.2.4.

Every fit reads the raw encoder counts of the logs, never the odometry pose the chair computed with
its old parameters, so one set of drives serves any candidate parameters: odometry is recomputed
from the counts with (2.1)–(2.9) by :func:`odometry_poses`.

**Wheel radii (3.1)–(3.2).** On the straight drive at the wall, the laser's line fit
(:func:`~trax_gym.calibration.laser_geometry.wall_line`) gives each frame the rear axle's distance
to the wall and the heading relative to it. Per frame k the path increment Δs_k is the drop of that
distance over cos ψ, and the laser's heading change Δθ_k splits it between the wheels:
b_k = (Δs_k + (B/2)Δθ_k, Δs_k − (B/2)Δθ_k) — the thesis takes both equal to the distance, which is
the Δθ = 0 case; the chair never drives exactly straight (§3.2.2), and B is only needed roughly for
this small term. Then r̂ = argmin Σ‖A_k r − b_k‖², A_k = diag(n Δe_r,k, n Δe_l,k), solved per wheel
in closed form.

**Wheel base (3.3).** Over the marked laps of a circle of known radius R, with the calibrated radii,
the odometry's radius R̂ = (B/2)(r_r E_r + r_l E_l)/(r_r E_r − r_l E_l) (E: the counts over the
laps) must equal R, so B = 2R |r_r E_r − r_l E_l| / (r_r E_r + r_l E_l). The clockwise and
counter-clockwise estimates are averaged: a residual error in the ratio r_r/r_l biases them in
opposite directions and cancels.

**Validation (§3.2.4).** Laser points drawn in odometry coordinates show the room twisting when the
parameters are wrong. The twist is measured as the odometry's heading change over the laps minus
the true one: ±2π per lap plus the small heading difference between the chair's true poses at the
start and end marks, which the laser measures by matching the two scans
(:func:`~trax_gym.calibration.laser_geometry.match_scans`). From (2.5), a twist τ per lap has two
parts: the part common to both directions, a = (τ_ccw + τ_cw)/2, comes from the radii's ratio —
an odometry heading drift of (ε_r − ε_l)·2πR/B per lap whatever the direction; the opposite part,
b = (τ_ccw − τ_cw)/2 = 2π(B_true r̄/(B r̄_true) − 1), comes from the wheel base (a common error of
both radii looks exactly like a wheel-base error here — the straight drive pins the radii). So:
opposite twists → wheel base wrong; the same twist → radii wrong; neither → both right.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from trax_gym.calibration.drives import LAPS_BEGIN, LAPS_END
from trax_gym.calibration.laser_geometry import match_scans, scan_points, wall_line
from trax_gym.chair.drive_log import DriveLog, DriveLogError
from trax_gym.models.kinematics import arc_core
from trax_gym.vehicle.profile import VehicleProfile

RADII_TOLERANCE = 5e-4
"""Relative error of the radii's ratio below which the twist calls the radii right [-]: a 0.05 %
mismatch twists the 2 m circle by 0.011 rad per lap, ten times what the scan match resolves."""
TRACK_TOLERANCE = 2.5e-3
"""Relative wheel-base error below which the twist calls it right [-] (0.016 rad per lap)."""
TRACK_AGREEMENT = 0.01
"""Largest relative difference of the CW and CCW wheel-base estimates after the radii's
refinement [-]; more means the chair was not on the circle (e.g. it could not steer that tight)."""


class CalibrationError(ValueError):
    """The logs cannot give a fit: says which files and what is missing."""


@dataclass(frozen=True)
class OdometryParameters:
    """What odometry (2.1)–(2.5) needs: radii r_r, r_l [m], track B [m], n [rad/count]."""

    radius_right: float
    radius_left: float
    track: float
    rad_per_count: float

    @classmethod
    def of(cls, profile: VehicleProfile) -> OdometryParameters:
        """The profile's nominal values."""
        w = profile.wheels
        return cls(w.radius_right, w.radius_left, profile.geometry.track, w.rad_per_count)

    def travel(self, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Wheel travels (Δd_r, Δd_l) [m] for count increments [..., 2], eqs. (2.1)–(2.2)."""
        c = np.asarray(counts, float)
        return (
            self.rad_per_count * self.radius_right * c[..., 0],
            self.rad_per_count * self.radius_left * c[..., 1],
        )


def odometry_poses(log: DriveLog, params: OdometryParameters) -> np.ndarray:
    """Odometry [N, 3] recomputed from the log's counts with ``params``, from its first pose.

    Each frame's count increments are integrated as one arc, eqs. (2.4)–(2.9).
    """
    log.require(records=2, counts=True)
    assert log.counts is not None
    d_r, d_l = params.travel(np.diff(log.counts, axis=0))
    out = np.empty((len(log), 3))
    x, y, th = (float(v) for v in log.pose[0])
    out[0] = x, y, th
    for k, (a, b) in enumerate(zip(d_r.tolist(), d_l.tolist()), start=1):
        x, y, th = arc_core(x, y, th, 0.5 * (a + b), (a - b) / params.track)
        out[k] = x, y, th
    return out


def drive_kind(log: DriveLog) -> str:
    """The drive's name from the header (``meta["drive"]``), or DriveLogError."""
    kind = log.header.meta.get("drive")
    if not isinstance(kind, str):
        raise DriveLogError(
            "the header's meta names no calibration drive ('drive'); "
            "record it with trax-gym calibration-drives or trax_gym.calibration.drives",
            path=log.path,
            line=1,
            field="meta.drive",
        )
    return kind


def laps_rows(log: DriveLog) -> tuple[int, int]:
    """Rows of the ``laps begin`` and ``laps end`` marks of a circle log."""
    marks = {text: row for row, text in log.events}
    for mark in (LAPS_BEGIN, LAPS_END):
        if mark not in marks:
            cut = " (the log is cut off)" if log.truncated else ""
            raise DriveLogError(
                f"no '{mark}' mark: the laps are incomplete{cut}", path=log.path, field="event"
            )
    return marks[LAPS_BEGIN], marks[LAPS_END]


def _meta_number(log: DriveLog, name: str) -> float:
    value = log.header.meta.get(name)
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise DriveLogError(
            f"must be a positive number (got {value!r})",
            path=log.path,
            line=1,
            field=f"meta.{name}",
        )
    return float(value)


# -- wheel radii, (3.1)–(3.2) -------------------------------------------------------------------


@dataclass(frozen=True)
class RadiiFit:
    """Wheel radii [m] by (3.1)–(3.2); samples used, laser-measured distance [m], RMS residual
    of b_k per wheel [m]."""

    radius_right: float
    radius_left: float
    samples: int
    distance: float
    residual_rms: tuple[float, float]


MIN_WALL_SAMPLES = 20
MIN_WALL_DISTANCE = 2.0


def fit_wheel_radii(logs: Sequence[DriveLog], profile: VehicleProfile) -> RadiiFit:
    """Least squares (3.2) over the frames of the wall drives (see the module docstring)."""
    if not logs:
        raise CalibrationError("the wheel radii need a straight drive at a wall ('wall' log)")
    g, n = profile.geometry, profile.wheels.rad_per_count
    angles, max_range = profile.laser.angles, profile.laser.max_range
    a_rows, b_rows, distance = [], [], 0.0
    for log in logs:
        log.require(records=MIN_WALL_SAMPLES, counts=True, ranges=True)
        assert log.counts is not None and log.ranges is not None
        axle, psi = np.full(len(log), np.nan), np.full(len(log), np.nan)
        for k in range(len(log)):
            line = wall_line(log.ranges[k], angles, max_range)
            if line is not None and line.distance > 0.5:
                pb = line.angle + g.laser_yaw  # the wall's normal in the body frame
                axle[k] = line.distance + g.laser_x * math.cos(pb) + g.laser_y * math.sin(pb)
                psi[k] = pb
        ok = np.isfinite(axle[1:]) & np.isfinite(axle[:-1])
        de = np.diff(log.counts, axis=0)[ok]
        ds = -np.diff(axle)[ok] / np.cos(0.5 * (psi[1:] + psi[:-1]))[ok]
        dth = -np.diff(psi)[ok]
        a_rows.append(n * de)
        b_rows.append(np.column_stack([ds + 0.5 * g.track * dth, ds - 0.5 * g.track * dth]))
        distance += float(np.nansum(ds))
    a, b = np.concatenate(a_rows), np.concatenate(b_rows)
    names = ", ".join(str(log.path) for log in logs)
    if len(a) < MIN_WALL_SAMPLES or distance < MIN_WALL_DISTANCE or not (a > 0).any():
        raise CalibrationError(
            f"{names}: too few samples for the wheel radii: {len(a)} frames with the wall in view "
            f"over {distance:.2f} m (need ≥ {MIN_WALL_SAMPLES} frames over ≥ "
            f"{MIN_WALL_DISTANCE} m driven toward a wall)"
        )
    r = (a * b).sum(axis=0) / (a * a).sum(axis=0)  # (3.2), per wheel: A_k is diagonal
    res = np.sqrt(np.mean((a * r - b) ** 2, axis=0))
    return RadiiFit(float(r[0]), float(r[1]), len(a), distance, (float(res[0]), float(res[1])))


# -- wheel base, (3.3) -----------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackFit:
    """Wheel base B [m] by (3.3): the mean of the per-log estimates ``per_log`` (direction, B)."""

    track: float
    per_log: tuple[tuple[str, float], ...]


def fit_track(logs: Sequence[DriveLog], params: OdometryParameters) -> TrackFit:
    """B such that the odometry's circle radius (3.3) over the marked laps equals the true one."""
    if not logs:
        raise CalibrationError("the wheel base needs the circle drives ('circle' logs)")
    per_log = []
    for log in logs:
        log.require(records=10, counts=True)
        assert log.counts is not None
        i, j = laps_rows(log)
        radius = _meta_number(log, "radius")
        d_r, d_l = params.travel(log.counts[j] - log.counts[i])
        if abs(d_r - d_l) < 1e-6 * abs(d_r + d_l) or d_r + d_l <= 0:
            raise CalibrationError(f"{log.path}: the wheels travelled alike: not a circle drive")
        per_log.append(
            (
                str(log.header.meta.get("direction", "?")),
                float(2 * radius * abs(d_r - d_l) / (d_r + d_l)),
            )
        )
    return TrackFit(float(np.mean([b for _, b in per_log])), tuple(per_log))


# -- validation, §3.2.4 ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Twist:
    """The room's twist on one circle drive: per lap [rad], counter-clockwise positive."""

    direction: Literal["ccw", "cw"]
    per_lap: float
    laps: int
    scan_rotation: float
    """True heading change between the start and end marks beyond whole laps, from the laser
    [rad]."""


def measure_twist(log: DriveLog, params: OdometryParameters, profile: VehicleProfile) -> Twist:
    """The odometry's heading error over the marked laps of a circle log, per lap."""
    log.require(records=10, counts=True, ranges=True)
    assert log.counts is not None and log.ranges is not None
    i, j = laps_rows(log)
    direction = log.header.meta.get("direction")
    if direction not in ("ccw", "cw"):
        raise DriveLogError(
            f"must be 'ccw' or 'cw' (got {direction!r})", path=log.path, field="meta.direction"
        )
    laps = int(_meta_number(log, "laps"))
    d_r, d_l = params.travel(log.counts[j] - log.counts[i])
    turned = (d_r - d_l) / params.track  # (2.5) summed over the laps
    angles, max_range = profile.laser.angles, profile.laser.max_range
    rotation, _ = match_scans(
        scan_points(log.ranges[i], angles, max_range), scan_points(log.ranges[j], angles, max_range)
    )
    sign = 1.0 if direction == "ccw" else -1.0
    twist = (turned - sign * 2 * math.pi * laps - rotation) / laps
    return Twist(direction, float(twist), laps, float(rotation))  # type: ignore[arg-type]


Culprit = Literal["wheel radii", "wheel base", "both", "neither"]


@dataclass(frozen=True)
class Diagnosis:
    """What the twists say (§3.2.4): the culprit and the relative errors they imply."""

    culprit: Culprit
    radii_ratio_error: float
    """Implied (ε_r − ε_l) of the odometry's radii [-] from the common twist."""
    track_error: float
    """Implied B_true/B − 1 [-] from the opposite twist."""
    twist_ccw: float
    twist_cw: float

    def describe(self) -> str:
        words = {
            "wheel radii": "the room twists the same way both laps: the wheel radii are wrong",
            "wheel base": "the room twists opposite ways: the wheel base is wrong",
            "both": "the twists differ and do not cancel: radii and wheel base both wrong",
            "neither": "no twist either way: radii and wheel base are right",
        }
        return (
            f"twist per lap CCW {self.twist_ccw:+.4f} rad, CW {self.twist_cw:+.4f} rad → "
            f"{words[self.culprit]} (implied radii ratio error {self.radii_ratio_error:+.3%}, "
            f"wheel base error {self.track_error:+.3%})"
        )


def diagnose(twists: Sequence[Twist], radius: float, track: float) -> Diagnosis:
    """The culprit from one CCW and one CW twist (the means if there are several)."""
    by = {d: [t.per_lap for t in twists if t.direction == d] for d in ("ccw", "cw")}
    if not by["ccw"] or not by["cw"]:
        raise CalibrationError(
            "the twist diagnosis needs a clockwise and a counter-clockwise drive"
        )
    ccw, cw = float(np.mean(by["ccw"])), float(np.mean(by["cw"]))
    same, opposite = 0.5 * (ccw + cw), 0.5 * (ccw - cw)
    ratio = same * track / (2 * math.pi * radius)
    base = opposite / (2 * math.pi)
    radii_bad, base_bad = abs(ratio) > RADII_TOLERANCE, abs(base) > TRACK_TOLERANCE
    culprit: Culprit = (
        "both"
        if radii_bad and base_bad
        else "wheel radii"
        if radii_bad
        else "wheel base"
        if base_bad
        else "neither"
    )
    return Diagnosis(culprit, float(ratio), float(base), ccw, cw)


# -- the whole calibration -------------------------------------------------------------------------


def calibrated_profile(
    profile: VehicleProfile, radius_right: float, radius_left: float, track: float
) -> VehicleProfile:
    """``profile`` with the calibrated nominal radii and track.

    The simulator's ``truth`` scales are rescaled so that the chair's TRUE radii and track stay
    what they were (new scale = true / new nominal): the calibrated profile simulates the same
    physical chair, now with better odometry.
    """
    w, g, t = profile.wheels, profile.geometry, profile.truth
    true_r, true_l = w.radius_right * t.radius_right_scale, w.radius_left * t.radius_left_scale
    true_b = g.track * t.track_scale
    return profile.with_overrides(
        {
            "name": f"{profile.name}_calibrated",
            "description": f"{profile.description} Odometry calibrated (thesis §3).",
            "wheels": {"radius_right": radius_right, "radius_left": radius_left},
            "geometry": {"track": track},
            "truth": {
                "radius_right_scale": true_r / radius_right,
                "radius_left_scale": true_l / radius_left,
                "track_scale": true_b / track,
            },
        }
    )


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`."""

    radii: RadiiFit
    """The radii of (3.1)–(3.2)."""
    refined_radii: tuple[float, float] | None
    """The radii after the twist's refinement (None without it); ``after`` holds what is used."""
    track: TrackFit
    before: OdometryParameters
    after: OdometryParameters
    twists_before: tuple[Twist, ...]
    twists_after: tuple[Twist, ...]
    diagnosis_before: Diagnosis
    diagnosis_after: Diagnosis
    profile: VehicleProfile
    validated_on: tuple[Path, ...]
    """The circle logs the twists were measured on."""
    independent: bool
    """Whether those were separate validation laps (``purpose: validation``); if not, the twists
    after the calibration re-use the fitted laps and only check the radii's ratio."""


def split_logs(logs: Sequence[DriveLog]) -> dict[str, list[DriveLog]]:
    """The logs by drive kind (``wall``, ``circle``, ``speed_sweep``, …)."""
    out: dict[str, list[DriveLog]] = {}
    for log in logs:
        out.setdefault(drive_kind(log), []).append(log)
    return out


def calibrate(
    logs: Sequence[DriveLog], profile: VehicleProfile, *, refine: bool = True
) -> Calibration:
    """Radii from the wall drives (3.2), B from the circles with those radii (3.3), the twists.

    ``refine``: where the twists after that still share a common part (the radii's ratio, which the
    straight drive resolves only to a few 0.01 %), move the radii apart by it, keeping their mean
    from (3.2), and fit B again — the thesis's validation loop (§3.2.4) closed by the measured
    twist instead of another drive at the wall.

    The twists before and after are measured on the validation laps (circle logs with
    ``purpose: validation``, driven once more as §3.2.4 asks) where there are any.
    """
    kinds = split_logs(logs)
    walls, all_circles = kinds.get("wall", []), kinds.get("circle", [])
    circles = [c for c in all_circles if c.header.meta.get("purpose", "fit") != "validation"]
    checks = [c for c in all_circles if c.header.meta.get("purpose") == "validation"] or circles
    names = ", ".join(str(log.path) for log in logs) or "(no logs)"
    if not walls or not circles:
        missing = [k for k, v in (("wall", walls), ("circle", circles)) if not v]
        raise CalibrationError(f"{names}: no {' or '.join(missing)} drive among the logs")
    radii = fit_wheel_radii(walls, profile)
    before = OdometryParameters.of(profile)
    radius = _meta_number(circles[0], "radius")
    r_r, r_l = radii.radius_right, radii.radius_left
    track = fit_track(circles, OdometryParameters(r_r, r_l, before.track, before.rad_per_count))
    after = OdometryParameters(r_r, r_l, track.track, before.rad_per_count)
    tw_after = tuple(measure_twist(c, after, profile) for c in circles)
    diag_after = diagnose(tw_after, radius, after.track)
    refined = None
    if refine:
        ratio = diag_after.radii_ratio_error
        r_r, r_l = r_r * (1 - 0.5 * ratio), r_l * (1 + 0.5 * ratio)
        refined = (r_r, r_l)
        track = fit_track(circles, OdometryParameters(r_r, r_l, before.track, before.rad_per_count))
        after = OdometryParameters(r_r, r_l, track.track, before.rad_per_count)
        tw_after = tuple(measure_twist(c, after, profile) for c in circles)
        diag_after = diagnose(tw_after, radius, after.track)
    values = [b for _, b in track.per_log]
    if max(values) - min(values) > TRACK_AGREEMENT * track.track:
        raise CalibrationError(
            f"{', '.join(str(c.path) for c in circles)}: the laps disagree on the wheel base "
            f"({', '.join(f'{d} {b:.4f} m' for d, b in track.per_log)}): the chair did not stay on "
            "the circle (too tight for its steering?) — drive the laps again"
        )
    tw_before = tuple(measure_twist(c, before, profile) for c in checks)
    tw_after = tuple(measure_twist(c, after, profile) for c in checks)
    diag_after = diagnose(tw_after, _meta_number(checks[0], "radius"), after.track)
    return Calibration(
        radii=radii,
        refined_radii=refined,
        track=track,
        before=before,
        after=after,
        twists_before=tw_before,
        twists_after=tw_after,
        diagnosis_before=diagnose(tw_before, _meta_number(checks[0], "radius"), before.track),
        diagnosis_after=diag_after,
        profile=calibrated_profile(profile, after.radius_right, after.radius_left, after.track),
        validated_on=tuple(c.path for c in checks),
        independent=checks is not circles,
    )


def laser_map(
    log: DriveLog, poses: np.ndarray, profile: VehicleProfile, rows: Sequence[int] | np.ndarray
) -> np.ndarray:
    """Laser returns of frames ``rows`` in the coordinates of ``poses`` [N, 3] → points [k, 2]."""
    assert log.ranges is not None
    g = profile.geometry
    angles, max_range = profile.laser.angles, profile.laser.max_range
    out = []
    for k in rows:
        p = scan_points(log.ranges[k], angles, max_range)
        x, y, th = poses[k]
        c, s = math.cos(th), math.sin(th)
        lx, ly, lth = (
            x + c * g.laser_x - s * g.laser_y,
            y + s * g.laser_x + c * g.laser_y,
            th + g.laser_yaw,
        )
        cl, sl = math.cos(lth), math.sin(lth)
        out.append(
            np.column_stack([lx + cl * p[:, 0] - sl * p[:, 1], ly + sl * p[:, 0] + cl * p[:, 1]])
        )
    return np.concatenate(out) if out else np.zeros((0, 2))


def end_point_error(log: DriveLog, poses: np.ndarray | None = None) -> float:
    """Distance [m] between the last odometry pose (``poses`` or the log's) and the true one
    (simulator logs only: the real chair's is measured with a ruler, §3.2.5)."""
    if log.truth is None:
        raise DriveLogError(
            "has no ground truth (a real chair's end point is measured by hand)",
            path=log.path,
            field="truth",
        )
    p = log.pose if poses is None else poses
    return float(np.hypot(*(p[-1, :2] - log.truth["pose"][-1, :2])))
