"""Environments for learning: the learning observation and a [−1, 1] action over TraxEnv,
scenario mixes, and the difficulty ladder as a curriculum.

* :class:`LearningEnv` wraps one TraxEnv: the action in [−1, 1]² is mapped linearly onto the
  policy's action box in chair units (a sub-box of the env's: by default u1 ≤ 0.20, about
  0.9 m/s, because nothing in a 1–2 m corridor needs the chair's 2.8 m/s top speed) and the
  observation is a :mod:`~trax_gym.rl.observation` vector.
* :class:`ScenarioMix` draws one scenario per episode from a list (the same spaces throughout).
* :class:`LadderCurriculum` is a mix over ladder levels 0 … ``level``; :meth:`raise_level`
  widens it (the training callback calls it when the recent success rate is high enough); with
  ``extra`` scenarios, half the episodes are drawn from those instead.

Switching scenarios per episode costs no map building: a scenario (map, clearance and laser
fields) is built once per process (``resolve_scenario``, the buildings' own cache), and the
learning envs over it — each with its chair's pymunk world, about 0.1 s and 2 MB to build for a
building floor — wait in a pool between episodes (:func:`take_env`, :func:`give_env`). A mix
holds one env at a time, so the eight mixes of a training run, which share one pool, need about
one env per scenario however many scenarios they draw from (``benchmarks/rl_world_switch.py``
measures the reset cost). A pool belongs to one vector env (``pool``, a name): a reused pymunk
space solves contacts differently from a new one, so two runs in one process must not hand envs
to each other, or the same seed would no longer give the same run.
"""

from __future__ import annotations

import itertools
import json
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from trax_gym.agents.base import Prior
from trax_gym.agents.localized import LocalizedPose
from trax_gym.rl.observation import LearningObservation, check_action_box

DEFAULT_ACTION_LOW = (0.0, -0.15)
DEFAULT_ACTION_HIGH = (0.20, 0.15)


def make_trax_env(scenario: str) -> gym.Env:
    """A registered scenario (``LTurn``, ``Ladder07``) or a scenario file, with its time limit."""
    if scenario.endswith((".yaml", ".yml")):
        from trax_gym.envs import make_scenario

        return make_scenario(scenario)
    import trax_gym  # noqa: F401 - registers the ids

    return gym.make(f"trax_gym/{scenario}-v0")


def check_scenarios(names) -> None:
    """Raise ValueError naming any scenario that is neither registered nor an existing file
    (set names such as ``buildings-train`` expand first, see :mod:`trax_gym.rl.targets`)."""
    import trax_gym  # noqa: F401 - registers the ids
    from trax_gym.rl.targets import expand

    for name in expand(names):
        if name.endswith((".yaml", ".yml")):
            if not Path(name).is_file():
                raise ValueError(f"scenario file {name!r} does not exist")
        elif f"trax_gym/{name}-v0" not in gym.registry:
            from trax_gym.envs.registry import shipped_scenarios

            known = ", ".join(sorted(shipped_scenarios()))
            raise ValueError(
                f"unknown scenario {name!r}; shipped: {known}, Ladder00…Ladder59, or a YAML file"
            )


def to_chair_action(action, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """[−1, 1]² → the box [low, high] in chair units (clipped first)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return low + 0.5 * (a + 1.0) * (high - low)


class LearningEnv(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """One TraxEnv seen through the learning observation, with the action in [−1, 1]²."""

    def __init__(
        self,
        env: gym.Env,
        action_low: Sequence[float] = DEFAULT_ACTION_LOW,
        action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
        observation: str = "v1",
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, action_low=action_low, action_high=action_high, observation=observation
        )
        gym.Wrapper.__init__(self, env)
        self.low = np.asarray(action_low, dtype=np.float64)
        self.high = np.asarray(action_high, dtype=np.float64)
        check_action_box(self.low, self.high, env.action_space)
        prior = Prior.from_scenario(env.unwrapped.scenario)  # type: ignore[attr-defined]
        self.features = LearningObservation(prior, self.low, self.high, observation)
        self.observation_space = self.features.space
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.features.reset()
        return self.features(obs), info

    def step(self, action):
        command = to_chair_action(action, self.low, self.high)
        self.features.record(command)
        obs, reward, terminated, truncated, info = self.env.step(command.astype(np.float32))
        return self.features(obs), reward, terminated, truncated, info


POOL_LIMIT = 400
"""Idle learning envs kept per process (the least recently returned go first): enough for one
per world of the buildings train split and a few to spare, about 1 GB at most."""
_POOL: OrderedDict[str, list[gym.Env]] = OrderedDict()
_POOL_NAMES = itertools.count()


def new_pool() -> str:
    """A pool name not used before in this process."""
    return f"pool-{next(_POOL_NAMES)}"


def _pool_key(scenario: str, settings: dict[str, Any], pool: str) -> str:
    return json.dumps([pool, scenario, settings], sort_keys=True, default=str)


class LocalizedObservation(gym.Wrapper):
    """A TraxEnv's observation with the map-localised pose and the path features of it
    (:class:`~trax_gym.agents.localized.LocalizedPose`, from the observation and the nominal
    prior only): what a policy whose card says ``localized`` sees at test time."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.localized = LocalizedPose(Prior.from_scenario(env.unwrapped.scenario))  # type: ignore[attr-defined]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.localized.reset()
        return self.localized(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.localized(obs), reward, terminated, truncated, info


def make_learning_env(
    scenario: str,
    *,
    action_low: Sequence[float] = DEFAULT_ACTION_LOW,
    action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
    observation: str = "v1",
    randomise: dict[str, Any] | None = None,
    localized: bool = False,
) -> LearningEnv:
    """A new learning env on ``scenario``; ``randomise`` (a :class:`~trax_gym.rl.randomise.
    Randomisation` mapping) draws a chair per episode where it is enabled; ``localized``: the
    observation's pose is the map-localised one (:class:`LocalizedObservation`)."""
    env = make_trax_env(scenario)
    if randomise and randomise.get("enabled"):
        from trax_gym.rl.randomise import DomainRandomisation

        env = DomainRandomisation(env, randomise)
    if localized:
        env = LocalizedObservation(env)
    return LearningEnv(env, action_low, action_high, observation)


def take_env(scenario: str, settings: dict[str, Any], pool: str) -> LearningEnv:
    """An idle learning env on ``scenario`` with ``settings`` (:func:`make_learning_env`'s
    keywords) from ``pool``, or a new one."""
    idle = _POOL.get(_pool_key(scenario, settings, pool))
    if idle:
        return idle.pop()  # type: ignore[return-value]
    return make_learning_env(scenario, **settings)


def give_env(scenario: str, settings: dict[str, Any], env: gym.Env, pool: str) -> None:
    """Return an env that :func:`take_env` gave out; the pools keep at most ``POOL_LIMIT``."""
    key = _pool_key(scenario, settings, pool)
    _POOL.setdefault(key, []).append(env)
    _POOL.move_to_end(key)
    while sum(len(v) for v in _POOL.values()) > POOL_LIMIT:
        oldest = next(iter(_POOL))
        _POOL[oldest].pop(0).close()
        if not _POOL[oldest]:
            del _POOL[oldest]


def drop_pool(pool: str | None = None) -> None:
    """Close the idle envs of ``pool`` (of every pool: None)."""
    prefix = json.dumps([pool])[:-1] + "," if pool is not None else ""
    for key in [k for k in _POOL if k.startswith(prefix)]:
        for env in _POOL.pop(key):
            env.close()


class ScenarioMix(gym.Env):
    """One scenario per episode, drawn uniformly from ``scenarios`` (names or files).

    ``randomise``: the per-episode chair (:class:`~trax_gym.rl.randomise.Randomisation`'s fields);
    off by default. ``pool``: the name of the pool the envs of the scenarios come from, shared
    by the mixes of one vector env (module docstring); by default the mix's own.
    """

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        scenarios: Sequence[str],
        action_low: Sequence[float] = DEFAULT_ACTION_LOW,
        action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
        observation: str = "v1",
        randomise: dict[str, Any] | None = None,
        pool: str | None = None,
    ):
        if not scenarios:
            raise ValueError("a scenario mix needs at least one scenario")
        self.pool = pool or new_pool()
        self.scenarios = list(scenarios)
        self._kwargs: dict[str, Any] = {
            "action_low": tuple(action_low),
            "action_high": tuple(action_high),
            "observation": observation,
            "randomise": dict(randomise) if randomise else None,
        }
        self.current = self.scenarios[0]
        self._active: LearningEnv | None = take_env(self.current, self._kwargs, self.pool)
        self.observation_space = self._active.observation_space
        self.action_space = self._active.action_space

    def _env(self, name: str) -> LearningEnv:
        """The env of ``name``, held until the next episode is on another scenario."""
        if self._active is not None and self.current == name:
            return self._active
        if self._active is not None:
            give_env(self.current, self._kwargs, self._active, self.pool)
        self._active = take_env(name, self._kwargs, self.pool)
        self.current = name
        return self._active

    def choices(self) -> list[str]:
        """The scenarios the next episode is drawn from."""
        return self.scenarios

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        choices = self.choices()
        name = choices[int(self.np_random.integers(len(choices)))]
        env_seed = int(self.np_random.integers(2**31 - 1))
        obs, info = self._env(name).reset(seed=env_seed, options=options)
        info["scenario"] = self.current
        return obs, info

    def step(self, action):
        if self._active is None:
            raise RuntimeError("step() after close(): make a new env")
        obs, reward, terminated, truncated, info = self._active.step(action)
        info["scenario"] = self.current
        return obs, reward, terminated, truncated, info

    def close(self):
        """Close the env in use and the idle envs of the pool (the vector env is done)."""
        if self._active is not None:
            self._active.close()
            self._active = None
        drop_pool(self.pool)


class LadderCurriculum(ScenarioMix):
    """The ladder as a curriculum: episodes on levels 0 … ``level`` (half of them on the newest
    ``window`` levels), widened one level at a time by :meth:`raise_level`. With ``extra``
    scenarios (e.g. the buildings train split), half of all episodes are on one of those."""

    def __init__(
        self,
        *,
        level: int = 0,
        top: int = 49,
        window: int = 3,
        extra: Sequence[str] = (),
        **kwargs: Any,
    ):
        from trax_gym.scenarios.ladder import LADDER_LEVELS

        if not 0 <= level <= top < LADDER_LEVELS:
            raise ValueError(f"need 0 <= level <= top < {LADDER_LEVELS} (got {level}, {top})")
        super().__init__([f"Ladder{k:02d}" for k in range(top + 1)], **kwargs)
        self.level, self.top, self.window = level, top, window
        self.extra = list(extra)

    def choices(self) -> list[str]:
        if self.extra and self.np_random.random() < 0.5:
            return self.extra
        ladder = self.scenarios[: self.top + 1]
        frontier = ladder[max(0, self.level - self.window + 1) : self.level + 1]
        if self.np_random.random() < 0.5:
            return frontier
        return ladder[: self.level + 1]

    def raise_level(self) -> int:
        """Open the next level (up to ``top``); returns the new level."""
        self.level = min(self.level + 1, self.top)
        return self.level

    def set_level(self, level: int) -> None:
        self.level = max(0, min(int(level), self.top))
