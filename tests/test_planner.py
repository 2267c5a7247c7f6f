"""The base-trajectory planner (§5): switching, feedback rule, criterion, stopping, prediction."""

import dataclasses
import math

import numpy as np
import pytest

from trax_gym.agents import Prior, Status
from trax_gym.chair import SimChair
from trax_gym.envs import TraxEnv, resolve_scenario
from trax_gym.maps import GlobalPath, GridMap
from trax_gym.maps.grid_map import UNKNOWN
from trax_gym.planner import THESIS_SIZED, BaseTrajectoryPlanner, PlannerParams, seven_points
from trax_gym.planner.planner import footprint_checkpoints, footprint_corners
from trax_gym.planner.rollout import evaluate_candidates, footprint_hits
from trax_gym.sim import Obstacle

BLIND = PlannerParams(delay_aware=False, hard_horizon=28, preferred_margin=0.0, j4=0.0)
"""The tuned planner without issue 17's prediction changes (the blind prediction, the 5.6 s hard
horizon, no preferred margin) and without the clearance term: the tests of the check, the layer
and the recovery pin their behaviour on it, where a scene's verdicts do not depend on the
prediction."""

# -- segment switching (§5.2) ------------------------------------------------------------------

PATH = GlobalPath.from_points([[0, 0], [4, 0], [4, 4], [0, 4]], radius=0.5)


def test_switch_when_inside_the_checkpoint_circle():
    assert PATH.switch_segment(0, (3.7, 0.2)) == 1  # 0.36 m from (4, 0)
    assert PATH.switch_segment(0, (3.3, 0.0)) == 0  # 0.7 m away, and closer to segment 0


def test_switch_when_closer_to_the_next_segment():
    # Fig. 5.1: an obstacle in front of the checkpoint pushed the chair out to (4.8, 1.0):
    # outside the circle, but nearer the segment (4,0)→(4,4) than (0,0)→(4,0).
    assert PATH.switch_segment(0, (4.8, 1.0)) == 1
    assert PATH.switch_segment(0, (3.0, 0.9)) == 0


def test_the_goal_counts_only_on_the_last_segment():
    loop = GlobalPath.from_points([[0, 0], [4, 0], [4, 4], [0.3, 0.2]], radius=0.5)
    assert not loop.reached_goal((0.2, 0.1), 0)  # passing the goal at the start of the loop
    assert loop.reached_goal((0.2, 0.1), 2)


def test_several_switches_at_once_and_never_past_the_last():
    assert PATH.switch_segment(0, (3.8, 3.9)) == 2  # inside the circle at (4, 4) as well
    assert PATH.switch_segment(2, (-5.0, 4.0)) == 2


# -- the feedback rule (5.2)–(5.6) -------------------------------------------------------------


def feedback_run(a, b, c, steps=600, start=(0.0, 0.6, 0.35)):
    from trax_gym.planner.rollout import feedback_sequence

    path = GlobalPath.from_points([[-10.0, 0.0], [500.0, 0.0]], radius=0.5)
    out = np.empty(steps)
    L, v, dt = 0.75, 0.3, 0.1
    feedback_sequence(
        np.array(start),
        0.0,
        v,
        dt,
        L,
        path.frames,
        np.asarray(path.theta_ref),
        0,
        path.circles,
        a,
        b,
        c,
        1,
        -0.55,
        0.6,
        steps,
        out,
    )
    pose, poses = np.array(start), []
    from trax_gym.models import tricycle_step

    for phi in out:
        pose = tricycle_step(pose, v, phi, L, dt)
        poses.append(pose)
    return np.array(poses)


def test_feedback_rule_converges_to_the_line_when_stable():
    a, b, c = PlannerParams().feedback
    assert a * b - c > 0
    poses = feedback_run(a, b, c)
    assert abs(poses[-1, 1]) < 0.01 and abs(poses[-1, 2]) < 0.01  # Δl → 0, θ → θ_ref
    assert abs(poses[:, 1]).max() < 1.0  # and it does not swing wide on the way


def test_feedback_rule_without_ab_greater_than_c_does_not_settle():
    poses = feedback_run(0.2, 0.5, 2.0)  # ab − c < 0
    assert abs(poses[-100:, 1]).max() > 0.1


# -- the criterion and collisions ----------------------------------------------------------------


def corridor_prior(profile, obstacles=()):
    occ = np.ones((60, 300), dtype=bool)
    occ[1:-1, 1:-1] = False  # 15 m x 3 m, walls one cell thick at 0.05 m
    grid = GridMap.from_occupancy(occ, 0.05)
    path = GlobalPath.from_points([[1.0, 1.5], [14.0, 1.5]], radius=0.5)
    return grid, path


def test_a_colliding_candidate_is_never_chosen(trax):
    grid, path = corridor_prior(trax)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), BLIND)
    pose = np.array([2.0, 1.5, 0.0])
    # a box on the path 1.35 m ahead of the chair's front, seen by the laser
    box = Obstacle(kind="box", x=4.4, y=1.5, length=0.4, width=0.6)
    chair = SimChair(grid, trax, start_pose=tuple(pose), obstacles=(box,))
    ranges = chair.reset(seed=0).laser_ranges
    plan = planner.replan(pose, ranges, 0.0)
    assert plan is not None and plan.clear < plan.candidates
    occ = planner.layer
    tan = np.tan(plan.phi)[None, :]
    score, collided, _, _ = planner.evaluate(pose, plan.speed, np.ascontiguousarray(tan), occ)
    assert not collided[0] and np.isfinite(score[0])
    # driving straight on (the best score if nothing were there) collides
    straight = np.zeros((1, planner.params.horizon))
    _, hit, _, _ = planner.evaluate(pose, plan.speed, straight, occ)
    assert hit[0]
    # ...and every candidate that collides scores −∞
    s_all, c_all, _, _ = planner.evaluate(pose, plan.speed, planner._tree_tan, occ)
    assert np.all(np.isneginf(s_all[c_all])) and np.all(np.isfinite(s_all[~c_all]))


def test_a_fully_blocked_corridor_ends_in_stopped_not_a_collision():
    scenario = resolve_scenario("StraightCorridor")
    wall = Obstacle(kind="box", x=4.0, y=0.9, length=0.3, width=1.6)
    scenario = dataclasses.replace(scenario, obstacles=(wall,))
    env = TraxEnv(scenario)
    obs, info = env.reset(seed=0)
    agent = BaseTrajectoryPlanner(Prior.from_scenario(scenario))
    for _ in range(600):
        action, _ = agent.predict(obs)
        obs, _, _, _, info = env.step(action)
        assert not info["collision"]
        if agent.status is Status.STOPPED:
            break
    assert agent.status is Status.STOPPED
    for _ in range(20):  # it stays stopped, calling for help, and touches nothing
        action, _ = agent.predict(obs)
        assert np.array_equal(action, [0.0, 0.0])
        obs, _, _, _, info = env.step(action)
        assert not info["collision"]
    assert info["true_pose"][0] + env.scenario.profile.geometry.front < 4.0 - 0.15


# mid-corridor (the tuned criterion's dl_floor ties 293 there), 1.5 m and 0.5 m before the goal
TIES = [(PlannerParams(), 6.0), (PlannerParams(), 12.5), (PlannerParams(), 13.5)]
TIES += [(THESIS_SIZED, 12.5), (THESIS_SIZED, 13.5)]


@pytest.mark.parametrize(
    ("params", "x"), TIES, ids=["tuned-6", "tuned-12.5", "tuned-13.5", "thesis-12.5", "thesis-13.5"]
)
def test_tied_candidates_break_to_the_feedback_rule_not_to_a_side(trax, params, x):
    grid, path = corridor_prior(trax)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
    pose = np.array([x, 1.5, 0.0])  # on the line, along it, nothing in the way
    ranges = np.full(trax.laser.beams, trax.laser.max_range)
    plan = planner.replan(pose, ranges, 0.0)
    tan = planner.predicted_tangents(planner._tree_phi, 0.0) if params.delay_aware else None
    score = planner.evaluate(
        pose, plan.speed, planner._tree_tan if tan is None else tan, planner.layer
    )[0]
    tied = np.flatnonzero(score == score.max())
    assert plan.score == score.max() and len(tied) > 1
    # the tree's first tied candidate turns (the old argmax: right lock first) ...
    assert np.abs(planner._tree_phi[tied[0]]).max() > 0.15
    # ... the chosen one, like the feedback rule on the line, drives straight on
    assert np.abs(plan.phi).max() < 0.02


def test_seven_points_are_the_thesis_points(trax):
    pts = seven_points(trax)
    g = trax.geometry
    expected = {
        (-g.rear_overhang, -g.width / 2),
        (g.front, -g.width / 2),
        (g.front, g.width / 2),
        (-g.rear_overhang, g.width / 2),
        (g.front, 0.0),
        (0.5 * (g.front - g.rear_overhang), -g.width / 2),
        (0.5 * (g.front - g.rear_overhang), g.width / 2),
    }
    assert {tuple(np.round(p, 9)) for p in pts} == {tuple(np.round(e, 9)) for e in expected}
    bigger = seven_points(trax, scale=1.2)
    assert np.ptp(bigger[:, 1]) == pytest.approx(1.2 * g.width)


def _outline_touches(grid, body, pose, step=5e-4):
    """The reference: the closed outline through ``body`` sampled every ``step`` [m]."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    bx, by = body[:, 0], body[:, 1]
    world = np.column_stack((x + c * bx - s * by, y + s * bx + c * by))
    ends = np.roll(world, -1, axis=0)
    pts = []
    for a, b in zip(world, ends, strict=True):
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / step) + 1)
        pts.append(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    return bool(grid.is_occupied(np.concatenate(pts)).any())


def test_the_outline_check_sees_a_cell_corner_between_two_points(trax):
    # A single wall cell whose corner pokes 1.5 cm into the chair's left side halfway between
    # two of the outline's points (0.05 m apart): the points miss it, the simulator's contact
    # does not (its walls are these cells), and neither does the outline's edge test.
    body = footprint_checkpoints(trax, spacing=0.05)
    half = float(body[:, 1].max())
    xs = np.sort(body[np.isclose(body[:, 1], half), 0])
    mid = 0.5 * (xs[3] + xs[4])
    cells = np.zeros((100, 100), dtype=np.int8)
    cells[50, 50] = 100  # the cell spans [2.50, 2.55] x [2.50, 2.55] at 0.05 m
    grid = GridMap(cells, 0.05)
    # The chair turned 45 deg, its side's point (mid, half - 0.015) on the cell's corner
    # (2.55, 2.50), whose bisector points to the chair's left: the corner 1.5 cm inside the
    # side, the side crossing the cell over 3 cm centred between two points.
    th = math.pi / 4
    bx, by = mid, half - 0.015
    x = 2.55 - (math.cos(th) * bx - math.sin(th) * by)
    y = 2.50 - (math.sin(th) * bx + math.cos(th) * by)
    pose = (x, y, th)
    assert _outline_touches(grid, body, pose)
    none = np.zeros((0, 2))
    assert not footprint_hits(grid.occupied, *grid.frame, body, none, *pose)
    assert footprint_hits(grid.occupied, *grid.frame, body, footprint_corners(trax), *pose)


@pytest.mark.parametrize("yaw", [0.0, 0.37])
def test_the_outline_check_is_exact_on_the_grid(trax, yaw):
    # Random specks, random poses: the edge test agrees with the outline sampled every 0.5 mm,
    # on a map drawn at an angle too (the compiled kernels' one grid transform).
    rng = np.random.default_rng(7)
    cells = np.where(rng.random((60, 60)) < 0.02, 100, 0).astype(np.int8)
    grid = GridMap(cells, 0.05, (0.3, -0.2, yaw))
    body = footprint_checkpoints(trax, spacing=0.05)
    corners = footprint_corners(trax)
    ox, oy = grid.origin[0], grid.origin[1]
    c, s = math.cos(yaw), math.sin(yaw)
    agree = missed = hits = 0
    for _ in range(400):
        u, v = rng.uniform(0.9, 2.1, size=2)
        pose = (ox + c * u - s * v, oy + s * u + c * v, rng.uniform(-math.pi, math.pi))
        ref = _outline_touches(grid, body, pose)
        got = footprint_hits(grid.occupied, *grid.frame, body, corners, *pose)
        hits += ref
        missed += ref and not got
        agree += ref == got
    assert missed == 0  # never less than the truth
    assert hits > 100 and agree >= 398  # and more only by a sliver under 0.5 mm


def test_the_footprint_margin_keeps_off_the_map_but_not_off_the_laser_layer(trax):
    # The chair drives straight along the corridor with its left side 5 mm from the upper wall
    # (its inner face at y = 2.95): clear for the plain check; with a 1 cm footprint_margin the
    # map's wall is too close. A box the laser sees 5 mm from the side is an obstacle where the
    # laser puts it, odometry or not: the margin does not apply to it.
    grid, path = corridor_prior(trax)
    half = 0.5 * trax.geometry.width
    pose = np.array([2.0, 2.95 - half - 0.005, 0.0])
    straight = np.zeros((1, 10))
    results = {}
    for margin in (0.0, 0.01):
        params = dataclasses.replace(BLIND, footprint_margin=margin, hard_horizon=10)
        planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
        wall = planner.evaluate(pose, 0.3, straight, planner._map_occ)[1][0]
        # the same gap to an unmapped box, in the laser layer only: the chair 0.6 m lower
        low = pose - np.array([0.0, 0.6, 0.0])
        layer = planner._map_occ.copy()
        layer[round((low[1] + half + 0.005) / 0.05) :, 40:60] = True  # from y = 2.35, x 2-3 m
        box = planner.evaluate(low, 0.3, straight, layer)[1][0]
        results[margin] = (bool(wall), bool(box))
    assert results[0.0] == (False, False)
    assert results[0.01] == (True, False)


def test_prediction_matches_the_simulator_in_the_ideal_profile(ideal):
    _, path = corridor_prior(ideal)
    occ = np.zeros((200, 400), dtype=bool)
    open_grid = GridMap.from_occupancy(occ, 0.05)
    planner = BaseTrajectoryPlanner(Prior(open_grid, path, ideal), THESIS_SIZED)
    u2 = np.repeat([0.05, -0.08, 0.0, 0.09], 14)  # four pieces over 56 control periods
    u1 = planner.params.u1
    v = float(ideal.speed.steady_speed(u1))
    phi = ideal.steering.angle(u2, u1)
    start = np.array([3.0, 5.0, 0.2])
    # the model at the physics rate (the simulator's chassis follows one physics step late)
    substeps = ideal.rates.physics_substeps
    tan = np.ascontiguousarray(np.tan(np.repeat(phi, substeps))[None, :])
    poses = np.empty((1, tan.shape[1], 3))
    n = tan.shape[1]
    evaluate_candidates(
        start,
        v,
        1.0 / ideal.rates.physics_hz,
        ideal.geometry.wheelbase,
        tan,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        occ,
        occ,
        0.05,
        0.0,
        0.0,
        1.0,
        0.0,
        path.frames,
        path.circles,
        np.asarray(path.theta_ref),
        0,
        1.0,
        1.0,
        1.0,
        0.1,
        0.5,
        0.1,
        n,
        0.0,
        np.zeros((1, 1)),
        np.zeros((1, 1)),
        0.0,
        0.2,
        np.zeros((0, 2)),
        0.0,
        1,
        np.empty(1),
        np.empty(1, np.bool_),
        np.empty((1, 3)),
        np.empty(1, np.bool_),
        poses,
    )
    chair = SimChair(open_grid, ideal, start_pose=tuple(start))
    chair.reset(seed=0)
    for k, u in enumerate(u2):
        chair.step(u1, float(u))
        lagged = poses[0, (k + 1) * substeps - 2]  # one physics step behind
        np.testing.assert_allclose(chair.truth().pose, lagged, atol=1e-9)
    assert n == 56 * substeps


def test_params_are_validated():
    from trax_gym.config import ConfigError

    with pytest.raises(ConfigError, match=r"pieces.*must divide horizon"):
        PlannerParams(horizon=56, pieces=5)
    with pytest.raises(ConfigError, match="feedback"):
        PlannerParams(feedback=(1.0, -1.0, 0.5))
    for field, value in (
        ("point_spacing", -1.0),
        ("check_substeps", 0),
        ("wait_time", math.nan),
        ("resume_margin", -0.1),
        ("clearance_cap", 0.0),
        ("j4", math.inf),
        ("preferred_margin", -0.01),
        ("margin_tolerance", math.nan),
        ("footprint_margin", -0.01),
    ):
        with pytest.raises(ConfigError, match=field):
            PlannerParams(**{field: value})
    with pytest.raises(ConfigError, match=r"footprint_margin.*outline check"):
        PlannerParams(footprint_margin=0.01, point_spacing=0.0)
    assert PlannerParams().n_base_trajectories == 9**4
    assert math.isfinite(THESIS_SIZED.j1)


def test_shipped_parameters_are_the_documented_defaults(tmp_path):
    from trax_gym.resources import data_dir

    shipped = PlannerParams.from_yaml(data_dir("baselines") / "base_trajectory.yaml")
    assert shipped == PlannerParams()  # regenerate with PlannerParams().to_yaml(...) on change
    text = (data_dir("baselines") / "base_trajectory.yaml").read_text()
    assert "# Checked points along each long side" in text  # each value carries its reason
    PlannerParams(horizon=28, pieces=2).to_yaml(tmp_path / "p.yaml")
    assert PlannerParams.from_yaml(tmp_path / "p.yaml") == PlannerParams(horizon=28, pieces=2)


def test_replanning_by_distance(ideal):
    grid, path = corridor_prior(ideal)
    params = PlannerParams(replan_steps=100, replan_distance=0.3)  # 100 of 112 periods
    planner = BaseTrajectoryPlanner(Prior(grid, path, ideal), params)
    env_chair = SimChair(grid, ideal, start_pose=(2.0, 1.5, 0.0))
    frame = env_chair.reset(seed=0)
    plans = 0
    for _ in range(60):  # 6 s at 0.30 m/s = 1.8 m
        obs = {
            "pose": frame.odom_pose.astype(np.float32),
            "velocity": np.array([frame.odom_velocity[0], frame.curvature], np.float32),
            "laser": frame.laser_ranges.astype(np.float32),
        }
        before = planner.plan
        action = planner.act(obs)
        plans += planner.plan is not before
        frame = env_chair.step(float(action[0]), float(action[1]))
    assert 6 <= plans <= 8  # the first plan, then one per 0.3 m


# -- the controller's lags in the prediction (delay_aware) -----------------------------------------

LAGGED = {
    "steering": {
        "delay": 0.3,
        "slew_rate": 0.8,
        "sides": {
            "left": {"delay": 0.2, "slew_rate": 1.0},
            "right": {"delay": 0.4, "slew_rate": 0.6},
        },
    },
    "acceleration": {"time_constant": [0.0, 0.9]},
}
"""The ideal chair (no noise, no spread, no slow-down) with a steering delay and slew rate per
side and a braking lag: the prediction's only differences from the simulator are what it models."""


def _predicted_poses(planner, start, u2, phi_now):
    """The planner's rollout of one u2 sequence [horizon] from ``start`` [horizon, 3]."""
    phi = planner._steering.angle(u2, planner.params.u1)
    tan = planner.predicted_tangents(phi[None, :], phi_now)
    poses = np.empty((1, len(u2), 3))
    planner.evaluate(start, planner._intended_speed, tan, planner._map_occ, poses)
    return poses[0]


def test_the_delay_aware_prediction_follows_the_simulator_with_lags_per_side(ideal):
    chair_profile = ideal.with_overrides(LAGGED)
    occ = np.zeros((200, 400), dtype=bool)
    grid = GridMap.from_occupancy(occ, 0.05)
    _, path = corridor_prior(ideal)
    params = dataclasses.replace(THESIS_SIZED, predict_periods=1, horizon=60, pieces=4)
    prior = Prior(grid, path, chair_profile)
    aware = BaseTrajectoryPlanner(prior, dataclasses.replace(params, delay_aware=True))
    blind = BaseTrajectoryPlanner(prior, params)
    u2 = np.repeat([0.09, -0.11, 0.0, 0.05], 15)  # left lock, right lock, straight, half left
    start = np.array([3.0, 5.0, 0.2])
    got = {p: _predicted_poses(p, start, u2, 0.0) for p in (aware, blind)}
    chair = SimChair(grid, chair_profile, start_pose=tuple(start))
    chair.reset(seed=0)
    err = {p: [] for p in got}
    wheels = []
    phi = aware._steering.angle(u2, aware.params.u1)
    for k, u in enumerate(u2):
        chair.step(aware.params.u1, float(u))
        aware._command(float(phi[k]))  # the planner's own model of the wheels, period by period
        wheels.append(aware.wheels - chair.controller.steering_angle_now)
        for p in got:
            err[p].append(float(np.hypot(*(chair.truth().pose[:2] - got[p][k, :2]))))
    # The model's angle is the controller's at each period's end, except after the wheels change
    # side (and slew rate) within a period, until they reach their target: the model changes it
    # at the period's end, 0.04 rad off for the 23 periods of the slew from left to right lock.
    wheels = np.abs(wheels)
    assert wheels.max() < 0.05 and np.count_nonzero(wheels > 1e-9) <= 25
    # The simulator's chassis follows one physics step (0.02 s, 6 mm) late, and its wheels
    # change side (and slew rate) within a control period where the prediction changes them at
    # its end: 4 cm after 6 s (1.8 m) through two changes of lock. Blind to the lags: 33 cm.
    assert max(err[aware]) < 0.05
    assert max(err[blind]) > 0.3 > 6 * max(err[aware])


def test_the_delay_aware_prediction_starts_from_the_wheels_and_the_commands_sent(trax):
    grid = GridMap.from_occupancy(np.zeros((200, 400), dtype=bool), 0.05)  # 20 m x 10 m, open
    _, path = corridor_prior(trax)
    start = np.array([10.0, 5.0, 0.0])
    aware = BaseTrajectoryPlanner(
        Prior(grid, path, trax), dataclasses.replace(BLIND, delay_aware=True)
    )
    n = aware.params.horizon
    lock_left = np.full(n, trax.steering.u2_left_sat)
    # the wheels at full right lock: a turn to the left first goes on turning right
    right = trax.steering.phi_right_max
    poses = _predicted_poses(aware, start, lock_left, right)
    assert poses[0, 2] < 0.0 and poses[-1, 2] > 1.0
    # the thesis's prediction turns left at once
    blind = BaseTrajectoryPlanner(Prior(grid, path, trax), BLIND)
    assert _predicted_poses(blind, start, lock_left, right)[0, 2] > 0.0
    # straight wheels, but a full right lock sent a period ago: still in the 0.2 s delay
    aware._sent[:] = right
    poses = _predicted_poses(aware, start, np.zeros(n), 0.0)
    assert poses[0, 2] < 0.0
    # the hard horizon covers the replanning interval and a stop at the slowest braking lag
    tau_b = trax.acceleration.time_constant[1]
    stop = (aware.params.replan_steps * 0.1 + 3 * tau_b) / aware._dt
    assert aware.hard_steps >= math.ceil(stop - 1e-9)
    assert blind.hard_steps == blind.params.hard_horizon


def test_lagged_tangents_share_prefixes_exactly():
    from trax_gym.planner.rollout import lagged_tangents

    levels = np.array([-0.5, 0.0, 0.3, 0.6])
    combos = np.array(list(__import__("itertools").product(range(4), repeat=3)))
    cmds = np.ascontiguousarray(levels[np.repeat(combos, 5, axis=1)])
    sent = np.array([0.1, -0.2, 0.3])
    together = np.empty_like(cmds)
    lagged_tangents(cmds, sent, 0.05, 2, 3, 1, 0.05, 0.1, together)
    alone = np.empty_like(cmds)
    for c in range(len(cmds)):
        lagged_tangents(cmds[c : c + 1].copy(), sent, 0.05, 2, 3, 1, 0.05, 0.1, alone[c : c + 1])
    np.testing.assert_array_equal(together, alone)


# -- the clearance term, unknown cells, the recovery wait (beyond the thesis) ------------------


def test_brush_clearance_is_the_distance_to_the_disc_and_restores_exactly():
    from trax_gym.planner.rollout import brush_clearance

    cap, radius, res = 0.2, 0.08, 0.05
    base = np.full((40, 60), cap, dtype=np.float32)
    base[:, :3] = 0.0  # a wall on the left
    field = base.copy()
    xs, ys = np.array([1.52, 2.2]), np.array([1.03, 1.4])
    brush_clearance(field, base, res, 0.0, 0.0, 1.0, 0.0, xs, ys, radius, cap, False)
    centres = (np.mgrid[0:40, 0:60] + 0.5) * res  # rows (y), cols (x)
    dist = np.min([np.hypot(centres[1] - x, centres[0] - y) for x, y in zip(xs, ys)], axis=0)
    want = np.minimum(base, np.maximum(dist - radius, 0.0))
    np.testing.assert_allclose(field, want, atol=1e-6)
    assert field[20, 30] == pytest.approx(max(math.hypot(1.525 - 1.52, 1.025 - 1.03) - radius, 0))
    brush_clearance(field, base, res, 0.0, 0.0, 1.0, 0.0, xs, ys, radius, cap, True)
    assert np.array_equal(field, base)


def test_the_clearance_term_prefers_the_candidate_farther_from_the_wall(trax):
    grid, path = corridor_prior(trax)  # walls at y = 0.05 and 2.95, path on y = 1.5
    params = dataclasses.replace(PlannerParams(), j4=1.0, clearance_cap=0.4, j4_walls=True)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
    thesis = BaseTrajectoryPlanner(Prior(grid, path, trax), dataclasses.replace(params, j4=0.0))
    straight = np.zeros((2, params.horizon))
    half_width = 0.5 * trax.geometry.width
    # the same straight line, 0.8 m and 0.3 m from the right wall's edge (y = 0.05)
    near, far = np.array([2.0, 0.05 + half_width + 0.3, 0.0]), np.array([2.0, 1.5, 0.0])
    occ = planner._map_occ
    got = [planner.evaluate(pose, 0.3, straight[:1], occ)[0][0] for pose in (near, far)]
    plain = [thesis.evaluate(pose, 0.3, straight[:1], occ)[0][0] for pose in (near, far)]
    # J4 adds min(d, cap)/cap: ≈ 0.3/0.4 near the wall (cells quantise d by a cell), 1 centred
    assert got[1] - plain[1] == pytest.approx(1.0)
    assert got[0] - plain[0] == pytest.approx(0.3 / 0.4, abs=0.05 / 0.4 + 1e-9)
    # and a laser return beside the line lowers it: the layer is in the field too
    pose = far
    ranges = np.full(trax.laser.beams, trax.laser.max_range)
    beam = int(np.argmin(np.abs(trax.laser.angles - (-math.pi / 3))))  # 60° to the right
    ranges[beam - 2 : beam + 3] = 0.6  # a post 0.5 m right of the laser, 0.2 m off the side
    layer = planner.obstacle_layer(pose, ranges)
    with_post = planner.evaluate(pose, 0.3, straight[:1], layer)[0][0]
    assert with_post < got[1] - 0.5


def test_without_the_walls_the_clearance_term_counts_only_what_the_map_does_not_know(trax):
    """``j4_walls`` off: passing a mapped wall closely costs nothing (a door must be passed so),
    passing a laser return the map does not explain costs as much as with the walls."""
    grid, path = corridor_prior(trax)
    params = dataclasses.replace(PlannerParams(), j4=1.0, clearance_cap=0.4, j4_walls=False)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
    walls = BaseTrajectoryPlanner(
        Prior(grid, path, trax), dataclasses.replace(params, j4_walls=True)
    )
    thesis = BaseTrajectoryPlanner(Prior(grid, path, trax), dataclasses.replace(params, j4=0.0))
    straight = np.zeros((1, params.horizon))
    near = np.array([2.0, 0.05 + 0.5 * trax.geometry.width + 0.1, 0.0])  # 0.1 m from the wall
    occ = planner._map_occ
    base = thesis.evaluate(near, 0.3, straight, occ)[0][0]
    assert planner.evaluate(near, 0.3, straight, occ)[0][0] - base == pytest.approx(1.0)
    assert walls.evaluate(near, 0.3, straight, occ)[0][0] - base < 0.5
    pose = np.array([2.0, 1.5, 0.0])
    ranges = np.full(trax.laser.beams, trax.laser.max_range)
    beam = int(np.argmin(np.abs(trax.laser.angles - (-math.pi / 3))))
    ranges[beam - 2 : beam + 3] = 0.6  # the post of the test before, far from both walls
    scores = []
    for agent in (planner, walls):
        layer = agent.obstacle_layer(pose, ranges)
        scores.append(agent.evaluate(pose, 0.3, straight, layer)[0][0])
    centred = thesis.evaluate(pose, 0.3, straight, occ)[0][0] + 1.0
    assert scores[0] == pytest.approx(scores[1]) and scores[0] < centred - 0.5


def test_unknown_cells_are_walls_to_the_planner(trax):
    grid, path = corridor_prior(trax)
    cells = grid.cells.copy()
    cells[:, 90:94] = UNKNOWN  # a band of unknown cells across the corridor at x = 4.5–4.7 m
    unknown = GridMap(cells, grid.resolution, grid.origin)
    planner = BaseTrajectoryPlanner(Prior(unknown, path, trax), BLIND)
    ranges = np.full(trax.laser.beams, trax.laser.max_range)  # nothing the laser could see
    pose = np.array([3.0, 1.5, 0.0])
    assert planner.replan(pose, ranges, 0.0) is None  # 0.5 m before it
    assert (
        BaseTrajectoryPlanner(Prior(grid, path, trax), BLIND).replan(pose, ranges, 0.0) is not None
    )
    assert planner.replan(np.array([5.5, 1.5, 0.0]), ranges, 0.0) is not None  # beyond it


def _blocked_then_clear(params, trax, clear_after):
    """The planner on a corridor whose laser sees a wall 0.6 m ahead for ``clear_after``
    control periods, then nothing: (status, control periods to the first u1 > 0 after the
    block, u1 of every period)."""
    grid, path = corridor_prior(trax)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
    pose = np.array([2.0, 1.5, 0.0])
    blocked = np.full(trax.laser.beams, trax.laser.max_range)
    ahead = np.abs(trax.laser.angles) < 0.6
    blocked[ahead] = 0.6 / np.cos(trax.laser.angles[ahead])
    free = np.full(trax.laser.beams, trax.laser.max_range)
    u1 = []
    for k in range(150):
        ranges = blocked if k < clear_after else free
        obs = {"pose": pose, "velocity": np.zeros(2), "laser": ranges}
        u1.append(float(planner.act(obs)[0]))
    return planner.status, u1


def test_the_recovery_waits_for_a_moved_obstacle_before_calling_for_help(trax):
    params = dataclasses.replace(BLIND, wait_time=8.0)
    status, u1 = _blocked_then_clear(params, trax, clear_after=20)
    assert u1[0] == 0.0 and all(u == 0.0 for u in u1[:20])  # stopped while blocked
    assert status is Status.DRIVING and u1[-1] > 0.0  # and off again once it is gone
    # it starts once the remembered returns (scan_memory replans) have left the layer
    first = next(k for k, u in enumerate(u1) if u > 0.0)
    replan = params.replan_steps
    assert 20 <= first <= 20 + (params.scan_memory + 1) * replan
    # never blocked for longer than the wait: it calls for help
    status, u1 = _blocked_then_clear(params, trax, clear_after=150)
    assert status is Status.STOPPED and not any(u1)  # (150 periods > the 80 of the wait)
    # the thesis's planner calls for help at once
    status, u1 = _blocked_then_clear(BLIND, trax, clear_after=20)
    assert status is Status.STOPPED and not any(u1)


def test_the_resume_footprint_is_grown_by_the_margin_on_every_side(trax):
    from trax_gym.planner.planner import footprint_checkpoints

    spacing = PlannerParams().point_spacing
    plain = footprint_checkpoints(trax, side_points=8, spacing=spacing)
    grown = footprint_checkpoints(trax, side_points=8, margin=0.05, spacing=spacing)
    g = trax.geometry
    assert grown[:, 0].min() == pytest.approx(-g.rear_overhang - 0.05)
    assert grown[:, 0].max() == pytest.approx(g.front + 0.05)
    assert np.abs(grown[:, 1]).max() == pytest.approx(0.5 * g.width + 0.05)
    assert len(grown) >= len(plain)
    planner = BaseTrajectoryPlanner(
        Prior(*corridor_prior(trax), trax), dataclasses.replace(PlannerParams(), wait_time=1.0)
    )
    assert np.array_equal(planner._body_resume, grown)


@pytest.mark.parametrize(("j4", "j4_walls"), [(0.0, True), (1.0, True), (1.0, False)])
def test_skipping_the_points_where_the_covering_discs_are_clear_changes_nothing(trax, j4, j4_walls):
    from trax_gym.planner.planner import covering_discs

    rng = np.random.default_rng(4)
    occ = np.ones((80, 300), dtype=bool)
    occ[1:-1, 1:-1] = False  # 15 m x 4 m
    specks = rng.integers((1, 1), (79, 299), size=(15, 2))
    occ[specks[:, 0], specks[:, 1]] = True  # one-cell specks, as in a SLAM map
    grid = GridMap.from_occupancy(occ, 0.05)
    path = GlobalPath.from_points([[1.0, 2.0], [14.0, 2.0]], radius=0.5)
    params = dataclasses.replace(BLIND, point_spacing=0.05, j4=j4, j4_walls=j4_walls)
    planner = BaseTrajectoryPlanner(Prior(grid, path, trax), params)
    centres, radius = covering_discs(planner._body)
    # the discs cover every checked point
    gaps = np.hypot(*(planner._body[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    assert np.all(gaps.min(axis=1) <= radius + 1e-12)
    ranges = np.full(trax.laser.beams, trax.laser.max_range)
    ranges[60:75] = 1.5  # a chair-sized return ahead and to the right
    mixed = 0
    for pose in ([2.0, 2.0, 0.0], [4.0, 1.2, 0.4], [6.0, 2.6, -0.3], [9.0, 2.0, 0.2]):
        pose = np.array(pose)
        planner.reset()  # no returns remembered from the other poses
        layer = planner.obstacle_layer(pose, ranges)
        skipped = [a.copy() for a in planner.evaluate(pose, 0.3, planner._tree_tan, layer)]
        discs = planner._discs
        planner._discs = np.zeros((0, 2))
        every = [a.copy() for a in planner.evaluate(pose, 0.3, planner._tree_tan, layer)]
        planner._discs = discs
        for a, b in zip(skipped, every):
            np.testing.assert_array_equal(a, b)
        mixed += 0 < skipped[1].sum() < len(skipped[1])  # some collide, some do not
    assert mixed >= 2


@pytest.mark.parametrize(
    ("j4", "delay_aware", "substeps"), [(0.0, False, 3), (0.5, True, 2), (0.0, True, 1)]
)
def test_shared_prefixes_give_each_candidate_its_own_rollout(j4, delay_aware, substeps):
    """The rollout resumes each candidate where it parts from the one before (the tree's
    lexicographic order): its scores, collisions, end poses, switches and poses must be those
    of rolling it out alone, on a scene where many candidates collide and some reach a switch."""
    from trax_gym.envs import TraxEnv

    env = TraxEnv("ChairsInCorridor")
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.15, 0.0], np.float32))
    params = dataclasses.replace(
        BLIND,
        levels=(-0.55, -0.3, 0.0, 0.3, 0.6), j4=j4, delay_aware=delay_aware,
        check_substeps=substeps,
    )  # fmt: skip
    planner = BaseTrajectoryPlanner(Prior.from_scenario(env.scenario), params)
    pose, laser = obs["pose"].astype(float), obs["laser"].astype(float)
    planner.replan(pose, laser, 0.0)  # the layer, the field, the commands sent
    occ, speed = planner.layer, planner.prediction_speed()
    tan = planner.predicted_tangents(planner._tree_phi, planner.wheels)
    n, horizon = tan.shape
    poses = np.full((n, horizon, 3), np.nan)  # a rollout that ends early leaves the rest
    together = [a.copy() for a in planner.evaluate(pose, speed, tan, occ, poses)]
    collided = together[1]
    assert 0 < collided.sum() < n  # the scene tells clear candidates from colliding ones
    for c in range(n):
        alone_poses = np.full((1, horizon, 3), np.nan)
        alone = planner.evaluate(
            pose, speed, np.ascontiguousarray(tan[c : c + 1]), occ, alone_poses
        )
        for a, b in zip(together, alone):
            assert np.array_equal(a[c : c + 1], b), c
        assert np.array_equal(poses[c], alone_poses[0], equal_nan=True), c


def test_a_preferred_margin_is_kept_where_it_costs_little_and_spent_where_it_must():
    """With ``preferred_margin`` the plan is one that clears the grown footprint wherever such a
    plan scores within the tolerance; where no candidate clears the grown footprint (a margin
    wider than the corridor allows), the plan is the plain check's, as without the margin."""
    env = TraxEnv("ChairsInCorridor")
    obs, _ = env.reset(seed=3)
    for _ in range(80):  # beside the first chair, where the plain best passes it closely
        obs, *_ = env.step(np.array([0.15, 0.0], np.float32))
    prior = Prior.from_scenario(env.scenario)
    pose, laser = obs["pose"].astype(float), obs["laser"].astype(float)
    plain = BaseTrajectoryPlanner(prior, BLIND)
    plain_plan = plain.replan(pose, laser, 0.0)
    kept = BaseTrajectoryPlanner(
        prior, dataclasses.replace(BLIND, preferred_margin=0.05, margin_tolerance=1.0)
    )
    plan = kept.replan(pose, laser, 0.0)
    assert plain_plan is not None and plan is not None

    def fatal_with_margin(u2):
        tan = np.tan(kept._steering.angle(u2[None, :], kept.params.u1))
        speed = kept.prediction_speed()
        return bool(kept.evaluate(pose, speed, tan, kept.layer, body="margin")[1][0])

    assert fatal_with_margin(plain_plan.u2)  # the scene: the plain best comes within 5 cm
    assert not fatal_with_margin(plan.u2)
    assert plain_plan.score - 1.0 <= plan.score < plain_plan.score
    wide = BaseTrajectoryPlanner(prior, dataclasses.replace(BLIND, preferred_margin=0.6))
    fallback = wide.replan(pose, laser, 0.0)
    assert fallback is not None and np.array_equal(fallback.u2, plain_plan.u2)


def test_an_overridden_command_keeps_the_wheels_model_on_the_controller(ideal):
    """A learner (or a shield) sends other commands than the planner's: told of them, the
    planner's model of the wheels follows the controller; not told, it drifts off."""
    chair_profile = ideal.with_overrides(LAGGED)
    grid = GridMap.from_occupancy(np.zeros((200, 400), dtype=bool), 0.05)
    _, path = corridor_prior(ideal)
    prior = Prior(grid, path, chair_profile)
    told, untold = (BaseTrajectoryPlanner(prior, PlannerParams()) for _ in range(2))
    chair = SimChair(grid, chair_profile, start_pose=(3.0, 5.0, 0.2))
    chair.reset(seed=0)
    planned = told._steering.angle(np.repeat([0.09, -0.11, 0.0], 15), told.params.u1)
    sent = np.repeat([-0.11, 0.05, 0.09], 15)  # what really went to the chair
    gap = {told: [], untold: []}
    for k, u in enumerate(sent):
        for p in gap:
            p._command(float(planned[k]))  # what act() sends through the model
        told.overridden((told.params.u1, float(u)))
        chair.step(told.params.u1, float(u))
        for p in gap:
            gap[p].append(abs(p.wheels - chair.controller.steering_angle_now))
    # as in the test above: the model is the controller's but for the periods of a change of side
    assert max(gap[told]) < 0.05 and np.count_nonzero(np.array(gap[told]) > 1e-9) <= 25
    assert max(gap[untold]) > 0.5
    # telling it what it sent itself changes nothing
    again = BaseTrajectoryPlanner(prior, PlannerParams())
    for phi in planned[:10]:
        again._command(float(phi))
    before = (again.wheels, again._sent.copy())
    again.overridden(
        (again.params.u1, float(again._steering.u2_for_angle(planned[9], again.params.u1)))
    )
    assert again.wheels == pytest.approx(before[0], abs=1e-12)
    np.testing.assert_allclose(again._sent, before[1], atol=1e-9)
