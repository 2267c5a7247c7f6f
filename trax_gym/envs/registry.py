"""Registration: each shipped ``envs/*.yaml`` becomes ``trax_gym/<Name>-v0``.

The difficulty ladder (:mod:`trax_gym.scenarios.ladder`, seed 0) is ``trax_gym/Ladder00-v0`` …
``Ladder59-v0``, from wide and straight to impossible. The buildings
(:mod:`trax_gym.scenarios.buildings`) are ``trax_gym/Building000-v0`` … ``Building299-v0``, each
built from its seed when first made; registering them reads only their time limits from the
shipped table ``trax_gym/scenarios/buildings.csv``. Besides them, ``trax_gym/Scenario-v0``
takes any scenario file and truncates at the file's own time limit::

    gymnasium.make("trax_gym/Scenario-v0", scenario="my_floor.yaml")

(a ``max_episode_steps`` given to ``make`` adds a limit of its own: the shorter one ends the
episode), as does ``trax_gym.envs.make_scenario("my_floor.yaml")``.
``trax_gym/Hardware-v0`` (nondeterministic) drives the real chair over Player:
:func:`trax_gym.hardware.env.make_hardware_env`.
"""

from __future__ import annotations

import csv
import math
from functools import cache
from pathlib import Path

import gymnasium as gym
import yaml

from trax_gym.resources import data_dir

ENTRY_POINT = "trax_gym.envs.trax_env:TraxEnv"
NAMESPACE = "trax_gym"
LADDER_LEVELS = 60
"""``trax_gym.scenarios.ladder.LADDER_LEVELS``, repeated here so that registering the ids
(``import trax_gym``) loads neither the ladder nor numba (a test keeps the two equal)."""
LADDER_EPISODE_STEPS = 1340
"""The ladder's time limit in control periods: ``ceil(LADDER_TIME_LIMIT · 10 Hz)`` (as above)."""


@cache
def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenario names → their files."""
    out = {}
    for path in sorted(data_dir("envs").glob("*.yaml")):
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        out[data["name"]] = path
    return out


def episode_steps(path: Path) -> int:
    """The time limit of a scenario file in control periods (without loading its map, and
    reading only the control rate of its profile file)."""
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    ref = data.get("profile", "trax")
    rates = (data.get("profile_overrides") or {}).get("rates", {})
    control_hz = rates.get("control_hz")
    if control_hz is None:
        control_hz = _profile_control_hz(
            path.parent / ref if ref.endswith((".yaml", ".yml")) else data_dir_profile(ref)
        )
    return math.ceil(float(data["time_limit"]) * control_hz - 1e-9)


def scenario_env(scenario, **kwargs) -> gym.Env:
    """``Scenario-v0``'s entry point: a TraxEnv truncated at its scenario's time limit."""
    from trax_gym.envs.trax_env import TraxEnv

    env = TraxEnv(scenario, **kwargs)
    return gym.wrappers.TimeLimit(env, env.scenario.max_episode_steps)


def data_dir_profile(name: str) -> Path:
    """The file of a shipped vehicle profile (``trax``, ``ideal``, …)."""
    return Path(__file__).resolve().parent.parent / "vehicle" / "profiles" / f"{name}.yaml"


def _profile_control_hz(path: Path) -> float:
    """``rates.control_hz`` of a profile file; anything unusual is left to ``load_profile``,
    which names the file, the field and the value."""
    try:
        value = yaml.safe_load(path.read_text(encoding="utf-8"))["rates"]["control_hz"]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            return float(value)
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        pass
    from trax_gym.vehicle import load_profile

    return load_profile(path if path.is_file() else path.stem).rates.control_hz


BUILDINGS_TABLE = Path(__file__).resolve().parents[1] / "scenarios" / "buildings.csv"
BUILDING_COUNT = 300
"""Registered buildings (trax_gym.scenarios.buildings.WORLD_COUNT, checked by the tests)."""
BUILDING_DEFAULT_LIMIT = 400.0
"""Time limit [s] of a building missing from the table (the table not yet written)."""


def building_time_limits() -> dict[str, float]:
    """Building names → time limits [s], from the shipped table (without building a world)."""
    out: dict[str, float] = {}
    if BUILDINGS_TABLE.is_file():
        with BUILDINGS_TABLE.open(encoding="utf-8", newline="") as fh:
            for row in csv.DictReader(fh):
                out[row["name"]] = float(row["time_limit"])
    return out


def register_envs() -> None:
    """Register the shipped scenarios, the ladder, the buildings and ``Scenario-v0``
    (idempotent)."""
    limits = building_time_limits()
    control_hz = _profile_control_hz(data_dir_profile("trax"))  # the buildings' profile
    for index in range(BUILDING_COUNT):
        name = f"Building{index:03d}"
        env_id = f"{NAMESPACE}/{name}-v0"
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point=ENTRY_POINT,
                kwargs={"scenario": name},
                max_episode_steps=math.ceil(
                    limits.get(name, BUILDING_DEFAULT_LIMIT) * control_hz - 1e-9
                ),
            )
    for level in range(LADDER_LEVELS):
        env_id = f"{NAMESPACE}/Ladder{level:02d}-v0"
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point=ENTRY_POINT,
                kwargs={"scenario": f"Ladder{level:02d}"},
                max_episode_steps=LADDER_EPISODE_STEPS,
            )
    for name, path in shipped_scenarios().items():
        env_id = f"{NAMESPACE}/{name}-v0"
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point=ENTRY_POINT,
                kwargs={"scenario": name},
                max_episode_steps=episode_steps(path),
            )
    if f"{NAMESPACE}/Scenario-v0" not in gym.registry:
        gym.register(f"{NAMESPACE}/Scenario-v0", entry_point=f"{__name__}:scenario_env")
    if f"{NAMESPACE}/Hardware-v0" not in gym.registry:  # the real chair: trax_gym.hardware.env
        gym.register(
            f"{NAMESPACE}/Hardware-v0",
            entry_point="trax_gym.hardware.env:make_hardware_env",
            nondeterministic=True,
        )


def make_scenario(path: str | Path, **kwargs) -> gym.Env:
    """``gymnasium.make`` of any scenario file, truncated at the file's own time limit.

    The file is loaded once per process (again when it changes: ``resolve_scenario``), so the
    episodes of a benchmark worker share its map, clearance field and pymunk worlds; the env's
    spec holds the file's path."""
    path = Path(path)
    from trax_gym.envs.trax_env import resolve_scenario

    scenario = resolve_scenario(path)  # errors name the file, the field and the value
    return gym.make(
        f"{NAMESPACE}/Scenario-v0",
        scenario=str(path),  # the spec keeps (and its wrappers deep-copy) the name, not the map
        max_episode_steps=scenario.max_episode_steps,
        **kwargs,
    )
