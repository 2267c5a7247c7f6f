"""Training for generalisation: the buildings-train target, domain randomisation (in range,
reproducible, changing the dynamics as the models say), observation v2's memory and its numpy
export, and the env pool that lets a mix switch worlds without rebuilding them."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import yaml

import trax_gym  # noqa: F401
from trax_gym.agents import Prior
from trax_gym.config import ConfigError
from trax_gym.rl import envs as rl_envs
from trax_gym.rl.envs import LadderCurriculum, LearningEnv, ScenarioMix, make_trax_env
from trax_gym.rl.observation import COMMAND_HISTORY, MOTION_HISTORY, V2_SIZE
from trax_gym.rl.randomise import DomainRandomisation, Randomisation, randomised_profile
from trax_gym.rl.targets import buildings_split, evenly, expand
from trax_gym.rl.train import TrainConfig, resolve_config
from trax_gym.scenarios.buildings import world_split, world_table
from trax_gym.vehicle import load_profile

LOW, HIGH = (0.0, -0.15), (0.20, 0.15)


# -- targets ---------------------------------------------------------------------------------------


def test_buildings_train_is_every_feasible_train_world_and_no_test_world():
    names = expand(["buildings-train"])
    table = world_table()
    train = [n for n, row in table.items() if row["split"] == "train"]
    assert len(train) == 250
    assert names == [n for n in train if table[n]["feasible"]]
    assert 200 <= len(names) < 250  # the infeasible ones are left out
    assert all(world_split(int(n[8:])) == "train" for n in names)
    test = buildings_split("test")
    assert not set(test) & set(names) and all(int(n[8:]) % 6 == 3 for n in test)
    # Sets mix with names, repeats once, ladder left to the curriculum.
    assert expand(["LTurn", "buildings-train", "ladder", "LTurn"]) == ["LTurn", *names]


def test_evenly_spreads_a_subset_over_the_list():
    names = [f"w{i}" for i in range(45)]
    picked = evenly(names, 12)
    assert len(picked) == 12 and picked[0] == "w0" and picked[-1] == "w44"
    assert len(set(picked)) == 12 and evenly(names, 100) == names


def test_train_configs_for_the_buildings_target():
    config = resolve_config("ppo", ["buildings-train"])
    assert config.observation == "v2" and config.randomise.enabled
    curve = config.curve()
    assert len(curve) == 12 and all(world_split(int(n[8:])) == "test" for n in curve)
    assert config.scenarios() == expand(["buildings-train"])
    with pytest.raises(ConfigError, match="evaluation only"):
        TrainConfig(algo="ppo", target=("buildings-test",))
    mixed = TrainConfig(algo="ppo", target=("ladder", "buildings-train"))
    assert mixed.ladder and mixed.key == "ladder+buildings-train"
    assert not resolve_config("ppo", ["StraightCorridor"]).randomise.enabled  # off by default


def test_a_ladder_with_extra_scenarios_draws_half_its_episodes_from_them():
    env = LadderCurriculum(level=0, top=3, extra=["StraightCorridor"])
    env.reset(seed=0)
    seen = [env.reset()[1]["scenario"] for _ in range(200)]
    share = seen.count("StraightCorridor") / len(seen)
    assert 0.4 < share < 0.6 and set(seen) == {"StraightCorridor", "Ladder00"}
    env.close()


# -- domain randomisation --------------------------------------------------------------------------


def test_bad_ranges_name_their_field():
    with pytest.raises(ConfigError, match=r"speed_gain.*low <= high"):
        Randomisation(speed_gain=(1.2, 0.8))
    with pytest.raises(ConfigError, match=r"dropout_probability.*within"):
        Randomisation(dropout_probability=(0.0, 0.9))
    with pytest.raises(ConfigError, match=r"randomise\.steering_delayz"):
        resolve_config("ppo", ["LTurn"], overrides={"randomise": {"steering_delayz": [0, 1]}})


def test_drawn_chairs_stay_in_their_ranges_and_keep_the_geometry():
    r = Randomisation(enabled=True)
    base = load_profile("trax")
    rng = np.random.default_rng(0)
    for _ in range(200):
        d = r.draw(rng)
        for name, value in d.items():
            field = name.removesuffix("_right").removesuffix("_left")
            lo, hi = getattr(r, field)
            assert lo <= value <= hi, name
        p = randomised_profile(base, d)
        assert p.geometry == base.geometry and p.rates == base.rates
        assert math.exp(p.speed.a1 - base.speed.a1) == pytest.approx(d["speed_gain"])
        # The tansig scaled: full lock scales, the dead-band edge stays a zero of the curve.
        assert p.steering.phi_left_max == pytest.approx(
            d["lock_scale_left"] * base.steering.phi_left_max
        )
        assert p.steering.phi_right_max == pytest.approx(
            d["lock_scale_right"] * base.steering.phi_right_max
        )
        assert p.steering.left.angle(base.steering.dead_band) == pytest.approx(0.0, abs=1e-9)
        assert p.steering.delay == d["steering_delay"]
        assert p.turn_slowdown.delay == (d["turn_delay"],) * 2
        assert p.truth.track_scale == pytest.approx(base.truth.track_scale * d["track_scale"])


def drive(randomisation, seed=3, steps=60, command=(0.15, 0.0), scenario="StraightCorridor"):
    env = DomainRandomisation(make_trax_env(scenario), randomisation)
    _, info = env.reset(seed=seed)
    drawn = info["randomised"]
    speeds, angles, poses = [], [], []
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(np.array(command, np.float32))
        speeds.append(info["true_speed"])
        angles.append(info["steering_angle"])
        poses.append(info["true_pose"])
        if terminated or truncated:
            break
    return drawn, np.array(speeds), np.array(angles), np.array(poses), obs


def test_the_draw_is_reproducible_from_the_seed_and_changes_with_it():
    on = Randomisation(enabled=True)
    a, _, _, pa, _ = drive(on, seed=5)
    b, _, _, pb, _ = drive(on, seed=5)
    c, _, _, pc, _ = drive(on, seed=6)
    assert a == b and a != c
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(pa, pc)
    # The chair's own per-drive draws are those of the unwrapped env (a stream of its own).
    env = make_trax_env("StraightCorridor")
    env.reset(seed=5)
    wrapped = DomainRandomisation(make_trax_env("StraightCorridor"), Randomisation())
    _, info = wrapped.reset(seed=5)
    assert info["randomised"] == {}  # off: nothing drawn, nothing changed
    assert wrapped.unwrapped.chair.drive == env.unwrapped.chair.drive


def test_the_speed_gain_scales_the_steady_speed():
    """K multiplies V(u1) (4.2): the steady speeds of two chairs are in the ratio of their K."""
    slow = Randomisation(enabled=True, speed_gain=(0.9, 0.9))
    fast = Randomisation(enabled=True, speed_gain=(1.1, 1.1))
    _, s_slow, *_ = drive(slow)
    _, s_fast, *_ = drive(fast)
    assert s_fast[-10:].mean() / s_slow[-10:].mean() == pytest.approx(1.1 / 0.9, rel=1e-6)


def test_the_lock_scale_and_the_steering_delay_change_the_steering():
    """Full left lock scales with the tansig (4.5); a longer delay starts the wheels later."""
    base = {"enabled": True, "steering_delay": (0.2, 0.2), "slew_rate": (0.8, 0.8)}
    _, _, full, *_ = drive(Randomisation(**base, lock_scale=(1.0, 1.0)), command=(0.12, 0.15))
    _, _, scaled, *_ = drive(Randomisation(**base, lock_scale=(0.9, 0.9)), command=(0.12, 0.15))
    phi_max = load_profile("trax").steering.phi_left_max
    assert full[-1] == pytest.approx(phi_max, rel=1e-9)  # at lock after 6 s
    assert scaled[-1] == pytest.approx(0.9 * phi_max, rel=1e-9)
    late = {**base, "steering_delay": (0.34, 0.34)}
    _, _, delayed, *_ = drive(Randomisation(**late), command=(0.12, 0.15), steps=10)
    _, _, prompt, *_ = drive(Randomisation(**base), command=(0.12, 0.15), steps=10)
    moving = lambda a: int(np.argmax(np.abs(a) > 0.05))  # noqa: E731 - first period turning
    assert moving(delayed) > moving(prompt)


def test_laser_dropouts_read_the_maximum_range():
    drop = Randomisation(enabled=True, dropout_probability=(0.4, 0.4))
    clean = Randomisation(enabled=True, dropout_probability=(0.0, 0.0))
    *_, obs_drop = drive(drop, steps=1)
    *_, obs_clean = drive(clean, steps=1)
    max_range = load_profile("trax").laser.max_range
    share = float(np.mean(obs_drop["laser"] == max_range))
    assert 0.25 < share < 0.55  # about 40 % of 181 beams (the 1.6 m corridor's walls are near)
    assert np.mean(obs_clean["laser"] == max_range) < 0.1


def test_a_mix_randomises_only_when_asked_and_the_benchmark_chair_is_the_profile():
    on = ScenarioMix(["StraightCorridor"], randomise={"enabled": True})
    off = ScenarioMix(["StraightCorridor"])
    _, info_on = on.reset(seed=0)
    _, info_off = off.reset(seed=0)
    assert info_on["randomised"] and "randomised" not in info_off
    assert off._active.unwrapped.chair.profile == load_profile("trax")
    on.close()
    off.close()


# -- observation v2 --------------------------------------------------------------------------------


def test_v2_is_v1_with_the_last_commands_and_motion_newest_first():
    v1 = LearningEnv(make_trax_env("LTurn"), LOW, HIGH, "v1")
    v2 = LearningEnv(make_trax_env("LTurn"), LOW, HIGH, "v2")
    x1, _ = v1.reset(seed=1)
    x2, _ = v2.reset(seed=1)
    assert x2.shape == (V2_SIZE,) == v2.observation_space.shape
    np.testing.assert_array_equal(x2[:32], x1)
    np.testing.assert_allclose(x2[32:50], np.tile([-1.0, 0.0], COMMAND_HISTORY))  # the stop
    np.testing.assert_array_equal(x2[50:], 0.0)  # at rest
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (30, 2)).astype(np.float32)
    frames = [x1]
    for k, a in enumerate(actions):
        x1, *_ = v1.step(a)
        x2, *_ = v2.step(a)
        np.testing.assert_array_equal(x2[:32], x1)
        stop = np.array([-1.0, 0.0])
        older = [actions[k - j] if k >= j else stop for j in range(1, COMMAND_HISTORY + 1)]
        want = np.concatenate(older)
        np.testing.assert_allclose(x2[32:50], want, atol=1e-6)
        motion = [frames[-j][19:21] for j in range(1, MOTION_HISTORY + 1) if len(frames) >= j]
        motion += [np.zeros(2)] * (MOTION_HISTORY - len(motion))
        np.testing.assert_allclose(x2[50:], np.concatenate(motion), atol=1e-6)
        frames.append(x1)


def test_a_v2_policy_exports_to_numpy_and_drives_the_same_as_the_env_loop(tmp_path):
    """The numpy actor matches torch to 1e-5 on recorded v2 observations, and a policy agent
    builds the same v2 vectors (histories included) as the learning env it was trained in."""
    import torch
    from stable_baselines3 import PPO

    from trax_gym.rl.agent import PolicyAgent
    from trax_gym.rl.envs import to_chair_action
    from trax_gym.rl.numpy_policy import NUMPY_FILE, export_numpy_policy

    env = LearningEnv(make_trax_env("LTurn"), LOW, HIGH, "v2")
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]})
    with torch.no_grad():  # a fresh PPO's mean action is ~0 (gain 0.01): make it steer
        model.policy.action_net.weight.mul_(100.0)
    actor = export_numpy_policy(model)
    actor.save(tmp_path / NUMPY_FILE)
    card = {"algo": "ppo", "observation": "v2", "action_low": list(LOW), "action_high": list(HIGH)}
    (tmp_path / "policy.yaml").write_text(yaml.safe_dump(card))
    obs, _ = env.reset(seed=2)
    raw = gym.make("trax_gym/LTurn-v0")
    raw_obs, _ = raw.reset(seed=2)
    agent = PolicyAgent(Prior.from_scenario(raw.unwrapped.scenario), tmp_path)
    agent.reset()
    seen, torch_actions = [], []
    for _ in range(80):
        seen.append(obs)
        torch_actions.append(model.predict(obs, deterministic=True)[0])
        action = actor.predict(obs)
        command = agent.act(raw_obs)  # the same actor on the agent's own v2 features
        np.testing.assert_allclose(
            command, to_chair_action(action, agent.low, agent.high), atol=1e-6
        )
        obs, _, terminated, truncated, _ = env.step(action)
        raw_obs, _, terminated, truncated, _ = raw.step(command)
        if terminated or truncated:
            break
    seen_arr, want = np.array(seen), np.array(torch_actions)
    assert np.abs(actor.predict(seen_arr) - want).max() <= 1e-5
    assert np.ptp(want[:, 1]) > 0.1  # the steering varies: a real comparison
    assert np.abs(seen_arr[:, 32:50]).max() > 0.1  # and the histories are in play


# -- the env pool ----------------------------------------------------------------------------------


def test_mixes_switch_worlds_without_building_envs_again(monkeypatch):
    """An env is built only when every env of its scenario is in use by another mix: per
    scenario, as many as the most mixes that were on it at once (not one per mix)."""
    rl_envs.drop_pool()
    built: list[str] = []
    make = rl_envs.make_learning_env

    def counting(scenario, **kwargs):
        built.append(scenario)
        return make(scenario, **kwargs)

    monkeypatch.setattr(rl_envs, "make_learning_env", counting)
    names = ["StraightCorridor", "LTurn", "Ladder00"]
    mixes = [ScenarioMix(names, pool="run") for _ in range(4)]
    peak = dict.fromkeys(names, 0)
    for k, mix in enumerate(mixes):
        mix.reset(seed=k)
    for _ in range(20):
        for mix in mixes:
            mix.reset()
            on = [m.current for m in mixes]
            for name in names:
                peak[name] = max(peak[name], on.count(name))
    assert {n: built.count(n) for n in names} == peak
    assert len(built) < len(names) * len(mixes)  # one env per scenario and mix without the pool
    alone = ScenarioMix(names)  # a mix of its own: another pool, never handed these envs
    assert alone.pool != "run" and len(built) == sum(peak.values()) + 1
    for mix in [*mixes, alone]:
        mix.close()
    assert not rl_envs._POOL  # closing a vector env's mixes closes their idle envs too


def test_the_pool_keeps_a_bounded_number_of_idle_envs(monkeypatch):
    rl_envs.drop_pool()
    monkeypatch.setattr(rl_envs, "POOL_LIMIT", 2)
    settings = {"action_low": LOW, "action_high": HIGH, "observation": "v1", "randomise": None}
    envs = [rl_envs.take_env("StraightCorridor", settings, "p") for _ in range(3)]
    for env in envs:
        rl_envs.give_env("StraightCorridor", settings, env, "p")
    assert sum(len(v) for v in rl_envs._POOL.values()) == 2
    assert envs[0].unwrapped._closed  # the oldest was closed
    assert rl_envs.take_env("StraightCorridor", settings, "other") not in envs  # pools apart
    assert rl_envs.take_env("StraightCorridor", settings, "p") is envs[2]
    rl_envs.drop_pool()


def test_the_learning_curve_drives_its_worlds_every_curve_freq_steps(tmp_path):
    """Rows at each multiple of curve_freq; a 5 s cap on a corridor the chair cannot cross in
    5 s (top speed of the policy box about 0.9 m/s) leaves no success, only timeouts or crashes."""
    from trax_gym.rl.train import train

    kwargs = {"n_steps": 128, "batch_size": 64, "n_epochs": 1}
    config = TrainConfig(
        algo="ppo",
        target=("StraightCorridor",),
        n_envs=2,
        total_timesteps=1024,
        algo_kwargs=kwargs,
        eval_freq=10**6,
        eval_episodes=1,
        curve_scenarios=("StraightCorridor", "LTurn"),
        curve_freq=512,
        curve_time_limit=5.0,
    )
    length = rl_envs.make_trax_env("StraightCorridor").unwrapped.scenario.path.length
    assert length > 0.9 * 5.0 + 1.0
    train(tmp_path / "run", config, progress=False)
    lines = (tmp_path / "run" / "eval" / "curve.csv").read_text().splitlines()
    assert lines[0].startswith("steps,success,collision,timeout")
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    assert [r[0] for r in rows] == [512, 1024]
    for _, success, collision, timeout, *_ in rows:
        assert success == 0 and collision + timeout == pytest.approx(1.0)
