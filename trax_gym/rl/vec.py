"""SB3VecEnv: stable-baselines3's ``VecEnv`` over :class:`~trax_gym.envs.vector.TraxVectorEnv`.

The adapter that lets PPO and SAC train on n chairs of one scenario in one process: what
``DummyVecEnv([ScenarioMix([name])] * n)`` gives (the learning observation and the [−1, 1]
action of :class:`~trax_gym.rl.envs.LearningEnv`, the per-episode seeds of
:class:`~trax_gym.rl.envs.ScenarioMix`), without n Python env stacks: the chairs step in the
vector env, and the ``v1`` feature vectors of all of them come from one compiled call.

It follows SB3's VecEnv conventions: ``reset()`` returns the observations only and uses the seeds
given to ``seed()`` (env i gets seed + i, once); ``step_wait`` returns float32 rewards, done
flags and one info dict per env with ``is_success``, ``TimeLimit.truncated`` and, for an env that
ended, ``terminal_observation`` (the next episode's first observation is in the returned batch).
Each episode's chair seed is drawn, as ScenarioMix draws it, from a generator seeded by the
env's reset seed, so a run on this adapter sees the very episodes — observations, rewards and
dones bit for bit — of the same run on ``DummyVecEnv`` (``tests/test_rl_vec.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from trax_gym.agents.base import Prior
from trax_gym.envs.vector import TraxVectorEnv
from trax_gym.maps.path import segment_frame_core, switch_segment_core
from trax_gym.rl.envs import DEFAULT_ACTION_HIGH, DEFAULT_ACTION_LOW
from trax_gym.rl.observation import (
    CHECKPOINT_SCALE,
    LASER_SCALE,
    REMAINING_SCALE,
    SECTORS,
    LearningObservation,
    check_action_box,
)


@njit(cache=True)
def v1_kernel(
    rows,
    pose,
    velocity,
    laser,
    frames,
    circles,
    theta_ref,
    checkpoints,
    segment_lengths,
    remaining_after,
    sector_starts,
    wheelbase,
    low,
    high,
    last_command,
    segment,
    out,
):
    """The ``v1`` vectors (:class:`LearningObservation`) of the envs in ``rows`` from their
    TraxEnv observations (float32 pose [n, 3], velocity [n, 2], laser [n, beams]), switching
    each env's tracked ``segment`` first (§5.2); into ``out`` [n, 32] float32. (The float32
    inputs are widened with ``np.float64``: numba's ``float()`` keeps a float32 a float32, and
    its trigonometry would then run in single precision.)"""
    beams = laser.shape[1]
    n_checkpoints = checkpoints.shape[0]
    for r in range(rows.shape[0]):
        i = rows[r]
        x, y, th = np.float64(pose[i, 0]), np.float64(pose[i, 1]), np.float64(pose[i, 2])
        seg = switch_segment_core(frames, circles, segment[i], x, y)
        segment[i] = seg
        for j in range(SECTORS):
            end = sector_starts[j + 1] if j + 1 < SECTORS else beams
            m = math.inf
            for b in range(sector_starts[j], end):
                m = min(m, min(np.float64(laser[i, b]), LASER_SCALE))
            out[i, j] = m / LASER_SCALE
        v, kappa = np.float64(velocity[i, 0]), np.float64(velocity[i, 1])
        out[i, 19] = v
        out[i, 20] = kappa * wheelbase
        along, dl = segment_frame_core(frames, seg, x, y)
        out[i, 21] = max(-2.0, min(2.0, dl))
        dth = th - theta_ref[seg]
        out[i, 22], out[i, 23] = math.sin(dth), math.cos(dth)
        c, s = math.cos(th), math.sin(th)
        for k in range(2):
            index = seg + 1 if k == 0 else min(seg + 2, n_checkpoints - 1)
            dx, dy = checkpoints[index, 0] - x, checkpoints[index, 1] - y
            bx = (c * dx + s * dy) / CHECKPOINT_SCALE
            by = (-s * dx + c * dy) / CHECKPOINT_SCALE
            out[i, 24 + 2 * k] = min(max(bx, -2.0), 2.0)
            out[i, 25 + 2 * k] = min(max(by, -2.0), 2.0)
        out[i, 28] = 1.0 if seg + 1 == n_checkpoints - 1 else 0.0
        left = max(segment_lengths[seg] - max(along, 0.0), 0.0)
        out[i, 29] = min((left + remaining_after[seg]) / REMAINING_SCALE, 2.0)
        for k in range(2):
            out[i, 30 + k] = 2.0 * (last_command[i, k] - low[k]) / (high[k] - low[k]) - 1.0


OBSERVATIONS = ("v1", "raw", "dict")
"""What the adapter's observations are: the learning vectors ``v1`` and ``raw``
(:mod:`trax_gym.rl.observation`), or ``dict``, TraxEnv's own Dict (for ``MultiInputPolicy``)."""


class SB3VecEnv(VecEnv):
    """n chairs of one scenario for stable-baselines3 (see the module).

    ``venv``: a :class:`TraxVectorEnv` (its ``reseed`` is taken over); ``action_low`` /
    ``action_high``: the policy's action box in chair units (the actions are in [−1, 1]² in
    every case); ``observation``: one of :data:`OBSERVATIONS`; ``name``: the scenario's name
    in the infos (``info["scenario"]``, as ScenarioMix writes it).
    """

    def __init__(
        self,
        venv: TraxVectorEnv,
        action_low: Sequence[float] = DEFAULT_ACTION_LOW,
        action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
        observation: str = "v1",
        name: str | None = None,
    ):
        self.venv = venv
        self.low = np.asarray(action_low, dtype=np.float64)
        self.high = np.asarray(action_high, dtype=np.float64)
        check_action_box(self.low, self.high, venv.single_action_space)
        scenario = venv.scenario
        self.name = name or scenario.name
        if observation not in OBSERVATIONS:
            raise ValueError(f"unknown observation {observation!r}; known: {OBSERVATIONS}")
        self.observation = observation
        self.features = LearningObservation(
            Prior.from_scenario(scenario),
            self.low,
            self.high,
            "v1" if observation == "dict" else observation,
        )
        n = venv.num_envs
        space = venv.single_observation_space if observation == "dict" else self.features.space
        super().__init__(n, space, spaces.Box(-1.0, 1.0, (2,), np.float32))
        path = scenario.path
        self._frames = np.ascontiguousarray(path.frames)
        self._circles = np.ascontiguousarray(path.circles)
        self._theta_ref = np.ascontiguousarray(path.theta_ref, dtype=float)
        self._checkpoints = np.array([(cp.x, cp.y) for cp in path.checkpoints], dtype=float)
        self._segment_lengths = np.ascontiguousarray(path.segment_lengths, dtype=float)
        self._remaining_after = np.ascontiguousarray(self.features._remaining_after, dtype=float)
        self._sector_starts = np.ascontiguousarray(self.features._bounds, dtype=np.int64)
        self._wheelbase = float(self.features.wheelbase)
        self._first_command = np.array([self.low[0], 0.5 * (self.low[1] + self.high[1])])
        self._segment = np.zeros(n, dtype=np.int64)
        self._last_command = np.tile(self._first_command, (n, 1))
        self._out: np.ndarray | dict[str, np.ndarray]
        if observation == "dict":
            self._out = {key: value.copy() for key, value in venv._obs.items()}
        else:
            shape = self.observation_space.shape
            assert shape is not None
            self._out = np.zeros((n, *shape), dtype=np.float32)
        self._all = np.arange(n, dtype=np.int64)
        self._mix: list[np.random.Generator | None] = [None] * n
        self._actions: np.ndarray | None = None
        venv.reseed = self._episode_seed

    # -- seeds as ScenarioMix draws them -----------------------------------------------------------

    def _episode_seed(self, i: int) -> int:
        """The chair seed of env i's next episode: ScenarioMix.reset's draws from its generator
        (the scenario's index among one, then the env seed)."""
        rng = self._mix[i]
        if rng is None:  # never seeded: fresh entropy, as gym.Env's np_random
            rng = self._mix[i] = np.random.default_rng()
        rng.integers(1)
        return int(rng.integers(2**31 - 1))

    # -- observations ------------------------------------------------------------------------------

    def _observe(self, rows: np.ndarray, obs: dict[str, np.ndarray]) -> None:
        """The observations of the envs in ``rows`` from the vector env's, into ``_out``."""
        out = self._out
        if isinstance(out, dict):
            for key, value in out.items():
                value[rows] = obs[key][rows]
            return
        if self.observation == "raw":
            raw = self.features._raw_space
            for i in rows.tolist():
                out[i] = np.concatenate([obs[key][i].ravel() for key in raw.spaces])
            return
        v1_kernel(
            rows,
            obs["pose"],
            obs["velocity"],
            obs["laser"],
            self._frames,
            self._circles,
            self._theta_ref,
            self._checkpoints,
            self._segment_lengths,
            self._remaining_after,
            self._sector_starts,
            self._wheelbase,
            self.low,
            self.high,
            self._last_command,
            self._segment,
            out,
        )

    def _emit(self):
        """A copy of all observations (an array, or SB3's dict of arrays)."""
        out = self._out
        if isinstance(out, dict):
            return {key: value.copy() for key, value in out.items()}
        return out.copy()

    def _row(self, i: int):
        """A copy of env i's observation."""
        out = self._out
        if isinstance(out, dict):
            return {key: value[i].copy() for key, value in out.items()}
        return out[i].copy()

    # -- VecEnv API --------------------------------------------------------------------------------

    def reset(self):
        seeds = self._seeds
        env_seeds = []
        for i in range(self.num_envs):
            if seeds[i] is not None:
                self._mix[i] = np.random.default_rng(seeds[i])
            env_seeds.append(self._episode_seed(i))
        obs, infos = self.venv.reset(seed=env_seeds)
        self._segment[:] = 0
        self._last_command[:] = self._first_command
        self._observe(self._all, obs)
        self.reset_infos = [
            {"is_success": bool(infos["is_success"][i]), "scenario": self.name}
            for i in range(self.num_envs)
        ]
        self._reset_seeds()
        self._reset_options()
        return self._emit()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        a = np.clip(np.asarray(self._actions, dtype=np.float64), -1.0, 1.0)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        commands = self.low + 0.5 * (a + 1.0) * (self.high - self.low)  # to_chair_action
        self._actions = None
        obs, rewards, terminated, truncated, infos = self.venv.step(commands.astype(np.float32))
        self._last_command[:] = commands
        dones = terminated | truncated
        ended = np.flatnonzero(dones)
        if ended.size:
            final = infos["final_obs"]
            before = {key: value.copy() for key, value in obs.items()}
            for i in ended.tolist():
                for key, value in final[i].items():
                    before[key][i] = value
            self._observe(self._all, before)
            terminal = {i: self._row(i) for i in ended.tolist()}
            self._segment[ended] = 0
            self._last_command[ended] = self._first_command
            self._observe(ended, obs)
        else:
            self._observe(self._all, obs)
        success = infos["is_success"]
        out: list[dict[str, Any]] = []
        term, trunc = terminated.tolist(), truncated.tolist()
        for i in range(self.num_envs):
            info: dict[str, Any] = {
                "is_success": bool(success[i]),
                "scenario": self.name,
                "TimeLimit.truncated": trunc[i] and not term[i],
            }
            out.append(info)
        for i in ended.tolist():
            out[i]["is_success"] = bool(infos["final_info"]["is_success"][i])
            out[i]["terminal_observation"] = terminal[i]
            self.reset_infos[i] = {"is_success": bool(success[i]), "scenario": self.name}
        return self._emit(), rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        gym.logger.warn("SB3VecEnv does not render")
        return [None] * self.num_envs

    def _targets(self, indices: VecEnvIndices) -> list[Any]:
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of each chair's TraxEnv."""
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        return [
            getattr(env, method_name)(*method_args, **method_kwargs)
            for env in self._targets(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No gymnasium wrappers: the time limit and the learning observation are the vector
        env's and this adapter's own."""
        return [False] * len(list(self._get_indices(indices)))


def make_sb3_vec(
    scenario: str,
    n: int,
    *,
    action_low: Sequence[float] = DEFAULT_ACTION_LOW,
    action_high: Sequence[float] = DEFAULT_ACTION_HIGH,
    observation: str = "v1",
) -> SB3VecEnv:
    """``SB3VecEnv`` over ``trax_gym.make_vec(scenario, n)`` (a registered name or a file)."""
    from trax_gym.envs.vector import make_vec

    return SB3VecEnv(
        make_vec(scenario, n),
        action_low,
        action_high,
        observation,
        name=scenario,
    )
