"""SB3VecEnv (trax_gym.rl.vec): stable-baselines3's VecEnv conventions over the vector env, the
very episodes of the DummyVecEnv stack it replaces, and PPO and SAC training on it."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from trax_gym.rl.envs import ScenarioMix
from trax_gym.rl.train import TrainConfig, make_model, make_vec_env, uses_vector_env
from trax_gym.rl.vec import SB3VecEnv, make_sb3_vec


@pytest.mark.parametrize(("name", "observation"), [("ChairsInCorridor", "v1"), ("LTurn", "raw")])
def test_the_adapter_gives_the_dummy_vec_env_episodes_bit_for_bit(name, observation):
    n = 3
    old = DummyVecEnv([lambda: ScenarioMix([name], observation=observation)] * n)
    new = make_sb3_vec(name, n, observation=observation)
    assert isinstance(new, VecEnv)
    assert new.observation_space == old.observation_space
    assert new.action_space == old.action_space
    assert old.seed(3) == new.seed(3)
    assert np.array_equal(old.reset(), new.reset())
    rng = np.random.default_rng(1)
    ends = 0
    for k in range(150):
        if k % 15 == 0:  # full speed, hard turns (some beyond the box): walls end episodes
            steer = rng.uniform(-1.3, 1.3, size=n)
        actions = np.column_stack((rng.uniform(0.8, 1.2, size=n), steer)).astype(np.float32)
        old.step_async(actions)
        new.step_async(actions)
        o1, r1, d1, i1 = old.step_wait()
        o2, r2, d2, i2 = new.step_wait()
        assert np.array_equal(o1, o2)
        assert np.array_equal(r1, r2) and r2.dtype == r1.dtype == np.float32
        assert np.array_equal(d1, d2)
        for i in range(n):
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
            assert i1[i]["is_success"] == i2[i]["is_success"]
            assert i2[i]["scenario"] == name
            assert ("terminal_observation" in i2[i]) == bool(d1[i])
            if d1[i]:
                ends += 1
                assert np.array_equal(i1[i]["terminal_observation"], i2[i]["terminal_observation"])
    assert ends >= 3
    assert new.get_attr("render_mode") == [None] * n
    assert new.env_is_wrapped(DummyVecEnv) == [False] * n
    new.close()


def small_config(**over):
    kwargs = {"n_steps": 32, "batch_size": 64, "n_epochs": 2, "learning_rate": 1e-3}
    base = {
        "algo": "ppo",
        "target": ("StraightCorridor",),
        "n_envs": 4,
        "algo_kwargs": kwargs,
        "eval_freq": 10**6,
    }
    return TrainConfig(**(base | over))


@pytest.mark.slow
def test_ppo_on_the_vector_env_learns_exactly_as_on_the_dummy_vec_env():
    """Two PPO iterations, the same seed: the same policy parameters to the last bit."""
    config = small_config(seed=5)
    params = []
    for dummy in (False, True):
        venv = make_vec_env(config, dummy=dummy)
        assert isinstance(venv.venv, DummyVecEnv if dummy else SB3VecEnv)
        model = make_model(config, venv, None)
        model.learn(2 * 32 * 4)
        params.append([p.detach().numpy().copy() for p in model.policy.parameters()])
        venv.close()
    assert all(np.array_equal(a, b) for a, b in zip(*params))


def test_sac_trains_on_the_adapter_with_terminal_observations():
    venv = make_sb3_vec("StraightCorridor", 2)
    model = SAC(
        "MlpPolicy",
        venv,
        learning_starts=40,
        batch_size=16,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [16, 16]},
    )
    model.learn(80)
    assert model.num_timesteps >= 80
    assert model.replay_buffer.size() >= 40
    venv.close()


def test_train_uses_the_vector_env_for_one_scenario_only():
    assert uses_vector_env(small_config())
    assert not uses_vector_env(small_config(), subprocess=True)
    assert not uses_vector_env(small_config(target=("StraightCorridor", "LTurn")))
    assert not uses_vector_env(small_config(target=("ladder",)))
    assert not uses_vector_env(small_config(), scenarios=["LTurn"])  # evaluation


def test_dict_observations_are_the_raw_ones_unflattened_and_train_a_multi_input_ppo():
    """``dict``: TraxEnv's own observations (SB3's dict of arrays, terminal ones as dicts),
    the values the ``raw`` adapter — equal to the DummyVecEnv stack above — flattens."""
    from stable_baselines3 import PPO

    raw, named = (
        make_sb3_vec("LTurn", 2, observation="raw"),
        make_sb3_vec("LTurn", 2, observation="dict"),
    )
    assert named.observation_space == named.venv.single_observation_space
    keys = list(named.observation_space.spaces)

    def flat(obs):
        return np.concatenate([np.asarray(obs[k]).reshape(obs[k].shape[0], -1) for k in keys], 1)

    raw.seed(4)
    named.seed(4)
    assert np.array_equal(raw.reset(), flat(named.reset()))
    ends = 0
    for k in range(120):
        if k % 15 == 0:
            steer = np.full(2, 1.3 if k % 30 else -1.3)
        actions = np.column_stack((np.ones(2), steer)).astype(np.float32)
        raw.step_async(actions)
        named.step_async(actions)
        o1, r1, d1, i1 = raw.step_wait()
        o2, r2, d2, i2 = named.step_wait()
        assert np.array_equal(o1, flat(o2)) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for i in np.flatnonzero(d1):
            ends += 1
            final = {key: value[None] for key, value in i2[i]["terminal_observation"].items()}
            assert np.array_equal(i1[i]["terminal_observation"], flat(final)[0])
    assert ends >= 1
    model = PPO("MultiInputPolicy", named, n_steps=16, batch_size=16, n_epochs=1, device="cpu")
    model.learn(32)
    assert model.num_timesteps >= 32
    with pytest.raises(ValueError, match="unknown observation 'v9'"):
        make_sb3_vec("LTurn", 1, observation="v9")
