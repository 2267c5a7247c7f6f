"""Scenarios: maps, paths, start poses and obstacles as data files; the shipped suite."""

from trax_gym.scenarios.scenario import (
    RandomObstacles,
    Scenario,
    footprint_points,
    load_scenario,
    point_along,
)

__all__ = ["RandomObstacles", "Scenario", "footprint_points", "load_scenario", "point_along"]
