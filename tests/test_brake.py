"""The learned brake (trax_gym.rl.brake): the labels mark the states a collision follows within
the horizon, the classifier learns a separable rule, and a policy folder with a brake stops the
chair and calls for help only once it stands."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
import yaml

import trax_gym  # noqa: F401
from trax_gym.agents import Prior, Status
from trax_gym.agents.registry import make_agent
from trax_gym.rl.agent import shipped_policy
from trax_gym.rl.brake import BRAKE_FILE, Brake, collision_labels, fit_brake, load_brake
from trax_gym.rl.numpy_policy import NumpyPolicy


def constant(probability: float, inputs: int) -> NumpyPolicy:
    """A classifier that says ``probability`` whatever it sees."""
    logit = np.float32(np.log(probability / (1.0 - probability)))
    box = np.zeros(1, np.float32), np.ones(1, np.float32)
    weights = (np.zeros((1, inputs), np.float32),)
    return NumpyPolicy(weights, (np.array([logit], np.float32),), ("Identity",), "sigmoid", *box)


def test_the_labels_mark_the_last_horizon_of_each_collision():
    labels = collision_labels([5, 3, 4], ["success", "collision", "collision"], horizon_steps=2)
    np.testing.assert_array_equal(labels, [0, 0, 0, 0, 0, 0, 1, 1, 0, 0, 1, 1])
    # a rollout shorter than the horizon is all "collides"
    np.testing.assert_array_equal(collision_labels([2], ["collision"], 5), [1, 1])


def test_the_classifier_learns_a_separable_rule():
    pytest.importorskip("torch")
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 3)).astype(np.float32)
    y = (x[:, 0] + 0.5 * x[:, 1] > 0.3).astype(np.float32)
    classifier, loss = fit_brake(
        x, y, net_arch=(16,), epochs=20, batch_size=256, learning_rate=3e-3, seed=0
    )
    p = classifier.predict(x)[:, 0]
    assert classifier.output == "sigmoid" and p.min() >= 0.0 and p.max() <= 1.0
    assert np.mean((p > 0.5) == (y > 0.5)) > 0.97 and loss < 0.2


def test_the_brake_stops_first_and_calls_for_help_once_standing():
    brake = Brake(constant(0.8, 3), threshold=0.5)
    x = np.zeros(3, np.float32)
    assert brake.update(x, speed=0.3) and not brake.calling  # braking, still rolling
    assert brake.update(x, speed=0.01) and brake.calling
    quiet = Brake(constant(0.2, 3), threshold=0.5)
    assert not quiet.update(x, speed=0.0) and not quiet.calling
    with pytest.raises(ValueError, match="threshold"):
        Brake(constant(0.2, 3), threshold=1.0)


def speed_above(threshold: float, inputs: int) -> NumpyPolicy:
    """A classifier that is sure of a collision once the measured speed, the learning
    observation's entry 19 (v2), exceeds ``threshold`` [m/s], and sure of none below it."""
    weights = np.zeros((1, inputs), np.float32)
    weights[0, 19] = 1000.0
    box = np.zeros(1, np.float32), np.ones(1, np.float32)
    bias = np.array([-1000.0 * threshold], np.float32)
    return NumpyPolicy((weights,), (bias,), ("Identity",), "sigmoid", *box)


def _folder_with_brake(tmp_path, classifier):
    folder = tmp_path / "policy"
    shutil.copytree(shipped_policy("dagger"), folder, ignore=shutil.ignore_patterns(BRAKE_FILE))
    card = yaml.safe_load((folder / "policy.yaml").read_text())
    card.pop("brake", None)
    if classifier is not None:  # (None: the policy without a brake)
        classifier(np.load(folder / "policy.npz")["w0"].shape[1]).save(folder / BRAKE_FILE)
        card["brake"] = {"threshold": 0.5}
    (folder / "policy.yaml").write_text(yaml.safe_dump(card))
    return folder


def _drive(folder, periods: int):
    env = gym.make("trax_gym/StraightCorridor-v0")
    obs, _ = env.reset(seed=0)
    agent = make_agent(f"policy:{folder}", Prior.from_scenario(env.unwrapped.scenario))
    agent.reset()
    actions, speeds = [], []
    for _ in range(periods):
        action = agent.act(obs)
        speeds.append(float(obs["velocity"][0]))
        if agent.status is not Status.DRIVING:
            break
        actions.append(action)
        obs, *_ = env.step(action)
    env.close()
    return agent, np.array(actions), np.array(speeds)


def test_a_policy_folder_with_a_brake_stops_the_chair_then_calls_for_help(tmp_path):
    folder = _folder_with_brake(tmp_path, lambda n: speed_above(0.1, n))
    agent, actions, speeds = _drive(folder, 300)
    assert agent.status is Status.STOPPED and agent.stats() == {"braked": 1}
    fired = int(np.argmax(speeds > 0.1))
    assert fired > 0 and (actions[:fired, 0] > 0).all()  # it drove until the brake fired
    assert (actions[fired:, 0] == 0.0).all() and len(actions) > fired + 2  # then braked ...
    assert speeds[-1] < 0.02 and (speeds[fired:-1] >= 0.02).all()  # ... until it stood
    assert agent.parameters()["brake"] == {"threshold": 0.5}
    # a brake that never fires changes nothing
    quiet_folder = _folder_with_brake(tmp_path / "q", lambda n: speed_above(10.0, n))
    quiet, driven, _ = _drive(quiet_folder, 30)
    _, reference, _ = _drive(_folder_with_brake(tmp_path / "plain", None), 30)
    assert quiet.status is Status.DRIVING and quiet.stats() == {"braked": 0}
    np.testing.assert_array_equal(driven, reference)


def test_a_brake_file_without_its_card_section_is_named(tmp_path):
    folder = _folder_with_brake(tmp_path, lambda n: constant(0.9, n))
    card = yaml.safe_load((folder / "policy.yaml").read_text())
    del card["brake"]
    (folder / "policy.yaml").write_text(yaml.safe_dump(card))
    with pytest.raises(ValueError, match=r"brake\.threshold"):
        load_brake(folder, card)


def test_a_policy_behind_a_shield_remembers_the_command_really_sent():
    """The learning observation holds the last second of commands sent; when a shield replaces
    the policy's action, the history must hold the replacement, as in training."""
    env = gym.make("trax_gym/StraightCorridor-v0")
    obs, _ = env.reset(seed=0)
    agent = make_agent("dagger", Prior.from_scenario(env.unwrapped.scenario))
    agent.reset()
    agent.act(obs)
    sent = np.array([0.05, -0.1])
    agent.overridden(sent)
    np.testing.assert_array_equal(agent.features.last_command, sent)
    env.close()


def test_the_brake_learns_on_the_infeasible_train_worlds_too():
    """DAgger's buildings-train target is the feasible train worlds only (the planner's labels
    end where it stops); the brake must also see where the policy cannot get through."""
    from trax_gym.rl.imitation import resolve_config
    from trax_gym.rl.targets import buildings_split

    worlds = resolve_config(["buildings-train"]).brake_worlds()
    feasible = set(buildings_split("train"))
    everything = buildings_split("train", feasible_only=False)
    assert sorted(worlds) == sorted(everything) and len(everything) > len(feasible)
    assert resolve_config(["LTurn"]).brake_worlds() == ["LTurn"]


def test_a_damaged_rollout_file_is_named_with_what_to_do(tmp_path):
    from trax_gym.rl.brake import _load_rollouts

    (tmp_path / "ep_00000.npz").write_bytes(b"PK\x03\x04 cut off")
    with pytest.raises(ValueError, match=r"ep_00000.npz: damaged rollout file .*--resume drives"):
        _load_rollouts(tmp_path)
