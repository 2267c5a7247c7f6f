"""Trained stable-baselines3 policies as benchmark agents (``ppo``, ``sac``, ``policy:DIR``).

A policy folder holds ``model.zip`` (SB3's file), ``policy.yaml`` (how it was trained: the
algorithm, the observation version, the action box, the command, the hyper-parameters) and
``policy.npz``, the deterministic actor exported to plain numpy (:mod:`trax_gym.rl.numpy_policy`).
The shipped ones live in ``baselines/policies/<name>/``; a training run's folder works the same
way. An agent drives with ``policy.npz`` wherever it exists, so it runs on the core install
without torch, and the same actions come out on every install; a folder with ``model.zip`` only
needs the ``rl`` extra (stable-baselines3, torch). Loading reads only local files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trax_gym.agents.base import Agent, Prior, Status
from trax_gym.agents.localized import LocalizedPose
from trax_gym.extras import require
from trax_gym.resources import data_dir
from trax_gym.rl.brake import Brake, load_brake
from trax_gym.rl.envs import to_chair_action
from trax_gym.rl.numpy_policy import (
    NUMPY_FILE,
    NumpyPolicy,
    export_numpy_policy,
    load_numpy_policy,
)
from trax_gym.rl.observation import LearningObservation

SHIPPED = ("ppo", "sac", "dagger", "dagger-loc")
"""The shipped policies (``baselines/policies/<name>/``); ``dagger-loc`` is DAgger trained and
driven on the map-localised pose (its card says ``localized``)."""
ALGOS = ("ppo", "sac", "dagger")
"""How a policy was trained (a card's ``algo``); :func:`algo_class` gives its model class."""
POLICY_FILE = "policy.yaml"
MODEL_FILE = "model.zip"


def shipped_policy(name: str) -> Path:
    """The folder of a shipped policy (``ppo`` or ``sac``)."""
    return data_dir("baselines") / "policies" / name


def read_policy_card(folder: str | Path) -> dict[str, Any]:
    """``policy.yaml`` of a policy folder, checked for what loading needs."""
    folder = Path(folder)
    card_path = folder / POLICY_FILE
    if not card_path.is_file() or not any((folder / f).is_file() for f in (MODEL_FILE, NUMPY_FILE)):
        raise FileNotFoundError(
            f"{folder}: not a policy folder (needs {POLICY_FILE} and {MODEL_FILE} or {NUMPY_FILE})"
        )
    card = yaml.safe_load(card_path.read_text(encoding="utf-8")) or {}
    for key in ("algo", "observation", "action_low", "action_high"):
        if key not in card:
            raise ValueError(f"{card_path}: field {key!r} is missing")
    if not isinstance(card.get("localized", False), bool):
        raise ValueError(
            f"{card_path}: field 'localized' must be true or false (got {card['localized']!r})"
        )
    if card["algo"] not in ALGOS:
        raise ValueError(
            f"{card_path}: field 'algo' must be one of {', '.join(ALGOS)} (got {card['algo']!r})"
        )
    return card


def algo_class(name: str) -> Any:
    """The stable-baselines3 class of a card's ``algo``: ``ppo``, ``sac``, or ``dagger`` (the
    imitation of :mod:`trax_gym.rl.imitation` trains a PPO policy's network)."""
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC, "dagger": PPO}[name]


@cache
def load_policy(folder: str) -> tuple[Any, dict[str, Any]]:
    """(the SB3 model on the CPU, its card), cached per process; needs the ``rl`` extra."""
    card = read_policy_card(folder)
    require("rl", f"the policy in {folder} (it has no {NUMPY_FILE})")
    model = algo_class(card["algo"]).load(str(Path(folder) / MODEL_FILE), device="cpu")
    return model, card


class _TorchActor:
    """The SB3 model's deterministic ``predict``, shaped like :class:`NumpyPolicy`'s."""

    def __init__(self, model: Any):
        self.model = model

    def predict(self, observation: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(observation, deterministic=True)
        return np.asarray(action, dtype=np.float32)


@cache
def load_actor(folder: str) -> tuple[NumpyPolicy | _TorchActor, dict[str, Any]]:
    """(the deterministic actor, its card), cached per process: ``policy.npz`` where the folder
    has one, else the SB3 model (which needs the ``rl`` extra)."""
    card = read_policy_card(folder)
    npz = Path(folder) / NUMPY_FILE
    if npz.is_file():
        return load_numpy_policy(npz), card
    model, _ = load_policy(folder)
    return _TorchActor(model), card


def load_brake_cached(folder: str) -> Brake | None:
    """A fresh :class:`~trax_gym.rl.brake.Brake` of the folder (its network read once per
    process), or None where the folder has no ``brake.npz``."""
    loaded = _brake_network(folder)
    return None if loaded is None else Brake(*loaded)


@cache
def _brake_network(folder: str) -> tuple[NumpyPolicy, float] | None:
    brake = load_brake(folder, load_actor(folder)[1])  # the card, read once
    return None if brake is None else (brake.classifier, brake.threshold)


def export_policy(folder: str | Path) -> Path:
    """Write ``policy.npz`` beside ``model.zip`` (needs the ``rl`` extra to read the model)."""
    folder = Path(folder)
    model, _ = load_policy(str(folder.resolve()))
    return export_numpy_policy(model).save(folder / NUMPY_FILE)


class PolicyAgent(Agent):
    """A trained policy driving by the learning observation; deterministic actions. Where the
    folder has a learned brake (``brake.npz``, :mod:`trax_gym.rl.brake`), the agent stops when
    the brake says a collision is near and calls for help once the chair stands."""

    def __init__(self, prior: Prior, folder: str | Path, name: str = "policy"):
        super().__init__(prior)
        self.folder = str(Path(folder).resolve())
        self.actor, self.card = load_actor(self.folder)
        self.name = name
        self.low = np.asarray(self.card["action_low"], dtype=np.float64)
        self.high = np.asarray(self.card["action_high"], dtype=np.float64)
        self.features = LearningObservation(prior, self.low, self.high, self.card["observation"])
        self.brake = load_brake_cached(self.folder)
        self.localized: LocalizedPose | None = None
        """Where the card says ``localized`` (the policy learned on the map-localised pose):
        the pose it drives on; None drives on the observation's pose (odometry, or a pose an
        outer ``+loc`` localised already: :func:`~trax_gym.agents.registry.make_agent`)."""
        if self.card.get("localized", False):
            self.localized = LocalizedPose(prior)

    def reset(self) -> None:
        super().reset()
        self.features.reset()
        if self.brake is not None:
            self.brake.reset()
        if self.localized is not None:
            self.localized.reset()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.localized is not None:
            observation = self.localized(observation)
        x = self.features(observation)
        action = self.actor.predict(x)
        command = to_chair_action(action, self.low, self.high)
        if self.brake is not None and self.brake.update(x, float(observation["velocity"][0])):
            command = np.array([0.0, command[1]])
            if self.brake.calling:
                self.status = Status.STOPPED
        self.features.record(command)
        return command.astype(np.float32)

    def overridden(self, command) -> None:
        """The chair was sent ``command`` instead of this period's action (a shield stepped
        in): the observation's command history holds what was really sent, as in training."""
        self.features.replace_last(command)

    def drop_brake(self) -> None:
        """Drive without the folder's brake: a shield wrapping this agent answers for
        collisions (``ShieldParams.inner_brake``)."""
        self.brake = None

    def stats(self) -> dict[str, int]:
        """With a brake: ``braked`` (1 if the brake stopped the chair this episode, else 0);
        localised: ``scans_unused`` (as :class:`~trax_gym.agents.localized.Localized`'s)."""
        counts = {} if self.brake is None else {"braked": int(self.brake.braking)}
        if self.localized is not None:
            counts["scans_unused"] = self.localized.unused
        return counts

    def parameters(self) -> dict[str, Any]:
        card = self.card
        keep = (
            "algo",
            "observation",
            "localized",
            "action_low",
            "action_high",
            "target",
            "timesteps",
        )
        runs_on = "numpy" if isinstance(self.actor, NumpyPolicy) else "torch"
        brake = None if self.brake is None else {"threshold": self.brake.threshold}
        return {
            "folder": self.folder,
            "actor": runs_on,
            "brake": brake,
            **{k: card[k] for k in keep if k in card},
        }


def shipped_policies() -> dict[str, Callable[[Prior], PolicyAgent]]:
    """The shipped policies that have a model file, as agent factories by name (``ppo``,
    ``sac``): the registry (:mod:`trax_gym.agents.registry`) makes them agents. They run on
    every install, by their ``policy.npz``."""
    factories: dict[str, Callable[[Prior], PolicyAgent]] = {}
    for name in SHIPPED:
        folder = shipped_policy(name)
        if (folder / NUMPY_FILE).is_file() or (folder / MODEL_FILE).is_file():
            factories[name] = _PolicyFactory(folder, name)
    return factories


@dataclass(frozen=True)
class _PolicyFactory:
    folder: Path
    name: str

    def __call__(self, prior: Prior) -> PolicyAgent:
        return PolicyAgent(prior, self.folder, self.name)
