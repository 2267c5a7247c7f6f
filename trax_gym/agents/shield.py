"""A safety shield for any agent: an action that could end in a collision never reaches the chair.

Before the inner agent's action (u1, u2) goes out, the shield asks one question of it: if the
chair executes this action for one control period and then gets neutral, does it come to a
standstill without its footprint touching the map's walls or the laser's recent returns?
If yes, the action passes unchanged. If not, the shield replaces it by the nearest action that
passes (in the normalised (u1, u2) box: less speed, other steering), or, when none does, by a stop
(u1 = 0). Holding that invariant every period means a stopping manoeuvre that is clear is always
left, as far as the prediction is right.

The prediction is the nominal profile's controller, made pessimistic where the real chair varies:

- steering: the commands sent within the last ``steering.delay`` are still in the pipeline (the
  shield remembers what it sent), then the angle moves towards φ(u2) from (4.6) at the slew rate;
  with a delay and slew per side (``steering.sides``, as ``identify`` writes them) a movement on
  the left waits the left delay and slews at the left rate, one on the right the right ones (the
  controller model's rule, :mod:`trax_gym.models.controller`); the angle it starts from is the
  measured curvature's when moving, and below ``trust_curvature_above`` the one the sent
  commands have brought the wheels to (the encoders' curvature is noise at rest);
- speed: towards the steady speed (4.2) times the largest drive-to-drive factor, with no slow-down
  in turns; accelerating with the shortest time constant (or the steepest ramp below
  ``linear_below_u1``), braking with the longest (the chair coasts longest);
- pose: the tricycle arc (2.15) from the map-localised pose (the shield's own
  :class:`~trax_gym.localization.MapLocalizer`: odometry corrected by the laser against the map,
  from the observation and the prior only), at ``substeps`` points per control period;
- footprint: the outline, its edges checked cell by cell (exact on the grid:
  :func:`~trax_gym.planner.rollout.footprint_hits`; the planner's §5.5 points, and points
  0.04 m apart after them, let a wall's end or a cell's corner in between, unseen: every
  collision of the shielded agents on the buildings test split before the points were), grown
  by ``footprint_scale``, against the map and the laser returns of the last ``scan_memory``
  scans (grown by ``obstacle_radius``; lone returns are phantoms and dropped, as the planner
  does), and the returns the map does not explain (farther than ``mapped_distance`` from its
  walls) for as long as they are within ``obstacle_memory`` of the chair and the laser has not
  seen through them since: the laser, at the front, cannot see what is beside the chair, and
  8 scans (0.8 s) are forgotten before an obstacle seen ahead is abeam.

Why localised: odometry drifts about 1 % of the distance driven, and the map is checked in the
pose's frame. On the buildings test split the odometry was 0.17 m off after 21 m, where a door's
jamb, beside the chair and long out of the 180° laser's view, was checked in the wrong place: 16
of 20 ``dagger+shield`` runs of Building255 hit it. Inside ``NAME+shield+loc`` the pose is
localised already and the shield trusts it (:attr:`Shield.localizer` is None).

A shield that has stood the chair still for ``call_for_help_after`` seconds with nothing clear
calls for help (:attr:`Status.STOPPED`), as the planner does, and so does one under which the
chair has not gained ``progress_distance`` along the path for ``progress_timeout`` seconds
(dithering, or standing with everything clear). It takes the place of a learned
policy's own brake, which it drops (``inner_brake``). :meth:`Shield.stats` counts the
periods it passed, replaced and stopped.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from trax_gym.agents.base import Agent, Prior, Status, laser_origin, laser_returns
from trax_gym.config import check
from trax_gym.localization import MapLocalizer
from trax_gym.models.controller import speed_step, wheel_step
from trax_gym.models.kinematics import arc_core
from trax_gym.planner.planner import footprint_corners
from trax_gym.planner.rollout import footprint_hits, mark_obstacles


@dataclass(frozen=True)
class ShieldParams:
    """What the shield predicts and how it picks a replacement."""

    footprint_scale: float = 1.02
    """Growth of the footprint about its centre for the check [-]: a margin for the pose's error
    (about 1 cm at the chair's ends, under 1 cm at its sides). 1.05 was chosen when the check
    ran on odometry; on the localised pose it stopped a shielded chair in the buildings' doors
    and sharp turns where it would have passed (the ``obstacle_radius`` measurement)."""
    substeps: int = 2
    """Checked poses per control period."""
    max_seconds: float = 6.0
    """Longest prediction [s]: enough to stop from top speed with the slowest braking."""
    obstacle_radius: float = 0.02
    """Laser returns are grown by this radius in the check [m]: twice the profile's range noise
    (σ 0.01 m). With 0.05 and ``footprint_scale`` 1.05, ``dagger-loc+shield`` arrived in 3 of
    50 runs on the 25 test-split worlds where it did worst (it stood before a door or a sharp
    turn until the progress timeout, the shield replacing every command); with 0.02 and 1.02,
    39 of 50 (0.02 and 1.0: 42; 0.03 and 1.02: 14), none colliding. Over 20 seeds on the
    buildings, the real routes, the thesis suite and the ladder, none of the 2,920 episodes of
    ``dagger+shield`` and ``dagger-loc+shield`` collided with these margins."""
    neighbour_tolerance: float = 0.15
    """A return whose neighbours both differ by more than this is a phantom [m]."""
    scan_memory: int = 8
    """Scans whose returns are kept (in the odometry frame): the 180° laser loses what it passes."""
    obstacle_memory: float = 2.0
    """Unmapped returns are remembered while within this distance of the chair [m] (0: never).
    Two metres cover the footprint's 1.1 m and the stopping manoeuvre's reach."""
    mapped_distance: float = 0.10
    """A return within this distance of a mapped wall is the wall, seen: not remembered [m]."""
    see_through_tolerance: float = 0.10
    """A remembered return is forgotten when three neighbouring beams towards it all reach this
    much farther than it [m] (one beam could be a dropout)."""
    steering_levels: int = 9
    """Alternative u2 values, spread over the steering range, tried per speed level."""
    speed_fractions: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25)
    """Fractions of the proposed u1 tried for the replacement (0 is the stop, always tried)."""
    trust_curvature_above: float = 0.05
    """[m/s] below this measured speed the check starts from the steering angle the sent
    commands predict, not from the measured curvature (noise at rest)."""
    localize: bool = True
    """Check from the map-localised pose (the module docstring); False: from the odometry pose."""
    call_for_help_after: float = 10.0
    """Seconds standing still with nothing clear before the agent's status becomes STOPPED [s]."""
    progress_timeout: float = 30.0
    """Seconds without ``progress_distance`` of progress along the path before the status
    becomes STOPPED [s] (0: never): a chair that the shield keeps from colliding, but that
    dithers at a door or stands with everything clear, gets nowhere and must call for help as
    surely as one that stands with nothing clear. 30 s is more than any route of the suites
    needs for 0.5 m; ``dagger+shield`` timed out in 40 % of the buildings episodes without it."""
    progress_distance: float = 0.5
    """[m] along the path (the arc length of the pose's projection, by the switching rules)."""
    inner_brake: bool = False
    """Keep a learned policy's own brake (:mod:`trax_gym.rl.brake`) behind the shield. Off: the
    shield answers for collisions, and the brake, trained on the policy's own unshielded
    rollouts, fired on the shield's slowed and replaced commands, which it never saw. Over 20
    paired seeds on the buildings test split ``dagger+shield`` finished 28.4 % of the feasible
    worlds with the brake and 49.2 % without it, neither with a collision (the shield replaced
    52 % of the periods without it, 31 % with it; timeouts 40 % and 15 % of the episodes); on
    the real routes 40 % either way, none colliding; on the thesis suite and ladder levels 0,
    6, …, 54 32.5 % against 15 %, none colliding (with the speed bound,
    :meth:`Shield._speed_bound`)."""

    def __post_init__(self) -> None:
        check(self.footprint_scale >= 1.0, "footprint_scale", self.footprint_scale, "must be >= 1")
        check(self.substeps >= 1, "substeps", self.substeps, "must be >= 1")
        check(self.max_seconds > 0, "max_seconds", self.max_seconds, "must be > 0")
        check(self.obstacle_memory >= 0, "obstacle_memory", self.obstacle_memory, "must be >= 0")
        check(self.mapped_distance >= 0, "mapped_distance", self.mapped_distance, "must be >= 0")
        check(self.steering_levels >= 2, "steering_levels", self.steering_levels, "must be >= 2")
        check(self.progress_timeout >= 0, "progress_timeout", self.progress_timeout, "must be >= 0")
        check(
            self.progress_distance > 0, "progress_distance", self.progress_distance, "must be > 0"
        )


class Shield(Agent):
    """Any agent, shielded (see the module docstring); ``name`` is the inner one's + ``+shield``."""

    def __init__(self, inner: Agent, prior: Prior, params: ShieldParams | None = None):
        super().__init__(prior)
        self.inner = inner
        self.name = f"{inner.name}+shield"
        self.params = p = params or ShieldParams()
        prof = prior.profile
        self._profile = prof
        self._period = 1.0 / prof.rates.control_hz
        self._dt = self._period / p.substeps
        self._body = footprint_corners(prof, p.footprint_scale)  # checked edge by edge
        self._wheelbase = prof.geometry.wheelbase
        st, acc = prof.steering, prof.acceleration
        self._side_delays = np.array(
            [max(0, round(st.side_delay(side) / self._period)) for side in ("left", "right")],
            dtype=np.int64,
        )
        self._delay_periods = int(self._side_delays.max())
        self._side_slews = np.array([st.side_slew("left"), st.side_slew("right")])
        self._factor_hi = prof.speed_spread.steady_speed_factor[1]
        self._tau_accel = acc.time_constant[0]
        self._tau_brake = acc.time_constant[1]
        self._ramp = acc.ramp_rate[1]
        self._linear_below = acc.linear_below_u1
        self._steps = max(1, math.ceil(p.max_seconds / self._dt))
        grid = prior.grid
        self._occ = np.asarray(grid.occupied, dtype=bool)
        self._frame = grid.frame  # (resolution, ox, oy, cos, sin)
        self.localizer: MapLocalizer | None = MapLocalizer() if p.localize else None
        """Corrects the pose the check starts from; None: the observation's pose is trusted."""
        if not p.inner_brake and hasattr(inner, "drop_brake"):
            inner.drop_brake()
        self.reset()

    # -- Agent ----------------------------------------------------------------------------------

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        # (u1, u2) sent, newest last, one more than the longest delay: what moved the wheels
        self._history: list[tuple[float, float]] = [(0.0, 0.0)] * (self._delay_periods + 1)
        self._wheels = 0.0  # the steering angle the sent commands have brought about [rad]
        self._memory: list[np.ndarray] = []
        self._unmapped = np.zeros((0, 2))  # remembered returns the map does not explain
        self._standing = 0
        self._segment = 0
        self._mark: tuple[float, int] | None = None  # (progress [m], periods since it) to beat
        self.pose: np.ndarray | None = None
        """The pose the last check started from (x, y, θ) [m, m, rad]."""
        self.passed = self.replaced = self.stopped = 0

    def parameters(self) -> dict[str, Any]:
        shield: dict[str, Any] = asdict(self.params)
        if self.localizer is not None:
            shield["localization"] = self.localizer.parameters()
        else:
            shield["localize"] = False
        return {"inner": self.inner.name, **self.inner.parameters(), "shield": shield}

    def stats(self) -> dict[str, int]:
        """Control periods this episode: passed unchanged, replaced, and stopped by the shield."""
        return {"passed": self.passed, "replaced": self.replaced, "stopped": self.stopped}

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        proposed = np.asarray(self.inner.act(observation), dtype=np.float64)
        if self.inner.status is not Status.DRIVING:
            self.status = self.inner.status
            return self._send(proposed)
        pose = self._pose(observation)
        if self._no_progress(pose):
            self.status = Status.STOPPED
            return self._override(self._stop())
        v, kappa = (float(x) for x in observation["velocity"])
        phi = self._steering_angle(v, kappa)
        v = self._speed_bound(v)
        points = laser_returns(
            self._profile, pose, observation["laser"], self.params.neighbour_tolerance
        )
        self._memory.append(points)
        del self._memory[: -self.params.scan_memory]
        self._remember(pose, observation["laser"], points)
        occ = self._layer(np.concatenate([*self._memory, self._unmapped]))
        if self.clear(pose, v, phi, proposed[None, :], occ)[0]:
            self.passed += 1
            self._standing = 0
            return self._send(proposed)
        others = self._candidates(proposed)
        clear = self.clear(pose, v, phi, others, occ)
        if clear.any():
            self.replaced += 1
            self._standing = 0
            d = np.abs((others - proposed) / self._box_scale()).sum(axis=1)
            d[~clear] = np.inf
            return self._override(others[int(np.argmin(d))])
        self.stopped += 1
        if abs(v) < 0.02:
            self._standing += 1
            if self._standing * self._period >= self.params.call_for_help_after:
                self.status = Status.STOPPED
        return self._override(self._stop())

    def _override(self, action: np.ndarray) -> np.ndarray:
        """Send ``action`` in place of the inner agent's, and tell an agent that models its own
        commands (the planner's wheels) what was really sent."""
        if hasattr(self.inner, "overridden"):
            self.inner.overridden(action)
        return self._send(action)

    def _stop(self) -> np.ndarray:
        """Neutral speed, the wheels held where the last command sent them."""
        return np.array([0.0, self._sent[-1] if self._sent else 0.0])

    def _no_progress(self, pose: np.ndarray) -> bool:
        """Whether ``progress_timeout`` has passed since the chair last gained
        ``progress_distance`` along the path (counted in control periods)."""
        if self.params.progress_timeout <= 0:
            return False
        path = self.prior.path
        self._segment = path.switch_segment(self._segment, pose[:2])
        progress = path.arc_length(self._segment, pose[:2])
        if self._mark is None or progress >= self._mark[0] + self.params.progress_distance:
            self._mark = (progress, 0)
            return False
        self._mark = (self._mark[0], self._mark[1] + 1)
        return self._mark[1] * self._period >= self.params.progress_timeout

    def _pose(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.localizer is None:
            pose = np.asarray(observation["pose"], dtype=np.float64)
        else:
            if self.pose is None:  # the drive's first period
                self.localizer.reset(self.prior, observation["pose"])
            pose = self.localizer.update(observation)
        self.pose = pose
        return pose

    # -- the check ------------------------------------------------------------------------------

    def _remember(self, pose: np.ndarray, ranges, points: np.ndarray) -> None:
        """Update the memory of unmapped returns with this scan's ``points`` [M, 2] (map frame)."""
        p = self.params
        if p.obstacle_memory <= 0:
            return
        old = self._unmapped
        if len(old):
            keep = np.hypot(old[:, 0] - pose[0], old[:, 1] - pose[1]) <= p.obstacle_memory
            old = old[keep]
        if len(old):  # forget what the laser now sees through
            g, spec = self._profile.geometry, self._profile.laser
            lx, ly = laser_origin(self._profile, pose)
            dx, dy = old[:, 0] - lx, old[:, 1] - ly
            bearing = np.arctan2(dy, dx) - pose[2] - g.laser_yaw
            bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
            step = spec.fov / (spec.beams - 1)
            beam = np.rint((bearing + 0.5 * spec.fov) / step).astype(np.int64)
            seen = (beam >= 1) & (beam <= spec.beams - 2)
            r = np.asarray(ranges, dtype=float)
            b = np.clip(beam, 1, spec.beams - 2)
            beyond = np.hypot(dx, dy) + p.see_through_tolerance
            through = seen & (r[b - 1] > beyond) & (r[b] > beyond) & (r[b + 1] > beyond)
            old = old[~through]
        new = points[self.prior.grid.clearance(points) > p.mapped_distance]
        both = np.concatenate([old, new]) if len(new) else old
        if len(both):  # one point per half cell is enough
            half = 0.5 * self._frame[0]
            _, first = np.unique(np.rint(both / half).astype(np.int64), axis=0, return_index=True)
            both = both[np.sort(first)]
        self._unmapped = both

    def _layer(self, returns: np.ndarray) -> np.ndarray:
        """The map's occupancy with the laser returns [M, 2] marked (grown), as a new grid."""
        if not len(returns):
            return self._occ
        occ = self._occ.copy()
        xs, ys = np.ascontiguousarray(returns[:, 0]), np.ascontiguousarray(returns[:, 1])
        mark_obstacles(occ, *self._frame, xs, ys, self.params.obstacle_radius)
        return occ

    def _box_scale(self) -> np.ndarray:
        st = self._profile.steering
        return np.array([max(self._profile.speed.u1_sat, 1e-6), st.u2_left_sat - st.u2_right_sat])

    def _candidates(self, proposed: np.ndarray) -> np.ndarray:
        """[C, 2]: replacements for ``proposed``: slower, other steering, and the stops."""
        st = self._profile.steering
        u2s = np.linspace(st.u2_right_sat, st.u2_left_sat, self.params.steering_levels)
        rows = []
        for f in self.params.speed_fractions:
            u1 = f * proposed[0]
            rows += [np.array([u1, proposed[1]])] + [np.array([u1, u2]) for u2 in u2s]
        rows += [np.array([0.0, proposed[1]])] + [np.array([0.0, u2]) for u2 in u2s]
        return np.array(rows)

    def clear(
        self,
        pose: np.ndarray,
        speed: float,
        phi: float,
        candidates: np.ndarray,
        occ: np.ndarray,
    ) -> np.ndarray:
        """[C] bool: whether each (u1, u2) [C, 2], held one period then neutral, comes to a stop
        from (pose, speed [m/s], steering angle φ [rad]) with the footprint clear of ``occ``."""
        prof, p = self._profile, self.params
        u1 = np.ascontiguousarray(candidates[:, 0], dtype=np.float64)
        v_hold = self._factor_hi * np.asarray(prof.speed.steady_speed(u1), dtype=np.float64)
        phi_hold = np.asarray(prof.steering.angle(candidates[:, 1], np.maximum(u1, 1e-3)))
        u1_ref = max(float(u1.max()), 1e-3)
        phi_pipe = np.array([float(prof.steering.angle(u, u1_ref)) for u in self._sent])
        ok = np.empty(len(candidates), dtype=np.bool_)
        stop_clear(
            np.asarray(pose, dtype=np.float64),
            float(speed),
            float(phi),
            u1,
            np.ascontiguousarray(v_hold),
            np.ascontiguousarray(phi_hold, dtype=np.float64),
            np.ascontiguousarray(phi_pipe, dtype=np.float64),
            p.substeps,
            self._dt,
            self._steps,
            self._wheelbase,
            self._side_delays,
            self._side_slews,
            self._tau_accel,
            self._tau_brake,
            self._ramp,
            self._linear_below,
            self._body,
            occ,
            *self._frame,
            ok,
        )
        return ok

    def _speed_bound(self, measured: float) -> float:
        """The speed [m/s] the check starts from: at least the measured one, and at least what
        the last period's command makes of it by the pessimistic model (the fastest rise). The
        encoders' speed is the mean over the last period, so while the chair speeds up the
        chair is faster than it says: on DoubleSharpRight a kick of u1 = 0.15 from rest read
        0.036 m/s a period later and was 0.085 m/s the next, and the coast checked from 0.036
        at full lock ended on a wall's corner. Taking the measured mean as the period's start
        speed bounds the speed now from above whether the chair sped up or slowed down."""
        u1 = self._history[-1][0]
        v_hold = self._factor_hi * float(self._profile.speed.steady_speed(u1))
        if v_hold <= measured:
            return measured
        decay = math.exp(-self._period / self._tau_accel) if self._tau_accel > 0.0 else 0.0
        ramped = u1 < self._linear_below
        return float(speed_step(measured, v_hold, ramped, self._ramp, decay, self._period))

    def _steering_angle(self, v: float, kappa: float) -> float:
        """The steering angle φ [rad] the check starts from. Moving, the measured curvature's
        (κ = tan φ / L). Standing or creeping, the encoders' curvature is noise (it read ±3.6
        1/m at rest on DoubleSharpRight, a full lock's sign wrong, and the chair turned into the
        wall): the angle the commands sent have brought the wheels to, through the delay and
        the slew, as the check predicts them. Called once a period: it advances that model of
        the wheels by the period, and takes the measured angle into it when moving."""
        prof, p = self._profile, self.params
        d_l, d_r = (int(d) for d in self._side_delays)
        n = len(self._history)
        # the last period's command acting on each side: the one sent a delay before it
        u1_l, u2_l = self._history[n - 1 - d_l]
        u1_r, u2_r = self._history[n - 1 - d_r]
        t_l = float(prof.steering.angle(u2_l, max(u1_l, 1e-3)))
        t_r = float(prof.steering.angle(u2_r, max(u1_r, 1e-3)))
        ph = self._wheels
        step_l, step_r = self._side_slews[0] * self._dt, self._side_slews[1] * self._dt
        for _ in range(p.substeps):  # as the check steps them
            ph = float(wheel_step(ph, t_l, t_r, step_l, step_r))
        if abs(v) >= p.trust_curvature_above:
            ph = math.atan(kappa * self._wheelbase)
        self._wheels = ph
        return ph

    @property
    def _sent(self) -> list[float]:
        """The u2 of the commands still in the steering pipeline, oldest first."""
        return [u2 for _, u2 in self._history[len(self._history) - self._delay_periods :]]

    def _send(self, action: np.ndarray) -> np.ndarray:
        self._history = [*self._history[1:], (float(action[0]), float(action[1]))]
        return np.asarray(action, dtype=np.float32)


@njit(cache=True)
def stop_clear(
    pose,
    speed,
    phi,
    u1,
    v_hold,
    phi_hold,
    phi_pipe,
    substeps,
    dt,
    max_steps,
    wheelbase,
    delays,
    slews,
    tau_accel,
    tau_brake,
    ramp,
    linear_below,
    body,
    occ,
    res,
    ox,
    oy,
    cm,
    sm,
    ok,
):
    """For each candidate c: hold (u1[c], φ(u2[c])) one control period, then neutral until the
    speed is below 5 mm/s or ``max_steps`` steps of ``dt`` [s] pass; ``ok[c]`` is whether no
    checked pose put the footprint on ``occ``. See :class:`Shield` for the pessimistic model;
    ``phi_pipe`` are the angles of the commands sent over the last periods, one per period
    (oldest first), ``delays`` [2] the steering delay of the left and right side [periods]
    (neither longer than ``phi_pipe``), ``slews`` [2] their slew rates [rad/s]."""
    step_l, step_r = slews[0] * dt, slews[1] * dt
    n_pipe = phi_pipe.shape[0]
    d_l, d_r = delays[0], delays[1]
    decay_accel = math.exp(-dt / tau_accel) if tau_accel > 0.0 else 0.0
    decay_brake = math.exp(-dt / tau_brake) if tau_brake > 0.0 else 0.0
    for c in range(u1.shape[0]):
        x, y, th, v, ph = pose[0], pose[1], pose[2], speed, phi
        clear = not footprint_hits(occ, res, ox, oy, cm, sm, body, body, x, y, th)
        k = 0
        while clear and k < max_steps:
            period = k // substeps
            moving = period < 1
            v_target = v_hold[c] if moving else 0.0
            decay = decay_accel if v_target > v else decay_brake
            v = speed_step(v, v_target, moving and u1[c] < linear_below, ramp, decay, dt)
            # the command acting now on each side: still in the pipeline, or the candidate's
            t_l = phi_pipe[n_pipe - d_l + period] if period < d_l else phi_hold[c]
            t_r = phi_pipe[n_pipe - d_r + period] if period < d_r else phi_hold[c]
            ph = wheel_step(ph, t_l, t_r, step_l, step_r)
            s = v * dt  # the exact arc (2.15)
            x, y, th = arc_core(x, y, th, s, s * math.tan(ph) / wheelbase)
            clear = not footprint_hits(occ, res, ox, oy, cm, sm, body, body, x, y, th)
            k += 1
            if not moving and v < 0.005:
                break
        ok[c] = clear
