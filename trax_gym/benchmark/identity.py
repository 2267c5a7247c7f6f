"""What a benchmark scenario *is*, independent of how it was named on the command line.

A scenario's identity is ``<name>-<12 hex digits>``: its name and the start of a SHA-256 over
its content — the map as loaded (cells, resolution, origin), the route (checkpoint centres and
radii), the start pose, the fixed unmapped obstacles and the rule that draws the others, the
vehicle profile with every constant, and the time limit. The same file reached by an absolute
path, a relative one or through ``..`` has one identity; so do a map saved as PGM and as PNG.
Episode seeds, ``--resume`` and the summary key on it, never on a path. A field added to the
profile later and marked ``omit_when_default`` (e.g. ``steering.sides``) counts only when it is
set, so the identities (and seeds) of the scenarios from before it stay as they were.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

import numpy as np

from trax_gym.config import omitted
from trax_gym.scenarios import Scenario

DIGITS = 12
"""Hex digits of the content hash kept in an identity (48 bits)."""


def _canonical(value: Any) -> Any:
    """JSON-able form with floats as ``repr`` (exact) and tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _canonical(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not omitted(f, value)
        }
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def content_hash(scenario: Scenario) -> str:
    """SHA-256 (hex) of everything an episode on ``scenario`` depends on (see module doc)."""
    grid = scenario.grid
    h = hashlib.sha256()
    cells = np.ascontiguousarray(grid.cells, dtype=np.int8)
    h.update(f"map {cells.shape[0]}x{cells.shape[1]}\n".encode())
    h.update(cells.tobytes())
    rest = {
        "resolution": grid.resolution,
        "origin": grid.origin,
        "route": [[cp.x, cp.y, cp.radius] for cp in scenario.path.checkpoints],
        "start": scenario.start,
        "obstacles": scenario.obstacles,
        "random_obstacles": scenario.random_obstacles,
        "profile": scenario.profile,
        "time_limit": scenario.time_limit,
    }
    h.update(json.dumps(_canonical(rest), sort_keys=True).encode())
    return h.hexdigest()


def scenario_id(scenario: Scenario) -> str:
    """``<name>-<first 12 hex digits of content_hash>``, e.g. ``LTurn-3fa2c01b9e4d``."""
    return f"{scenario.name}-{content_hash(scenario)[:DIGITS]}"
