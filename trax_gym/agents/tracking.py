"""What the classic path followers (pure pursuit, Stanley, the DWA) share: the geometry of a
lookahead point, body and world frames, and :class:`Tracker`, the common agent part (the segment
by the switching rules, the finish check, the steering estimate, the forward model, the stop rule).

The trackers themselves are one module each: :mod:`trax_gym.agents.pure_pursuit`,
:mod:`trax_gym.agents.stanley`, :mod:`trax_gym.agents.dwa`. Each is an
:class:`~trax_gym.agents.Agent` that sees only the observation (odometry pose, measured speed,
laser ranges) and the prior (map, global path, nominal vehicle profile). The chair's speed model
(thesis (4.2)) gives V = 0 below u1 = 0.10, so speed is regulated in u1 ∈ [0.10, 0.15]
(V ≈ 0.135–0.30 m/s) or to 0 to stop. Steering angles go to u2 through the inverse steering
model (4.6). The registry (:mod:`trax_gym.agents.registry`) names them "pure-pursuit",
"stanley" and "dwa".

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
from dataclasses import asdict
from typing import Any

import numpy as np

from trax_gym.agents.base import STOP, Agent, Prior, Status
from trax_gym.maps import GlobalPath
from trax_gym.models.kinematics import tricycle_step
from trax_gym.scenarios import footprint_points

OUTLINE_SPACING = 0.1
"""Spacing [m] of the footprint outline points checked against the map: a wall corner cannot
poke more than a few centimetres between two of them unseen."""


# -- geometry shared by the trackers ---------------------------------------------------------------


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


class Tracker(Agent):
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
