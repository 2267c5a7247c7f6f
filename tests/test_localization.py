"""Map-based localisation: the signed distance field, the filter on seeded drives (odometry drift,
start pose errors, unmapped obstacles, an empty scan), the ``+loc`` wrapper, and that nothing of
the simulator's truth is read."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import room

import trax_gym
from trax_gym.agents import Prior, Status
from trax_gym.agents.localized import Localized, path_features
from trax_gym.agents.registry import check_agent, make_agent
from trax_gym.agents.shield import Shield
from trax_gym.config import ConfigError
from trax_gym.envs import TraxEnv, resolve_scenario
from trax_gym.localization import LocalizerParams, MapLocalizer
from trax_gym.localization.scan_match import _field_at
from trax_gym.maps import GlobalPath


def pose_error(estimate, truth) -> tuple[float, float]:
    dth = (float(estimate[2]) - float(truth[2]) + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(float(estimate[0]) - truth[0], float(estimate[1]) - truth[1]), abs(dth)


def drifting(name: str, **truth):
    """The scenario ``name`` with the chair's true wheel radii / track scaled by ``truth``, so
    odometry (which uses the nominal ones, (2.4)–(2.5)) drifts."""
    scenario = resolve_scenario(name)
    profile = scenario.profile
    profile = dataclasses.replace(profile, truth=dataclasses.replace(profile.truth, **truth))
    return dataclasses.replace(scenario, profile=profile)


# -- the field -------------------------------------------------------------------------------------


def test_signed_distance_crosses_zero_on_the_wall_face_and_grows_like_the_distance():
    grid = room(40, 30, 0.05)  # walls one cell thick around a 2.0 m x 1.5 m room
    field = np.ascontiguousarray(grid.signed_distance_field)
    out = np.empty(3)
    # the left wall's inner face is at x = 0.05; at y = 0.75 the nearest wall is that one
    for x in (0.05, 0.20, 0.40):
        assert _field_at(field, *grid.frame, x, 0.75, out)
        assert out[0] == pytest.approx(x - 0.05, abs=1e-6)
        np.testing.assert_allclose(out[1:], [1.0, 0.0], atol=1e-6)  # unit gradient, into free
    assert _field_at(field, *grid.frame, 0.03, 0.75, out) and out[0] < 0.0  # inside the wall
    assert not _field_at(field, *grid.frame, -1.0, 0.75, out)  # off the map
    assert grid.signed_distance_field.dtype == np.float32
    assert grid.signed_distance_field is grid.signed_distance_field  # built once per map


# -- the filter on seeded drives ---------------------------------------------------------------


def test_drift_is_corrected_on_a_seeded_drive_of_a_drifting_chair():
    """LTurn with the right wheel 1 % larger than odometry believes and the track 2 % wider:
    odometry's heading runs off by about 0.5° a metre. The planner drives on the localised pose
    (``base-trajectory+loc``) and turns the corner; the localised error stays under 2 cm and
    0.3°, odometry's exceeds 10 cm."""
    scenario = drifting("LTurn", radius_right_scale=1.01, track_scale=1.02)
    env = TraxEnv(scenario)
    agent = make_agent("base-trajectory+loc", Prior.from_scenario(scenario))
    assert isinstance(agent, Localized)
    agent.reset()
    obs, info = env.reset(seed=4)
    odo, loc = [], []
    for _ in range(300):
        action, _ = agent.predict(obs)
        odo.append(pose_error(obs["pose"], info["true_pose"]))
        loc.append(pose_error(agent.pose, info["true_pose"]))
        if agent.status is not Status.DRIVING:
            break
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    odo_m, loc_m = np.array(odo), np.array(loc)
    assert not info["collision"] and len(loc_m) > 200
    assert odo_m[:, 0].max() > 0.10
    assert loc_m[:, 0].max() < 0.02 and math.degrees(loc_m[:, 1].max()) < 0.3
    assert np.sqrt(np.mean(loc_m[:, 0] ** 2)) < 0.2 * np.sqrt(np.mean(odo_m[:, 0] ** 2))
    assert agent.stats()["scans_unused"] == 0


def start_error(name: str, error) -> tuple[MapLocalizer, np.ndarray, np.ndarray]:
    """(the localiser, its estimate, the truth) after ten scans of the chair standing at the
    start of ``name``, given a start pose ``error`` (dx, dy, dθ) off the truth; only the
    observations' odometry pose and laser reach it."""
    scenario = resolve_scenario(name)
    env = TraxEnv(scenario)
    obs, info = env.reset(seed=0)
    truth = info["true_pose"].copy()
    localizer = MapLocalizer()
    localizer.reset(Prior.from_scenario(scenario), truth + np.asarray(error))
    for _ in range(10):
        estimate = localizer.update({"pose": obs["pose"], "laser": obs["laser"]})
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    return localizer, estimate, truth


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_start_pose_error_of_centimetres_and_degrees_is_corrected(sign):
    """In DoorToCorridor's room, whose walls fix x, y and θ, a start pose 4 cm, 3 cm and 2° off
    is within 2 mm and 0.05° of the truth after ten scans standing still."""
    error = sign * np.array([0.04, -0.03, math.radians(2.0)])
    localizer, estimate, truth = start_error("DoorToCorridor", error)
    position, heading = pose_error(estimate, truth)
    assert position < 0.002 and math.degrees(heading) < 0.05
    assert localizer.matched > 100


def test_along_a_featureless_corridor_only_the_across_and_the_heading_are_corrected():
    """LTurn starts in a corridor along x whose end is beyond the laser's 8 m: the scan fixes y
    and θ, and nothing along x, so the 4 cm along it stay and so does their σ (5 cm)."""
    localizer, estimate, truth = start_error("LTurn", [0.04, -0.03, math.radians(2.0)])
    assert abs(truth[2]) < 1e-6  # heading along x
    assert estimate[0] - truth[0] == pytest.approx(0.04, abs=1e-3)
    assert abs(estimate[1] - truth[1]) < 0.002
    assert math.degrees(pose_error(estimate, truth)[1]) < 0.05
    sigma = np.sqrt(np.diag(localizer.covariance))
    assert sigma[0] > 0.05 and sigma[1] < 0.01


def test_unmapped_obstacles_do_not_pull_the_estimate():
    """ChairsInCorridor: the laser sees the unmapped chairs most of the way; the localised error
    stays under 1 cm while odometry goes beyond 5 cm. The chair's wheels are 0.5 % larger and
    smaller than nominal, the mean radius right, so odometry's heading drifts and its distance
    does not (distance along the corridor is what the walls cannot correct)."""
    scenario = drifting("ChairsInCorridor", radius_right_scale=1.005, radius_left_scale=0.995)
    env = TraxEnv(scenario)
    agent = make_agent("base-trajectory+loc", Prior.from_scenario(scenario))
    agent.reset()
    obs, info = env.reset(seed=1)
    assert env.chair.world.obstacles  # type: ignore[attr-defined]  # a SimChair
    worst_odo = worst_loc = 0.0
    for _ in range(200):
        action, _ = agent.predict(obs)
        worst_odo = max(worst_odo, pose_error(obs["pose"], info["true_pose"])[0])
        worst_loc = max(worst_loc, pose_error(agent.pose, info["true_pose"])[0])
        if agent.status is not Status.DRIVING:
            break
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert worst_odo > 0.05 and worst_loc < 0.01


def test_an_empty_scan_leaves_the_odometry_increment_and_grows_the_covariance(trax):
    """Max-range returns carry no information: the estimate is the start pose moved by the
    odometry increment (composed in the start pose's frame), and P only grows."""
    prior = Prior(room(40, 30, 0.05), GlobalPath.from_points([[0.5, 0.5], [1.5, 0.5]]), trax)
    localizer = MapLocalizer()
    start = np.array([1.0, 0.7, 0.3])
    localizer.reset(prior, start)
    empty = np.full(trax.laser.beams, trax.laser.max_range, dtype=np.float32)
    p0 = localizer.covariance.copy()
    odo0 = np.array([5.0, -2.0, 1.0])
    assert np.allclose(localizer.update({"pose": odo0, "laser": empty}), start)
    # odometry moves 0.2 m forward and turns 0.1 rad: so does the estimate, in its own frame
    odo1 = np.array([5.0 + 0.2 * math.cos(1.0), -2.0 + 0.2 * math.sin(1.0), 1.1])
    estimate = localizer.update({"pose": odo1, "laser": empty})
    np.testing.assert_allclose(
        estimate, [1.0 + 0.2 * math.cos(0.3), 0.7 + 0.2 * math.sin(0.3), 0.4], atol=1e-9
    )
    assert localizer.matched == 0
    assert np.all(np.diag(localizer.covariance) > np.diag(p0))


def test_grazing_returns_are_kept_lone_phantoms_and_max_range_dropped(trax):
    """Along a wall at grazing incidence neighbouring ranges differ by more than the planner's
    5 cm and are kept (they fix the heading); a lone return at half the range of the wall behind
    it is a phantom and dropped; max-range beams carry nothing."""
    prior = Prior(room(40, 30, 0.05), GlobalPath.from_points([[0.5, 0.5], [1.5, 0.5]]), trax)
    localizer = MapLocalizer()
    localizer.reset(prior, [1.0, 0.7, 0.0])
    ranges = np.full(trax.laser.beams, trax.laser.max_range)
    ranges[10:14] = [3.0, 3.4, 3.9, 4.5]  # a wall seen at a glance: 0.4-0.6 m apart
    ranges[50:55] = [2.0, 2.0, 1.0, 2.0, 2.0]  # a phantom at half the range
    body = localizer.returns(ranges)
    angles = trax.laser.angles
    expected = np.r_[10:14, 50, 51, 53, 54]
    g = trax.geometry
    np.testing.assert_allclose(
        body[:, 0], g.laser_x + ranges[expected] * np.cos(g.laser_yaw + angles[expected])
    )
    assert len(body) == 8


# -- the wrapper -------------------------------------------------------------------------------


def test_the_wrapper_gives_the_inner_agent_the_env_s_path_features_of_its_pose(ideal):
    """On the ideal profile odometry is the truth and the localised pose agrees with it to a
    millimetre, so the path features the wrapper recomputes are the env's."""
    scenario = dataclasses.replace(resolve_scenario("LTurn"), profile=ideal)
    env = TraxEnv(scenario)
    seen = []

    class Recorder(Localized):
        def act(self, observation):
            seen.append((observation, self.localize(observation)))
            return np.array([0.15, 0.0], dtype=np.float32)

    prior = Prior.from_scenario(scenario)
    agent = Recorder(make_agent("stanley", prior), prior)
    agent.reset()
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        action, _ = agent.predict(obs)
        obs, *_ = env.step(action)
    for raw, localized in seen:
        np.testing.assert_allclose(localized["pose"][:2], raw["pose"][:2], atol=2e-3)
        np.testing.assert_allclose(localized["path"], raw["path"], atol=3e-3)
        assert localized["laser"] is raw["laser"] and localized["velocity"] is raw["velocity"]
    f = path_features(scenario.path, [*scenario.path.points[0].tolist(), 0.0], 0)
    assert f[2] == pytest.approx(scenario.path.segment_lengths[0])


def test_loc_is_a_suffix_of_any_agent_and_nests_with_the_shield(trax):
    prior = Prior(room(40, 30, 0.05), GlobalPath.from_points([[0.5, 0.5], [1.5, 0.5]]), trax)
    agent = make_agent("stanley+shield+loc", prior)
    assert isinstance(agent, Localized) and isinstance(agent.inner, Shield)
    assert agent.name == "stanley+shield+loc"
    assert "localization" in agent.parameters()
    check_agent("dwa+loc")
    check_agent("mppi+loc+shield")
    with pytest.raises(ValueError, match=r"unknown agent .nope\+loc.*\+loc"):
        check_agent("nope+loc")


# -- bad input, and the truth is never read ----------------------------------------------------


def test_bad_input_is_refused_with_the_field_named(trax):
    prior = Prior(room(40, 30, 0.05), GlobalPath.from_points([[0.5, 0.5], [1.5, 0.5]]), trax)
    localizer = MapLocalizer()
    with pytest.raises(RuntimeError, match="before reset"):
        localizer.update({"pose": np.zeros(3), "laser": np.zeros(181)})
    with pytest.raises(ValueError, match="start_pose"):
        localizer.reset(prior, [1.0, math.nan, 0.0])
    localizer.reset(prior, [1.0, 0.7, 0.0])
    with pytest.raises(ValueError, match="observation\\['laser'\\]: 10 ranges"):
        localizer.update({"pose": np.zeros(3), "laser": np.zeros(10)})
    with pytest.raises(ValueError, match="observation\\['pose'\\]"):
        localizer.update({"pose": np.array([0.0, np.inf, 0.0]), "laser": np.zeros(181)})
    with pytest.raises(ConfigError, match="robust_scale"):
        LocalizerParams(robust_scale=0.0)
    with pytest.raises(ConfigError, match="min_returns"):
        LocalizerParams(min_returns=2)


def test_the_localization_package_imports_nothing_of_the_simulator():
    """Same code on the real chair: no module of trax_gym.localization imports the simulator,
    the simulated chair, the env or the benchmark (where the truth lives)."""
    root = Path(trax_gym.__file__).parent / "localization"
    files = sorted(root.glob("*.py"))
    assert len(files) >= 2
    banned = ("trax_gym.sim", "trax_gym.chair", "trax_gym.envs", "trax_gym.benchmark")
    for file in files:
        for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                assert not name.startswith(banned), (file.name, name)
