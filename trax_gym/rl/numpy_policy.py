"""A trained policy's deterministic actor in plain numpy: run a policy where torch is not installed.

A chair's small computer runs ``trax-gym drive --agent policy:DIR`` with the core install only, so
the actor that the learned policies use at test time (the mean action of PPO's Gaussian, the
tanh-squashed mean of SAC's) is exported from the stable-baselines3 model into ``policy.npz``
beside ``model.zip``: the weights of each linear layer, its activation, and the output transform.
The forward pass runs in float64 and rounds its result to float32: its actions match the torch
policy's to float rounding (the tests hold them to 1e-5 on recorded observations), and they are
the same on every CPU. In float32 they were not: the BLAS library picks its matrix kernels by
the CPU (AVX-512, AVX2, SSE) and numpy its tanh, and their last bits differ; a last bit of
difference in a command grows over an episode into another contact with a wall, so a seeded
episode recorded on one machine did not replay on another. Float64's differences are some
10⁻¹⁶, far below float32's rounding of the result.

What is exported, per algorithm (SB3's ``MlpPolicy`` over a flat Box observation only):

=====  ==================================================  =====================================
algo   layers                                              output
=====  ==================================================  =====================================
ppo    ``mlp_extractor.policy_net`` then ``action_net``    clipped to the action box (as predict)
sac    ``actor.latent_pi`` then ``actor.mu``               tanh, then unscaled to the action box
=====  ==================================================  =====================================

Anything else (image or dict observations, state-dependent exploration at test time, other
algorithms) is refused with the reason, rather than exported wrong.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

NUMPY_FILE = "policy.npz"
FORMAT = "trax-gym numpy policy"
VERSION = 1


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def _identity(x: np.ndarray) -> np.ndarray:
    return x


_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "Tanh": np.tanh,
    "ReLU": _relu,
    "Identity": _identity,
}


class PolicyExportError(ValueError):
    """A model that the numpy actor cannot represent, or a bad ``policy.npz``."""


@dataclass(frozen=True, eq=False)
class NumpyPolicy:
    """Deterministic actor: ``x → act_k(W_k x + b_k)`` layer by layer, then the output transform."""

    weights: tuple[np.ndarray, ...]
    """(out, in) float32 per linear layer."""
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    """Activation after each layer (``Identity`` after the last)."""
    output: str
    """``clip`` (PPO: clip to the box), ``tanh`` (SAC: squash, then unscale to the box) or
    ``sigmoid`` (a classifier's probability, :mod:`trax_gym.rl.brake`; the box is [0, 1])."""
    low: np.ndarray
    high: np.ndarray
    """The model's action box (float32)."""

    _wide: tuple[tuple[np.ndarray, np.ndarray], ...] = field(init=False, repr=False)
    """(weights transposed, biases) per layer in float64, for the forward pass."""
    _box: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    """(low, high) in float64."""

    def __post_init__(self) -> None:
        wide = tuple(
            (w.astype(np.float64).T, b.astype(np.float64))
            for w, b in zip(self.weights, self.biases)
        )
        object.__setattr__(self, "_wide", wide)
        object.__setattr__(
            self, "_box", (self.low.astype(np.float64), self.high.astype(np.float64))
        )

    def network(self, observation: np.ndarray) -> np.ndarray:
        """The last layer's output before the output transform (PPO's Gaussian mean, SAC's
        pre-tanh mean), in float64, for one observation or a batch on the leading axis."""
        x = np.asarray(observation, dtype=np.float32).astype(np.float64)
        for (w_t, b), act in zip(self._wide, self.activations):
            x = _ACTIVATIONS[act](x @ w_t + b)
        return x

    def predict(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic action for one observation (or a batch on the leading axis)."""
        x = self.network(observation)
        if self.output == "sigmoid":
            return (0.5 + 0.5 * np.tanh(0.5 * x)).astype(np.float32)  # no exp to overflow
        low, high = self._box
        if self.output == "tanh":
            x = low + 0.5 * (np.tanh(x) + 1.0) * (high - low)
        return np.clip(x, low, high).astype(np.float32)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "activations": list(self.activations),
            "output": self.output,
        }
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(meta)), "low": self.low}
        arrays["high"] = self.high
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"w{i}"], arrays[f"b{i}"] = w, b
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(path)
        return path


def load_numpy_policy(path: str | Path) -> NumpyPolicy:
    """Read ``policy.npz``; a wrong or damaged file is a :class:`PolicyExportError` naming it."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            n = len(meta["activations"])
            weights = tuple(np.asarray(data[f"w{i}"], dtype=np.float32) for i in range(n))
            biases = tuple(np.asarray(data[f"b{i}"], dtype=np.float32) for i in range(n))
            low = np.asarray(data["low"], dtype=np.float32)
            high = np.asarray(data["high"], dtype=np.float32)
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise PolicyExportError(f"{path}: not a readable numpy policy ({exc})") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise PolicyExportError(f"{path}: format {meta.get('format')!r} {meta.get('version')!r}")
    if meta.get("output") not in ("clip", "tanh", "sigmoid"):
        raise PolicyExportError(f"{path}: field 'output' must be clip, tanh or sigmoid")
    bad = [a for a in meta["activations"] if a not in _ACTIVATIONS]
    if bad:
        raise PolicyExportError(f"{path}: unknown activation(s) {bad}")
    for i in range(1, n):
        if weights[i].shape[1] != weights[i - 1].shape[0]:
            raise PolicyExportError(f"{path}: layer {i} does not fit layer {i - 1}")
    return NumpyPolicy(weights, biases, tuple(meta["activations"]), meta["output"], low, high)


def _layers(modules: list[Any], where: str) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """Linear layers and the activation after each, from a flat list of torch modules."""
    weights: list[np.ndarray] = []
    biases: list[np.ndarray] = []
    acts: list[str] = []
    for module in modules:
        kind = type(module).__name__
        if kind == "Linear":
            weights.append(module.weight.detach().cpu().numpy().astype(np.float32))
            bias = module.bias
            out = module.weight.shape[0]
            biases.append(
                np.zeros(out, np.float32) if bias is None else bias.detach().cpu().numpy()
            )
            acts.append("Identity")
        elif kind in _ACTIVATIONS and weights:
            if acts[-1] != "Identity":
                raise PolicyExportError(f"{where}: two activations in a row")
            acts[-1] = kind
        else:
            raise PolicyExportError(f"{where}: cannot export a {kind} layer")
    return weights, biases, acts


def export_numpy_policy(model: Any) -> NumpyPolicy:
    """The deterministic actor of a stable-baselines3 PPO or SAC model (needs torch)."""
    policy = model.policy
    name = type(model).__name__
    actor = getattr(policy, "actor", None) or policy  # SAC's actor has its own extractor
    extractor = type(getattr(actor, "features_extractor", None)).__name__
    if extractor != "FlattenExtractor":
        raise PolicyExportError(f"{name}: only flat Box observations export ({extractor})")
    if getattr(policy, "use_sde", False):
        raise PolicyExportError(f"{name}: state-dependent exploration does not export")
    if name == "PPO":
        modules = [*policy.mlp_extractor.policy_net, policy.action_net]
        output = "clip"
    elif name == "SAC":
        modules = [*policy.actor.latent_pi, policy.actor.mu]
        output = "tanh"
    else:
        raise PolicyExportError(f"{name}: only PPO and SAC export")
    weights, biases, acts = _layers(modules, name)
    space = model.action_space
    low = np.asarray(space.low, dtype=np.float32)
    high = np.asarray(space.high, dtype=np.float32)
    return NumpyPolicy(tuple(weights), tuple(biases), tuple(acts), output, low, high)
