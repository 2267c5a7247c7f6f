"""Every shipped scenario carries its feasibility verdict and metrics, and the verdict counts
the scenario's fixed obstacles (burnt into the map)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trax_gym.envs import resolve_scenario
from trax_gym.envs.registry import shipped_scenarios
from trax_gym.scenarios.route_check import route_assessment, with_fixed_obstacles
from trax_gym.scenarios.scenario import Obstacle


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_every_shipped_scenario_is_assessed_feasible(name):
    params = resolve_scenario(name).params
    assert params["feasible"] is True, params.get("reason")
    assert params["reason"].startswith("ok: forward drive")
    assert params["profile"] == "trax"
    for key in ("distance_to_closest_obstacle", "tortuosity", "narrowest_corridor"):
        assert params[key] is None or params[key] >= 0


@pytest.mark.parametrize("name", ["StraightCorridor", "ObstacleBeforeCheckpoint"])
def test_the_written_assessment_is_what_the_check_finds_now(name):
    sc = resolve_scenario(name)
    fresh, swept = route_assessment(sc)
    assert swept is not None
    assert fresh == {k: sc.params[k] for k in fresh}


def test_fixed_obstacles_are_burnt_in_and_can_close_a_route():
    sc = resolve_scenario("StraightCorridor")
    assert with_fixed_obstacles(sc) is sc.grid  # no fixed obstacles: the map itself
    y_mid = float(np.mean([cp.y for cp in sc.path.checkpoints]))
    wall = Obstacle(kind="box", x=7.0, y=y_mid, yaw=0.0, length=0.3, width=2.0)
    blocked = dataclasses.replace(sc, obstacles=(wall,))
    grid = with_fixed_obstacles(blocked)
    assert grid.is_occupied(np.array([[7.0, y_mid], [7.1, y_mid + 0.5]])).all()
    assert not sc.grid.is_occupied(np.array([[7.0, y_mid]])).any()
    assessment, swept = route_assessment(blocked)
    assert assessment["feasible"] is False and swept is None
    # A small box beside the path leaves the route open.
    box = Obstacle(kind="box", x=7.0, y=y_mid + 0.55, yaw=0.0, length=0.2, width=0.2)
    assert route_assessment(dataclasses.replace(sc, obstacles=(box,)))[0]["feasible"] is True
