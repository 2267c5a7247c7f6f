"""Scenarios: maps, paths, start poses and obstacles as data files; the shipped suite."""

from trax_gym.scenarios.ladder import (
    PassageSpec,
    build_passage,
    feasibility,
    ladder,
    ladder_level,
    ladder_table,
)
from trax_gym.scenarios.scenario import (
    RandomObstacles,
    Scenario,
    footprint_points,
    load_scenario,
    point_along,
)

__all__ = [
    "PassageSpec",
    "RandomObstacles",
    "Scenario",
    "build_passage",
    "feasibility",
    "footprint_points",
    "ladder",
    "ladder_level",
    "ladder_table",
    "load_scenario",
    "point_along",
]
