"""Classic trackers (regulated pure pursuit, Stanley, DWA): laws, stop rule, avoidance, episodes."""

import dataclasses
import math

import numpy as np
import pytest

from trax_gym.agents import Prior, Status
from trax_gym.agents.dwa import DynamicWindow
from trax_gym.agents.pure_pursuit import RegulatedPurePursuit, pure_pursuit_curvature
from trax_gym.agents.registry import AGENTS, make_agent, register_defaults
from trax_gym.agents.stanley import Stanley, stanley_angle
from trax_gym.agents.tracking import lookahead_point
from trax_gym.benchmark import run_episode
from trax_gym.envs import TraxEnv, resolve_scenario
from trax_gym.maps import GlobalPath, GridMap
from trax_gym.scenarios import Scenario
from trax_gym.sim import Obstacle

TRACKERS = {"pure-pursuit": RegulatedPurePursuit, "stanley": Stanley, "dwa": DynamicWindow}
STRAIGHT = GlobalPath.from_points([[0.0, 0.0], [10.0, 0.0]], radius=0.5)


def open_prior(profile, path=STRAIGHT):
    grid = GridMap.from_occupancy(np.zeros((100, 300), dtype=bool), 0.05, (-2.0, -2.5, 0.0))
    return Prior(grid, path, profile)


def drive(env, agent, steps):
    """Run ``agent`` in ``env`` for up to ``steps`` periods; the infos and the stop reason."""
    obs, info = env.reset(seed=0)
    infos = [info]
    for _ in range(steps):
        action, _ = agent.predict(obs)
        if agent.status is not Status.DRIVING:
            break
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return obs, infos


# -- the laws -----------------------------------------------------------------------------------


def test_pure_pursuit_curvature_is_two_sin_alpha_over_ell():
    assert pure_pursuit_curvature((0.0, 0.0, 0.0), (1.2, 0.0)) == 0.0
    for ell_x, d in ((1.2, 0.3), (0.8, -0.2), (2.0, 1.0)):
        ell2 = ell_x**2 + d**2
        assert pure_pursuit_curvature((0.0, 0.0, 0.0), (ell_x, d)) == pytest.approx(2 * d / ell2)
    # the same geometry, turned and moved: the law lives in the rear-axle frame
    th = 2.0
    c, s = math.cos(th), math.sin(th)
    point = (3.0 + c * 1.2 - s * 0.3, -1.0 + s * 1.2 + c * 0.3)
    assert pure_pursuit_curvature((3.0, -1.0, th), point) == pytest.approx(2 * 0.3 / 1.53)


def test_lookahead_point_lies_on_the_polyline_at_the_lookahead_distance():
    path = GlobalPath.from_points([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]], radius=0.5)
    np.testing.assert_allclose(lookahead_point(path, 0, 1.0, 0.2, 1.0), [1.0 + math.sqrt(0.96), 0])
    p = lookahead_point(path, 0, 3.5, 0.0, 1.2)  # around the corner
    assert p[0] == pytest.approx(4.0) and math.hypot(p[0] - 3.5, p[1]) == pytest.approx(1.2)
    np.testing.assert_allclose(lookahead_point(path, 1, 4.0, 3.5, 1.2), [4.0, 4.0])  # the end
    np.testing.assert_allclose(lookahead_point(path, 0, 2.0, 3.0, 1.2), [2.0, 0.0])  # far off


def test_stanley_steers_straight_on_the_line_and_back_towards_it(trax):
    assert stanley_angle(0.0, 0.0, 0.3, 1.0, 0.3) == 0.0
    agent = Stanley(open_prior(trax))
    assert agent.steering_angle((2.0, 0.0, 0.0), 0.3) == 0.0
    left = agent.steering_angle((2.0, 0.3, 0.0), 0.3)  # left of the line: turn right
    right = agent.steering_angle((2.0, -0.3, 0.0), 0.3)
    assert left < 0.0 < right and left == pytest.approx(-math.atan(0.3 / 0.6))
    # the cross-track error is the front axle's: heading away from the line on the line
    assert agent.steering_angle((2.0, 0.0, 0.2), 0.3) < -0.2
    # heading error alone: steer back to θ_ref; far off, clipped to full lock
    assert agent.steering_angle((2.0, -0.75 * math.sin(-0.1), -0.1), 0.3) == pytest.approx(0.1)
    assert agent.steering_angle((2.0, -3.0, 0.0), 0.0) == trax.steering.phi_left_max


# -- status, parameters, registration ------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(TRACKERS))
def test_finished_inside_half_the_goal_circle_and_stopped_after(name, trax):
    agent = TRACKERS[name](open_prior(trax))
    obs = {
        "pose": np.array([9.9, 0.1, 0.0], dtype=np.float32),
        "velocity": np.array([0.3, 0.0], dtype=np.float32),
        "laser": np.full(trax.laser.beams, trax.laser.max_range, dtype=np.float32),
        "path": np.zeros(4, dtype=np.float32),
    }
    action = agent.act(obs)
    assert agent.status is Status.FINISHED and np.array_equal(action, [0.0, 0.0])
    obs["pose"] = np.array([5.0, 0.0, 0.0], dtype=np.float32)
    assert np.array_equal(agent.act(obs), [0.0, 0.0]) and agent.status is Status.FINISHED
    agent.reset()
    assert agent.status is Status.DRIVING
    action = agent.act(obs)
    assert action.dtype == np.float32 and action.shape == (2,) and 0.10 <= action[0] <= 0.15


@pytest.mark.parametrize("name", sorted(TRACKERS))
def test_parameters_are_the_dataclass_and_the_names_are_registered(name, trax):
    register_defaults()
    assert AGENTS[name] is TRACKERS[name]
    agent = make_agent(name, open_prior(trax))
    assert isinstance(agent, TRACKERS[name]) and agent.name == name
    params = agent.parameters()
    assert params == dataclasses.asdict(agent.params) and params["finish_fraction"] == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        agent.params.finish_fraction = 1.0  # type: ignore[misc]


# -- episodes ------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["StraightCorridor", "LTurn"])
@pytest.mark.parametrize("name", sorted(TRACKERS))
def test_trackers_reach_the_goal(name, scenario):
    register_defaults()
    for index in (0, 1):
        record = run_episode(scenario, name, index)
        assert record.outcome == "success", (name, scenario, index, record.outcome)
        assert record.min_clearance > 0.05


def blocked_corridor():
    scenario = resolve_scenario("StraightCorridor")
    wall = Obstacle(kind="box", x=4.0, y=0.9, length=0.3, width=1.6)
    return dataclasses.replace(scenario, obstacles=(wall,))


@pytest.mark.parametrize("name", sorted(TRACKERS))
def test_a_fully_blocked_corridor_ends_in_stopped_not_a_collision(name):
    scenario = blocked_corridor()
    env = TraxEnv(scenario)
    agent = TRACKERS[name](Prior.from_scenario(scenario))
    obs, infos = drive(env, agent, 600)
    assert agent.status is Status.STOPPED
    assert not any(info["collision"] for info in infos)
    for _ in range(20):  # it stays stopped, calling for help, and touches nothing
        action, _ = agent.predict(obs)
        assert np.array_equal(action, [0.0, 0.0])
        obs, _, _, _, info = env.step(action)
        assert not info["collision"]
    front = info["true_pose"][0] + scenario.profile.geometry.front
    assert 4.0 - 0.15 - 0.6 < front < 4.0 - 0.15 - 0.15  # stopped short, not far off


def box_corridor(profile):
    """A 15 m x 3 m corridor with a box on the path 5 m ahead of the start."""
    occ = np.ones((60, 300), dtype=bool)
    occ[1:-1, 1:-1] = False
    grid = GridMap.from_occupancy(occ, 0.05)
    path = GlobalPath.from_points([[1.0, 1.5], [14.0, 1.5]], radius=0.5)
    box = Obstacle(kind="box", x=6.0, y=1.5, length=0.5, width=0.6)
    return Scenario(
        name="BoxInCorridor",
        grid=grid,
        path=path,
        start=(1.0, 1.5, 0.0),
        profile=profile,
        time_limit=90.0,
        obstacles=(box,),
    )


@pytest.mark.slow
def test_dwa_drives_around_a_box_on_the_path(trax):
    scenario = box_corridor(trax)
    env = TraxEnv(scenario)
    agent = DynamicWindow(Prior.from_scenario(scenario))
    _, infos = drive(env, agent, scenario.max_episode_steps)
    assert infos[-1]["is_success"], agent.status
    assert not any(info["collision"] for info in infos)
    ys = np.array([info["true_pose"][1] for info in infos])
    assert np.abs(ys - 1.5).max() > 0.6  # it went round the box, not through it
    # pure pursuit, which does not plan around anything, stops in front of it instead
    agent = RegulatedPurePursuit(Prior.from_scenario(scenario))
    _, infos = drive(env, agent, scenario.max_episode_steps)
    assert agent.status is Status.STOPPED and not any(info["collision"] for info in infos)


def test_no_agent_module_imports_the_benchmark_or_the_registry():
    """The registry knows the agents, not the other way round: no module under trax_gym/agents/
    (but the registry) nor rl/agent.py imports trax_gym.benchmark or the registry, so the old
    circle trackers → episodes → rl.agent → episodes is gone."""
    import ast
    from pathlib import Path

    import trax_gym

    root = Path(trax_gym.__file__).parent
    files = [f for f in (root / "agents").glob("*.py") if f.name != "registry.py"]
    files.append(root / "rl" / "agent.py")
    assert len(files) >= 8
    for file in files:
        for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                assert not name.startswith("trax_gym.benchmark"), (file.name, name)
                assert name != "trax_gym.agents.registry", (file.name, name)
