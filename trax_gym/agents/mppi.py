"""MPPI for the car-like chair: the sampling-based predictive controller most ground robots run now
(Nav2's MPPI controller), as a peer of the thesis's planner.

Model Predictive Path Integral control (Williams, Aldrich & Theodorou 2017, "Model predictive path
integral control: from theory to applications", J. Guidance, Control, and Dynamics 40(2)), per
control period:

1. Sample K control sequences ``U + ε_k`` (N steps of (u1, u2)) around the nominal sequence U,
   the last cycle's result shifted by one step; ε_k ~ N(0, diag(σ_u1², σ_u2²)), clipped to the box.
2. Roll each through the nominal chair: the speed model (4.2) with a first-order response (the
   profile's mean time constant), the steering model (4.6) behind the steering delay (the commands
   already sent act first) and the slew rate, the tricycle arc (2.15) — the same compiled cores as
   the simulator and the planner.
3. Score each by a cost S_k: a collision (three discs covering the footprint against the map's
   clearance field and the grown laser returns of the last scans) ends the rollout at a fixed
   cost; otherwise the squared distance to the path (the segment tracked by the switching rules
   of §5.2), the heading error to the segment, a proximity cost inside ``clearance_margin`` of any
   obstacle, the smoothness of u2, and minus the progress along the path; reaching the goal circle
   ends the rollout with a bonus.
4. Average: U ← Σ_k w_k (U + ε_k) / Σ_k w_k with w_k = exp(−(S_k − min S) / λ); send U[0].

When every sample collides for ``call_for_help_after`` seconds, the chair stops and calls for help
(Status.STOPPED), as the planner and trackers do. The parameters and their reasons are in
``baselines/mppi.yaml``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from trax_gym.agents.base import STOP, Agent, Prior, Status, laser_returns
from trax_gym.config import check, load_yaml
from trax_gym.maps.path import arc_length_core, segment_frame_core, switch_segment_core
from trax_gym.models.kinematics import arc_core, wrap_core
from trax_gym.models.speed import steady_speed_core
from trax_gym.models.steering import steering_angle_core
from trax_gym.planner.rollout import grid_cell, mark_obstacles


@dataclass(frozen=True)
class MppiParams:
    """MPPI's settings; ``baselines/mppi.yaml`` holds the shipped values with their reasons."""

    samples: int = 1000
    """K: control sequences per cycle."""
    horizon: int = 56
    """N: prediction steps of ``step_periods`` control periods each."""
    step_periods: int = 2
    """Control periods per prediction step; the controller replans every step (0.2 s: 11.2 s of
    horizon, about 3.4 m at 0.3 m/s — a turn into a corridor starts well before its corner)."""
    u1_min: float = 0.11
    """Least u1 [-] sampled while driving (the speed model (4.2) gives V = 0 below u1 = 0.10)."""
    u1_max: float = 0.16
    """Largest u1 [-] sampled (0.16 → about 0.37 m/s by (4.2))."""
    u1_nominal: float = 0.15
    """u1 of the first nominal sequence [-]."""
    sigma_u1: float = 0.02
    sigma_u2: float = 0.04
    """Standard deviations of the control noise [-]."""
    temperature: float = 1.0
    """λ of the exponential weights [cost units]."""
    w_path: float = 20.0
    """Weight of Δl² per step [1/m²]."""
    w_heading: float = 5.0
    """Weight of (θ − θ_ref)² per step [1/rad²]."""
    w_progress: float = 20.0
    """Weight of the progress along the path over the horizon [1/m]."""
    w_clearance: float = 200.0
    """Weight of (margin − clearance)² per step inside the margin [1/m²]."""
    clearance_margin: float = 0.12
    """Free space wanted around the footprint discs [m]."""
    w_smooth: float = 200.0
    """Weight of Δu2² per step [-]."""
    collision_cost: float = 1000.0
    goal_bonus: float = 50.0
    obstacle_radius: float = 0.05
    """Laser returns are grown by this radius [m]."""
    neighbour_tolerance: float = 0.15
    """A return whose neighbours both differ by more than this is a phantom [m]."""
    wall_tolerance: float = 0.15
    """Returns closer than this to a mapped wall are the wall, not an obstacle [m]."""
    scan_memory: int = 8
    """Scans whose returns are kept in the odometry frame (the 180° laser loses what it passes)."""
    finish_fraction: float = 0.5
    """FINISHED once the pose is inside this fraction of the last checkpoint's radius."""
    hard_seconds: float = 2.0
    """A sample counts as blocked when it collides within this time [s]; the chair stops when
    every sample is blocked (a collision later in the horizon only costs)."""
    call_for_help_after: float = 3.0
    """Seconds of every sample colliding before the chair stops and calls for help [s]."""
    seed: int = 0
    """Seed of the sampling noise (reset with every episode)."""

    def __post_init__(self) -> None:
        check(self.samples >= 2, "samples", self.samples, "must be >= 2")
        check(self.horizon >= 2, "horizon", self.horizon, "must be >= 2")
        check(self.temperature > 0, "temperature", self.temperature, "must be > 0")
        check(0 < self.u1_max <= 1, "u1_max", self.u1_max, "must be in (0, 1]")

    @classmethod
    def from_yaml(cls, path: str | Path) -> MppiParams:
        data = load_yaml(path) or {}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        check(not unknown, "mppi", unknown, f"unknown field(s) in {path}; known: {sorted(known)}")
        return cls(**data)


class Mppi(Agent):
    """MPPI over (u1, u2) sequences; see the module docstring."""

    name = "mppi"

    def __init__(self, prior: Prior, params: MppiParams | None = None):
        super().__init__(prior)
        self.params = p = params or MppiParams()
        prof = prior.profile
        g = prof.geometry
        self._period = 1.0 / prof.rates.control_hz
        self._dt = p.step_periods * self._period  # one prediction step [s]
        self._wheelbase = g.wheelbase
        # Collision: three discs of the chair's half-width along the centre line (their
        # clearance, from the map's field and the grown laser returns) and the footprint's
        # corners and front middle (on the map's occupied cells), which the discs do not reach.
        x0, x1, half = -g.rear_overhang, g.front, 0.5 * g.width
        third = (x1 - x0) / 3.0
        self._disc_x = np.array([x0 + 0.5 * third, x0 + 1.5 * third, x0 + 2.5 * third])
        # plus half a cell's diagonal: the clearance is looked up at the nearest cell
        self._disc_r = half + 0.71 * prior.grid.resolution
        self._corners = np.array([[x0, -half], [x0, half], [x1, -half], [x1, half], [x1, 0.0]])
        # A corner needs no lookup where its nearest disc's centre reads at least its distance
        # from that centre plus the field's error, (√2 − 1/2) cells, rounded up (see
        # mppi_rollout_costs).
        reach = np.hypot(
            self._corners[:, 0, None] - self._disc_x[None, :], self._corners[:, 1, None]
        )
        self._corner_disc = np.argmin(reach, axis=1)
        self._corner_clear = reach.min(axis=1) + 1.5 * prior.grid.resolution
        st, acc = prof.steering, prof.acceleration
        self._steer_p = np.asarray(st.vector)
        self._steer_t = tuple(float(c) for c in self._steer_p)  # for the kernel: no refcounts
        self._u2_lo, self._u2_hi = st.u2_right_sat, st.u2_left_sat
        self._slew = st.slew_rate * self._period  # per control period [rad]
        self._delay_periods = round(st.delay / self._period)
        self._tau = 0.5 * (acc.time_constant[0] + acc.time_constant[1])
        sp = prof.speed
        self._speed_p = np.array([sp.a1, sp.a2, sp.u1_stop, sp.u1_sat])
        grid = prior.grid
        self._frame = grid.frame
        self._clearance = np.ascontiguousarray(grid.clearance_field)
        self._occ = np.asarray(grid.occupied, dtype=bool)  # the field's cells: one shape
        path = prior.path
        self._frames, self._circles = path.frames, path.circles
        self._theta_ref = np.asarray(path.theta_ref)
        self._hard_steps = max(1, round(p.hard_seconds / self._dt))
        self._weights = np.array(
            [
                p.w_path,
                p.w_heading,
                p.w_progress,
                p.w_clearance,
                p.clearance_margin,
                p.w_smooth,
                p.collision_cost,
                p.goal_bonus,
            ]
        )
        k, n = p.samples, p.horizon
        self._cost = np.empty(k)
        self._weights_k = np.empty(k)  # the samples' exponential weights, normalised
        self._hit = np.empty(k, dtype=np.bool_)
        self._normals = np.empty((k, n))  # u1's standard normals of a cycle
        self._sigma = np.array([p.sigma_u1, p.sigma_u2])
        self._lo = np.array([p.u1_min, self._u2_lo])
        self._hi = np.array([p.u1_max, self._u2_hi])
        self.reset()

    def reset(self) -> None:
        super().reset()
        p = self.params
        self.segment = 0
        self._rng = np.random.default_rng(p.seed)
        self._nominal = np.zeros((p.horizon, 2))
        self._nominal[:, 0] = p.u1_nominal
        self._pending: deque[float] = deque([0.0] * self._delay_periods)  # φ not yet acting
        self._phi = 0.0
        self._held: np.ndarray | None = None
        self._held_for = 0
        self._memory: list[np.ndarray] = []
        self._blocked = 0
        self.last_cost = math.nan

    def parameters(self) -> dict[str, Any]:
        return asdict(self.params)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        p = self.params
        pose = np.asarray(observation["pose"], dtype=np.float64)
        path = self.prior.path
        self.segment = path.switch_segment(self.segment, pose[:2])
        if self.status is Status.DRIVING and path.reached_goal(
            pose[:2], self.segment, p.finish_fraction
        ):
            self.status = Status.FINISHED
        if self.status is not Status.DRIVING:
            return self._send(STOP.copy())
        if self._held is not None and self._held_for < p.step_periods:
            self._held_for += 1  # a prediction step lasts step_periods control periods
            return self._send(self._held)
        points = laser_returns(
            self.prior.profile, pose, observation["laser"], p.neighbour_tolerance
        )
        self._memory.append(points)
        del self._memory[: -p.scan_memory]
        layer = self._layer(np.concatenate(self._memory))
        speed = float(observation["velocity"][0])
        command = self.plan(pose, speed, layer)
        if command is None:
            self._blocked += 1
            self._held = None
            if self._blocked * self._period >= p.call_for_help_after:
                self.status = Status.STOPPED
            return self._send(STOP.copy())
        self._blocked = 0
        self._held, self._held_for = command, 1
        return self._send(command)

    def plan(self, pose: np.ndarray, speed: float, layer: np.ndarray) -> np.ndarray | None:
        """One MPPI cycle from ``pose`` at ``speed`` [m/s]: the action to send, or None when every
        sample collides. Updates the nominal sequence."""
        p = self.params
        controls = np.empty((p.samples, p.horizon, 2))
        # the nominal itself is always one of the samples (sample 0)
        mppi_controls(
            self._rng, self._nominal, self._sigma, self._lo, self._hi, self._normals, controls
        )
        pending = np.array(self._pending, dtype=np.float64)
        mppi_rollout_costs(
            pose,
            speed,
            self._phi,
            pending,
            controls,
            p.step_periods,
            self._period,
            self._wheelbase,
            self._slew,
            self._tau,
            self._speed_p,
            self._steer_t,
            self._disc_x,
            self._disc_r,
            self._corners,
            self._corner_disc,
            self._corner_clear,
            self._occ,
            self._clearance,
            layer,
            *self._frame,
            self._frames,
            self._circles,
            self._theta_ref,
            self.segment,
            self._weights,
            self._hard_steps,
            self._cost,
            self._hit,
            p.u1_min,
            p.u1_max,
        )
        if self._hit.all():
            return None
        mppi_average(self._cost, p.temperature, controls, self._weights_k, self._nominal)
        self.last_cost = float(self._cost.min())
        command = self._nominal[0].copy()
        self._nominal[:-1] = self._nominal[1:]  # shift: next cycle starts one step later
        return command

    def _layer(self, returns: np.ndarray) -> np.ndarray:
        """The laser returns [M, 2] grown by the discs' radius plus ``obstacle_radius``."""
        layer = np.zeros_like(self._occ)
        if len(returns):
            xs, ys = np.ascontiguousarray(returns[:, 0]), np.ascontiguousarray(returns[:, 1])
            radius = self._disc_r + self.params.obstacle_radius
            mark_obstacles(layer, *self._frame, xs, ys, radius)
        return layer

    def _send(self, action: np.ndarray) -> np.ndarray:
        """The action as float32; the steering estimate (delay, slew) kept up to date."""
        u1, u2 = float(action[0]), float(action[1])
        phi = steering_angle_core(u2, max(u1, 1e-3), self._steer_p) if u1 > 0 else 0.0
        self._pending.append(phi)
        target = self._pending.popleft()
        self._phi += min(max(target - self._phi, -self._slew), self._slew)
        return np.array([u1, u2], dtype=np.float32)


@njit(cache=True, inline="always")
def _wrapped(angle):
    """``wrap_core(angle)``, bit for bit, without its floating remainder where ``angle + π`` is
    in [0, 2π) already (the heading errors of a rollout, nearly always): Python's ``%`` gives
    back such a dividend exactly (fmod is exact; the sign already is the divisor's)."""
    shifted = angle + math.pi
    if 0.0 <= shifted < 2.0 * math.pi:
        return shifted - math.pi
    return wrap_core(angle)


@njit(cache=True, inline="always")
def _in_circle(x, y, cx, cy, r):
    """``math.hypot(x - cx, y - cy) <= r``, the same verdicts, without the hypot where either
    offset exceeds 2r (a hypot is never below its larger argument by more than an ulp)."""
    dx, dy = x - cx, y - cy
    if abs(dx) > 2.0 * r or abs(dy) > 2.0 * r:
        return False
    return math.hypot(dx, dy) <= r


@njit(cache=True)
def mppi_controls(rng, nominal, sigma, lo, hi, normals, controls):
    """The samples of one cycle: controls [K, N, 2] = clip(U + ε_k) about the nominal U [N, 2],
    sample 0 the nominal itself, each input clipped to [lo, hi] [2].

    The noise is ``rng.standard_normal((K, N))`` for u1 (kept in ``normals`` [K, N]), then again
    for u2, scaled by ``sigma`` [2]: numba's ``standard_normal`` is numpy's ziggurat, line for
    line, on the same bit generator, so the stream is numpy's (tested), at a third of numpy's
    time (no call per draw). The sums and clips are numpy's ``U + σ z`` and ``np.clip``, scalar
    by scalar: the same sums, and the same comparisons (a value equal to a bound gives the
    bound)."""
    for k in range(controls.shape[0]):
        for t in range(controls.shape[1]):
            normals[k, t] = rng.standard_normal()
    for k in range(controls.shape[0]):
        for t in range(controls.shape[1]):
            z2 = rng.standard_normal()  # drawn for sample 0 too: the stream stays numpy's
            for j in range(2):
                z = normals[k, t] if j == 0 else z2
                u = nominal[t, j] + (z * sigma[j] if k > 0 else 0.0)
                u = u if u > lo[j] else lo[j]
                controls[k, t, j] = u if u < hi[j] else hi[j]


@njit(cache=True)
def mppi_average(cost, temperature, controls, w, nominal):
    """Step 4: ``nominal`` [N, 2] = Σ_k w_k controls[k] / Σ_k w_k, w_k = exp(−(S_k − min S) / λ)
    (kept in ``w`` [K]), summed over k in order.

    One fixed order of operations, compiled, because the result must not depend on the CPU:
    numpy's ``exp`` and the BLAS behind ``tensordot`` pick their kernels by the CPU (AVX-512,
    AVX2, ...) and their last bits differ, and a last bit in the nominal grows over an episode
    into another drive (OPENBLAS_CORETYPE=Haswell changed 6 of 6 seeded episodes' traces, and
    their lengths). ``math.exp`` is the C library's, as in every other compiled core."""
    best = cost.min()  # exact on any CPU
    total = 0.0
    for k in range(cost.shape[0]):
        w[k] = math.exp(-(cost[k] - best) / temperature)
        total += w[k]
    for k in range(cost.shape[0]):
        w[k] /= total
    nominal[:] = 0.0
    for k in range(cost.shape[0]):
        for t in range(nominal.shape[0]):
            for j in range(2):
                nominal[t, j] += w[k] * controls[k, t, j]


@njit(cache=True)
def mppi_rollout_costs(
    pose,
    speed,
    phi0,
    pending,
    controls,
    substeps,
    dt,
    wheelbase,
    slew,
    tau,
    speed_p,
    steer_p,
    disc_x,
    disc_r,
    corners,
    corner_disc,
    corner_clear,
    occ,
    clearance,
    layer,
    res,
    ox,
    oy,
    cm,
    sm,
    frames,
    circles,
    theta_ref,
    segment0,
    weights,
    hard_steps,
    cost,
    hit,
    u1_lo,
    u1_hi,
):
    """Roll out controls [K, N, 2] from (pose, speed, φ0), each held ``substeps`` periods of
    ``dt`` [s], and write cost [K] and hit [K]. ``pending`` are the steering targets [rad] of the
    commands already sent, one per period, which act first (the steering delay). ``hit[k]`` is
    whether sample k collides within its first ``hard_steps`` steps. ``occ``, ``clearance`` and
    ``layer`` share one shape.

    The same numbers as rolling each sample out on its own, step by step, with less work and
    in another order. The motion of a block of 8 steps is computed before their checks (it
    does not depend on them, and the processor overlaps its transcendental calls; the block
    bounds what is computed past a collision or the goal). The steering angle behind the delay
    is the same for every sample (``pending``), so it and its tangent are computed once; tan φ
    is computed again only when φ changed (once the slew has caught up with the command); the
    speed of u1 on a bound of the clip is computed once. A disc centre's cell is found once for
    the clearance and the layer; a footprint point (corner) is not looked up on ``occ`` where
    the rollout already collides, nor where the clearance at its covering disc
    ``corner_disc[q]`` reads at least ``corner_clear[q]``: the point's distance from the disc
    centre plus more than the field's error (a cell centre lies within √2/2 cells of any point
    in it, and the field is the distance between cell centres minus half a cell), so no
    occupied cell, nor the map's edge, is that near. Array arguments to non-inlined callees cost
    an atomic reference count per call, hence the steering constants as a tuple and the segment
    switch called only before the last segment (the rules never leave it)."""
    w_path, w_head, w_prog, w_clear, margin, w_smooth, c_collide, bonus = weights
    a1, a2, u1_stop, u1_sat = speed_p[0], speed_p[1], speed_p[2], speed_p[3]
    v_lo = steady_speed_core(u1_lo, a1, a2, u1_stop, u1_sat)  # u1 clipped to a bound: often
    v_hi = steady_speed_core(u1_hi, a1, a2, u1_stop, u1_sat)
    decay = math.exp(-dt / tau) if tau > 0.0 else 0.0
    last = frames.shape[0] - 1
    goal = circles.shape[0] - 1  # the last checkpoint's circle
    start_progress = arc_length_core(frames, segment0, pose[0], pose[1])
    rows, cols = occ.shape
    n_steps = controls.shape[1]
    # φ behind the delay, the same for every sample: per period, with its tangent
    n_pending = min(pending.shape[0], n_steps * substeps)
    ph_pending = np.empty(n_pending)
    tan_pending = np.empty(n_pending)
    ph = phi0
    for period in range(n_pending):
        ph += min(max(pending[period] - ph, -slew), slew)
        ph_pending[period] = ph
        tan_pending[period] = math.tan(ph)
    tan0 = math.tan(phi0)
    disc_clear = np.empty(disc_x.shape[0])
    block = 8  # steps whose motion is computed before their checks
    poses = np.empty((block, 5))  # x, y, θ, cos θ, sin θ after each step of a block
    for k in range(controls.shape[0]):
        # the motion (xm, ym, thm, v, φ) runs up to a block ahead of the checks (x, y, th)
        xm, ym, thm, v, ph = pose[0], pose[1], pose[2], speed, phi0
        x, y, th = xm, ym, thm
        tan_ph = tan0
        seg = segment0
        total = 0.0
        collided = False
        nearest = 1.0
        prev_u2 = controls[k, 0, 1]
        ended = False
        for t0 in range(0, n_steps, block):
            t1 = min(t0 + block, n_steps)
            for t in range(t0, t1):
                u1, u2 = controls[k, t, 0], controls[k, t, 1]
                if u1 == u1_hi:
                    v_target = v_hi
                elif u1 == u1_lo:
                    v_target = v_lo
                else:
                    v_target = steady_speed_core(u1, a1, a2, u1_stop, u1_sat)
                phi_cmd = steering_angle_core(u2, max(u1, 1e-3), steer_p)
                for sub in range(substeps):
                    period = t * substeps + sub
                    v = v_target + (v - v_target) * decay
                    if period < n_pending:
                        ph, tan_ph = ph_pending[period], tan_pending[period]
                    else:
                        turn = min(max(phi_cmd - ph, -slew), slew)
                        if turn != 0.0 or ph == 0.0:  # φ + ±0 is φ, bit for bit, unless φ is ±0
                            ph += turn
                            tan_ph = math.tan(ph)
                    s = v * dt  # the exact arc (2.15)
                    xm, ym, thm = arc_core(xm, ym, thm, s, s * tan_ph / wheelbase)
                b = t - t0
                poses[b, 0], poses[b, 1], poses[b, 2] = xm, ym, thm
                poses[b, 3], poses[b, 4] = math.cos(thm), math.sin(thm)
            for t in range(t0, t1):
                b = t - t0
                x, y, th, c, sn = poses[b, 0], poses[b, 1], poses[b, 2], poses[b, 3], poses[b, 4]
                nearest = 1e9
                for d in range(disc_x.shape[0]):
                    px, py = x + c * disc_x[d], y + sn * disc_x[d]
                    row, col, inside = grid_cell(rows, cols, res, ox, oy, cm, sm, px, py)
                    disc_clear[d] = clearance[row, col] if inside else 0.0
                    free = disc_clear[d] - disc_r
                    if not inside or layer[row, col]:
                        free = -1.0
                    nearest = min(nearest, free)
                if nearest > 0.0:
                    for q in range(corners.shape[0]):
                        if disc_clear[corner_disc[q]] >= corner_clear[q]:
                            continue  # no occupied cell this near the disc's centre
                        px = x + c * corners[q, 0] - sn * corners[q, 1]
                        py = y + sn * corners[q, 0] + c * corners[q, 1]
                        row, col, inside = grid_cell(rows, cols, res, ox, oy, cm, sm, px, py)
                        if not inside or occ[row, col]:
                            nearest = -1.0
                            break
                if nearest <= 0.0:
                    collided = t < hard_steps
                    total += c_collide * (1.0 + (n_steps - t) / n_steps)
                    ended = True
                    break
                if nearest < margin:
                    total += w_clear * (margin - nearest) ** 2
                if seg < last:  # (the rules never leave the last segment)
                    seg = switch_segment_core(frames, circles, seg, x, y)
                _, dl = segment_frame_core(frames, seg, x, y)
                err = _wrapped(th - theta_ref[seg])
                u2 = controls[k, t, 1]
                total += w_path * dl * dl + w_head * err * err
                total += w_smooth * (u2 - prev_u2) ** 2
                prev_u2 = u2
                if seg == last and _in_circle(
                    x, y, circles[goal, 0], circles[goal, 1], circles[goal, 2]
                ):
                    total -= bonus * (1.0 + (n_steps - t) / n_steps)
                    ended = True
                    break
            if ended:
                break
        if nearest > 0.0:
            progress = arc_length_core(frames, seg, x, y) - start_progress
            total -= w_prog * progress
        cost[k] = total
        hit[k] = collided
