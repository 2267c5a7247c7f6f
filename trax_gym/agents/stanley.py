"""Stanley: the front-axle cross-track controller of Hoffmann, Tomlin, Montemerlo & Thrun (2007),
"Autonomous automobile trajectory tracking for off-road driving", ACC; constant speed; pure
pursuit's stop rule (:meth:`~trax_gym.agents.tracking.Tracker.blocked`). Benchmark agent
"stanley"; measured success in :mod:`trax_gym.agents.tracking`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trax_gym.agents.base import Prior, laser_returns
from trax_gym.agents.tracking import Tracker
from trax_gym.models.kinematics import wrap_angle


def stanley_angle(
    heading_error: float, cross_track: float, speed: float, gain: float, soft: float
) -> float:
    """Stanley's steering law φ [rad] (Hoffmann et al. 2007, the kinematic law with their k_s).

    ``heading_error`` θ_ref − θ [rad]; ``cross_track`` Δl of the front axle [m], > 0 left of the
    path (thesis §5.4), so the correction −atan(k Δl / (k_s + V)) turns back towards it; ``speed``
    V [m/s] (negative values count as 0); ``gain`` k [1/s]; ``soft`` k_s [m/s]. Not clipped.
    """
    return float(wrap_angle(heading_error)) - math.atan(
        gain * cross_track / (soft + max(speed, 0.0))
    )


@dataclass(frozen=True)
class StanleyParams:
    """Stanley (Hoffmann et al. 2007) for the chair, with the reason for each."""

    u1: float = 0.15
    """Speed signal, constant [-]: V ≈ 0.30 m/s, the thesis's indoor speed (§5.1, §4.3)."""
    gain: float = 1.0
    """k [1/s]: small errors decay at k V / (k_s + V) ≈ 0.5 /s at cruise speed. On LTurn
    (6 drives each) k = 0.5–2 drove alike (0.47 m to the walls); k ≥ 2.5 overshoots once after
    the corner, the steering's 0.2 s delay and 0.8 rad/s slew lagging the law."""
    softening: float = 0.3
    """k_s [m/s] (Hoffmann et al.'s softening): keeps the law finite and gentle at standstill,
    when the drive starts; about the cruise speed."""
    stop_time: float = 1.0
    """Time [s] the commanded motion is checked ahead: the slowest deceleration of the profile
    (first order, τ ≤ 0.9 s, coasting V τ) plus one control period."""
    stop_margin: float = 0.10
    """Extra distance [m] ahead of the front that must stay clear after the stopping time."""
    side_margin: float = 0.05
    """Margin [m] around the sides and the rear of the checked footprint: laser noise and a few
    centimetres of odometry."""
    map_margin: float = 0.0
    """Outline points whose map clearance is at most this [m] count as hitting a wall (0: on an
    occupied cell)."""
    neighbour_tolerance: float = 0.05
    """A return counts only if a neighbouring beam's range is within this [m]: a phantom that
    passes lies at most this short of a real surface; real neighbours differ by the noise
    (0.014 m std) and, on walls ahead, by a centimetre or two."""
    finish_fraction: float = 0.5
    """Finished within this fraction of the goal circle's radius (as the planner)."""


class Stanley(Tracker):
    """Stanley steering at the front axle (Hoffmann et al. 2007); constant speed; stops, never
    swerves.

    φ = (θ_ref − θ) − atan(k Δl_f / (k_s + V)) with Δl_f the cross-track error (> 0 left) of
    the front axle (x + L cos θ, y + L sin θ) to its current segment, which follows the
    switching rules (§5.2) on the front axle's position; clipped to full lock, u2 by the inverse
    steering model. The stop rule is pure pursuit's (:meth:`blocked`).
    """

    name = "stanley"
    params: StanleyParams

    def __init__(self, prior: Prior, params: StanleyParams | None = None):
        super().__init__(prior, params or StanleyParams())

    def reset(self) -> None:
        super().reset()
        self.front_segment = 0

    def steering_angle(self, pose, speed: float) -> float:
        """Stanley's φ [rad] for the odometry pose (x, y, θ) at speed V [m/s], clipped to lock."""
        path = self.prior.path
        th = float(pose[2])
        fx = float(pose[0]) + self._wheelbase * math.cos(th)
        fy = float(pose[1]) + self._wheelbase * math.sin(th)
        self.front_segment = path.switch_segment(self.front_segment, (fx, fy))
        _, dl = path.point_frame(self.front_segment, fx, fy)
        phi = stanley_angle(
            float(path.theta_ref[self.front_segment]) - th,
            dl,
            speed,
            self.params.gain,
            self.params.softening,
        )
        return min(max(phi, self._phi_right), self._phi_left)

    def drive(
        self, pose: np.ndarray, observation: dict[str, np.ndarray]
    ) -> tuple[float, float] | None:
        p = self.params
        speed = float(observation["velocity"][0])
        phi = self.steering_angle(pose, speed)
        points = laser_returns(
            self.prior.profile, pose, observation["laser"], p.neighbour_tolerance
        )
        if self.blocked(pose, points, p.u1, phi, speed):
            return None
        return p.u1, phi
