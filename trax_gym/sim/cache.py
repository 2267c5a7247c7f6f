"""Per-process cache of what is derived from a map alone (the laser's fields, the walls'
geometry, idle pymunk worlds).

A benchmark worker runs many episodes of a scenario one after the other, and a training run
steps many envs of one scenario side by side; with the scenario cache of
:func:`trax_gym.envs.trax_env.resolve_scenario` they share one map (a read-only
:class:`GridMap`), so its clearance field and what :func:`per_grid` keeps are built once.

The values live on the grid object itself, so they go when the grid goes, even when they refer
to it (a world holds its grid).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_ATTRIBUTE = "_per_grid_values"


def per_grid(grid: Any, key: Any, build: Callable[[], Any]) -> Any:
    """The value ``build()`` made for ``grid`` under ``key``, built on first use; dropped with
    the grid."""
    values = grid.__dict__.get(_ATTRIBUTE)
    if values is None:
        values = grid.__dict__[_ATTRIBUTE] = {}
    if key not in values:
        values[key] = build()
    return values[key]
