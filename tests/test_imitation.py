"""DAgger with the planner as the expert (trax_gym.rl.imitation): the labels are the planner's
commands, the learner drives as configured, the network fits the labels, and a run folder is a
policy agent that resumes after an interruption."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml

import trax_gym  # noqa: F401
from trax_gym.agents import Prior
from trax_gym.agents.registry import make_agent
from trax_gym.config import ConfigError
from trax_gym.rl.envs import to_chair_action
from trax_gym.rl.imitation import (
    ImitationConfig,
    collect_episode,
    drive_policy,
    fit,
    from_chair_action,
    make_model,
    resolve_config,
    train_imitation,
)

pytest.importorskip("stable_baselines3")

LOW, HIGH = np.array([0.0, -0.15]), np.array([0.20, 0.15])
PLAIN = ImitationConfig(target=("StraightCorridor",), noise_std=0.0).settings()


def test_from_chair_action_inverts_to_chair_action():
    a = np.random.default_rng(0).uniform(-1, 1, (100, 2))
    np.testing.assert_allclose(from_chair_action(to_chair_action(a, LOW, HIGH), LOW, HIGH), a)
    # outside the box: clipped to its edge
    np.testing.assert_allclose(from_chair_action([0.5, -0.5], LOW, HIGH), [1.0, -1.0])


def test_without_noise_the_labels_are_the_planners_own_episode():
    """Iteration 0 with no perturbation: the labels, back in chair units, are the commands the
    planner gives driving the same episode alone, and the episode ends as the planner's does."""
    got = collect_episode("StraightCorridor", 3, PLAIN)
    env = gym.make("trax_gym/StraightCorridor-v0")
    obs, info = env.reset(seed=3)
    planner = make_agent("base-trajectory", Prior.from_scenario(env.unwrapped.scenario))
    planner.reset()
    commands = []
    while True:
        action, _ = planner.predict(obs)
        commands.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if info["is_success"]:
            break
        assert not (info["collision"] or terminated or truncated)
    assert got["outcome"] == "success" and got["steps"] == len(commands)
    np.testing.assert_allclose(to_chair_action(got["labels"], LOW, HIGH), commands, atol=1e-6)
    assert got["observations"].shape == (len(commands), 58)
    assert got["expert_drove"].all()


def test_the_perturbation_moves_the_chair_but_not_the_labels():
    noisy = ImitationConfig(target=("StraightCorridor",), noise_std=0.03).settings()
    a = collect_episode("StraightCorridor", 3, PLAIN)
    b = collect_episode("StraightCorridor", 3, noisy)
    n = min(len(a["labels"]), len(b["labels"]))
    # different states (the last command sent is part of the observation) ...
    assert np.abs(a["observations"][:n, 30:32] - b["observations"][:n, 30:32]).max() > 0.05
    # ... and labels that are still the planner's: u1 its constant 0.15 while it drives
    assert np.allclose(to_chair_action(b["labels"], LOW, HIGH)[:, 0], 0.15, atol=1e-6)


def _student(tmp_path, observations, labels, epochs=20):
    from trax_gym.rl.numpy_policy import export_numpy_policy

    config = ImitationConfig(target=("StraightCorridor",), epochs=epochs, net_arch=(32, 32))
    model = make_model(config)
    loss = fit(model, observations, labels, config, seed=0)
    return export_numpy_policy(model).save(tmp_path / "student.npz"), loss


def test_the_learner_drives_with_the_share_beta_gives_it(tmp_path):
    demo = collect_episode("StraightCorridor", 1, PLAIN)
    path, _ = _student(tmp_path, demo["observations"], demo["labels"], epochs=2)
    alone = collect_episode("StraightCorridor", 2, PLAIN, student=str(path), beta=0.0)
    assert not alone["expert_drove"].any()
    half = collect_episode("StraightCorridor", 2, PLAIN, student=str(path), beta=0.5)
    assert 0.3 < half["expert_drove"].mean() < 0.7
    # the labels are the planner's, not the learner's actions
    from trax_gym.rl.numpy_policy import load_numpy_policy

    own = load_numpy_policy(path).predict(alone["observations"])
    assert np.abs(own - alone["labels"]).max() > 0.05
    assert np.allclose(to_chair_action(alone["labels"], LOW, HIGH)[:, 0], 0.15, atol=1e-6)


def test_fit_regresses_the_labels(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (4000, 58)).astype(np.float32)
    y = np.tanh(np.stack([x[:, 0] - x[:, 1], 0.5 * x[:, 2]], axis=1)).astype(np.float32)
    path, loss = _student(tmp_path, x, y, epochs=40)
    from trax_gym.rl.numpy_policy import load_numpy_policy

    err = load_numpy_policy(path).predict(x) - y
    assert loss < 0.01 and np.sqrt(np.mean(err**2)) < 0.1
    assert np.var(y) > 0.1  # a constant would not do


def test_configuration_errors_name_the_field():
    with pytest.raises(ConfigError, match="beta"):
        ImitationConfig(target=("LTurn",), beta=1.5)
    with pytest.raises(ConfigError, match="test split"):
        ImitationConfig(target=("buildings-test",))
    with pytest.raises(ConfigError, match="episodes"):
        resolve_config(["LTurn"], overrides={"episodes": -1})
    assert not resolve_config(["buildings-train"]).randomise.enabled
    assert not resolve_config(["LTurn"]).randomise.enabled


@pytest.mark.slow
def test_a_run_is_a_policy_agent_and_resumes_where_it_stopped(tmp_path):
    config = ImitationConfig(
        target=("StraightCorridor",),
        iterations=1,
        episodes=2,
        epochs=3,
        workers=1,
        net_arch=(32, 32),
        curve_scenarios=("StraightCorridor",),
        curve_time_limit=5.0,
        brake_rollouts=2,
        brake_epochs=1,
        time_limit=20.0,
    )
    run = tmp_path / "run"
    train_imitation(run, config, progress=False)
    card = yaml.safe_load((run / "policy.yaml").read_text())
    assert card["algo"] == "dagger" and card["expert"] == "base-trajectory"
    # the learned brake: two rollouts of the final policy, the classifier beside it
    assert card["brake"]["rollouts"] == 2 and card["brake"]["threshold"] == 0.5
    assert (run / "brake.npz").is_file() and len(list((run / "data" / "brake").iterdir())) == 2
    assert card["target"] == ["StraightCorridor"] and card["records"] > 500
    rows = (run / "eval" / "curve.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("iteration,records")
    # the folder drives as an agent, by its numpy actor
    agent = make_agent(
        f"policy:{run}",
        Prior.from_scenario(gym.make("trax_gym/StraightCorridor-v0").unwrapped.scenario),
    )
    assert agent.parameters()["algo"] == "dagger" and agent.parameters()["actor"] == "numpy"
    assert agent.parameters()["brake"] == {"threshold": 0.5}
    # an interruption during iteration 1: one episode kept, no training of it yet
    record = yaml.safe_load((run / "run.yaml").read_text())
    record["iterations_done"], record["finished"] = 0, False
    (run / "run.yaml").write_text(yaml.safe_dump(record))
    kept = run / "data" / "iter_1" / "ep_0000.npz"
    before = kept.stat().st_mtime_ns
    (run / "data" / "iter_1" / "ep_0001.npz").unlink()
    (run / "checkpoints" / "iter_1.zip").unlink()
    brake_before = (run / "brake.npz").stat().st_mtime_ns
    train_imitation(run, resume=True, progress=False)
    assert kept.stat().st_mtime_ns == before  # not collected again
    # the policy was trained again, so its brake was too, on new rollouts of it
    assert (run / "brake.npz").stat().st_mtime_ns != brake_before
    assert (run / "data" / "iter_1" / "ep_0001.npz").is_file()
    assert (run / "checkpoints" / "iter_1.zip").is_file()
    assert len((run / "eval" / "curve.csv").read_text().splitlines()) == 4
    with pytest.raises(FileExistsError):
        train_imitation(run, config, progress=False)


def test_drive_policy_reports_the_outcome(tmp_path):
    demo = collect_episode("StraightCorridor", 1, PLAIN)
    path, _ = _student(tmp_path, demo["observations"], demo["labels"], epochs=1)
    outcome = drive_policy("StraightCorridor", 0, {**PLAIN, "curve_time_limit": 1.0}, str(path))
    assert outcome == "timeout"  # 1 s of driving reaches no goal 8 m away


def test_the_command_line_refuses_what_dagger_does_not_take(tmp_path, capsys):
    from trax_gym.cli import main

    with pytest.raises(SystemExit, match="does not take --steps, --ladder"):
        main(["train", "--algo", "dagger", "--scenario", "LTurn", "--steps", "9", "--ladder"])
    with pytest.raises(SystemExit, match="give --scenario"):
        main(["train", "--algo", "dagger", "--out", str(tmp_path / "x")])
    # --resume finds a DAgger run by its run.yaml, without --algo
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.yaml").write_text("algo: dagger\n")
    capsys.readouterr()
    assert main(["train", "--resume", "--out", str(run)]) == 2
    assert "not a DAgger run record" in capsys.readouterr().err


@pytest.mark.slow
def test_collected_episodes_are_the_same_in_worker_processes():
    from trax_gym.rl.imitation import run_jobs

    jobs = [("collect", ("StraightCorridor", k, PLAIN), {}, k) for k in range(2)]
    here = {job[3]: r for r, job in run_jobs(jobs, 1, "here", False)}
    pooled = {job[3]: r for r, job in run_jobs(jobs, 2, "pool", False)}
    assert sorted(pooled) == [0, 1]
    for k in pooled:
        np.testing.assert_array_equal(pooled[k]["labels"], here[k]["labels"])
        assert pooled[k]["outcome"] == here[k]["outcome"] == "success"


def test_a_damaged_episode_file_is_named_with_what_to_do(tmp_path):
    from trax_gym.rl.imitation import _load_records, _save_episode

    folder = tmp_path / "data" / "iter_0"
    folder.mkdir(parents=True)
    good = collect_episode("StraightCorridor", 1, {**PLAIN, "time_limit": 2.0})
    _save_episode(folder / "ep_0000.npz", good)
    x, y, episodes = _load_records(tmp_path / "data")
    assert len(x) == len(y) == good["steps"] == episodes[0]["steps"]
    (folder / "ep_0001.npz").write_bytes(b"PK\x03\x04 torn")  # cut off mid-write by a crash
    with pytest.raises(ValueError, match=r"ep_0001.npz: damaged episode file .*--resume"):
        _load_records(tmp_path / "data")


def test_a_localised_run_trains_on_the_pose_its_policy_drives_on(tmp_path):
    """``localized``: the learning env's observation (what the planner labels and the learner
    learns from) is, period by period, the one the policy agent computes from the chair's raw
    observation, alone (its card says ``localized``) or inside ``+loc``; and it is not
    odometry's."""
    from trax_gym.rl.envs import make_learning_env

    demo = collect_episode("StraightCorridor", 1, {**PLAIN, "time_limit": 2.0})
    path, _ = _student(tmp_path, demo["observations"], demo["labels"], epochs=1)
    folder = tmp_path / "policy"
    folder.mkdir()
    path.rename(folder / "policy.npz")
    card = {"algo": "dagger", "observation": "v2", "action_low": LOW.tolist()}
    card |= {"action_high": HIGH.tolist(), "localized": True}
    (folder / "policy.yaml").write_text(yaml.safe_dump(card))
    action = np.array([0.5, 0.2], dtype=np.float32)  # u1 0.15, u2 0.03: a slow left arc

    def learning(localized):
        env = make_learning_env("StraightCorridor", observation="v2", localized=localized)
        xs = [env.reset(seed=4)[0]]
        for _ in range(25):
            xs.append(env.step(action)[0])
        env.close()
        return np.array(xs[:-1])

    def agent_sees(name):
        env = gym.make("trax_gym/StraightCorridor-v0")
        obs, _ = env.reset(seed=4)
        agent = make_agent(name, Prior.from_scenario(env.unwrapped.scenario))
        policy = agent.inner if name.endswith("+loc") else agent
        seen = []

        class Recorder:
            def predict(self, x):
                seen.append(x)
                return action

        policy.actor = Recorder()
        agent.reset()
        for _ in range(25):
            obs, *_ = env.step(agent.predict(obs)[0])
        env.close()
        return policy, np.array(seen)

    trained = learning(localized=True)
    alone, seen = agent_sees(f"policy:{folder}")
    assert alone.localized is not None and alone.parameters()["localized"] is True
    np.testing.assert_allclose(seen, trained, atol=1e-6)
    inner, seen_inside = agent_sees(f"policy:{folder}+loc")
    assert inner.localized is None  # the outer +loc localises, once
    np.testing.assert_allclose(seen_inside, trained, atol=1e-6)
    odometry = learning(localized=False)
    assert np.abs(odometry - trained).max() > 1e-4  # the localised pose is not odometry's
    np.testing.assert_array_equal(odometry[:, :19], trained[:, :19])  # the laser sectors are

    card["localized"] = "yes"
    (folder / "policy.yaml").write_text(yaml.safe_dump(card))
    with pytest.raises(ValueError, match="'localized' must be true or false"):
        make_agent(f"policy:{folder}", alone.prior)
    with pytest.raises(ConfigError, match="localized"):
        ImitationConfig(target=("LTurn",), localized="yes")  # type: ignore[arg-type]
    assert resolve_config(["buildings-train"]).localized
    assert not resolve_config(["LTurn"]).localized
