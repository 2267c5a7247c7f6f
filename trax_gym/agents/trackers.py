"""Classic path followers as the thesis planner's peers: regulated pure pursuit, Stanley, a DWA.

Each is an :class:`~trax_gym.agents.Agent` that sees only the observation (odometry pose,
measured speed, laser ranges) and the prior (map, global path, nominal vehicle profile):

- :class:`RegulatedPurePursuit` — pure pursuit (Coulter 1992) with the speed regulation of
  Macenski et al. (2023), "Regulated pure pursuit for robot path tracking", Autonomous Robots
  47: adaptive lookahead, slowing in tight curves, near obstacles and towards the goal, and a
  collision check of the commanded motion. It follows the path and never plans around anything;
  what it sees in its way stops it (status STOPPED, calling for help, as the thesis's Algorithm 1).
- :class:`Stanley` — the front-axle cross-track controller of Hoffmann, Tomlin, Montemerlo &
  Thrun (2007), "Autonomous automobile trajectory tracking for off-road driving", ACC; constant
  speed; the same stop rule.
- :class:`DynamicWindow` — the Dynamic Window Approach of Fox, Burgard & Thrun (1997), "The
  dynamic window approach to collision avoidance", IEEE RAM 4(1), adapted to a car-like chair:
  constant-steering arcs rolled out through the tricycle model (thesis (2.15)) with the
  steering's delay and slew, scored by heading to a point on the path, distance to the path,
  free length of the arc, clearance to obstacles and speed.

The chair's speed model (thesis (4.2)) gives V = 0 below u1 = 0.10, so speed is regulated in
u1 ∈ [0.10, 0.15] (V ≈ 0.135–0.30 m/s) or to 0 to stop. Steering angles go to u2 through the
inverse steering model (4.6). :func:`register_trackers` makes them benchmark agents
"pure-pursuit", "stanley" and "dwa".

Measured success (``run_episode``, episode indices 0–9, the shipped scenarios as of commit
ae86a79; in brackets the other outcomes, s = stopped and calling for help; there were no
collisions and no timeouts; the thesis's planner for comparison)::

    scenario                  pure-pursuit   stanley        dwa           base-trajectory
    StraightCorridor          10/10          10/10          10/10         10/10
    LTurn                     10/10          10/10          10/10         10/10
    DoorToCorridor             0/10 (10 s)    0/10 (10 s)    9/10 (1 s)   10/10
    ObstacleBeforeCheckpoint   0/10 (10 s)    0/10 (10 s)   10/10          9/10 (1 s)
    ChairsInCorridor           0/10 (10 s)    0/10 (10 s)   10/10          9/10 (1 s)

Pure pursuit and Stanley stop in the room of DoorToCorridor (they turn for the corridor before
the door and the stop rule sees the wall) and in front of the boxes, as designed. The DWA's
weights were tuned on episode indices 0–15 of the four harder scenarios (the table's 0–9
among them); on indices 16–35, not used for tuning, it succeeded in 18/20 (DoorToCorridor),
19/20 (ObstacleBeforeCheckpoint), 20/20 (ChairsInCorridor) and 20/20 (LTurn), else stopped.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from trax_gym.agents.base import STOP, Agent, Prior, Status, laser_returns
from trax_gym.maps import GlobalPath
from trax_gym.models.kinematics import tricycle_step, wrap_angle
from trax_gym.scenarios import footprint_points

OUTLINE_SPACING = 0.1
"""Spacing [m] of the footprint outline points checked against the map: a wall corner cannot
poke more than a few centimetres between two of them unseen."""


# -- geometry shared by the trackers ---------------------------------------------------------------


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


def lookahead_point(path: GlobalPath, segment: int, x: float, y: float, distance: float):
    """The lookahead point [2] [m] on the path polyline for the rear axle at (x, y) [m].

    From the projection of (x, y) onto ``segment`` (clamped to it) the polyline is followed
    forward to its first point at ``distance`` [m] from (x, y) (the circle–polyline intersection
    of pure pursuit). When the projection itself is farther, it is the point; when the path ends
    inside the circle, the last checkpoint is.
    """
    pts = path.points
    p = np.array([x, y])
    along, _ = path.point_frame(segment, x, y)
    t = min(max(along / path.segment_lengths[segment], 0.0), 1.0)
    a = pts[segment] + t * (pts[segment + 1] - pts[segment])
    if math.hypot(*(a - p)) >= distance:
        return a
    for j in range(segment, path.n_segments):
        b = pts[j + 1]
        if math.hypot(*(b - p)) >= distance:
            d, f = b - a, a - p
            qa, qb, qc = float(d @ d), 2.0 * float(f @ d), float(f @ f) - distance**2
            u = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
            return a + u * d
        a = b
    return pts[-1].copy()


def box_distance(local: np.ndarray, box: tuple[float, float, float]) -> np.ndarray:
    """Distance [m] of body-frame points [..., 2] to the footprint rectangle ``box`` =
    (rear x, front x, half width) [m]; 0 inside it."""
    x0, x1, hw = box
    u, v = local[..., 0], local[..., 1]
    du = np.maximum(np.maximum(x0 - u, u - x1), 0.0)
    dv = np.maximum(np.abs(v) - hw, 0.0)
    return np.hypot(du, dv)


def to_body(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World points [M, 2] in the body frames of poses [..., 3] → [..., M, 2] [m]."""
    c, s = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
    dx = points[:, 0] - poses[..., 0, None]
    dy = points[:, 1] - poses[..., 1, None]
    return np.stack((c * dx + s * dy, -s * dx + c * dy), axis=-1)


def to_world(body: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Body-frame points [P, 2] placed at poses [..., 3] → world points [..., P, 2] [m]."""
    c, s = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
    x = poses[..., 0, None] + c * body[:, 0] - s * body[:, 1]
    y = poses[..., 1, None] + s * body[:, 0] + c * body[:, 1]
    return np.stack((x, y), axis=-1)


# -- the common part -------------------------------------------------------------------------------


class _Tracker(Agent):
    """What the three trackers share: the segment by the switching rules (§5.2), the finish
    check, laser returns in the odometry frame, the steering's delay and slew as the nominal
    profile gives them, the forward model and the stop rule."""

    params: Any

    def __init__(self, prior: Prior, params: Any):
        super().__init__(prior)
        self.params = params
        prof = prior.profile
        g = prof.geometry
        self._wheelbase = g.wheelbase
        self._box = (-g.rear_overhang, g.front, 0.5 * g.width)
        self._outline = footprint_points(prof, (0.0, 0.0, 0.0), spacing=OUTLINE_SPACING)
        self._dt = 1.0 / prof.rates.control_hz
        self._delay_steps = round(prof.steering.delay * prof.rates.control_hz)
        self._slew = prof.steering.slew_rate * self._dt  # largest change per period [rad]
        self._phi_right = prof.steering.phi_right_max
        self._phi_left = prof.steering.phi_left_max
        self._max_drop = prof.turn_slowdown.max_drop
        self._speed_factor = prof.speed_spread.steady_speed_factor[1]
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.segment = 0
        self._phi = 0.0  # estimate of the wheels' angle [rad]
        self._pending: deque[float] = deque([0.0] * self._delay_steps)  # commands not yet acting

    def parameters(self) -> dict[str, Any]:
        return asdict(self.params)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        pose = np.asarray(observation["pose"], dtype=float)
        path = self.prior.path
        self.segment = path.switch_segment(self.segment, pose[:2])
        if self.status is Status.DRIVING and path.reached_goal(
            pose[:2], self.segment, self.params.finish_fraction
        ):
            self.status = Status.FINISHED
        if self.status is not Status.DRIVING:
            return self._command(0.0, 0.0)
        control = self.drive(pose, observation)
        if control is None:
            self.status = Status.STOPPED  # something in the way: stop and call for help
            return self._command(0.0, 0.0)
        return self._command(*control)

    def drive(
        self, pose: np.ndarray, observation: dict[str, np.ndarray]
    ) -> tuple[float, float] | None:
        """(u1 [-], φ [rad]) for this period, or None to stop and call for help."""
        raise NotImplementedError

    def _command(self, u1: float, phi: float) -> np.ndarray:
        """The action for (u1, φ); keeps the steering estimate (delay, slew) up to date."""
        if u1 <= 0.0:
            action = STOP.copy()
            phi = 0.0
        else:
            phi = min(max(phi, self._phi_right), self._phi_left)
            u2 = float(self.prior.profile.steering.u2_for_angle(phi, u1))
            action = np.array([u1, u2], dtype=np.float32)
        self._pending.append(phi)
        target = self._pending.popleft()
        self._phi += min(max(target - self._phi, -self._slew), self._slew)
        return action

    def rollout(self, pose: np.ndarray, phi: np.ndarray, speed: np.ndarray, steps: int):
        """Predicted poses [C, steps, 3] for held steering targets φ [C] [rad] at speeds [C]
        [m/s], one control period per step: the commands already given act first (steering
        delay), the wheels slew towards the target at the profile's rate, the chair slows in
        turns (turn slow-down) and moves by the tricycle model (2.15)."""
        phi = np.asarray(phi, dtype=float)
        n = phi.shape[0]
        out = np.empty((n, steps, 3))
        p = np.broadcast_to(np.asarray(pose, dtype=float), (n, 3))
        wheels = np.full(n, self._phi)
        pending = list(self._pending)
        for k in range(steps):
            target = pending[k] if k < len(pending) else phi
            wheels = wheels + np.clip(target - wheels, -self._slew, self._slew)
            lock = np.where(wheels > 0.0, wheels / self._phi_left, wheels / self._phi_right)
            v = speed * (1.0 - self._max_drop * lock)
            p = tricycle_step(p, v, wheels, self._wheelbase, self._dt)
            out[:, k] = p
        return out

    def blocked(
        self, pose: np.ndarray, points: np.ndarray, u1: float, phi: float, speed: float
    ) -> bool:
        """The stop rule of pure pursuit and Stanley: whether the footprint, grown by the
        margins, driven along the commanded motion for the stopping time, meets a laser return
        or (by the prior map) a wall. ``speed`` is the measured V [m/s]; the nominal speed of
        ``u1`` (at the profile's fastest drive) is used if higher."""
        p = self.params
        v = max(speed, float(self.prior.profile.speed.steady_speed(u1)) * self._speed_factor)
        steps = max(1, math.ceil(p.stop_time / self._dt))
        poses = np.concatenate(
            (pose[None, :], self.rollout(pose, np.array([phi]), np.array([v]), steps)[0])
        )
        if len(points):
            local = to_body(points, poses)
            x0, x1, hw = self._box
            inside = (
                (local[..., 0] >= x0 - p.side_margin)
                & (local[..., 0] <= x1 + p.stop_margin)
                & (np.abs(local[..., 1]) <= hw + p.side_margin)
            )
            if inside.any():
                return True
        walls = self.prior.grid.clearance(to_world(self._outline, poses[1:]))
        return bool((walls <= p.map_margin).any())

    def _speed_for_u1(self, u1: float) -> float:
        return float(self.prior.profile.speed.steady_speed(u1))


# -- regulated pure pursuit ------------------------------------------------------------------------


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


class RegulatedPurePursuit(_Tracker):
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


# -- Stanley ---------------------------------------------------------------------------------------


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


class Stanley(_Tracker):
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


# -- Dynamic Window Approach -----------------------------------------------------------------------


@njit(cache=True)
def sweep_distances(poses, outline, field, resolution, ox, oy, cos_m, sin_m, points, box, out):
    """Clearances [m] of the footprint at every predicted pose, compiled.

    poses [C, K, 3]; ``outline`` [P, 2] body-frame outline points looked up in the map's
    clearance ``field`` (resolution [m], origin (ox, oy), yaw as cos/sin; 0 off the map);
    ``points`` [M, 2] world points (laser returns) measured to the footprint rectangle ``box``
    (rear x, front x, half width). Writes out[c, k, 0] the least map clearance of the outline
    and out[c, k, 1] the least distance of a point to the rectangle (inf without points).
    """
    rows, cols = field.shape
    x0, x1, hw = box[0], box[1], box[2]
    for c in range(poses.shape[0]):
        for k in range(poses.shape[1]):
            x, y, th = poses[c, k, 0], poses[c, k, 1], poses[c, k, 2]
            ct, st = math.cos(th), math.sin(th)
            wall = np.inf
            for p in range(outline.shape[0]):
                bx, by = outline[p, 0], outline[p, 1]
                dx = x + ct * bx - st * by - ox
                dy = y + st * bx + ct * by - oy
                col = math.floor((cos_m * dx + sin_m * dy) / resolution)
                row = math.floor((-sin_m * dx + cos_m * dy) / resolution)
                v = field[row, col] if 0 <= row < rows and 0 <= col < cols else 0.0
                wall = min(wall, v)
            near = np.inf
            for j in range(points.shape[0]):
                dx, dy = points[j, 0] - x, points[j, 1] - y
                u, w = ct * dx + st * dy, -st * dx + ct * dy
                du = max(max(x0 - u, u - x1), 0.0)
                dv = max(abs(w) - hw, 0.0)
                near = min(near, math.hypot(du, dv))
            out[c, k, 0] = wall
            out[c, k, 1] = near


@dataclass(frozen=True)
class DynamicWindowParams:
    """The Dynamic Window Approach (Fox et al. 1997) for the car-like chair, with reasons."""

    u1_levels: tuple[float, ...] = (0.12, 0.15)
    """Speed signals sampled [-]: V ≈ 0.19 and 0.30 m/s, both above the 0.10 dead zone; the
    slower one turns on a shorter stretch of the path, the steering lag being a fixed time."""
    angles: int = 21
    """Steering angles sampled evenly from full right to full left lock (and φ = 0): ≈ 0.06 rad
    apart, finer than the wheels move in one control period at full slew."""
    horizon: float = 2.0
    """Admissibility horizon [s]: a rollout must be clear this long — ≈ 0.6 m at 0.30 m/s, twice
    the stopping distance (≈ 0.3 m), and enough for the wheels to reach any lock (0.2 s delay,
    0.8 rad/s slew). With 2.5 s more drives stopped in DoorToCorridor's door while tuning: the
    late, hard turn out of it is discarded as it meets the wall within the longer horizon."""
    look_time: float = 6.0
    """The rollouts go on this long [s] for Fox et al.'s *dist*, the free time along the arc
    before it meets something (≈ 1.8 m at 0.30 m/s), and for the clearance to obstacles: an
    obstacle ahead is swerved from before it enters the admissibility horizon."""
    lookahead: float = 1.2
    """Distance [m] from each rollout's end to the path point its heading term aims at: about a
    rollout's length; 1.6–2 m turned the chair towards the next segment while still in
    DoorToCorridor's door and stopped it there in most drives while tuning."""
    w_heading: float = 1.0
    """Weight of the heading term 1 − |bearing of the lookahead point from the end pose| / π."""
    w_path: float = 0.5
    """Weight of the path term 1 − min(d, d_cap) / d_cap, d the end pose's distance to its
    segment (the path distance of ROS's DWA planner): keeps the chair lined up with the path
    through doors. At 1.0 it would not leave the path for ObstacleBeforeCheckpoint's box
    (stopped in front of it in most drives while tuning); at 0.25 fewer drives left the door."""
    path_cap: float = 0.3
    """Path distance [m] beyond which the path term is 0: about the room a 1.0 m door leaves."""
    w_dist: float = 1.0
    """Weight of the dist term, the free fraction of the look time (Fox et al.'s *dist*)."""
    w_clearance: float = 1.0
    """Weight of the clearance term min(d, d_cap) / d_cap, d the least distance of the
    footprint to an unmapped obstacle over the look time: it starts the swerve around an
    obstacle early; without it (or at 0.5) the chair squeezes past and ends up boxed in."""
    clearance_cap: float = 0.6
    """Clearance [m] above which more does not count: the chair's width, about what a 2.5 m
    corridor leaves beside a chair."""
    w_speed: float = 0.1
    """Weight of the speed term V / V_max: prefers cruise speed when both are clear."""
    laser_margin: float = 0.05
    """A rollout whose footprint comes this close [m] to a laser return is discarded: laser
    noise (0.01 m) and the model's error over the horizon."""
    map_margin: float = 0.05
    """A rollout whose outline points come this close [m] to a mapped wall is discarded: one
    cell, so a wall corner between two outline points (0.1 m apart) is not missed."""
    memory_time: float = 4.0
    """Returns of obstacles not in the map are remembered this long [s] in the odometry frame:
    a chair being passed leaves the 180° laser's view while beside the footprint."""
    wall_tolerance: float = 0.15
    """Returns closer than this [m] to a mapped wall are that wall (checked in the map, with a
    few centimetres of odometry drift) and are not used as obstacles."""
    neighbour_tolerance: float = 0.05
    """A return counts only if a neighbouring beam's range is within this [m]: a phantom that
    passes lies at most this short of a real surface."""
    finish_fraction: float = 0.5
    """Finished within this fraction of the goal circle's radius (as the planner)."""


class DynamicWindow(_Tracker):
    """A Dynamic Window Approach (Fox et al. 1997) adapted to the car-like chair.

    Each period every pair (φ, u1) of the sampled steering angles and speed signals is rolled
    out (:meth:`rollout`: the wheels slew from their estimated angle to φ after the steering
    delay — the dynamic window of a chair whose steering, not its speed, is the slow state —
    and the chair moves by the tricycle model (2.15)) for ``look_time`` seconds. A rollout is
    admissible if, over the first ``horizon`` seconds, its footprint keeps ``laser_margin`` from
    every return of an unmapped obstacle (this scan and the remembered ones; returns on mapped
    walls are left to the map) and its outline ``map_margin`` from the map's walls; a rollout
    that reaches the goal is checked only up to there. The admissible rollout with the highest

        w_h heading + w_p path + w_d dist + w_c clearance + w_v speed

    is driven for one period; if none is admissible the chair stops and calls for help
    (STOPPED). heading and path are taken at the end of the admissibility horizon, dist and
    clearance over the look time. Fox et al.'s velocity term becomes the speed term; a term on
    the change of steering was tried and dropped (it made the chair late out of doors).
    """

    name = "dwa"
    params: DynamicWindowParams

    def __init__(self, prior: Prior, params: DynamicWindowParams | None = None):
        p = params or DynamicWindowParams()
        super().__init__(prior, p)
        steering = prior.profile.steering
        phis = np.union1d(
            np.linspace(steering.phi_right_max, steering.phi_left_max, p.angles), [0.0]
        )
        u1s = np.asarray(p.u1_levels, dtype=float)
        self._cand_phi = np.tile(phis, len(u1s))
        self._cand_u1 = np.repeat(u1s, len(phis))
        self._cand_v = np.asarray(prior.profile.speed.steady_speed(self._cand_u1), dtype=float)
        self._steps = max(1, math.ceil(p.horizon / self._dt))
        self._look = max(self._steps, math.ceil(p.look_time / self._dt))
        self._v_top = float(self._cand_v.max())
        self._reach = self._v_top * p.look_time + math.hypot(*self._box[1:]) + p.clearance_cap
        grid = prior.grid
        self._field = np.ascontiguousarray(grid.clearance_field)
        self._grid_args = grid.frame
        self._box_arr = np.array(self._box)
        self._sweep = np.empty((len(self._cand_phi), self._look, 2))

    def reset(self) -> None:
        super().reset()
        self._memory = np.zeros((0, 2))
        self._memory_time = np.zeros(0)
        self._clock = 0.0
        self.scores: np.ndarray | None = None
        """The last cycle's scores per candidate (−inf: not admissible), for inspection."""
        self.terms: dict[str, np.ndarray] = {}
        """The last cycle's score terms per candidate, unweighted."""

    def remember(self, points: np.ndarray) -> np.ndarray:
        """Add this scan's returns of unmapped obstacles to the memory, forget the old, and give
        the remembered points [K, 2] (odometry frame, the newest per 5 cm cell)."""
        p = self.params
        if len(points):
            unmapped = self.prior.grid.clearance(points) >= p.wall_tolerance
            self._memory = np.concatenate((self._memory, points[unmapped]))
            self._memory_time = np.concatenate(
                (self._memory_time, np.full(int(unmapped.sum()), self._clock))
            )
        keep = self._memory_time > self._clock - p.memory_time
        mem, age = self._memory[keep], self._memory_time[keep]
        if len(mem):
            cells = np.floor(mem / 0.05).astype(np.int64)
            order = np.argsort(-age, kind="stable")
            _, first = np.unique(cells[order], axis=0, return_index=True)
            idx = order[first]
            mem, age = mem[idx], age[idx]
        self._memory, self._memory_time = mem, age
        return mem

    def path_terms(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(bearing [rad], distance [m]) of poses [C, 3] to the path, each on its segment by the
        switching rules (§5.2) from the current one: the bearing of the lookahead point
        (:func:`lookahead_point`, ``lookahead`` metres) relative to the heading, and the
        distance of the rear axle to the segment."""
        path = self.prior.path
        ell = self.params.lookahead
        bearing, distance = np.empty(len(poses)), np.empty(len(poses))
        for i, (x, y, th) in enumerate(poses):
            segment = path.switch_segment(self.segment, (x, y))
            distance[i] = path.point_distance(segment, x, y)
            tx, ty = lookahead_point(path, segment, x, y, ell)
            bearing[i] = wrap_angle(math.atan2(ty - y, tx - x) - th)
        return bearing, distance

    def drive(
        self, pose: np.ndarray, observation: dict[str, np.ndarray]
    ) -> tuple[float, float] | None:
        p = self.params
        path = self.prior.path
        self._clock += self._dt
        scan = laser_returns(self.prior.profile, pose, observation["laser"], p.neighbour_tolerance)
        points = self.remember(scan)  # the walls are checked in the map
        if len(points):
            points = points[np.hypot(*(points - pose[:2]).T) < self._reach]
        poses = self.rollout(pose, self._cand_phi, self._cand_v, self._look)  # [C, K, 3]
        n_cand, look = poses.shape[:2]
        sweep = self._sweep
        sweep_distances(
            poses,
            self._outline,
            self._field,
            *self._grid_args,
            np.ascontiguousarray(points),
            self._box_arr,
            sweep,
        )
        hit = (sweep[..., 0] <= p.map_margin) | (sweep[..., 1] <= p.laser_margin)  # [C, K]
        # The end of each admissibility horizon, or the first pose inside the finishing circle.
        end_step = np.full(n_cand, self._steps - 1)
        if self.segment == path.n_segments - 1:
            goal = path.checkpoints[-1]
            inside = (
                np.hypot(poses[..., 0] - goal.x, poses[..., 1] - goal.y)
                <= p.finish_fraction * goal.radius
            )
            reached = inside.any(axis=1)
            end_step = np.where(reached, np.minimum(np.argmax(inside, axis=1), end_step), end_step)
            hit &= ~(np.cumsum(inside, axis=1) > 0)  # nothing after arriving counts
        steps = np.arange(look)[None, :]
        checked = steps <= end_step[:, None]
        admissible = ~(hit & checked).any(axis=1)
        if not admissible.any():
            self.scores = None
            return None
        free = np.where(hit.any(axis=1), np.argmax(hit, axis=1), look) / look
        end = poses[np.arange(n_cand), end_step]
        bearing, distance = self.path_terms(end)
        heading = 1.0 - np.abs(bearing) / math.pi
        on_path = 1.0 - np.minimum(distance, p.path_cap) / p.path_cap
        near = sweep[..., 1].min(axis=1)  # to unmapped obstacles, over the look time
        clearance = np.minimum(near, p.clearance_cap) / p.clearance_cap
        speed = self._cand_v / self._v_top
        score = (
            p.w_heading * heading
            + p.w_path * on_path
            + p.w_dist * free
            + p.w_clearance * clearance
            + p.w_speed * speed
        )
        score = np.where(admissible, score, -np.inf)
        self.scores = score
        self.terms = {
            "heading": heading,
            "path": on_path,
            "dist": free,
            "clearance": clearance,
            "speed": speed,
        }
        best = int(np.argmax(score))
        return float(self._cand_u1[best]), float(self._cand_phi[best])


# -- registration ----------------------------------------------------------------------------------


def register_trackers() -> None:
    """Register the trackers with the benchmark as "pure-pursuit", "stanley" and "dwa"."""
    from trax_gym.benchmark.episodes import register_agent

    register_agent("pure-pursuit", RegulatedPurePursuit)
    register_agent("stanley", Stanley)
    register_agent("dwa", DynamicWindow)
