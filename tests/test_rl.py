"""RL with stable-baselines3: the learning observation, the envs, seeded training that learns,
interrupted training resumed, and the shipped policies as benchmark agents."""

import math
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import default_sigint
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import trax_gym  # noqa: F401
from trax_gym.agents import Prior
from trax_gym.config import ConfigError
from trax_gym.rl.agent import PolicyAgent, read_policy_card
from trax_gym.rl.envs import LadderCurriculum, LearningEnv, ScenarioMix, to_chair_action
from trax_gym.rl.observation import LearningObservation
from trax_gym.rl.train import (
    TrainConfig,
    latest_checkpoint,
    make_model,
    make_vec_env,
    resolve_config,
    train,
)

LOW, HIGH = (0.0, -0.15), (0.20, 0.15)


def straight_env():
    return LearningEnv(gym.make("trax_gym/StraightCorridor-v0"), LOW, HIGH)


def test_v1_features_at_the_start_of_the_straight_corridor():
    env = straight_env()
    x, _ = env.reset(seed=0)
    scenario = env.unwrapped.scenario
    start, cps = scenario.start, scenario.path.checkpoints
    assert x.shape == (32,) and x.dtype == np.float32
    assert np.all((x[:19] > 0) & (x[:19] <= 1))  # 1.6 m corridor: the side sectors see walls
    assert x[0] < 0.5 and x[18] < 0.5 and x[9] == pytest.approx(1.0)  # walls beside, far ahead
    assert x[19] == 0 and x[20] == 0  # standing
    assert x[23] == pytest.approx(math.cos(start[2] - scenario.path.theta_ref[0]), abs=1e-6)
    dx, dy = cps[1].x - start[0], cps[1].y - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    assert x[24] == pytest.approx(min((c * dx + s * dy) / 5, 2), abs=1e-4)
    assert x[25] == pytest.approx((-s * dx + c * dy) / 5, abs=1e-4)
    assert x[29] == pytest.approx(min(scenario.path.length / 20, 2), rel=0.05)
    np.testing.assert_allclose(x[30:], [-1.0, 0.0])  # no command yet: u1 at its low end, u2 = 0
    x, *_ = env.step(np.array([1.0, 1.0]))
    np.testing.assert_allclose(x[30:], [1.0, 1.0], atol=1e-6)


def test_the_action_maps_onto_the_policy_box_and_bad_boxes_are_refused():
    low, high = np.array(LOW), np.array(HIGH)
    np.testing.assert_allclose(to_chair_action([-1, -1], low, high), low)
    np.testing.assert_allclose(to_chair_action([1, 1], low, high), high)
    np.testing.assert_allclose(to_chair_action([0, 0], low, high), [0.10, 0.0])
    np.testing.assert_allclose(to_chair_action([5, -5], low, high), [0.20, -0.15])
    with pytest.raises(ValueError, match="must lie inside the env's"):
        LearningEnv(gym.make("trax_gym/StraightCorridor-v0"), (0.0, -0.2), (0.2, 0.2))


@pytest.mark.parametrize(
    "make",
    [
        straight_env,
        lambda: ScenarioMix(["StraightCorridor", "LTurn"]),
        lambda: LadderCurriculum(level=2),
    ],
    ids=["LearningEnv", "ScenarioMix", "LadderCurriculum"],
)
@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")  # LearningEnv wraps
def test_learning_envs_pass_both_checkers(make):
    env = make()
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(make(), warn=True)


def test_the_curriculum_widens_one_level_at_a_time():
    env = LadderCurriculum(level=0, top=3, window=2)
    env.reset(seed=0)
    seen = {env.reset()[1]["scenario"] for _ in range(10)}
    assert seen == {"Ladder00"}
    assert [env.raise_level() for _ in range(5)] == [1, 2, 3, 3, 3]
    seen = {env.reset()[1]["scenario"] for _ in range(60)}
    assert seen == {"Ladder00", "Ladder01", "Ladder02", "Ladder03"}


def test_hyperparameters_merge_the_default_with_the_target_section(tmp_path):
    config = resolve_config("ppo", ["StraightCorridor"], overrides={"seed": 3})
    assert config.total_timesteps == 150000 and config.seed == 3
    assert config.algo_kwargs["n_steps"] == 256  # from 'default'
    assert resolve_config("ppo", ["LTurn"]).total_timesteps == 500000
    bad = tmp_path / "hp.yaml"
    bad.write_text(yaml.safe_dump({"default": {"n_envz": 4}}))
    with pytest.raises(ConfigError, match=r"hp.yaml: field 'n_envz'.*did you mean 'n_envs'"):
        resolve_config("ppo", ["LTurn"], hyperparameters=bad)
    mixed = TrainConfig(algo="ppo", target=("ladder", "LTurn"))  # the curriculum and a mix
    assert mixed.ladder and mixed.scenarios() == ["LTurn"] and mixed.key == "ladder+LTurn"


def small_config(**over):
    kwargs = {"n_steps": 128, "batch_size": 64, "n_epochs": 4, "learning_rate": 1e-3}
    base = {
        "algo": "ppo",
        "target": ("StraightCorridor",),
        "n_envs": 4,
        "total_timesteps": 4096,
        "algo_kwargs": kwargs,
        "eval_freq": 10**6,
        "eval_episodes": 1,
    }
    return TrainConfig(**(base | over))


def first_iterations(seed):
    config = small_config(seed=seed)
    venv = make_vec_env(config)
    model = make_model(config, venv, None)
    model.learn(2 * 128 * 4)
    params = [p.detach().numpy().copy() for p in model.policy.parameters()]
    venv.close()
    return params


def test_the_same_seed_gives_identical_first_training_iterations():
    a, b, c = first_iterations(7), first_iterations(7), first_iterations(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, z) for x, z in zip(a, c))


def mean_return(policy, seeds, steps=300):
    """Mean undiscounted return over the first ``steps`` steps of one episode per seed."""
    env = straight_env()
    total = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        ret = 0.0
        for _ in range(steps):
            obs, r, terminated, truncated, _ = env.step(policy(obs))
            ret += r
            if terminated or truncated:
                break
        total.append(ret)
    return float(np.mean(total))


def test_ppo_learns_to_beat_a_random_policy_on_the_straight_corridor(tmp_path):
    """A few thousand PPO steps on the easiest scenario: seeded, so the rise is reproducible."""
    run = train(tmp_path / "run", small_config(total_timesteps=24576, seed=1), progress=False)
    from stable_baselines3 import PPO

    model = PPO.load(run / "model.zip", device="cpu")
    rng = np.random.default_rng(0)
    seeds = range(100, 106)
    random = mean_return(lambda obs: rng.uniform(-1, 1, 2), seeds)
    learned = mean_return(lambda obs: model.predict(obs, deterministic=True)[0], seeds)
    assert learned > random + 2.0, (learned, random)


def small_run_command(tmp_path, run_dir):
    hp = tmp_path / "hp.yaml"
    section = {
        "n_envs": 2,
        "checkpoint_freq": 1024,
        "eval_freq": 10**6,
        "eval_episodes": 1,
        "total_timesteps": 10**6,
        "algo_kwargs": {"n_steps": 128, "batch_size": 64, "n_epochs": 1},
    }
    hp.write_text(yaml.safe_dump({"default": section}))
    cmd = [sys.executable, "-m", "trax_gym.cli", "train", "--scenario", "StraightCorridor"]
    cmd += ["--hyperparameters", str(hp), "--out", str(run_dir), "--no-progress"]
    return cmd


def wait_for_checkpoint(proc, run_dir, steps):
    deadline = time.monotonic() + 120
    while latest_checkpoint(run_dir) is None or latest_checkpoint(run_dir)[0] < steps:
        assert proc.poll() is None, "training ended early"
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.2)


def test_ctrl_c_saves_a_checkpoint_of_the_current_step(tmp_path):
    run_dir = tmp_path / "run"
    cmd = small_run_command(tmp_path, run_dir)
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    try:
        wait_for_checkpoint(proc, run_dir, 1024)
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    steps, _ = latest_checkpoint(run_dir)
    # the checkpoint is of the step the interrupt came at (periodic ones are at multiples of 1024)
    assert f"interrupted at step {steps}" in out and "trax-gym train --resume --out" in out
    assert not yaml.safe_load((run_dir / "run.yaml").read_text())["finished"]


def test_an_interrupted_run_resumes_from_its_last_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    cmd = small_run_command(tmp_path, run_dir)
    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        wait_for_checkpoint(proc, run_dir, 2048)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    steps, _ = latest_checkpoint(run_dir)
    assert not (run_dir / "model.zip").exists()
    record = yaml.safe_load((run_dir / "run.yaml").read_text())
    record["config"]["total_timesteps"] = steps + 512  # finish soon after the checkpoint
    (run_dir / "run.yaml").write_text(yaml.safe_dump(record))
    train(run_dir, resume=True, progress=False)
    record = yaml.safe_load((run_dir / "run.yaml").read_text())
    assert record["finished"] and steps < record["timesteps"] <= steps + 512
    assert record["resumed"][0]["from_step"] == steps
    assert read_policy_card(run_dir)["timesteps"] == record["timesteps"]
    with pytest.raises(FileExistsError, match="holds a run already"):
        train(run_dir, small_config())


def test_a_policy_agent_refuses_a_folder_without_a_policy(tmp_path):
    env = gym.make("trax_gym/StraightCorridor-v0")
    prior = Prior.from_scenario(env.unwrapped.scenario)
    with pytest.raises(FileNotFoundError, match="not a policy folder"):
        PolicyAgent(prior, tmp_path)
    LearningObservation(prior, LOW, HIGH)  # the same features the agent builds
    with pytest.raises(ValueError, match="unknown observation version 'v9'"):
        LearningObservation(prior, LOW, HIGH, "v9")


def test_the_raw_variant_is_traxenvs_own_observation_flattened():
    inner = gym.make("trax_gym/LTurn-v0")
    env = LearningEnv(inner, LOW, HIGH, "raw")
    x, _ = env.reset(seed=4)
    raw, _ = inner.reset(seed=4)
    assert x.shape == (190,) and env.observation_space.contains(x)
    # gymnasium's Dict orders its keys: laser, path, pose, velocity
    np.testing.assert_array_equal(x[:181], raw["laser"])
    np.testing.assert_array_equal(x[181:185], raw["path"])
    np.testing.assert_array_equal(x[185:188], raw["pose"])


def test_the_curriculum_callback_opens_levels_as_episodes_succeed_and_a_resume_keeps_them(
    tmp_path, monkeypatch
):
    """With a threshold of 0, every finished episode on the newest level opens the next one."""
    from trax_gym.rl.train import Curriculum

    config = small_config(
        target=("ladder",),
        total_timesteps=2048,
        n_envs=2,
        checkpoint_freq=1024,
        curriculum=Curriculum(threshold=0.0, episodes=1, top=5),
    )
    run = train(tmp_path / "run", config, progress=False)
    steps, checkpoint = latest_checkpoint(run)
    level = yaml.safe_load(checkpoint.with_suffix(".state.yaml").read_text())["level"]
    assert 1 <= level <= 5
    record = yaml.safe_load((run / "run.yaml").read_text())
    record["config"]["total_timesteps"] = steps + 256
    (run / "run.yaml").write_text(yaml.safe_dump(record))
    from trax_gym.rl import train as train_module

    made = []
    original = train_module.make_vec_env

    def spy(*args, **kwargs):
        made.append(original(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(train_module, "make_vec_env", spy)
    train(run, resume=True, progress=False)
    assert made[0].get_attr("level")[0] >= level  # resumed at the saved level, not at 0


def test_an_unknown_scenario_is_refused_before_a_run_folder_exists(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario 'Nope'; shipped: ChairsInCorridor"):
        train(tmp_path / "run", small_config(target=("Nope",)))
    with pytest.raises(ValueError, match=r"scenario file 'missing\.yaml' does not exist"):
        train(tmp_path / "run", small_config(target=("missing.yaml",)))
    assert not (tmp_path / "run").exists()


def test_the_ladder_curriculum_uses_the_configured_action_box_and_observation():
    config = small_config(target=("ladder",), n_envs=1, action_high=(0.15, 0.10))
    config = TrainConfig(**{**config.__dict__, "observation": "raw"})
    venv = make_vec_env(config)
    (inner,) = venv.env_method("_env", "Ladder00")
    np.testing.assert_allclose(inner.high, [0.15, 0.10])
    assert venv.observation_space.shape == (190,)
    venv.close()
