"""Regulated pure pursuit: pure pursuit (Coulter 1992) with the speed regulation of Macenski et
al. (2023), "Regulated pure pursuit for robot path tracking", Autonomous Robots 47 — adaptive
lookahead, slowing in tight curves, near obstacles and towards the goal, and a collision check
of the commanded motion. It follows the path and never plans around anything; what it sees in
its way stops it (status STOPPED, calling for help, as the thesis's Algorithm 1). Benchmark
agent "pure-pursuit"; measured success in :mod:`trax_gym.agents.tracking`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trax_gym.agents.base import Prior, laser_returns
from trax_gym.agents.tracking import Tracker, box_distance, lookahead_point, to_body


def pure_pursuit_curvature(pose, point) -> float:
    """Pure pursuit's curvature κ = 2 sin α / ℓ [1/m] (Coulter 1992) from the rear axle.

    ``pose`` (x [m], y [m], θ [rad]) of the rear-axle middle, ``point`` (x, y) [m] the lookahead
    point; ℓ is the distance to it and α its bearing relative to the heading. κ > 0 turns left.
    """
    dx, dy = float(point[0]) - float(pose[0]), float(point[1]) - float(pose[1])
    ell = math.hypot(dx, dy)
    if ell < 1e-9:
        return 0.0
    alpha = math.atan2(dy, dx) - float(pose[2])
    return 2.0 * math.sin(alpha) / ell


@dataclass(frozen=True)
class PurePursuitParams:
    """Regulated pure pursuit (Macenski et al. 2023) for the chair, with the reason for each."""

    u1_max: float = 0.15
    """Cruise speed signal [-]: V ≈ 0.30 m/s, the thesis's indoor speed (§5.1, §4.3)."""
    u1_min: float = 0.10
    """Slowest signal that still moves the chair [-]: V = 0 below 0.10 (thesis §4.2.1)."""
    lookahead_time: float = 6.0
    """Lookahead distance per measured speed [s] (Macenski's adaptive lookahead): 1.8 m at
    0.30 m/s, shrinking to the minimum when the chair slows in a turn."""
    lookahead_min: float = 1.5
    """Lookahead at low speed [m]. Measured on LTurn (2 m corridor, 6 drives each): with
    0.5–0.8 m the turn starts too late and the stop rule halts the chair at the outer wall;
    1.0–1.4 m passes with 0.28–0.33 m to the walls, 1.5–2.0 m with 0.38 m."""
    lookahead_max: float = 2.0
    """Lookahead at most [m]: 2.5 m cuts the corner to 0.16 m from the inner wall (LTurn)."""
    regulation_radius: float = 2.0
    """Turning radius [m] below which the speed is scaled by r / r_reg (Macenski's curvature
    heuristic): full lock (≈ 1.1 m) then drives at V ≈ 0.16 m/s."""
    proximity_distance: float = 0.35
    """Footprint-to-laser-return distance [m] below which the speed is scaled by d / d_prox
    (Macenski's proximity heuristic): slow in doors, not in 1.6 m corridors (0.47 m a side)."""
    approach_distance: float = 1.0
    """Path length left [m] below which the speed is scaled by its fraction (approach to the
    goal), so the chair arrives slowly."""
    stop_time: float = 1.0
    """Time [s] the commanded motion is checked ahead: the slowest deceleration of the profile
    (first order, τ ≤ 0.9 s, coasting V τ) plus one control period."""
    stop_margin: float = 0.10
    """Extra distance [m] ahead of the front that must stay clear after the stopping time."""
    side_margin: float = 0.05
    """Margin [m] around the sides and the rear of the checked footprint: the laser's noise
    (0.01 m) and a few centimetres of odometry."""
    map_margin: float = 0.0
    """Outline points whose map clearance is at most this [m] count as hitting a wall: 0 means
    on an occupied cell; the laser covers what lies ahead with the margins above."""
    neighbour_tolerance: float = 0.05
    """A return counts only if a neighbouring beam's range is within this [m]: a phantom that
    passes lies at most this short of a real surface; real neighbours differ by the noise
    (0.014 m std) and, on walls ahead, by a centimetre or two."""
    finish_fraction: float = 0.5
    """Finished when the odometry pose is within this fraction of the goal circle's radius (as
    the planner): a few centimetres of odometry error do not leave the chair just outside."""


class RegulatedPurePursuit(Tracker):
    """Regulated pure pursuit (Macenski et al. 2023) on the global path; stops, never swerves.

    Each period: the lookahead distance ℓ = clip(V t_la, ℓ_min, ℓ_max); the lookahead point on
    the path polyline (:func:`lookahead_point`); κ = 2 sin α / ℓ (:func:`pure_pursuit_curvature`);
    φ = atan(L κ) clipped to full lock; the speed is the smallest of the cruise speed, the
    curvature-, proximity- and approach-regulated speeds, not below the slowest moving speed,
    and goes to u1 by the inverse speed model (4.2). If the commanded motion would meet a laser
    return or a wall within the stopping distance (:meth:`blocked`), the chair stops: STOPPED.
    """

    name = "pure-pursuit"
    params: PurePursuitParams

    def __init__(self, prior: Prior, params: PurePursuitParams | None = None):
        super().__init__(prior, params or PurePursuitParams())

    def drive(
        self, pose: np.ndarray, observation: dict[str, np.ndarray]
    ) -> tuple[float, float] | None:
        p = self.params
        path = self.prior.path
        speed = float(observation["velocity"][0])
        ell = min(max(speed * p.lookahead_time, p.lookahead_min), p.lookahead_max)
        target = lookahead_point(path, self.segment, pose[0], pose[1], ell)
        kappa = pure_pursuit_curvature(pose, target)
        phi = min(max(math.atan(self._wheelbase * kappa), self._phi_right), self._phi_left)
        kappa = math.tan(phi) / self._wheelbase  # what the wheels can give
        v_max, v_min = self._speed_for_u1(p.u1_max), self._speed_for_u1(p.u1_min)
        v = v_max
        radius = 1.0 / abs(kappa) if kappa != 0.0 else math.inf
        if radius < p.regulation_radius:
            v = min(v, v_max * radius / p.regulation_radius)
        points = laser_returns(
            self.prior.profile, pose, observation["laser"], p.neighbour_tolerance
        )
        if len(points):
            d_obstacle = float(box_distance(to_body(points, pose), self._box).min())
            if d_obstacle < p.proximity_distance:
                v = min(v, v_max * d_obstacle / p.proximity_distance)
        left = path.length - path.arc_length(self.segment, pose[:2])
        if left < p.approach_distance:
            v = min(v, v_max * left / p.approach_distance)
        v = min(max(v, v_min), v_max)
        u1 = min(max(self.prior.profile.speed.u1_for_speed(v), p.u1_min), p.u1_max)
        if self.blocked(pose, points, u1, phi, speed):
            return None
        return u1, phi
