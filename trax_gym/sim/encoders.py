"""Wheel encoders and the odometry they feed, sampled at the encoder rate (thesis §1.4: 250 Hz).

From the chair's true motion over each physics step — forward displacement and heading change of
the rear-axle middle in the body frame — the true wheels roll an arc each:

    s   = f Δθ / sin Δθ                  arc length from the forward displacement f of the chord
    d_r = s + (B_true/2) Δθ,   d_l = s − (B_true/2) Δθ

(sideways motion from a push is skidding, which encoders do not see). Each physics step is split
into ``encoder_substeps`` equal samples; slip scales a sample's rotation by (1 + ε), ε ~ N(0, σ).
The encoder counts are the floor of the true wheel angle over the count angle (quantisation).
Odometry then integrates the count increments with the NOMINAL radii and track, eqs. (2.1)–(2.9).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trax_gym.models.kinematics import arc_core, odometry_increment

# Parameter vector layout of the kernel.
E_TRACK_TRUE, E_R_TRUE, E_L_TRUE, E_RAD_PER_COUNT = range(4)
E_R_NOMINAL, E_L_NOMINAL, E_TRACK_NOMINAL, E_SLIP_STD = range(4, 8)
N_E = 8


def encoder_parameters(profile) -> np.ndarray:
    """The kernel's parameter vector (layout E_*) from a vehicle profile."""
    g, w, t = profile.geometry, profile.wheels, profile.truth
    e = np.empty(N_E)
    e[E_TRACK_TRUE] = g.track * t.track_scale
    e[E_R_TRUE] = w.radius_right * t.radius_right_scale
    e[E_L_TRUE] = w.radius_left * t.radius_left_scale
    e[E_RAD_PER_COUNT] = w.rad_per_count
    e[E_R_NOMINAL], e[E_L_NOMINAL], e[E_TRACK_NOMINAL] = w.radius_right, w.radius_left, g.track
    e[E_SLIP_STD] = t.slip_std
    return e


@njit(cache=True)
def encoder_odometry_kernel(poses, substeps, e, slip_normals, wheel_angle, counts, odom_pose):
    """Advance encoders and odometry over the true poses [n + 1, 3] of one control period.

    ``e`` holds the parameters (layout E_*). ``wheel_angle`` [2] (true, rad), ``counts`` [2]
    (int64) and ``odom_pose`` [3] are updated in place, right wheel first. ``slip_normals``
    [n · substeps, 2] are used when the slip std is > 0. Returns (odometry arc length [m],
    odometry heading change [rad]) over the period.
    """
    track_true, radius_r_true, radius_l_true = e[E_TRACK_TRUE], e[E_R_TRUE], e[E_L_TRUE]
    rad_per_count, slip_std = e[E_RAD_PER_COUNT], e[E_SLIP_STD]
    radius_r_nominal, radius_l_nominal = e[E_R_NOMINAL], e[E_L_NOMINAL]
    track_nominal = e[E_TRACK_NOMINAL]
    n = poses.shape[0] - 1
    total_s = 0.0
    total_dth = 0.0
    x, y, th = odom_pose[0], odom_pose[1], odom_pose[2]
    k = 0
    for i in range(n):
        c, s_ = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        fwd = c * (poses[i + 1, 0] - poses[i, 0]) + s_ * (poses[i + 1, 1] - poses[i, 1])
        dth = poses[i + 1, 2] - poses[i, 2]
        arc = fwd if abs(dth) < 1e-12 else fwd * dth / math.sin(dth)
        d_r = (arc + 0.5 * track_true * dth) / substeps
        d_l = (arc - 0.5 * track_true * dth) / substeps
        for _ in range(substeps):
            slip_r = 1.0 + slip_std * slip_normals[k, 0] if slip_std > 0.0 else 1.0
            slip_l = 1.0 + slip_std * slip_normals[k, 1] if slip_std > 0.0 else 1.0
            k += 1
            wheel_angle[0] += d_r * slip_r / radius_r_true
            wheel_angle[1] += d_l * slip_l / radius_l_true
            new_r = math.floor(wheel_angle[0] / rad_per_count)
            new_l = math.floor(wheel_angle[1] / rad_per_count)
            de_r, de_l = new_r - counts[0], new_l - counts[1]
            counts[0], counts[1] = new_r, new_l
            # (2.1)–(2.2): wheel travel from counts with the nominal radii.
            dd_r = rad_per_count * radius_r_nominal * de_r
            dd_l = rad_per_count * radius_l_nominal * de_l
            s, dtheta = odometry_increment(dd_r, dd_l, track_nominal)  # (2.4)–(2.5)
            x, y, th = arc_core(x, y, th, s, dtheta)  # (2.8)–(2.9)
            total_s += s
            total_dth += dtheta
    odom_pose[0], odom_pose[1], odom_pose[2] = x, y, th
    return total_s, total_dth
