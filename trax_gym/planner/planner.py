"""The thesis's base-trajectory planner (§5, Algorithm 1) as an agent.

Each replanning cycle (every ``replan_steps`` control periods or ``replan_distance`` metres):

1. the current segment is updated by the switching rules (§5.2) on the odometry pose;
2. the candidates are the tree of base trajectories (piecewise-constant u2, u1 constant, §5.3),
   the feedback rule's trajectory (5.2)–(5.6), and the unexecuted rest of the last best,
   completed with its last control (§5.3);
3. all candidates go through the model at once — the steering model (4.6) turns u2 into φ, the
   tricycle model (2.15) moves the chair — at the MEAN speed measured over the last stretch, or
   the intended speed before the first replan (§4.2.2); with ``delay_aware`` the wheels reach
   each φ late and at a limited rate, as the profile's controller moves them (steering delay
   and slew per side, from the planner's own model of the wheels' angle and the commands still
   in the delay);
4. the 7 footprint points (§5.5) are checked at every predicted pose against the map and a local
   obstacle layer built from the current laser scan (not kept: no SLAM);
5. the criterion (5.7)–(5.11) scores them; the best is executed until the next replan; if none is
   clear, the chair stops and calls for help (status STOPPED).

It uses only the prior (map, path, nominal profile) and the observation.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trax_gym.agents.base import STOP, Agent, Prior, Status, laser_returns
from trax_gym.models.controller import wheel_step
from trax_gym.planner.params import PlannerParams
from trax_gym.planner.rollout import (
    brush_clearance,
    evaluate_candidates,
    feedback_sequence,
    lagged_tangents,
    mark_obstacles,
)


def footprint_checkpoints(
    profile,
    scale: float = 1.0,
    side_points: int = 1,
    margin: float = 0.0,
    spacing: float = 0.0,
) -> np.ndarray:
    """The checked footprint points in the body frame [k, 2] (§5.5).

    With ``side_points = 1`` these are the thesis's 7 points: the 4 corners, the middle of each
    long side, the middle of the front. More side points spread evenly along each long side
    (and add the middle of the rear) close the gaps an obstacle thinner than the spacing could
    slip through. With ``spacing`` > 0 instead: the corners and points along all four sides no
    more than ``spacing`` [m] apart (after scaling). The footprint is first grown by
    ``margin`` [m] on every side, then scaled by ``scale`` about its centre.
    """
    g = profile.geometry
    x0, x1, w = -g.rear_overhang - margin, g.front + margin, 0.5 * g.width + margin
    xm = 0.5 * (x0 + x1)
    if spacing > 0:  # each side's points from its corner, in footprint_corners' order
        corners = np.array([[x0, -w], [x1, -w], [x1, w], [x0, w]])
        sides = []
        for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
            n = max(1, math.ceil(float(np.hypot(*(b - a))) * scale / spacing))
            sides.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
        out = np.concatenate(sides)
    else:
        pts = [[x0, -w], [x1, -w], [x1, w], [x0, w], [x1, 0.0]]
        for x in np.linspace(x0, x1, side_points + 2)[1:-1]:
            pts += [[x, -w], [x, w]]
        if side_points > 1:
            pts.append([x0, 0.0])
        out = np.array(pts)
    out[:, 0] = xm + scale * (out[:, 0] - xm)
    out[:, 1] *= scale
    return out


def footprint_corners(profile, scale: float = 1.0, margin: float = 0.0) -> np.ndarray:
    """The footprint's outline [4, 2], body frame, in order round it (rear right, front right,
    front left, rear left): grown by ``margin`` [m] on every side, then scaled by ``scale``
    about its centre, as :func:`footprint_checkpoints` places its points. The polygon the
    outline check traverses cell by cell (:func:`~trax_gym.planner.rollout.footprint_hits`)."""
    return footprint_checkpoints(profile, scale, margin=margin, spacing=math.inf)


def covering_discs(points: np.ndarray, count: int = 3) -> tuple[np.ndarray, float]:
    """Centres [count, 2] and radius [m] of ``count`` equal discs along the long axis of the
    bounding rectangle of body-frame ``points`` [k, 2] that together cover the rectangle."""
    (x0, y0), (x1, y1) = points.min(axis=0), points.max(axis=0)
    half = 0.5 * (x1 - x0) / count
    xs = x0 + half * (2 * np.arange(count) + 1)
    centres = np.column_stack((xs, np.full(count, 0.5 * (y0 + y1))))
    return centres, float(math.hypot(half, 0.5 * (y1 - y0)))


def seven_points(profile, scale: float = 1.0) -> np.ndarray:
    """The thesis's 7 footprint points [7, 2] (§5.5)."""
    return footprint_checkpoints(profile, scale, side_points=1)


@dataclass
class Plan:
    """The result of one replanning cycle (kept for inspection and pictures)."""

    u2: np.ndarray
    """Controls of the chosen candidate [horizon]."""
    phi: np.ndarray
    """Its steering angles [horizon] [rad]."""
    score: float
    kind: str
    """'tree', 'feedback' or 'rest'."""
    speed: float
    """Speed used for the prediction [m/s]."""
    clear: int
    """How many candidates were collision-free."""
    candidates: int


class BaseTrajectoryPlanner(Agent):
    """Base-trajectory planner of Lindefelt & Nordlund (2008), §5; see the module docstring."""

    name = "base-trajectory"

    def __init__(self, prior: Prior, params: PlannerParams | None = None):
        super().__init__(prior)
        self.params = p = params or PlannerParams()
        prof = prior.profile
        self._steering = prof.steering
        self._wheelbase = prof.geometry.wheelbase
        self._dt = p.predict_periods / prof.rates.control_hz  # one prediction step [s]
        self._body = footprint_checkpoints(
            prof, p.footprint_scale, p.side_points, spacing=p.point_spacing
        )
        self._body_resume = footprint_checkpoints(
            prof, p.footprint_scale, p.side_points, p.resume_margin, p.point_spacing
        )
        self._body_margin = footprint_checkpoints(
            prof, p.footprint_scale, p.side_points, p.preferred_margin, p.point_spacing
        )
        # with the outline's points, its corners: the polygon checked edge by edge
        self._outlines = tuple(
            footprint_corners(prof, p.footprint_scale, margin)
            if p.point_spacing > 0
            else np.zeros((0, 2))
            for margin in (0.0, p.resume_margin, p.preferred_margin)
        )
        # per footprint, the polygon checked against the map's walls alone: the plain check's
        # margin from them (not from the laser's returns); none for the grown footprints
        none = np.zeros((0, 2))
        self._map_outlines = (
            footprint_corners(prof, p.footprint_scale, p.footprint_margin)
            if p.footprint_margin > 0
            else none,
            none,
            none,
        )
        self._intended_speed = float(prof.speed.steady_speed(p.u1))
        # The tree: every combination of the angle levels over the pieces, held per piece.
        phi_levels = np.clip(
            np.asarray(p.levels, dtype=float),
            self._steering.phi_right_max,
            self._steering.phi_left_max,
        )
        u2_levels = self._steering.u2_for_angle(phi_levels, p.u1)
        phi_levels = self._steering.angle(u2_levels, p.u1)  # what the model predicts for them
        combos = np.array(list(itertools.product(range(len(phi_levels)), repeat=p.pieces)))
        per_piece = p.horizon // p.pieces
        index = np.repeat(combos, per_piece, axis=1)
        self._tree_u2 = u2_levels[index]
        self._tree_phi = np.ascontiguousarray(phi_levels[index])
        self._tree_tan = np.ascontiguousarray(np.tan(self._tree_phi))
        # The controller's lags (delay_aware): per side, in control periods.
        hz = prof.rates.control_hz
        st = self._steering
        self._delays = (round(st.side_delay("left") * hz), round(st.side_delay("right") * hz))
        self._slew_steps = (st.side_slew("left") / hz, st.side_slew("right") / hz)
        # To stand still the chair coasts V·τ_b (the first-order braking lag's speed integrated):
        # as far as it drives in τ_b at its speed, the rollout's measure of time.
        stop = p.replan_steps / hz + prof.acceleration.time_constant[1]
        self._stop_steps = min(p.horizon, math.ceil(stop / self._dt - 1e-9))
        # Map and laser geometry for the local obstacle layer.
        grid = prior.grid
        self._grid_args = grid.frame
        self._map_occ = np.ascontiguousarray(grid.occupied)
        if p.map_margin > 0:  # walls grown by the margin, once
            self._map_occ = np.ascontiguousarray(grid.clearance_field < p.map_margin)
        # The clearance field (map, capped; the laser layer brushed in each replanning): for
        # the criterion's J4, and for skipping the point check where the covering discs are
        # clear (with the outline's many points).
        self._use_field = p.j4 > 0 or p.point_spacing > 0
        self._discs = np.zeros((0, 2))
        self._disc_clear = (0.0, 0.0, 0.0)  # needed at the disc centres: driving, resuming,
        # with the preferred margin
        self._field_cap = p.clearance_cap
        if p.point_spacing > 0:
            # the field is exact to its cells' size; a marked return reaches a cell further
            # (J4's points are skipped where the discs read clearance_cap more, in J4's field)
            error = 2.0 * grid.resolution
            j4_cap = p.clearance_cap if p.j4 > 0 else 0.0
            self._discs, r = covering_discs(
                self._map_outlines[0] if len(self._map_outlines[0]) else self._body
            )
            _, r_resume = covering_discs(self._body_resume)
            _, r_margin = covering_discs(self._body_margin)
            self._disc_clear = (r + error, r_resume + error, r_margin + error)
            self._field_cap = max(
                p.clearance_cap, r_resume + error + j4_cap, r_margin + error + j4_cap
            )
        self._clear_base = np.zeros((1, 1), dtype=np.float32)
        if self._use_field:
            base = np.minimum(grid.clearance_field - p.map_margin, self._field_cap)
            self._clear_base = np.ascontiguousarray(np.maximum(base, 0.0), dtype=np.float32)
        self.clearance = self._clear_base.copy()
        """The clearance field [m] of the last replanning (map and laser layer, capped)."""
        # J4's field: the clearance itself, or (j4_walls off) the laser layer's alone
        self._j4_base, self.j4_clearance = self._clear_base, self.clearance
        if p.j4 > 0 and not p.j4_walls:
            self._j4_base = np.full_like(self._clear_base, self._field_cap)
            self.j4_clearance = self._j4_base.copy()
        """The clearance field [m] J4 reads (``clearance`` itself unless ``j4_walls`` is off)."""
        self._brushed = np.empty((0, 2))
        path = prior.path
        self._path_args = (path.frames, path.circles, np.asarray(path.theta_ref))
        n = len(self._tree_u2)
        self._score, self._collided = np.empty(n), np.empty(n, dtype=np.bool_)
        self._end, self._switched = np.empty((n, 3)), np.empty(n, dtype=np.bool_)
        self._no_poses = np.empty((0, 0, 3))
        self.reset()

    # -- Agent -----------------------------------------------------------------------------------

    def reset(self) -> None:
        super().reset()
        self.segment = 0
        self.plan: Plan | None = None
        self._step_in_plan = 0
        self._plan_pose = np.zeros(3)
        self._stretch: list[float] = []
        self._memory: list[np.ndarray] = []
        self.layer: np.ndarray | None = None
        self.clearance[:] = self._clear_base
        if self.j4_clearance is not self.clearance:
            self.j4_clearance[:] = self._j4_base
        self._brushed = np.empty((0, 2))
        self._sent = np.zeros(max(self._delays))  # angles commanded, last control periods
        self.waited: int | None = None
        """Control periods waited since no candidate was clear (``wait_time``); None while a
        plan is being driven."""
        self._before: tuple[float, float] | None = None  # (wheels, oldest sent) before the
        # last period's command, for overridden()
        self.wheels = 0.0
        """The wheels' angle [rad] by the planner's own model of the steering (delay_aware):
        its commands through the profile's delay and slew, from straight at the start."""

    def parameters(self) -> dict[str, Any]:
        return self.params.to_mapping()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        pose = np.asarray(observation["pose"], dtype=float)
        path = self.prior.path
        self.segment = path.switch_segment(self.segment, pose[:2])
        if path.reached_goal(pose[:2], self.segment, self.params.finish_fraction):
            self.status = Status.FINISHED
        if self.status is not Status.DRIVING:
            return STOP.copy()
        self._stretch.append(float(observation["velocity"][0]))
        if self.waited is not None:  # recovering: stopped, replanning every replan_steps
            self.waited += 1
            if self.waited % self.params.replan_steps:
                return self._stopped_command()
        if self.plan is None or self._time_to_replan(pose):
            self._plan_pose = pose.copy()
            self.plan = self.replan(
                pose,
                np.asarray(observation["laser"], dtype=float),
                float(observation["velocity"][1]),
            )
            self._step_in_plan = 0
            if self.plan is None:
                waited = 0 if self.waited is None else self.waited
                if waited < self.params.wait_time * self.prior.profile.rates.control_hz:
                    self.waited = waited  # wait, then look again
                    return self._stopped_command()
                self.status = Status.STOPPED  # no clear path: stop and call for help
                return STOP.copy()
            self.waited = None
        index = min(self._step_in_plan // self.params.predict_periods, len(self.plan.u2) - 1)
        self._step_in_plan += 1
        if self.params.delay_aware:
            self._command(float(self.plan.phi[index]))
        return np.array([self.params.u1, float(self.plan.u2[index])], dtype=np.float32)

    def _stopped_command(self) -> np.ndarray:
        """STOP, its steering command sent through the wheels' model too (delay_aware)."""
        if self.params.delay_aware:
            self._command(float(self._steering.angle(float(STOP[1]), self.params.u1)))
        return STOP.copy()

    def _command(self, phi: float) -> None:
        """Send φ [rad] this control period: the wheels' model moves one period (the rule of
        :func:`~trax_gym.planner.rollout.lagged_tangents`), and φ joins the commands sent."""
        m = len(self._sent)
        (d_l, d_r), (s_l, s_r) = self._delays, self._slew_steps
        self._before = (self.wheels, float(self._sent[0]) if m else 0.0)
        t_l = float(self._sent[m - d_l]) if d_l else phi
        t_r = float(self._sent[m - d_r]) if d_r else phi
        self.wheels = float(wheel_step(float(self.wheels), t_l, t_r, float(s_l), float(s_r)))
        if m:
            self._sent[:-1] = self._sent[1:]
            self._sent[-1] = phi

    def overridden(self, command) -> None:
        """The chair was sent ``command`` (u1, u2) this period instead of what :meth:`act`
        returned (a learner under training drove, or a shield stepped in): the wheels' model
        (``delay_aware``) takes the command sent, so later predictions start from the wheels
        where they really are. Call it after :meth:`act`, once per period."""
        if not self.params.delay_aware or self._before is None:
            return
        self.wheels, oldest = self._before
        m = len(self._sent)
        if m:  # undo the shift of the last period
            self._sent[1:] = self._sent[:-1].copy()
            self._sent[0] = oldest
        self._command(float(self._steering.angle(float(command[1]), self.params.u1)))

    def _time_to_replan(self, pose: np.ndarray) -> bool:
        """Replan after ``replan_steps`` control periods, or once the chair has driven
        ``replan_distance`` metres since the last plan, whichever comes first (§5.7)."""
        p = self.params
        if self._step_in_plan >= p.replan_steps:
            return True
        moved = math.hypot(pose[0] - self._plan_pose[0], pose[1] - self._plan_pose[1])
        return p.replan_distance > 0 and moved >= p.replan_distance

    # -- one replanning cycle --------------------------------------------------------------------

    def prediction_speed(self) -> float:
        """Mean measured speed over the last stretch (§4.2.2), or the intended speed."""
        if self._stretch:
            mean = float(np.mean(self._stretch))
            self._stretch = []
            if mean >= self.params.min_measured_speed:
                return mean
        return self._intended_speed

    def obstacle_layer(self, pose: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """The map's occupancy plus the current laser returns (inflated), as a new grid."""
        p = self.params
        points = laser_returns(self.prior.profile, pose, ranges, p.neighbour_tolerance)
        # Returns from the mapped walls are in the map already; marking them again (grown)
        # would only narrow every passage.
        points = points[self.prior.grid.clearance(points) >= p.wall_tolerance]
        if p.scan_memory > 0:  # the returns of the last few scans, in odometry frame
            self._memory.append(points)
            del self._memory[: -p.scan_memory]
            points = np.concatenate(self._memory)
        occ = self._map_occ.copy()
        mark_obstacles(occ, *self._grid_args, points[:, 0], points[:, 1], p.obstacle_radius)
        if self._use_field:  # the clearance fields: undo the last brush, brush these points
            fields = [(self.clearance, self._clear_base)]
            if self.j4_clearance is not self.clearance:
                fields.append((self.j4_clearance, self._j4_base))
            for field, base in fields:
                for xy, restore in ((self._brushed, True), (points, False)):
                    brush_clearance(
                        field,
                        base,
                        *self._grid_args,
                        np.ascontiguousarray(xy[:, 0]),
                        np.ascontiguousarray(xy[:, 1]),
                        p.obstacle_radius,
                        self._field_cap,
                        restore,
                    )
            self._brushed = points
        return occ

    def evaluate(self, pose, speed, tan_phi, occ, poses=None, body=None):
        """Scores, collision flags and end poses of candidates with steering tangents
        [C, horizon] from ``pose``; ``poses`` [C, horizon, 3] receives the predictions.
        ``body``: the footprint checked, "plain" (``footprint_margin`` from the map's walls),
        "resume" (grown by ``resume_margin``) or "margin" (grown by ``preferred_margin``); None:
        "resume" while waiting, else "plain"."""
        if body is None:
            body = "plain" if self.waited is None else "resume"
        which = ("plain", "resume", "margin").index(body)
        n = tan_phi.shape[0]
        if n == len(self._score):
            out = (self._score, self._collided, self._end, self._switched)
        else:
            out = (np.empty(n), np.empty(n, np.bool_), np.empty((n, 3)), np.empty(n, np.bool_))
        p = self.params
        evaluate_candidates(
            np.asarray(pose, dtype=float),
            speed,
            self._dt,
            self._wheelbase,
            tan_phi,
            (self._body, self._body_resume, self._body_margin)[which],
            self._outlines[which],
            self._map_outlines[which],
            self._map_occ,
            occ,
            *self._grid_args,
            *self._path_args,
            self.segment,
            p.j1,
            p.j2,
            p.j3,
            p.alpha,
            p.beta,
            p.dl_floor,
            self.hard_steps,
            p.tail_penalty,
            self.clearance,
            self.j4_clearance,
            p.j4,
            p.clearance_cap,
            self._discs,
            self._disc_clear[which],
            p.check_substeps,
            *out,
            self._no_poses if poses is None else poses,
        )
        return out

    @property
    def hard_steps(self) -> int:
        """Prediction steps within which a predicted collision rules a candidate out: the hard
        horizon (0: all), with ``delay_aware`` at least the replanning interval plus a stop
        with the slowest braking lag."""
        p = self.params
        steps = p.hard_horizon or p.horizon
        return max(steps, self._stop_steps) if p.delay_aware else steps

    def predicted_tangents(self, phi_cmd: np.ndarray, phi_now: float) -> np.ndarray:
        """tan φ [C, horizon] the rollout uses for commanded angles ``phi_cmd`` [C, horizon]:
        the commanded angles themselves (the thesis), or with ``delay_aware`` the angles the
        wheels reach from ``phi_now`` [rad] (at the start of this control period) behind the
        commands sent, the steering delay and slew
        (:func:`~trax_gym.planner.rollout.lagged_tangents`)."""
        if not self.params.delay_aware:
            return np.ascontiguousarray(np.tan(phi_cmd))
        out = np.empty(phi_cmd.shape)
        lagged_tangents(
            np.ascontiguousarray(phi_cmd, dtype=float),
            self._sent,
            phi_now,
            self.params.predict_periods,
            *self._delays,
            *self._slew_steps,
            out,
        )
        return out

    def feedback_phi(self, pose: np.ndarray, curvature: float, speed: float) -> np.ndarray:
        """Steering angles [horizon] of the feedback rule's trajectory (5.2)–(5.6)."""
        p = self.params
        a, b, c = p.feedback
        out = np.empty(p.horizon)
        feedback_sequence(
            np.asarray(pose, dtype=float),
            curvature,
            speed,
            self._dt,
            self._wheelbase,
            self._path_args[0],
            self._path_args[2],
            self.segment,
            self._path_args[1],
            a,
            b,
            c,
            p.feedback_steps,
            self._steering.phi_right_max,
            self._steering.phi_left_max,
            p.horizon,
            out,
        )
        return out

    def replan(self, pose: np.ndarray, ranges: np.ndarray, curvature: float) -> Plan | None:
        """One cycle of Algorithm 1; None when no candidate is clear."""
        p = self.params
        speed = self.prediction_speed()
        occ = self.obstacle_layer(pose, ranges)
        self.layer = occ
        # The wheels' angle now, by the planner's own model of them: the measured curvature is
        # the mean over the last period, behind the slewing wheels.
        phi_now = self.wheels
        tree_tan = (
            self.predicted_tangents(self._tree_phi, phi_now) if p.delay_aware else self._tree_tan
        )
        body = None  # the footprint of this replanning's checks (see evaluate)
        score, collided, _, _ = self.evaluate(pose, speed, tree_tan, occ)
        if p.preferred_margin > 0 and self.waited is None:
            # The tree again with the footprint grown by the margin: its best is taken where it
            # scores within margin_tolerance of the plain check's best (a margin kept wherever
            # it costs little, spent where only the plain footprint passes).
            plain = score.copy(), collided.copy()
            score, collided, _, _ = self.evaluate(pose, speed, tree_tan, occ, body="margin")
            body = "margin" if score.max() >= plain[0].max() - p.margin_tolerance else "plain"
            if body == "plain":
                score, collided = plain
        clear = int((~collided).sum())
        # The feedback rule's trajectory and the rest of the last best, completed.
        phi_fb = self.feedback_phi(pose, curvature, speed)
        extras = [("feedback", self._steering.u2_for_angle(phi_fb, p.u1))]
        if self.plan is not None:
            done = self._step_in_plan // p.predict_periods  # prediction steps executed
            rest = np.concatenate((self.plan.u2[done:], np.full(done, self.plan.u2[-1])))
            extras.append(("rest", rest))
        u2_extra = np.array([u2 for _, u2 in extras])
        phi_extra = self._steering.angle(u2_extra, p.u1)
        tan_extra = self.predicted_tangents(phi_extra, phi_now)
        s_extra, c_extra, _, _ = self.evaluate(pose, speed, tan_extra, occ, body=body)
        clear += int((~c_extra).sum())
        best_score = float(max(score.max(), s_extra.max()))
        if not math.isfinite(best_score):
            return None
        kind, u2 = self._break_tie(score, s_extra, best_score, extras, phi_extra, phi_fb)
        u2 = np.array(u2, dtype=float)
        return Plan(
            u2=u2,
            phi=self._steering.angle(u2, p.u1),
            score=best_score,
            kind=kind,
            speed=speed,
            clear=clear,
            candidates=len(score) + len(extras),
        )

    def _break_tie(
        self,
        score: np.ndarray,
        s_extra: np.ndarray,
        best_score: float,
        extras: list[tuple[str, np.ndarray]],
        phi_extra: np.ndarray,
        phi_fb: np.ndarray,
    ) -> tuple[str, np.ndarray]:
        """The best candidate; of several tied at the best, the one steering nearest the feedback
        rule's trajectory.

        Ties are common: near a goal, and wherever every candidate keeps its mean |Δl| under
        dl_floor, thousands of the tree's candidates score the same. The thesis is silent on
        ties. Taking the first in the tree's order took full right lock (the tree's first
        branch), and the chair drifted right on every open stretch (StraightCorridor 0.15 m RMS
        Δl, into the wall at its goal); the feedback rule converges to the line, so its own
        trajectory wins its ties, and of the others the nearest to it in steering (squared
        angle differences summed over the horizon), which favours no side.
        """
        tied_tree = np.flatnonzero(score == best_score)
        tied_extra = np.flatnonzero(s_extra == best_score)
        phi = np.concatenate((self._tree_phi[tied_tree], phi_extra[tied_extra]))
        k = int(np.argmin(np.square(phi - phi_fb).sum(axis=1)))
        if k < len(tied_tree):
            return "tree", self._tree_u2[tied_tree[k]]
        kind, u2 = extras[tied_extra[k - len(tied_tree)]]
        return kind, u2
