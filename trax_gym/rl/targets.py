"""Named sets of scenarios for training and evaluation targets.

A training target (``trax-gym train --scenario``, a hyper-parameter file's ``target``, a policy
card's ``target``) is a list of scenario names; besides single names it may hold a set:

================  ==================================================================================
name              scenarios
================  ==================================================================================
``ladder``        the ladder curriculum (:class:`~trax_gym.rl.envs.LadderCurriculum`, levels
                  opened one at a time); not expanded here
``buildings-train``  every feasible world of the buildings set's train split (``params["feasible"]``
                  of the world's scenario, from the shipped table ``buildings.csv``): 225 of 250
``buildings-test``   every feasible world of the test split (45 of the 50 worlds of the
                  benchmark suite ``buildings``): for learning curves, never for training
================  ==================================================================================

The benchmark's tables (:func:`trax_gym.benchmark.tables.seen`) read ``buildings-train`` and
``ladder`` in a card the same way, so a policy's seen and unseen worlds are told apart.
Infeasible worlds are left out of the sets: no route through them exists for the chair's
footprint, and an episode there only teaches that every action fails.
"""

from __future__ import annotations

from collections.abc import Iterable

LADDER = "ladder"
BUILDINGS_TRAIN = "buildings-train"
BUILDINGS_TEST = "buildings-test"
SETS = (BUILDINGS_TRAIN, BUILDINGS_TEST)
"""Set names that expand to scenario lists (``ladder`` is a curriculum, not a list)."""


def buildings_split(split: str, *, feasible_only: bool = True) -> list[str]:
    """Names of the buildings worlds of ``split`` (``train`` or ``test``), in index order;
    with ``feasible_only``, those whose shipped verdict is feasible."""
    from trax_gym.scenarios.buildings import WORLD_COUNT, world_name, world_split, world_table

    if split not in ("train", "test"):
        raise ValueError(f"split must be 'train' or 'test', got {split!r}")
    table = world_table()
    if feasible_only and not table:
        raise ValueError(
            "the buildings table (trax_gym/scenarios/buildings.csv) is missing, so the feasible "
            "worlds are unknown; write it with: python -m trax_gym.scenarios.buildings"
        )
    names = [world_name(i) for i in range(WORLD_COUNT) if world_split(i) == split]
    if feasible_only:
        names = [n for n in names if table.get(n, {}).get("feasible") is True]
    return names


def expand(names: Iterable[str]) -> list[str]:
    """Scenario names with every set name replaced by its worlds (order kept, repeats dropped);
    ``ladder`` is left out (the curriculum supplies its own levels)."""
    out: list[str] = []
    seen: set[str] = set()
    for name in names:
        if name == LADDER:
            continue
        if name == BUILDINGS_TRAIN:
            group = buildings_split("train")
        elif name == BUILDINGS_TEST:
            group = buildings_split("test")
        else:
            group = [name]
        for n in group:
            if n not in seen:
                seen.add(n)
                out.append(n)
    return out


def evenly(names: list[str], count: int) -> list[str]:
    """``count`` names spread evenly over ``names`` (first and last included), all if fewer."""
    if count <= 0 or count >= len(names):
        return list(names)
    if count == 1:
        return [names[0]]
    step = (len(names) - 1) / (count - 1)
    return [names[round(k * step)] for k in range(count)]
