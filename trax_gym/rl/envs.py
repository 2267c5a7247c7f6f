"""Environments for learning: the learning observation and a [−1, 1] action over TraxEnv,
scenario mixes, and the difficulty ladder as a curriculum.

* :class:`LearningEnv` wraps one TraxEnv: the action in [−1, 1]² is mapped linearly onto the
  policy's action box in chair units (a sub-box of the env's: by default u1 ≤ 0.20, about
  0.9 m/s, because nothing in a 1–2 m corridor needs the chair's 2.8 m/s top speed) and the
  observation is a :mod:`~trax_gym.rl.observation` vector.
* :class:`ScenarioMix` draws one scenario per episode from a list (the same spaces throughout).
* :class:`LadderCurriculum` is a mix over ladder levels 0 … ``level``; :meth:`raise_level`
  widens it (the training callback calls it when the recent success rate is high enough).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from trax_gym.agents.base import Prior
from trax_gym.rl.observation import LearningObservation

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
    """Raise ValueError naming any scenario that is neither registered nor an existing file."""
    import trax_gym  # noqa: F401 - registers the ids

    for name in names:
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
        inner = env.action_space
        assert isinstance(inner, spaces.Box)
        if not (np.all(self.low >= inner.low - 1e-9) and np.all(self.high <= inner.high + 1e-9)):
            raise ValueError(
                f"action box {self.low.tolist()}…{self.high.tolist()} must lie inside the env's "
                f"{inner.low.tolist()}…{inner.high.tolist()}"
            )
        if not np.all(self.high > self.low):
            raise ValueError("action_high must exceed action_low in both components")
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


class ScenarioMix(gym.Env):
    """One scenario per episode, drawn uniformly from ``scenarios`` (names or files)."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        scenarios: Sequence[str],
        action_low: Sequence[float] = DEFAULT_ACTION_LOW,
        action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
        observation: str = "v1",
    ):
        if not scenarios:
            raise ValueError("a scenario mix needs at least one scenario")
        self.scenarios = list(scenarios)
        self._kwargs = {
            "action_low": action_low,
            "action_high": action_high,
            "observation": observation,
        }
        self._envs: dict[str, LearningEnv] = {}
        first = self._env(self.scenarios[0])
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        self.current = self.scenarios[0]

    def _env(self, name: str) -> LearningEnv:
        if name not in self._envs:
            self._envs[name] = LearningEnv(make_trax_env(name), **self._kwargs)  # type: ignore[arg-type]
        return self._envs[name]

    def choices(self) -> list[str]:
        """The scenarios the next episode is drawn from."""
        return self.scenarios

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        choices = self.choices()
        self.current = choices[int(self.np_random.integers(len(choices)))]
        env_seed = int(self.np_random.integers(2**31 - 1))
        obs, info = self._env(self.current).reset(seed=env_seed, options=options)
        info["scenario"] = self.current
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self._env(self.current).step(action)
        info["scenario"] = self.current
        return obs, reward, terminated, truncated, info

    def close(self):
        for env in self._envs.values():
            env.close()


class LadderCurriculum(ScenarioMix):
    """The ladder as a curriculum: episodes on levels 0 … ``level`` (half of them on the newest
    ``window`` levels), widened one level at a time by :meth:`raise_level`."""

    def __init__(self, *, level: int = 0, top: int = 49, window: int = 3, **kwargs: Any):
        from trax_gym.scenarios.ladder import LADDER_LEVELS

        if not 0 <= level <= top < LADDER_LEVELS:
            raise ValueError(f"need 0 <= level <= top < {LADDER_LEVELS} (got {level}, {top})")
        super().__init__([f"Ladder{k:02d}" for k in range(top + 1)], **kwargs)
        self.level, self.top, self.window = level, top, window

    def choices(self) -> list[str]:
        frontier = self.scenarios[max(0, self.level - self.window + 1) : self.level + 1]
        if self.np_random.random() < 0.5:
            return frontier
        return self.scenarios[: self.level + 1]

    def raise_level(self) -> int:
        """Open the next level (up to ``top``); returns the new level."""
        self.level = min(self.level + 1, self.top)
        return self.level

    def set_level(self, level: int) -> None:
        self.level = max(0, min(int(level), self.top))
