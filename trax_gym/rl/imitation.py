"""``trax-gym train --algo dagger``: a policy that imitates the base-trajectory planner (DAgger).

Reinforcement learning from the reward alone never found the way out of a building's start room
(docs/rl.md): every route begins with the wide swing through a 1 m door that a 1.1 m turning
radius needs, and random exploration does not stumble on it. The planner does it on most
feasible worlds. Imitating it turns the search into supervised learning, and DAgger (Ross,
Gordon & Bagnell, 2011) makes the imitation hold up off the planner's own path:

1. **Iteration 0**: the planner drives every training world once; its commands are perturbed
   by a slowly varying noise on u2 before they reach the chair (DART, Laskey et al. 2017), so
   the recorded states include the planner correcting small errors. Each record is the learning
   observation (what the policy will see) and the planner's own clean command.
2. **Training**: the policy's network (stable-baselines3's PPO ``MlpPolicy``, so everything that
   loads, exports and benchmarks a PPO policy works unchanged) regresses the planner's commands
   in the policy's [−1, 1] action box by mean squared error, on every record so far.
3. **Iteration k ≥ 1**: the policy drives; each period the chair gets the planner's command
   with probability βᵏ, else the policy's. The planner watches every period, plans from the
   pose the policy brought it to and is told what was really sent (its wheel model stays
   true, :meth:`~trax_gym.planner.planner.BaseTrajectoryPlanner.overridden`), and its command is
   the label. Then train again on everything.

An episode's records end where the planner stops or finishes, or where the chair collides.
Every world draws its chair from the domain randomisation of the configuration (the planner
plans with the nominal profile, as on a real chair it does not know exactly).

The run folder::

    run.yaml            configuration, command, machine, versions, wall time, progress
    data/iter_<k>/      one npz per episode: observations, labels, outcome (kept; resumable)
    checkpoints/iter_<k>.zip   the policy after iteration k
    eval/curve.csv      after each iteration: the records and steps so far, and success,
                        collision and timeout on the learning curve's worlds (the test split)
    model.zip, policy.yaml, policy.npz   the final policy, its card, its numpy actor

An interrupted run (Ctrl-C, a crash) resumes with ``--resume``: finished episodes are kept,
and a finished iteration's training is not repeated.
"""

from __future__ import annotations

import os
import sys
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trax_gym.config import ConfigError, from_mapping, to_mapping
from trax_gym.rl.brake import BRAKE_FILE
from trax_gym.rl.randomise import Randomisation
from trax_gym.rl.targets import BUILDINGS_TEST, BUILDINGS_TRAIN, expand

EXPERT = "base-trajectory"
OUTCOMES = ("success", "collision", "stopped", "timeout")
CURVE_FIELDS = (
    "iteration",
    "records",
    "env_steps",
    "success",
    "collision",
    "timeout",
    "stopped",
    "expert_share",
    "wall_seconds",
)


@dataclass(frozen=True)
class ImitationConfig:
    """One DAgger run; ``baselines/rl/dagger.yaml`` holds these fields."""

    target: tuple[str, ...]
    """Scenario names or files and sets (``buildings-train``), see trax_gym.rl.targets."""
    seed: int = 0
    observation: str = "v2"
    localized: bool = False
    """The planner and the learner see the map-localised pose (:mod:`trax_gym.agents.localized`)
    instead of odometry's, in every episode of the run; the card says so and the policy agent
    localises itself."""
    action_low: tuple[float, float] = (0.0, -0.15)
    action_high: tuple[float, float] = (0.20, 0.15)
    net_arch: tuple[int, ...] = (256, 256)
    iterations: int = 4
    """Data collections after the planner's own (iteration 0), each followed by training."""
    episodes: int = 0
    """Episodes per iteration (0: one per target world)."""
    beta: float = 0.5
    """The planner drives a period of iteration k with probability beta ** k."""
    noise_std: float = 0.02
    """[u2 units] the perturbation of iteration 0's commands: an AR(1) noise of this spread ..."""
    noise_correlation: float = 0.9
    """... and this correlation from one control period to the next (a 1 s time scale)."""
    epochs: int = 30
    batch_size: int = 1024
    learning_rate: float = 1e-3
    workers: int = 2
    """Processes collecting episodes (the planner is most of the cost)."""
    time_limit: float = 120.0
    """[s] of simulated time per collected episode (the scenario's own limit, if earlier, holds)."""
    randomise: Randomisation = field(default_factory=Randomisation)
    curve_scenarios: tuple[str, ...] = ()
    """The learning curve's worlds (default for a buildings-train target: the feasible test
    split), each driven once after every iteration, deterministic, without randomisation."""
    curve_time_limit: float = 90.0
    torch_threads: int = 2
    brake_rollouts: int = 0
    """Rollouts of the final policy per training world for its learned brake
    (:mod:`trax_gym.rl.brake`); 0: no brake."""
    brake_horizon: float = 1.5
    """[s] a state is labelled "collides" when its rollout collides within this time."""
    brake_threshold: float = 0.5
    """The brake stops the chair once its probability of a collision exceeds this."""
    brake_epochs: int = 15
    brake_scenarios: tuple[str, ...] = ()
    """The brake's rollout worlds (default: the target's, and for buildings-train also the train
    split's infeasible worlds: the brake must learn where the policy cannot get through)."""

    def __post_init__(self) -> None:
        if not self.target:
            raise ConfigError("name at least one scenario", field="target")
        if BUILDINGS_TEST in self.target:
            raise ConfigError(
                "the test split is for evaluation only", field="target", value=list(self.target)
            )
        if not isinstance(self.localized, bool):
            raise ConfigError("must be true or false", field="localized", value=self.localized)
        if not isinstance(self.brake_rollouts, int) or self.brake_rollouts < 0:
            raise ConfigError(
                "must be 0 (no brake) or more", field="brake_rollouts", value=self.brake_rollouts
            )
        if not 0.0 < self.brake_threshold < 1.0:
            raise ConfigError(
                "must lie in (0, 1)", field="brake_threshold", value=self.brake_threshold
            )
        if not (isinstance(self.brake_horizon, (int, float)) and self.brake_horizon > 0):
            raise ConfigError("must be > 0", field="brake_horizon", value=self.brake_horizon)
        for name in (
            "iterations",
            "epochs",
            "batch_size",
            "workers",
            "torch_threads",
            "brake_epochs",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < (0 if name == "iterations" else 1):
                raise ConfigError("must be a positive integer", field=name, value=value)
        if not isinstance(self.episodes, int) or self.episodes < 0:
            raise ConfigError(
                "must be 0 (one per world) or more", field="episodes", value=self.episodes
            )
        if not 0.0 <= self.beta <= 1.0:
            raise ConfigError("must lie in [0, 1]", field="beta", value=self.beta)
        if not 0.0 <= self.noise_correlation < 1.0:
            raise ConfigError(
                "must lie in [0, 1)", field="noise_correlation", value=self.noise_correlation
            )
        for name in ("noise_std", "learning_rate", "time_limit", "curve_time_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ConfigError("must be a finite number >= 0", field=name, value=value)

    @property
    def key(self) -> str:
        return "+".join(Path(t).stem if t.endswith((".yaml", ".yml")) else t for t in self.target)

    def scenarios(self) -> list[str]:
        return expand(self.target)

    def brake_worlds(self) -> list[str]:
        if self.brake_scenarios:
            return expand(self.brake_scenarios)
        worlds = self.scenarios()
        if BUILDINGS_TRAIN in self.target:
            from trax_gym.rl.targets import buildings_split

            extra = buildings_split("train", feasible_only=False)
            worlds += [w for w in extra if w not in worlds]
        return worlds

    def curve(self) -> list[str]:
        if self.curve_scenarios:
            return expand(self.curve_scenarios)
        if BUILDINGS_TRAIN in self.target:
            return expand([BUILDINGS_TEST])
        return []

    def settings(self) -> dict[str, Any]:
        """What an episode worker needs of the configuration (plain values)."""
        return {
            "observation": self.observation,
            "localized": self.localized,
            "action_low": list(self.action_low),
            "action_high": list(self.action_high),
            "noise_std": self.noise_std,
            "noise_correlation": self.noise_correlation,
            "time_limit": self.time_limit,
            "randomise": to_mapping(self.randomise),
        }


def resolve_config(
    target: list[str],
    *,
    hyperparameters: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
) -> ImitationConfig:
    """``default`` of the hyper-parameter file, then the target's section, then ``overrides``."""
    from trax_gym.rl.train import hyperparameters_file, target_section

    source = Path(hyperparameters) if hyperparameters else hyperparameters_file("dagger")
    data = target_section(source, ImitationConfig(target=tuple(target)).key)
    data = {**data, "target": list(target), **(overrides or {})}
    return from_mapping(ImitationConfig, data, source=source)


# -- one episode -----------------------------------------------------------------------------------

_STUDENTS: dict[str, Any] = {}


def _student(path: str | None):
    if path is None:
        return None
    if path not in _STUDENTS:
        from trax_gym.rl.numpy_policy import load_numpy_policy

        _STUDENTS.clear()
        _STUDENTS[path] = load_numpy_policy(path)
    return _STUDENTS[path]


def from_chair_action(command, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Chair units → the policy's [−1, 1]² box (the inverse of ``to_chair_action``), clipped."""
    a = 2.0 * (np.asarray(command, dtype=np.float64) - low) / (high - low) - 1.0
    return np.clip(a, -1.0, 1.0)


def collect_episode(
    scenario: str,
    seed: int,
    settings: dict[str, Any],
    *,
    student: str | None = None,
    beta: float = 1.0,
) -> dict[str, Any]:
    """One episode on ``scenario``: the planner's labels on the states visited.

    ``student`` None: the planner drives, its commands perturbed (iteration 0). Else the numpy
    policy at that path drives, each period replaced by the planner's command with probability
    ``beta``. Returns the observations (float32, n × size), the labels (the planner's commands
    in the policy's box, float32, n × 2), who drove each period, the outcome and the steps."""
    from trax_gym.agents.base import Prior, Status
    from trax_gym.agents.registry import make_agent
    from trax_gym.rl.envs import make_learning_env, to_chair_action

    low = np.asarray(settings["action_low"], dtype=np.float64)
    high = np.asarray(settings["action_high"], dtype=np.float64)
    learning = make_learning_env(
        scenario,
        action_low=tuple(low),
        action_high=tuple(high),
        observation=settings["observation"],
        randomise=settings["randomise"],
        localized=settings.get("localized", False),
    )
    env: Any = learning.env  # the TraxEnv (randomised, localised); the features are kept here
    features = learning.features
    policy = _student(student)
    rng = np.random.default_rng([int(seed), 0xDA66])
    try:
        obs, info = env.reset(seed=int(seed))
        expert = make_agent(EXPERT, Prior.from_scenario(env.unwrapped.scenario))
        expert.reset()
        features.reset()
        dt = float(env.unwrapped.dt)
        steps_left = round(settings["time_limit"] / dt)
        a_noise = float(settings["noise_correlation"])
        s_noise = float(settings["noise_std"]) * (1.0 - a_noise**2) ** 0.5
        noise = 0.0
        xs, labels, expert_drove = [], [], []
        outcome, steps = "timeout", 0
        while steps_left > 0:
            x = features(obs)
            command, _ = expert.predict(obs)
            if expert.status is Status.STOPPED:
                outcome = "stopped"
                break
            if expert.status is Status.FINISHED:
                outcome = "success" if info.get("is_success") else "stopped"
                break
            xs.append(x)
            labels.append(from_chair_action(command, low, high))
            command = np.asarray(command, dtype=np.float64)
            if policy is None:
                noise = a_noise * noise + s_noise * rng.standard_normal()
                sent = np.clip(command + np.array([0.0, noise]), low, high)
                if command[0] <= 0.0:  # the planner stands still (waiting): so does the chair
                    sent = command
                by_expert = True
            elif rng.random() < beta:
                sent, by_expert = command, True
            else:
                sent, by_expert = to_chair_action(policy.predict(x), low, high), False
            expert_drove.append(by_expert)
            if hasattr(expert, "overridden"):
                expert.overridden(sent)
            features.record(sent)
            obs, _, terminated, truncated, info = env.step(sent.astype(np.float32))
            steps += 1
            steps_left -= 1
            if info["is_success"]:
                outcome = "success"
                break
            if info["collision"]:
                outcome = "collision"
                break
            if terminated or truncated:
                break
    finally:
        learning.close()
    size = int(np.prod(features.space.shape or (0,)))
    return {
        "scenario": scenario,
        "seed": int(seed),
        "observations": np.asarray(xs, dtype=np.float32).reshape(-1, size),
        "labels": np.asarray(labels, dtype=np.float32).reshape(-1, 2),
        "expert_drove": np.asarray(expert_drove, dtype=bool),
        "outcome": outcome,
        "steps": steps,
    }


def drive_policy(scenario: str, seed: int, settings: dict[str, Any], student: str) -> str:
    """The outcome of the numpy policy at ``student`` driving ``scenario`` alone, deterministic
    and without randomisation (a learning-curve episode)."""
    _, outcome = rollout_policy(
        scenario, seed, settings, student, time_limit=settings["curve_time_limit"], randomise=None
    )
    return outcome


def rollout_policy(
    scenario: str,
    seed: int,
    settings: dict[str, Any],
    student: str,
    *,
    time_limit: float,
    randomise: dict[str, Any] | None,
) -> tuple[np.ndarray, str]:
    """(the learning observations before each step [n, size] float32, the outcome) of the numpy
    policy at ``student`` driving ``scenario`` alone from reset ``seed``, for ``time_limit``
    simulated seconds, with the chair drawn by ``randomise`` (a Randomisation mapping) or not."""
    from trax_gym.rl.envs import make_learning_env

    env = make_learning_env(
        scenario,
        action_low=tuple(settings["action_low"]),
        action_high=tuple(settings["action_high"]),
        observation=settings["observation"],
        randomise=randomise,
        localized=settings.get("localized", False),
    )
    policy = _student(student)
    trax: Any = env.unwrapped
    xs, outcome = [], "timeout"
    try:
        x, info = env.reset(seed=int(seed))
        for _ in range(round(time_limit / float(trax.dt))):
            xs.append(x)
            x, _, terminated, truncated, info = env.step(policy.predict(x))
            if info["is_success"]:
                outcome = "success"
                break
            if info["collision"]:
                outcome = "collision"
                break
            if terminated or truncated:
                break
    finally:
        env.close()
    size = int(np.prod(env.observation_space.shape or (0,)))
    return np.asarray(xs, dtype=np.float32).reshape(-1, size), outcome


def episode_seed(seed: int, iteration: int, index: int) -> int:
    """The reset seed of a collected episode: distinct per run seed, iteration and episode."""
    return int(np.random.SeedSequence([seed, iteration, index, 0x1417]).generate_state(1)[0])


# -- parallel work -----------------------------------------------------------------------------


def _call(job: tuple) -> tuple:
    """(the result, the job) of a job (function name, args, kwargs, tag)."""
    name, args, kwargs = job[:3]
    from trax_gym.rl.brake import rollout_episode

    works = {"collect": collect_episode, "drive": drive_policy, "rollout": rollout_episode}
    work: Any = works[name]
    return work(*args, **kwargs), job


def run_jobs(jobs: list[tuple], workers: int, desc: str, progress: bool):
    """Yield (result, job) as the jobs finish, in ``workers`` spawned processes (1: here)."""
    from tqdm import tqdm

    with tqdm(total=len(jobs), desc=desc, unit="ep", disable=not progress, file=sys.stderr) as bar:
        if workers <= 1 or len(jobs) <= 1:
            for job in jobs:
                yield _call(job)
                bar.update()
            return
        from trax_gym.benchmark.runner import _pool_results

        # the benchmark's pool: workers that ignore Ctrl-C, die with this process, and are
        # killed mid-episode when the results are not all read (Ctrl-C, a failed episode)
        results, stop = _pool_results([(job,) for job in jobs], workers, job=_call)
        try:
            for result in results:
                yield result
                bar.update()
        finally:
            stop()


# -- training --------------------------------------------------------------------------------


def make_model(config: ImitationConfig):
    """A fresh PPO model whose policy network the imitation trains (PPO's ``MlpPolicy``: the
    file, the numpy export and the agent are those of a PPO policy)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from trax_gym.rl.envs import make_learning_env

    first = config.scenarios()[0]
    kwargs: dict[str, Any] = {
        "action_low": config.action_low,
        "action_high": config.action_high,
        "observation": config.observation,
    }
    venv = DummyVecEnv([lambda: make_learning_env(first, **kwargs)])
    model = PPO(
        "MlpPolicy",
        venv,
        seed=config.seed,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": list(config.net_arch), "log_std_init": -1.5},
    )
    return model


def fit(model, observations: np.ndarray, labels: np.ndarray, config: ImitationConfig, seed: int):
    """Regress the policy's mean action on the labels (mean squared error), ``config.epochs``
    passes in shuffled mini-batches; returns the last epoch's mean loss."""
    import torch

    policy = model.policy
    policy.set_training_mode(True)
    # the actor's layers (the flat observation's extractor has no parameters)
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    x_all = torch.as_tensor(observations, dtype=torch.float32)
    y_all = torch.as_tensor(labels, dtype=torch.float32)

    def batch_loss(idx):
        features = policy.extract_features(x_all[idx], policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
        return torch.mean((mean - y_all[idx]) ** 2)

    loss = minibatch_descent(
        params,
        batch_loss,
        len(x_all),
        epochs=config.epochs,
        batch_size=config.batch_size,
        learning_rate=config.learning_rate,
        seed=seed,
    )
    policy.set_training_mode(False)
    return loss


def minibatch_descent(
    parameters, batch_loss, n: int, *, epochs: int, batch_size: int, learning_rate: float, seed: int
) -> float:
    """Adam on ``parameters`` with its rate cosine-annealed over ``epochs`` passes through ``n``
    records in shuffled mini-batches (the order drawn from ``seed``); ``batch_loss(idx)`` is the
    loss of the records ``idx``. Returns the last epoch's mean loss."""
    import torch

    optimiser = torch.optim.Adam(parameters, lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, epochs)
    mean = 0.0
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        total, batches = 0.0, 0
        for start in range(0, n, batch_size):
            loss = batch_loss(order[start : start + batch_size])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach())
            batches += 1
        schedule.step()
        mean = total / max(batches, 1)
    return mean


def read_kept_file(
    path: Path, keys: tuple[str, ...], kind: str, redo: str
) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of a kept npz (``kind``: an episode, a rollout); a damaged one (cut
    off by a crash, or not an npz) is a one-line ValueError naming it and saying that after
    deleting it ``--resume`` ``redo`` (e.g. "collects that episode again")."""
    try:
        # numpy leaves the file open when it is not a whole npz: open it here
        with path.open("rb") as fh, np.load(fh, allow_pickle=False) as data:
            return {k: data[k] for k in keys}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(
            f"{path}: damaged {kind} file ({exc}); delete it and --resume {redo}"
        ) from None


def write_kept_file(path: Path, **arrays: Any) -> None:
    """Write the npz ``path`` whole or not at all: under a ``.tmp-`` name (not ``ep_*.npz``, so
    a resume does not count it) until it is complete, then renamed."""
    tmp = path.with_name(".tmp-" + path.name)
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _load_records(folder: Path) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    xs, ys, episodes = [], [], []
    keys = ("observations", "labels", "expert_drove", "outcome", "steps")
    for path in sorted(folder.glob("iter_*/ep_*.npz")):
        arrays = read_kept_file(path, keys, "episode", "collects that episode again")
        outcome, steps = str(arrays["outcome"]), int(arrays["steps"])
        xs.append(arrays["observations"])
        ys.append(arrays["labels"])
        drove = arrays["expert_drove"]
        episodes.append(
            {
                "iteration": int(path.parent.name.split("_")[1]),
                "outcome": outcome,
                "steps": steps,
                "expert_share": float(np.mean(drove)) if len(drove) else 1.0,
            }
        )
    if not xs:
        return np.zeros((0, 0), np.float32), np.zeros((0, 2), np.float32), episodes
    return np.concatenate(xs), np.concatenate(ys), episodes


def _save_episode(path: Path, result: dict[str, Any]) -> None:
    write_kept_file(
        path,
        observations=result["observations"],
        labels=result["labels"],
        expert_drove=result["expert_drove"],
        outcome=np.array(result["outcome"]),
        steps=np.array(result["steps"]),
        scenario=np.array(result["scenario"]),
        seed=np.array(result["seed"]),
    )


def train_imitation(
    run_dir: str | Path,
    config: ImitationConfig | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Run (or, with ``resume``, continue) DAgger in ``run_dir``; returns the policy folder."""
    import torch

    from trax_gym.rl.agent import MODEL_FILE, POLICY_FILE
    from trax_gym.rl.numpy_policy import NUMPY_FILE, export_numpy_policy
    from trax_gym.rl.train import _timed, _write_yaml, start_run

    run_dir = Path(run_dir)
    run_file = run_dir / "run.yaml"
    if resume:
        if not run_file.is_file():
            raise FileNotFoundError(f"{run_dir}: no run to resume (no run.yaml)")
        record = yaml.safe_load(run_file.read_text(encoding="utf-8"))
        if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
            raise ConfigError(
                "is not a DAgger run record (no 'config' mapping)", source=str(run_file)
            )
        config = from_mapping(ImitationConfig, record["config"], source=run_file)
    else:
        if config is None:
            raise ValueError("a new run needs a configuration")
        from trax_gym.rl.envs import check_scenarios

        check_scenarios([*config.scenarios(), *config.curve(), *config.brake_worlds()])
        record = start_run(run_dir, to_mapping(config), command, algo="dagger", iterations_done=-1)
    torch.set_num_threads(config.torch_threads)
    worlds = config.scenarios()
    settings = config.settings()
    count = config.episodes or len(worlds)
    data_dir = run_dir / "data"
    checkpoints = run_dir / "checkpoints"
    checkpoints.mkdir(parents=True, exist_ok=True)
    curve_file = run_dir / "eval" / "curve.csv"
    curve_file.parent.mkdir(parents=True, exist_ok=True)
    if not curve_file.is_file():
        curve_file.write_text(",".join(CURVE_FIELDS) + "\n", encoding="utf-8")
    from stable_baselines3 import PPO

    done = int(record.get("iterations_done", -1))
    if done >= 0:
        model = PPO.load(str(checkpoints / f"iter_{done}.zip"), device="cpu")
    else:
        model = make_model(config)
    if done < config.iterations:  # the policy changes: a brake of the old one is stale
        (run_dir / BRAKE_FILE).unlink(missing_ok=True)
        for stale in sorted((data_dir / "brake").glob("ep_*.npz")):
            stale.unlink()
    started = time.perf_counter()
    try:
        for k in range(done + 1, config.iterations + 1):
            folder = data_dir / f"iter_{k}"
            folder.mkdir(parents=True, exist_ok=True)
            student = None
            if k > 0:
                student = str(checkpoints / f"iter_{k - 1}.npz")
            jobs = []
            for j in range(count):
                if (folder / f"ep_{j:04d}.npz").is_file():
                    continue  # kept from before an interruption
                args = (worlds[j % len(worlds)], episode_seed(config.seed, k, j), settings)
                jobs.append(("collect", args, {"student": student, "beta": config.beta**k}, j))
            desc = f"iteration {k} episodes"
            for result, job in run_jobs(jobs, config.workers, desc, progress):
                _save_episode(folder / f"ep_{job[3]:04d}.npz", result)
            x, y, episodes = _load_records(data_dir)
            loss = fit(model, x, y, config, seed=config.seed * 1000 + k)
            tmp = checkpoints / f"iter_{k}.tmp.zip"
            model.save(str(tmp))
            os.replace(tmp, checkpoints / f"iter_{k}.zip")
            export_numpy_policy(model).save(checkpoints / f"iter_{k}.npz")
            npz = checkpoints / f"iter_{k}.npz"
            row = _curve_row(config, settings, k, npz, episodes, len(x), progress)
            row["wall_seconds"] = (
                float(record.get("wall_seconds", 0.0)) + time.perf_counter() - started
            )
            with curve_file.open("a", encoding="utf-8") as fh:
                fh.write(",".join(_fmt(row[f]) for f in CURVE_FIELDS) + "\n")
            plot_curve(curve_file)
            record.setdefault("losses", {})[k] = round(loss, 6)
            record["iterations_done"] = k
            _write_yaml(run_file, _timed(record, started))
            started = time.perf_counter()
    except KeyboardInterrupt:
        _write_yaml(run_file, _timed(record, started))
        raise
    final = int(record["iterations_done"])
    model = PPO.load(str(checkpoints / f"iter_{final}.zip"), device="cpu")
    tmp = run_dir / "model.tmp.zip"
    model.save(str(tmp))
    os.replace(tmp, run_dir / MODEL_FILE)
    x, _, episodes = _load_records(data_dir)
    record.update(records=len(x), timesteps=int(sum(e["steps"] for e in episodes)))
    export_numpy_policy(model).save(run_dir / NUMPY_FILE)
    if config.brake_rollouts and not (run_dir / BRAKE_FILE).is_file():
        from trax_gym.rl.brake import train_brake

        _write_yaml(run_file, record)
        started = time.perf_counter()
        record["brake"] = train_brake(run_dir, config, run_dir / NUMPY_FILE, progress)
        record = _timed(record, started)
    record["finished"] = True
    _write_yaml(run_file, record)
    card = {
        "algo": "dagger",
        "expert": EXPERT + ("+loc" if config.localized else ""),
        "observation": config.observation,
        "localized": config.localized,
        "action_low": list(config.action_low),
        "action_high": list(config.action_high),
        "target": list(config.target),
        "timesteps": record["timesteps"],
        "records": record["records"],
        "wall_seconds": record.get("wall_seconds"),
        "machine": record.get("machine"),
        "command": record.get("command"),
        "versions": record.get("versions"),
        "config": to_mapping(config),
    }
    if (run_dir / BRAKE_FILE).is_file() and "brake" in record:
        card["brake"] = record["brake"]
    _write_yaml(run_dir / POLICY_FILE, card)
    return run_dir


def plot_curve(curve_file: Path) -> Path | None:
    """``curve.png`` beside ``curve.csv``: success, collision and timeout on the learning
    curve's worlds against the environment steps collected; None without matplotlib (the
    ``render`` extra) or without rows."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    rows = np.genfromtxt(curve_file, delimiter=",", names=True, ndmin=1)
    if rows.size == 0:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    steps = rows["env_steps"] / 1e3
    for key, colour, marker in (
        ("success", "#009E73", "o"),
        ("collision", "#D55E00", "x"),
        ("timeout", "#0072B2", "s"),
    ):
        ax.plot(steps, 100 * rows[key], marker=marker, color=colour, label=key)
    for x, k in zip(steps, rows["iteration"]):
        ax.annotate(f"iteration {int(k)}", (x, 94), ha="center", fontsize=7, color="0.35")
    ax.set_xlabel("environment steps collected [thousands]")
    ax.set_ylabel("% of the curve's worlds")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, frameon=False)
    fig.tight_layout()
    out = curve_file.with_suffix(".png")
    fig.savefig(out)
    plt.close(fig)
    return out


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.4g}"


def _curve_row(config, settings, k, student: Path, episodes, records, progress) -> dict[str, float]:
    worlds = config.curve()
    outcomes: list[str] = []
    if worlds:
        plain = {**settings, "curve_time_limit": config.curve_time_limit}
        jobs: list[tuple] = [
            ("drive", (w, 1000 + i, plain, str(student)), {}, i) for i, w in enumerate(worlds)
        ]
        outcomes = [r for r, _ in run_jobs(jobs, config.workers, f"iteration {k} curve", progress)]
    n = max(len(outcomes), 1)
    mine = [e for e in episodes if e["iteration"] == k]
    return {
        "iteration": k,
        "records": records,
        "env_steps": sum(e["steps"] for e in episodes),
        "success": outcomes.count("success") / n,
        "collision": outcomes.count("collision") / n,
        "timeout": outcomes.count("timeout") / n,
        "stopped": outcomes.count("stopped") / n,
        "expert_share": float(np.mean([e["expert_share"] for e in mine])) if mine else 1.0,
        "wall_seconds": 0.0,
    }


__all__ = [
    "ImitationConfig",
    "collect_episode",
    "drive_policy",
    "fit",
    "resolve_config",
    "train_imitation",
]
