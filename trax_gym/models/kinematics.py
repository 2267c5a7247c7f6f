"""Kinematics: the exact circle-arc pose update shared by the tricycle model and odometry.

Pose is (x [m], y [m], θ [rad]) of the middle of the rear axle in the world frame.

Both models advance the pose along a circle arc of length ``s`` [m] that turns the heading by
``Δθ`` [rad]; the chord of that arc is ``Δd = (2 s / Δθ) sin(Δθ / 2)`` ((2.9), (2.16)) and is laid
off at the mean heading ``θ + Δθ/2`` ((2.8), (2.15)):

    x' = x + Δd cos(θ + Δθ/2),   y' = y + Δd sin(θ + Δθ/2),   θ' = θ + Δθ

- Tricycle model (2.15)–(2.16): ``s = V Ts`` and ``Δθ = (V Ts / L) tan φ`` (2.14).
- Odometry (2.1)–(2.9): wheel travels ``Δd_r = n r_r Δe_r``, ``Δd_l = n r_l Δe_l`` (2.1)–(2.2),
  ``s = (Δd_r + Δd_l)/2`` (2.4) and ``Δθ = (Δd_r − Δd_l)/B`` (2.5).
"""

from __future__ import annotations

import math

import numpy as np
from numba import guvectorize, njit

_SMALL = 1e-9


@njit(cache=True)
def chord(s: float, dtheta: float) -> float:
    """Chord [m] of an arc of length s [m] turning by Δθ [rad], eqs. (2.9)/(2.16)."""
    h = 0.5 * dtheta
    if abs(h) < _SMALL:
        return s * (1.0 - h * h / 6.0)
    return s * math.sin(h) / h


@njit(cache=True)
def arc_core(x: float, y: float, theta: float, s: float, dtheta: float):
    """Scalar core of the exact-arc pose update, eqs. (2.8)/(2.15). Returns (x', y', θ')."""
    d = chord(s, dtheta)
    mean_heading = theta + 0.5 * dtheta
    return x + d * math.cos(mean_heading), y + d * math.sin(mean_heading), theta + dtheta


@njit(cache=True)
def tricycle_increment(v: float, phi: float, wheelbase: float, dt: float):
    """Arc length s = V Ts [m] and heading change Δθ = (V Ts / L) tan φ [rad], eq. (2.15)."""
    s = v * dt
    return s, s * math.tan(phi) / wheelbase


@njit(cache=True)
def odometry_increment(d_right: float, d_left: float, track: float):
    """Arc length s = (Δd_r + Δd_l)/2 [m] (2.4) and Δθ = (Δd_r − Δd_l)/B [rad] (2.5)."""
    return 0.5 * (d_right + d_left), (d_right - d_left) / track


@guvectorize(["void(f8[:], f8, f8, f8[:])"], "(n),(),()->(n)", cache=True)
def arc_step(pose, s, dtheta, out):  # pragma: no cover - compiled
    """Exact-arc pose update (2.8)/(2.15) for pose [..., 3], arc length s [m], turn Δθ [rad]."""
    out[0], out[1], out[2] = arc_core(pose[0], pose[1], pose[2], s, dtheta)


@guvectorize(["void(f8[:], f8, f8, f8, f8, f8[:])"], "(n),(),(),(),()->(n)", cache=True)
def _tricycle_gufunc(pose, v, phi, wheelbase, dt, out):  # pragma: no cover - compiled
    s, dtheta = tricycle_increment(v, phi, wheelbase, dt)
    out[0], out[1], out[2] = arc_core(pose[0], pose[1], pose[2], s, dtheta)


@guvectorize(["void(f8[:], f8, f8, f8, f8[:])"], "(n),(),(),()->(n)", cache=True)
def _odometry_gufunc(pose, d_right, d_left, track, out):  # pragma: no cover - compiled
    s, dtheta = odometry_increment(d_right, d_left, track)
    out[0], out[1], out[2] = arc_core(pose[0], pose[1], pose[2], s, dtheta)


def tricycle_step(pose, v, phi, wheelbase: float, dt: float) -> np.ndarray:
    """Tricycle step, eqs. (2.15)–(2.16).

    pose [..., 3] (x [m], y [m], θ [rad]) of the rear-axle middle; v [m/s] speed; phi [rad]
    steering angle; wheelbase L [m]; dt = Ts [s]. Broadcasts over leading batch axes.
    """
    return _tricycle_gufunc(np.asarray(pose, dtype=float), v, phi, wheelbase, dt)


def wheel_travel(delta_counts, rad_per_count: float, radius_right: float, radius_left: float):
    """Wheel travel [m] from encoder count increments [..., 2] (right, left), eqs. (2.1)–(2.2).

    ``rad_per_count`` is the thesis's n: wheel rotation per encoder count [rad/count].
    Returns (Δd_r, Δd_l).
    """
    counts = np.asarray(delta_counts, dtype=float)
    return rad_per_count * radius_right * counts[..., 0], rad_per_count * radius_left * counts[
        ..., 1
    ]


def odometry_step(pose, d_right, d_left, track: float) -> np.ndarray:
    """Odometry pose update from wheel travels, eqs. (2.4)–(2.5), (2.8)–(2.9).

    pose [..., 3]; d_right, d_left [m] wheel travels over one sample; track B [m] (the thesis's
    "wheel base", the distance between the rear wheels). Exact on circle arcs.
    """
    return _odometry_gufunc(np.asarray(pose, dtype=float), d_right, d_left, track)


def wrap_angle(theta):
    """Angle(s) [rad] wrapped to [−π, π); a float for a float, an array for an array."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


wrap_core = njit(cache=True)(wrap_angle)
"""The same, compiled, for use inside other compiled kernels."""
