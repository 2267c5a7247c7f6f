"""A Dynamic Window Approach: Fox, Burgard & Thrun (1997), "The dynamic window approach to
collision avoidance", IEEE RAM 4(1), adapted to a car-like chair — constant-steering arcs rolled
out through the tricycle model (thesis (2.15)) with the steering's delay and slew, scored by
heading to a point on the path, distance to the path, free length of the arc, clearance to
obstacles and speed. Benchmark agent "dwa"; measured success in :mod:`trax_gym.agents.tracking`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from trax_gym.agents.base import Prior, laser_returns
from trax_gym.agents.tracking import Tracker, lookahead_point
from trax_gym.models.kinematics import wrap_angle
from trax_gym.planner.rollout import cell_value


@njit(cache=True)
def sweep_distances(poses, outline, field, resolution, ox, oy, cos_m, sin_m, points, box, out):
    """Clearances [m] of the footprint at every predicted pose, compiled.

    poses [C, K, 3]; ``outline`` [P, 2] body-frame outline points looked up in the map's
    clearance ``field`` (resolution [m], origin (ox, oy), yaw as cos/sin; 0 off the map);
    ``points`` [M, 2] world points (laser returns) measured to the footprint rectangle ``box``
    (rear x, front x, half width). Writes out[c, k, 0] the least map clearance of the outline
    and out[c, k, 1] the least distance of a point to the rectangle (inf without points).
    """
    x0, x1, hw = box[0], box[1], box[2]
    for c in range(poses.shape[0]):
        for k in range(poses.shape[1]):
            x, y, th = poses[c, k, 0], poses[c, k, 1], poses[c, k, 2]
            ct, st = math.cos(th), math.sin(th)
            wall = np.inf
            for p in range(outline.shape[0]):
                bx, by = outline[p, 0], outline[p, 1]
                px, py = x + ct * bx - st * by, y + st * bx + ct * by
                wall = min(wall, cell_value(field, resolution, ox, oy, cos_m, sin_m, px, py, 0.0))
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


class DynamicWindow(Tracker):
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
