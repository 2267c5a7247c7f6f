"""MPPI: it follows the path through a turn without touching anything, is reproducible, stops
when every sample is blocked, and reads its shipped parameters; its optimised cycle gives the
shipped cycle's numbers bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from numba import njit

from trax_gym.agents import Prior, Status
from trax_gym.agents.base import STOP, laser_returns
from trax_gym.agents.mppi import Mppi, MppiParams
from trax_gym.envs import TraxEnv
from trax_gym.maps.path import arc_length_core, segment_frame_core, switch_segment_core
from trax_gym.models.kinematics import arc_core, wrap_core
from trax_gym.models.speed import steady_speed_core
from trax_gym.models.steering import steering_angle_core
from trax_gym.planner.rollout import cell_value
from trax_gym.resources import data_dir


def drive(scenario: str, seed: int, params: MppiParams):
    env = gym.make(f"trax_gym/{scenario}-v0")
    obs, info = env.reset(seed=seed)
    agent = Mppi(Prior.from_scenario(env.unwrapped.scenario), params)
    actions, collided = [], False
    while True:
        action = agent.act(obs)
        if agent.status is not Status.DRIVING:
            break
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        collided |= bool(info["collision"])
        if terminated or truncated or info["is_success"]:
            break
    return agent, np.array(actions), collided, bool(info["is_success"])


@pytest.fixture(scope="module")
def shipped():
    return MppiParams.from_yaml(data_dir("baselines") / "mppi.yaml")


def test_it_takes_the_l_turn_without_a_contact_and_the_same_seed_repeats(shipped):
    _, actions, collided, success = drive("LTurn", 0, shipped)
    assert success and not collided
    assert actions[:, 1].max() > 0.03  # it steered left through the corner
    _, again, _, _ = drive("LTurn", 0, shipped)
    np.testing.assert_array_equal(actions, again)


def test_with_every_sample_blocked_it_stops_and_calls_for_help(shipped):
    env = gym.make("trax_gym/StraightCorridor-v0")
    obs, _ = env.reset(seed=0)
    agent = Mppi(Prior.from_scenario(env.unwrapped.scenario), shipped)
    wall = np.zeros_like(obs["laser"]) + 0.3  # a wall of returns 0.3 m ahead, every beam
    obs = {**obs, "laser": wall}
    outs = [agent.act(obs) for _ in range(40)]
    assert all(float(a[0]) == 0.0 for a in outs)  # never a forward command
    assert agent.status is Status.STOPPED


def test_unknown_fields_are_refused(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("samples: 10\nsampels: 3\n")
    with pytest.raises(ValueError, match="sampels"):
        MppiParams.from_yaml(bad)


# --- The optimised cycle gives today's numbers, bit for bit -------------------------------------
#
# The README's MPPI tables were measured with the plain cycle below (numpy's draws, add and clip,
# then one rollout per sample, step by step); Mppi.plan draws, clips and rolls out in compiled
# code, in another order and with work skipped where it cannot matter. Every cycle of these
# scenes must give the same costs, hit flags, nominal sequence and command.


@njit
def reference_rollout_costs(
    pose, speed, phi0, pending, controls, substeps, dt, wheelbase, slew, tau, speed_p, steer_p,
    disc_x, disc_r, corners, occ, clearance, layer, res, ox, oy, cm, sm, frames, circles,
    theta_ref, segment0, weights, hard_steps, cost, hit,
):  # fmt: skip
    """The rollout as MPPI shipped it (each sample alone, every lookup by cell_value)."""
    w_path, w_head, w_prog, w_clear, margin, w_smooth, c_collide, bonus = weights
    decay = math.exp(-dt / tau) if tau > 0.0 else 0.0
    last = frames.shape[0] - 1
    goal = circles.shape[0] - 1
    start_progress = arc_length_core(frames, segment0, pose[0], pose[1])
    for k in range(controls.shape[0]):
        x, y, th, v, ph = pose[0], pose[1], pose[2], speed, phi0
        seg = segment0
        total = 0.0
        collided = False
        nearest = 1.0
        prev_u2 = controls[k, 0, 1]
        for t in range(controls.shape[1]):
            u1, u2 = controls[k, t, 0], controls[k, t, 1]
            v_target = steady_speed_core(u1, speed_p[0], speed_p[1], speed_p[2], speed_p[3])
            phi_cmd = steering_angle_core(u2, max(u1, 1e-3), steer_p)
            for sub in range(substeps):
                period = t * substeps + sub
                target = pending[period] if period < pending.shape[0] else phi_cmd
                v = v_target + (v - v_target) * decay
                ph += min(max(target - ph, -slew), slew)
                s = v * dt
                x, y, th = arc_core(x, y, th, s, s * math.tan(ph) / wheelbase)
            c, sn = math.cos(th), math.sin(th)
            nearest = 1e9
            for d in range(disc_x.shape[0]):
                px, py = x + c * disc_x[d], y + sn * disc_x[d]
                free = cell_value(clearance, res, ox, oy, cm, sm, px, py, 0.0) - disc_r
                if cell_value(layer, res, ox, oy, cm, sm, px, py, True):
                    free = -1.0
                nearest = min(nearest, free)
            for q in range(corners.shape[0]):
                px = x + c * corners[q, 0] - sn * corners[q, 1]
                py = y + sn * corners[q, 0] + c * corners[q, 1]
                if cell_value(occ, res, ox, oy, cm, sm, px, py, True):
                    nearest = -1.0
            if nearest <= 0.0:
                collided = t < hard_steps
                total += c_collide * (1.0 + (controls.shape[1] - t) / controls.shape[1])
                break
            if nearest < margin:
                total += w_clear * (margin - nearest) ** 2
            seg = switch_segment_core(frames, circles, seg, x, y)
            _, dl = segment_frame_core(frames, seg, x, y)
            err = wrap_core(th - theta_ref[seg])
            total += w_path * dl * dl + w_head * err * err
            total += w_smooth * (u2 - prev_u2) ** 2
            prev_u2 = u2
            if (
                seg == last
                and math.hypot(x - circles[goal, 0], y - circles[goal, 1]) <= circles[goal, 2]
            ):
                total -= bonus * (1.0 + (controls.shape[1] - t) / controls.shape[1])
                break
        if nearest > 0.0:
            progress = arc_length_core(frames, seg, x, y) - start_progress
            total -= w_prog * progress
        cost[k] = total
        hit[k] = collided


class ReferenceCycle:
    """MPPI's cycle as shipped, in plain numpy around :func:`reference_rollout_costs`, with its
    own noise stream and nominal sequence; the chair's geometry and steering estimate are read
    from ``agent``."""

    def __init__(self, agent: Mppi):
        self.agent = agent
        self.rng = np.random.default_rng(agent.params.seed)
        self.nominal = np.zeros((agent.params.horizon, 2))
        self.nominal[:, 0] = agent.params.u1_nominal
        self.controls = None

    def plan(self, pose, speed, layer):
        a, p = self.agent, self.agent.params
        noise = np.empty((p.samples, p.horizon, 2))
        noise[..., 0] = self.rng.standard_normal((p.samples, p.horizon)) * p.sigma_u1
        noise[..., 1] = self.rng.standard_normal((p.samples, p.horizon)) * p.sigma_u2
        noise[0] = 0.0
        controls = self.nominal[None, :, :] + noise
        np.clip(controls[..., 0], p.u1_min, p.u1_max, out=controls[..., 0])
        np.clip(controls[..., 1], a._u2_lo, a._u2_hi, out=controls[..., 1])
        self.controls = controls
        self.cost, self.hit = np.empty(p.samples), np.empty(p.samples, dtype=np.bool_)
        reference_rollout_costs(
            pose, speed, a._phi, np.array(a._pending, dtype=np.float64), controls,
            p.step_periods, a._period, a._wheelbase, a._slew, a._tau, a._speed_p, a._steer_p,
            a._disc_x, a._disc_r, a._corners, a._occ, a._clearance, layer, *a._frame,
            a._frames, a._circles, a._theta_ref, a.segment, a._weights, a._hard_steps,
            self.cost, self.hit,
        )  # fmt: skip
        if self.hit.all():
            return None
        # the weighted mean in one order, the C library's exp (not numpy's SIMD exp or BLAS)
        best = float(self.cost.min())
        w = np.array([math.exp(-(c - best) / p.temperature) for c in self.cost])
        total = 0.0
        for x in w:
            total += x
        w /= total
        self.nominal = np.zeros_like(self.nominal)
        for k in range(p.samples):
            self.nominal += w[k] * controls[k]
        command = self.nominal[0].copy()
        self.nominal[:-1] = self.nominal[1:]
        return command


def same_cycles(scenario, seed, params, cycles, start=None, wall=None, drive=20):
    """Run ``cycles`` MPPI cycles of the optimised agent beside the reference on one scene and
    assert each is the same bit for bit; returns what the cycles exercised."""
    env = TraxEnv(scenario)
    obs, _ = env.reset(seed=seed)
    for _ in range(drive):
        obs, *_ = env.step(np.array([0.15, 0.0], np.float32))
    agent = Mppi(Prior.from_scenario(env.scenario), params)
    ref = ReferenceCycle(agent)
    seen = {"hit": 0, "collided": 0, "goal": 0, "bound": 0, "segments": set(), "stopped": 0}
    for _ in range(cycles):
        pose = np.asarray(obs["pose"], dtype=np.float64) if start is None else start
        agent.segment = agent.prior.path.switch_segment(agent.segment, pose[:2])
        laser = obs["laser"] if wall is None else np.minimum(obs["laser"], wall)
        points = laser_returns(agent.prior.profile, pose, laser, params.neighbour_tolerance)
        layer = agent._layer(points)
        speed = float(obs["velocity"][0])
        want = ref.plan(pose, speed, layer)
        got = agent.plan(pose, speed, layer)
        assert np.array_equal(agent._cost, ref.cost)
        assert np.array_equal(agent._hit, ref.hit)
        assert np.array_equal(agent._nominal, ref.nominal)
        if want is None:
            assert got is None
            seen["stopped"] += 1
        else:
            assert got is not None and got.tobytes() == want.tobytes()
        seen["hit"] += int(ref.hit.sum())
        seen["collided"] += int((ref.cost >= params.collision_cost).sum())
        seen["goal"] += int((ref.cost < -params.goal_bonus).sum())
        lo, hi = (params.u1_min, agent._u2_lo), (params.u1_max, agent._u2_hi)
        seen["bound"] += sum(
            int(np.isin(ref.controls[..., j], lo[j : j + 1] + hi[j : j + 1]).sum()) for j in (0, 1)
        )
        seen["segments"].add(agent.segment)
        action = agent._send(STOP.copy() if got is None else got)  # the steering estimate moves
        if start is None:
            obs, *_ = env.step(action)
    return seen


def test_the_cycle_is_the_shipped_cycle_bit_for_bit(shipped):
    # the benchmark's scene (planner_speed.py): samples collide late in the horizon, and many
    # inputs sit on the clip's bounds (without the clip they would not)
    seen = same_cycles("ChairsInCorridor", 3, MppiParams(samples=2000, horizon=56), 3)
    assert seen["collided"] > 0 and seen["bound"] > 0
    seen = same_cycles("ChairsInCorridor", 3, shipped, 12)
    assert seen["collided"] > 0
    # returns 0.9 m ahead: some samples hit within the hard horizon; at 0.6 m every one does
    seen = same_cycles("StraightCorridor", 0, shipped, 6, wall=0.9, drive=5)
    assert seen["hit"] > 0 and seen["stopped"] == 0
    seen = same_cycles("StraightCorridor", 0, shipped, 3, wall=0.6, drive=5)
    assert seen["stopped"] == 3
    # 1.2 m before the goal: rollouts end in its circle with the bonus (the progress alone
    # cannot earn the bonus's worth there)
    env = TraxEnv("ChairsInCorridor")
    env.reset(seed=3)
    gx, gy, _ = Prior.from_scenario(env.scenario).path.circles[-1]
    seen = same_cycles("ChairsInCorridor", 3, shipped, 3, start=np.array([gx - 1.2, gy, 0.0]))
    assert seen["goal"] > 0
    # the L's corner: rollouts switch segments, from the first segment and from the last
    seen = same_cycles("LTurn", 0, shipped, 3, start=np.array([8.0, 1.1, 0.4]), drive=0)
    assert seen["segments"] == {0}
    seen = same_cycles("LTurn", 0, shipped, 3, start=np.array([9.1, 2.2, 1.5]), drive=0)
    assert seen["segments"] == {1}


def test_numba_draws_numpys_normals():
    """mppi_controls draws in compiled code: numba's standard_normal must be numpy's stream,
    tails (the ziggurat's slow paths) included, and leave the generator where numpy would."""

    @njit
    def fill(rng, out):
        for i in range(out.shape[0]):
            out[i] = rng.standard_normal()

    tails = 0
    for seed in (0, 1, 7):
        ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
        got = np.empty(2_000_000)
        fill(ours, got)
        want = theirs.standard_normal(2_000_000)
        assert got.tobytes() == want.tobytes()
        assert ours.bit_generator.state == theirs.bit_generator.state
        tails += int((np.abs(want) > 3.6541528853610087).sum())
    assert tails > 0


@pytest.mark.parametrize("scenario", ["ChairsInCorridor", "LTurn", "DoorToCorridor"])
def test_a_corner_is_free_where_its_disc_reads_enough_clearance(scenario):
    """The rollout skips a corner's lookup where the clearance at its covering disc's centre
    reads at least ``_corner_clear``: over random poses on the map, such a corner never lies on
    an occupied cell or off the grid."""
    env = TraxEnv(scenario)
    env.reset(seed=0)
    agent = Mppi(Prior.from_scenario(env.scenario))
    grid = agent.prior.grid
    res, ox, oy, cm, sm = agent._frame
    rng = np.random.default_rng(0)
    n = 400_000
    rows, cols = agent._occ.shape

    def cells(px, py):
        dx, dy = px - ox, py - oy
        col = np.floor((cm * dx + sm * dy) / res).astype(int)
        row = np.floor((-sm * dx + cm * dy) / res).astype(int)
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        return np.where(inside, row, 0), np.where(inside, col, 0), inside

    lo = np.array([ox, oy]) - 0.5
    hi = np.array([ox, oy]) + np.array(grid.shape[::-1]) * res + 0.5
    x, y = rng.uniform(lo[0], hi[0], n), rng.uniform(lo[1], hi[1], n)
    th = rng.uniform(-np.pi, np.pi, n)
    c, s = np.cos(th), np.sin(th)
    skipped = 0
    for q, (bx, by) in enumerate(agent._corners):
        d = agent._disc_x[agent._corner_disc[q]]
        row, col, inside = cells(x + c * d, y + s * d)
        clear = np.where(inside, agent._clearance[row, col], 0.0)
        skip = clear >= agent._corner_clear[q]
        row, col, inside = cells(x + c * bx - s * by, y + s * bx + c * by)
        assert not np.any(skip & (~inside | agent._occ[row, col]))
        skipped += int(skip.sum())
    assert skipped > 0
