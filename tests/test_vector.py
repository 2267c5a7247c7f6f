"""The vector env (trax_gym.make_vec): Gymnasium's VectorEnv API, and exactly the episodes of n
separate ``gymnasium.make`` envs with the same seeds, bit for bit, across autoresets."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import trax_gym
from trax_gym.chair.base import ControlError
from trax_gym.envs.registry import shipped_scenarios
from trax_gym.envs.trax_env import resolve_scenario
from trax_gym.envs.vector import TraxVectorEnv
from trax_gym.scenarios import Scenario


def drive_both(name, n: int, steps: int, seeds, *, limit: int | None = None, seed=0):
    """Step make_vec and n gymnasium.make envs with the same random actions (some outside the
    action box); assert every observation, reward, termination and truncation equal; return
    counts of the ends, terminations, truncations and successes. ``name``: a registered
    scenario's name or a Scenario."""
    kwargs = {} if limit is None else {"max_episode_steps": limit}
    venv = trax_gym.make_vec(name, n, **kwargs)
    if isinstance(name, Scenario):
        kwargs.setdefault("max_episode_steps", name.max_episode_steps)
        envs = [gym.make("trax_gym/Scenario-v0", scenario=name, **kwargs) for _ in range(n)]
    else:
        envs = [gym.make(f"trax_gym/{name}-v0", **kwargs) for _ in range(n)]
    obs, infos = venv.reset(seed=seeds)
    for i, env in enumerate(envs):
        o, info = env.reset(seed=seeds[i])
        for key in o:
            assert np.array_equal(obs[key][i], o[key]), key
        assert infos["progress"][i] == info["progress"]
    rng = np.random.default_rng(seed)
    counts = {"ends": 0, "terminated": 0, "truncated": 0, "success": 0}
    for _ in range(steps):
        actions = rng.uniform([-0.05, -0.2], [0.35, 0.2], size=(n, 2)).astype(np.float32)
        obs, rewards, terminations, truncations, infos = venv.step(actions)
        for i, env in enumerate(envs):
            o, r, terminated, truncated, info = env.step(actions[i])
            assert rewards[i] == r
            assert terminations[i] == terminated and truncations[i] == truncated
            if terminated or truncated:
                counts["ends"] += 1
                counts["terminated"] += terminated
                counts["truncated"] += truncated
                counts["success"] += info["is_success"]
                assert infos["_final_obs"][i]
                final = infos["final_obs"][i]
                for key in o:
                    assert np.array_equal(final[key], o[key]), key
                for key in ("is_success", "collision", "progress", "cross_track", "time"):
                    assert infos["final_info"][key][i] == info[key], key
                final_pose = infos["final_info"]["true_pose"][i]
                np.testing.assert_array_equal(final_pose, info["true_pose"])
                o, info = env.reset()  # SAME_STEP: row i is the next episode's first step
            else:
                assert not infos["_final_obs"][i] if "_final_obs" in infos else True
                assert infos["reward_terms"]["progress"][i] == info["reward_terms"]["progress"]
            for key in o:
                assert np.array_equal(obs[key][i], o[key]), key
            assert infos["segment"][i] == info["segment"]
            assert infos["true_segment"][i] == info["true_segment"]
    venv.close()
    return counts


def test_make_vec_gives_the_episodes_of_separate_envs_bit_for_bit():
    """ChairsInCorridor: random obstacles, laser noise, contacts ending episodes; the vector
    env's one compiled call for the scans, observations and rewards equals TraxEnv's path."""
    counts = drive_both("ChairsInCorridor", 3, 160, [5, 17, 40])
    assert counts["terminated"] >= 3  # autoresets happened, after contacts


def test_pushed_obstacles_are_scanned_where_they_are_now():
    """Movable obstacles: their outlines move with pymunk's steps, gathered again each step."""
    base = resolve_scenario("ChairsInCorridor")
    assert base.random_obstacles is not None
    scenario = dataclasses.replace(
        base, random_obstacles=dataclasses.replace(base.random_obstacles, movable=True)
    )
    counts = drive_both(scenario, 2, 120, [5, 40], seed=2)
    assert counts["ends"] >= 1


def test_the_time_limit_truncates_as_gymnasium_make_does():
    counts = drive_both("StraightCorridor", 2, 90, [1, 2], limit=25, seed=3)
    assert counts["truncated"] >= 2


def test_the_vector_api_spaces_seeds_and_autoreset_mode():
    venv = trax_gym.make_vec("StraightCorridor", 3)
    assert isinstance(venv, gym.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert venv.num_envs == 3
    assert venv.action_space.shape == (3, 2)
    assert venv.observation_space["laser"].shape == (3, 181)
    single = gym.make("trax_gym/StraightCorridor-v0")
    assert venv.single_observation_space == single.observation_space
    assert venv.max_episode_steps == single.spec.max_episode_steps
    a, _ = venv.reset(seed=9)
    b, _ = venv.reset(seed=[9, 10, 11])
    c, _ = venv.reset(seed=[9, 10, 12])
    for key in a:
        assert np.array_equal(a[key], b[key])
    assert not np.array_equal(b["laser"][2], c["laser"][2])  # the laser noise of another seed
    assert venv.observation_space.contains(a)
    _, rewards, terminations, truncations, infos = venv.step(venv.action_space.sample())
    assert rewards.shape == terminations.shape == truncations.shape == (3,)
    assert infos["true_pose"].shape == (3, 3) and infos["_true_pose"].all()
    with pytest.raises(ValueError, match=r"a list of 3 seeds"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        venv.step(np.zeros((2, 2)))
    venv.close()
    with pytest.raises(RuntimeError, match="after close"):
        venv.step(np.zeros((3, 2)))


def test_a_non_finite_action_raises_before_any_chair_moves():
    venv = trax_gym.make_vec("StraightCorridor", 2)
    venv.reset(seed=0)
    venv.step(np.full((2, 2), [0.25, 0.0]))
    poses = [chair.world.chair_pose for chair in venv.chairs]
    with pytest.raises(ControlError, match="u2"):
        venv.step(np.array([[0.2, 0.0], [0.2, np.nan]]))
    assert [chair.world.chair_pose for chair in venv.chairs] == poses


def test_make_vec_takes_ids_names_files_and_rejects_the_rest(tmp_path):
    by_id = trax_gym.make_vec("trax_gym/LTurn-v0", 1)
    by_file = trax_gym.make_vec(shipped_scenarios()["LTurn"], 1)
    assert by_id.max_episode_steps == by_file.max_episode_steps == by_id.scenario.max_episode_steps
    assert trax_gym.make_vec("LTurn", 1, max_episode_steps=None).max_episode_steps is None
    with pytest.raises(ValueError, match="unknown scenario 'Nowhere'"):
        trax_gym.make_vec("Nowhere", 2)
    with pytest.raises(ValueError, match="not a simulated scenario"):
        trax_gym.make_vec("trax_gym/Hardware-v0", 1)
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        TraxVectorEnv("LTurn", 0)
