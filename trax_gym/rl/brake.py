"""The learned brake: a policy's own judgement that it is about to collide, and a stop.

DAgger (:mod:`trax_gym.rl.imitation`) copies the planner's driving but not its judgement to stop:
the labels are commands, and a regression of commands has no "call for help". Where the planner
would stop (a door narrower than the chair, a turn it cannot make), the imitation drives on and
collides. The brake is a second small network over the same learning observation: the
probability that the policy, driving on, collides within ``horizon`` seconds. It learns from
the policy's own rollouts on its training worlds, each state labelled by how its rollout ended
(a learned safety critic; Srinivasan et al. 2020, Thananjeyan et al. 2021, learn one from the
policy's own failures in the same way).

At test time (:class:`Brake`, which :class:`~trax_gym.rl.agent.PolicyAgent` uses wherever the
policy folder has ``brake.npz``): once the probability exceeds the card's threshold, the chair
gets u1 = 0, with the steering the policy asks for, until it stands; then the agent calls for
help (:attr:`~trax_gym.agents.base.Status.STOPPED`), as the planner does where nothing is clear.
The braking is driven, not assumed: a brake applied too late still collides.

It is not a shield (:mod:`trax_gym.agents.shield`): it checks nothing against the map or the
laser's returns, it is learned, and it can be wrong both ways (stopping in a passage the policy
would have made, or not stopping). The benchmark measures both.

The training stage (``trax-gym train --algo dagger`` runs it after the last iteration)::

    data/brake/ep_<j>.npz   one rollout of the final policy: observations, outcome (resumable)
    brake.npz               the classifier (the numpy policy format, ``sigmoid`` output)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from trax_gym.rl.numpy_policy import NumpyPolicy, load_numpy_policy

BRAKE_FILE = "brake.npz"
STANDING = 0.02
"""[m/s] below this measured speed a braking chair stands, and the agent calls for help."""


def rollout_episode(
    scenario: str, seed: int, settings: dict[str, Any], student: str
) -> dict[str, Any]:
    """The numpy policy at ``student`` driving ``scenario`` alone from reset ``seed`` (with the
    run's randomisation): the learning observations before each step and how it ended."""
    from trax_gym.rl.imitation import rollout_policy

    observations, outcome = rollout_policy(
        scenario,
        seed,
        settings,
        student,
        time_limit=settings["time_limit"],
        randomise=settings["randomise"],
    )
    return {
        "scenario": scenario,
        "seed": int(seed),
        "observations": observations,
        "outcome": outcome,
        "steps": len(observations),
    }


def collision_labels(lengths, outcomes, horizon_steps: int) -> np.ndarray:
    """[sum(lengths)] float32: 1 on the last ``horizon_steps`` states of each rollout that
    ended in a collision (the states from which the policy collides within the horizon), else 0."""
    lengths = np.asarray(lengths, dtype=np.int64)
    labels = np.zeros(int(lengths.sum()), dtype=np.float32)
    ends = np.cumsum(lengths)
    for end, length, outcome in zip(ends, lengths, outcomes):
        if outcome == "collision":
            labels[end - min(int(length), horizon_steps) : end] = 1.0
    return labels


def fit_brake(
    observations: np.ndarray,
    labels: np.ndarray,
    *,
    net_arch: tuple[int, ...],
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
) -> tuple[NumpyPolicy, float]:
    """(the classifier, the last epoch's mean binary cross-entropy): an MLP with ReLU layers
    ``net_arch`` over the observations, trained by Adam on the labels (needs torch)."""
    import torch

    from trax_gym.rl.imitation import minibatch_descent

    torch.manual_seed(seed)
    sizes = [observations.shape[1], *net_arch, 1]
    layers: list[Any] = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(torch.nn.ReLU())
    net = torch.nn.Sequential(*layers)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    x_all = torch.as_tensor(observations, dtype=torch.float32)
    y_all = torch.as_tensor(labels, dtype=torch.float32)
    mean_loss = minibatch_descent(
        net.parameters(),
        lambda idx: loss_fn(net(x_all[idx]).squeeze(1), y_all[idx]),
        len(x_all),
        epochs=epochs,
        batch_size=batch_size,
        learning_rate=learning_rate,
        seed=seed,
    )
    linear = [m for m in net if isinstance(m, torch.nn.Linear)]
    weights = tuple(m.weight.detach().numpy().astype(np.float32) for m in linear)
    biases = tuple(m.bias.detach().numpy().astype(np.float32) for m in linear)
    activations = tuple(["ReLU"] * (len(linear) - 1) + ["Identity"])
    box = np.zeros(1, np.float32), np.ones(1, np.float32)
    return NumpyPolicy(weights, biases, activations, "sigmoid", *box), mean_loss


class Brake:
    """The brake at test time: :meth:`update` each period with the learning observation and the
    measured speed says whether to brake; :attr:`calling` once the braked chair stands."""

    def __init__(self, classifier: NumpyPolicy, threshold: float):
        if classifier.output != "sigmoid":
            raise ValueError(f"a brake needs a sigmoid classifier, not {classifier.output!r}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"brake threshold: must lie in (0, 1), got {threshold}")
        self.classifier = classifier
        self.threshold = float(threshold)
        self.reset()

    def reset(self) -> None:
        self.braking = False
        """Whether the brake has been applied this drive (it is not released)."""
        self.calling = False
        """Whether the braked chair stands: the agent calls for help."""
        self.probability = 0.0
        """The last period's probability of a collision within the horizon."""

    def update(self, x: np.ndarray, speed: float) -> bool:
        """Whether this period's command must be a stop (u1 = 0)."""
        self.probability = float(self.classifier.predict(x)[0])
        if self.probability > self.threshold:
            self.braking = True
        if self.braking and abs(speed) < STANDING:
            self.calling = True
        return self.braking


def load_brake(folder: str | Path, card: dict[str, Any]) -> Brake | None:
    """The folder's brake (``brake.npz`` and the card's ``brake.threshold``), or None if it has
    none; a ``brake.npz`` without its card section is an error naming both."""
    path = Path(folder) / BRAKE_FILE
    if not path.is_file():
        return None
    section = card.get("brake")
    if not isinstance(section, dict) or "threshold" not in section:
        raise ValueError(
            f"{path}: the policy card {Path(folder) / 'policy.yaml'} has no 'brake.threshold'"
        )
    return Brake(load_numpy_policy(path), float(section["threshold"]))


def _save_rollout(path: Path, result: dict[str, Any]) -> None:
    from trax_gym.rl.imitation import write_kept_file

    write_kept_file(
        path,
        observations=result["observations"],
        outcome=np.array(result["outcome"]),
        scenario=np.array(result["scenario"]),
        seed=np.array(result["seed"]),
    )


def _load_rollouts(folder: Path) -> tuple[list[np.ndarray], list[str]]:
    from trax_gym.rl.imitation import read_kept_file

    xs, outcomes = [], []
    for path in sorted(folder.glob("ep_*.npz")):
        data = read_kept_file(
            path, ("observations", "outcome"), "rollout", "drives that rollout again"
        )
        xs.append(data["observations"])
        outcomes.append(str(data["outcome"]))
    return xs, outcomes


def train_brake(run_dir: Path, config: Any, student: Path, progress: bool) -> dict[str, Any]:
    """The brake stage of a DAgger run (``config`` an ImitationConfig): ``brake_rollouts``
    rollouts of the policy ``student`` (its numpy file) per brake world (``brake_worlds()``:
    the training worlds, and the infeasible ones of a buildings split), kept one file each
    in ``data/brake/``, then the classifier fitted and written to ``brake.npz``. Returns the
    card's ``brake`` section."""
    import time

    from trax_gym.rl.imitation import run_jobs

    started = time.perf_counter()
    worlds = config.brake_worlds()
    settings = config.settings()
    folder = run_dir / "data" / "brake"
    folder.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple] = []
    for j in range(config.brake_rollouts * len(worlds)):
        if (folder / f"ep_{j:05d}.npz").is_file():
            continue  # kept from before an interruption
        seed = int(np.random.SeedSequence([config.seed, j, 0xB4AE]).generate_state(1)[0])
        jobs.append(("rollout", (worlds[j % len(worlds)], seed, settings, str(student)), {}, j))
    for result, job in run_jobs(jobs, config.workers, "brake rollouts", progress):
        _save_rollout(folder / f"ep_{job[3]:05d}.npz", result)
    xs, outcomes = _load_rollouts(folder)
    dt = 1.0 / _control_hz(worlds[0])
    horizon = max(1, round(config.brake_horizon / dt))
    labels = collision_labels([len(x) for x in xs], outcomes, horizon)
    observations = np.concatenate(xs)
    classifier, loss = fit_brake(
        observations,
        labels,
        net_arch=tuple(config.net_arch),
        epochs=config.brake_epochs,
        batch_size=config.batch_size,
        learning_rate=config.learning_rate,
        seed=config.seed,
    )
    classifier.save(run_dir / BRAKE_FILE)
    return {
        "threshold": config.brake_threshold,
        "horizon": config.brake_horizon,
        "rollouts": len(xs),
        "collided": int(sum(o == "collision" for o in outcomes)),
        "records": len(observations),
        "positives": int(labels.sum()),
        "loss": round(loss, 6),
        "wall_seconds": round(time.perf_counter() - started, 1),
    }


def _control_hz(scenario: str) -> float:
    from trax_gym.rl.envs import make_learning_env

    env = make_learning_env(scenario)
    try:
        return 1.0 / float(env.unwrapped.dt)  # type: ignore[attr-defined]
    finally:
        env.close()
