"""The run's comparison tables (seen/unseen worlds, with/without the shield) and the plot of
success against the difficulty metrics, on records whose answers are known by construction."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from trax_gym.benchmark import tables
from trax_gym.benchmark.difficulty import binned_success, plot_difficulty, world_metrics
from trax_gym.scenarios.buildings import world_split


def record(agent, scenario, outcome, index=0, stats=None):
    return {
        "agent": agent,
        "scenario": scenario,
        "scenario_id": f"{scenario}@x",
        "index": index,
        "outcome": outcome,
        "agent_stats": stats or {},
    }


def test_seen_by_name_ladder_and_buildings_split():
    assert tables.seen("LTurn", ["StraightCorridor", "LTurn"])
    assert not tables.seen("CorridorToDoor", ["StraightCorridor", "LTurn"])
    assert tables.seen("Ladder33", ["ladder"]) and not tables.seen("LTurn", ["ladder"])
    train = next(i for i in range(12) if world_split(i) == "train")
    test = next(i for i in range(12) if world_split(i) == "test")
    assert tables.seen(f"Building{train:03d}", ["buildings-train"])
    assert not tables.seen(f"Building{test:03d}", ["buildings-train"])


def test_generalisation_splits_seen_from_unseen_beside_the_planner():
    header = {"scenarios": {"a": {"agents": {"ppo": {"target": ["StraightCorridor"]}}}}}
    records = [record("ppo", "StraightCorridor", "success", i) for i in range(4)]
    records += [record("ppo", "LTurn", o, i) for i, o in enumerate(["success"] + ["collision"] * 3)]
    records += [record("base-trajectory", "LTurn", "success", i) for i in range(4)]
    rows = {r["part"]: r for r in tables.generalisation(records, header)}
    assert rows["seen"]["success"][0] == 1.0 and rows["seen"]["success"][3] == 4
    assert rows["unseen"]["success"][0] == 0.25
    assert rows["unseen"]["collision"][0] == 0.75
    assert rows["unseen"]["planner_success"][0] == 1.0
    assert rows["seen"]["planner_success"][3] == 0  # the planner did not run there
    text = tables.markdown(records, header)
    assert "| ppo | unseen | 1 | 25%" in text and "| ppo | seen | 1 | 100%" in text


def test_shield_effect_counts_the_periods_it_stepped_in():
    records = [record("dwa", "LTurn", "collision", i) for i in range(2)]
    stats = [{"passed": 90, "replaced": 8, "stopped": 2}, {"passed": 100, "replaced": 0}]
    records += [record("dwa+shield", "LTurn", "success", i, s) for i, s in enumerate(stats)]
    records += [record("mppi+shield", "LTurn", "success")]  # no plain mppi: no row
    (row,) = tables.shield_effect(records)
    assert row["agent"] == "dwa"
    assert row["collision"][0] == 1.0 and row["collision_shielded"][0] == 0.0
    assert row["replaced_share"] == pytest.approx(8 / 200)
    assert row["stopped_share"] == pytest.approx(2 / 200)
    assert row["episodes_stopped"] == 1
    assert tables.markdown([], None) == ""


def test_by_scenario_sets_every_agent_side_by_side_in_the_runs_order():
    records = [record("ppo", "LTurn", o, i) for i, o in enumerate(["success", "collision"] * 2)]
    records += [record("dwa", "LTurn", "stopped", i) for i in range(3)]
    records += [record("dwa", "Ladder00", "success")]
    for r, barn in zip(records, [0.2, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.125]):
        r["barn_score"] = barn
    scenarios, agents, cells = tables.by_scenario(records)
    assert scenarios == ["LTurn", "Ladder00"] and agents == ["ppo", "dwa"]
    assert cells[("LTurn", "ppo")][:2] == (0.5, 0.5) and cells[("LTurn", "ppo")][3] == 4
    assert cells[("LTurn", "ppo")][2] == pytest.approx(0.1)  # IQM of 0, 0, 0.2, 0.3
    assert cells[("LTurn", "dwa")][:3] == (0.0, 0.0, 0.0)
    text = tables.markdown(records, None)
    assert "| scenario | ppo | dwa |" in text
    assert "| LTurn | 50% (50% coll.) | 0% |" in text
    assert "| Ladder00 | – | 100% |" in text  # ppo did not run there
    assert "| Ladder00 | – | 0.125 |" in text and "| LTurn | 0.100 | 0.000 |" in text


def fake_world(value, feasible=True):
    params = {
        "feasible": feasible,
        "distance_to_closest_obstacle": value,
        "tortuosity": 1.0 / value,
    }
    return SimpleNamespace(params=params)


def test_success_falls_with_difficulty_in_quantile_bins(tmp_path):
    values = [0.4, 0.5, 0.6, 0.8, 1.0, 1.2]
    loaded = {f"W{k}@x": (f"W{k}", fake_world(v)) for k, v in enumerate(values)}
    loaded["Wbad@x"] = ("Wbad", fake_world(0.45, feasible=False))
    by_world = world_metrics(loaded)
    assert "Wbad@x" not in by_world and len(by_world) == 6
    # The planner succeeds where the closest obstacle is ≥ 0.8 m away, never nearer.
    records = [
        record("base-trajectory", f"W{k}", "success" if v >= 0.8 else "stopped", i)
        for k, v in enumerate(values)
        for i in range(2)
    ]
    series = binned_success(records, by_world, "distance_to_closest_obstacle", bins=3)
    centres, rates, counts = np.array(series["base-trajectory"]).T
    np.testing.assert_allclose(centres, [0.45, 0.7, 1.1])
    np.testing.assert_allclose(rates, [0.0, 0.5, 1.0])
    assert list(counts) == [4, 4, 4]
    path = plot_difficulty(records, loaded, tmp_path, ["base-trajectory"], bins=3)
    assert path is not None and path.stat().st_size > 10_000
    assert plot_difficulty(records, dict(list(loaded.items())[:3]), tmp_path) is None
