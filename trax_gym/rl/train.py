"""``trax-gym train``: PPO and SAC from stable-baselines3 on a scenario, a mix, or the ladder.

A run lives in one folder::

    run.yaml            the resolved configuration, the arguments, the exact command, versions,
                        and (when done) the wall time and the final step count
    checkpoints/        step_<N>.zip (+ step_<N>.replay.pkl for SAC, step_<N>.state.yaml with the
                        curriculum level), written atomically every ``checkpoint_freq`` steps
    eval/               evaluations.npz (SB3's EvalCallback), best_model.zip
    tb/                 TensorBoard logs (where tensorboard is installed)
    model.zip           the final policy;  policy.yaml  its card (see trax_gym.rl.agent)
    policy.npz          its deterministic actor in plain numpy (trax_gym.rl.numpy_policy)

``--resume`` continues an interrupted run from its newest checkpoint to the configured total;
the folder then makes a policy agent (``--agents policy:DIR`` in the benchmark).
"""

from __future__ import annotations

import os
import platform
import re
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from trax_gym.config import ConfigError, from_mapping, load_yaml, merge, to_mapping
from trax_gym.resources import data_dir
from trax_gym.rl.agent import MODEL_FILE, POLICY_FILE, algo_class
from trax_gym.rl.numpy_policy import NUMPY_FILE, export_numpy_policy
from trax_gym.rl.randomise import Randomisation
from trax_gym.rl.targets import BUILDINGS_TEST, BUILDINGS_TRAIN, LADDER, SETS, evenly, expand

ALGOS = ("ppo", "sac")
CURVE_WORLDS = 12
"""Test-split worlds of the default learning curve of a buildings-train run."""


class Interrupted(KeyboardInterrupt):
    """Training was interrupted (Ctrl-C) after a checkpoint of the current step was saved."""

    def __init__(self, run_dir: Path, steps: int):
        super().__init__(f"interrupted at step {steps}; checkpoint saved in {run_dir}")
        self.run_dir, self.steps = run_dir, steps


@dataclass(frozen=True)
class Curriculum:
    """Ladder curriculum: open the next level when the success rate of the last ``episodes``
    episodes on the newest level reaches ``threshold``."""

    start: int = 0
    top: int = 49
    window: int = 3
    threshold: float = 0.8
    episodes: int = 40


@dataclass(frozen=True)
class TrainConfig:
    """One training run; the hyper-parameter files hold these fields (see baselines/rl/)."""

    algo: str
    target: tuple[str, ...]
    """Scenario names or files, and sets (``buildings-train``; ``ladder`` for the curriculum,
    alone or with others: then half the episodes are on those), see trax_gym.rl.targets."""
    total_timesteps: int = 500_000
    n_envs: int = 8
    seed: int = 0
    observation: str = "v1"
    action_low: tuple[float, float] = (0.0, -0.15)
    action_high: tuple[float, float] = (0.20, 0.15)
    net_arch: tuple[int, ...] = (64, 64)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    """Passed to the SB3 constructor (learning_rate, n_steps, batch_size, gamma, …)."""
    eval_scenarios: tuple[str, ...] = ()
    """Evaluated every ``eval_freq`` steps (default: the target; the ladder: every 10th level)."""
    eval_freq: int = 25_000
    eval_episodes: int = 6
    checkpoint_freq: int = 50_000
    torch_threads: int = 1
    curriculum: Curriculum = Curriculum()
    randomise: Randomisation = field(default_factory=Randomisation)
    """Domain randomisation of the training episodes (trax_gym.rl.randomise); off by default,
    and never in evaluation."""
    curve_scenarios: tuple[str, ...] = ()
    """The learning curve's fixed worlds (default for a buildings-train target: 12 feasible
    test-split worlds evenly spread), each driven once with a fixed seed every ``curve_freq``
    steps, deterministic and without randomisation: eval/curve.csv."""
    curve_freq: int = 50_000
    curve_time_limit: float = 90.0
    """[s] A learning-curve episode still driving then is a timeout (see callbacks.SuccessCurve)."""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"must be one of {ALGOS}", field="algo", value=self.algo)
        if not self.target:
            raise ConfigError("name at least one scenario, or 'ladder'", field="target")
        if BUILDINGS_TEST in self.target:
            raise ConfigError(
                "the test split is for evaluation only", field="target", value=list(self.target)
            )
        for name in (
            "total_timesteps",
            "n_envs",
            "eval_freq",
            "eval_episodes",
            "checkpoint_freq",
            "curve_freq",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError("must be a positive integer", field=name, value=value)

    @property
    def key(self) -> str:
        """The hyper-parameter file's key for this target: names joined by '+'."""
        return "+".join(Path(t).stem if t.endswith((".yaml", ".yml")) else t for t in self.target)

    @property
    def ladder(self) -> bool:
        """Whether the ladder curriculum is (part of) the target."""
        return LADDER in self.target

    def scenarios(self) -> list[str]:
        """The target's scenarios other than the ladder's, sets expanded."""
        return expand(self.target)

    def evaluation(self) -> list[str]:
        if self.eval_scenarios:
            return expand(self.eval_scenarios)
        levels = [f"Ladder{k:02d}" for k in range(0, self.curriculum.top + 1, 10)]
        return (levels if self.ladder else []) + self.scenarios()

    def curve(self) -> list[str]:
        """The learning curve's worlds (empty: no curve)."""
        if self.curve_scenarios:
            return expand(self.curve_scenarios)
        if BUILDINGS_TRAIN in self.target:
            return evenly(expand([BUILDINGS_TEST]), CURVE_WORLDS)
        return []


def hyperparameters_file(algo: str) -> Path:
    return data_dir("baselines") / "rl" / f"{algo}.yaml"


def resolve_config(
    algo: str,
    target: list[str],
    *,
    hyperparameters: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
) -> TrainConfig:
    """The configuration for ``algo`` on ``target``: the file's ``default`` section, then the
    section keyed by the target (e.g. ``StraightCorridor+LTurn`` or ``ladder``), then
    ``overrides`` (command-line values)."""
    source = Path(hyperparameters) if hyperparameters else hyperparameters_file(algo)
    data = target_section(source, TrainConfig(algo=algo, target=tuple(target)).key)
    data = {**data, "algo": algo, "target": list(target), **(overrides or {})}
    return from_mapping(TrainConfig, data, source=source)


def target_section(source: Path, key: str) -> dict[str, Any]:
    """A hyper-parameter file's ``default`` section merged with the section named ``key``."""
    sections = load_yaml(source)
    if not isinstance(sections, dict):
        raise ConfigError("must map target keys to settings", source=str(source))
    data: dict[str, Any] = {}
    for name in ("default", key):
        section = sections.get(name) or {}
        if not isinstance(section, dict):
            raise ConfigError("must be a mapping", field=name, source=str(source))
        data = merge(data, section) if data else dict(section)
    return data


# -- the run folder --------------------------------------------------------------------------------

_STEP = re.compile(r"step_(\d+)\.zip$")


def latest_checkpoint(run_dir: Path) -> tuple[int, Path] | None:
    """(steps, path) of the newest checkpoint in ``run_dir``, or None."""
    found = []
    for path in (run_dir / "checkpoints").glob("step_*.zip"):
        m = _STEP.search(path.name)
        if m:
            found.append((int(m.group(1)), path))
    return max(found) if found else None


def _versions() -> dict[str, str]:
    from trax_gym.extras import versions

    return versions()


def _write_yaml(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
    os.replace(tmp, path)


def start_run(run_dir: Path, config: dict[str, Any], command: str | None, **extra: Any):
    """Create a new run's folder and its ``run.yaml`` (the configuration, the command, machine,
    versions, start time, and ``extra`` fields); returns the record. Refuses a folder that holds
    a run already."""
    run_file = run_dir / "run.yaml"
    if run_file.exists():
        raise FileExistsError(f"{run_dir}: holds a run already (use --resume, or a new --out)")
    run_dir.mkdir(parents=True, exist_ok=True)
    record = {
        **extra,
        "config": config,
        "command": command or shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "machine": _machine(),
        "versions": _versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "finished": False,
        "wall_seconds": 0.0,
    }
    _write_yaml(run_file, record)
    return record


def _timed(record: dict[str, Any], started: float) -> dict[str, Any]:
    """``record`` with the seconds since ``started`` (``time.perf_counter``) added to its
    ``wall_seconds``: a run's wall time over all its resumes."""
    record["wall_seconds"] = round(
        float(record.get("wall_seconds", 0.0)) + time.perf_counter() - started, 1
    )
    return record


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.system()}"


# -- environments --------------------------------------------------------------------------------


def make_env_factory(config: TrainConfig, scenarios: list[str] | None = None):
    """A picklable factory of one training (or, with ``scenarios``, evaluation) env."""
    from trax_gym.rl.envs import LadderCurriculum, ScenarioMix

    kwargs: dict[str, Any] = {
        "action_low": config.action_low,
        "action_high": config.action_high,
        "observation": config.observation,
    }
    if scenarios is not None:  # evaluation: the chair as the benchmark drives it
        return _Factory(ScenarioMix, {"scenarios": list(scenarios), **kwargs})
    if config.randomise.enabled:
        kwargs["randomise"] = to_mapping(config.randomise)
    if config.ladder:
        c = config.curriculum
        curriculum = {"level": c.start, "top": c.top, "window": c.window}
        extra = {"extra": config.scenarios()}
        return _Factory(LadderCurriculum, {**curriculum, **extra, **kwargs})
    return _Factory(ScenarioMix, {"scenarios": config.scenarios(), **kwargs})


@dataclass(frozen=True)
class _Factory:
    cls: Any
    kwargs: dict[str, Any]

    def __call__(self):
        return self.cls(**self.kwargs)


def uses_vector_env(config: TrainConfig, *, subprocess: bool = False, scenarios=None) -> bool:
    """Whether the training envs are the one-process vector env (:mod:`trax_gym.rl.vec`): for a
    single scenario (not a mix, not the ladder or a set of worlds), without domain
    randomisation, with an observation the adapter computes, unless one process per env is
    asked for."""
    from trax_gym.rl.vec import OBSERVATIONS

    return (
        config.observation in OBSERVATIONS
        and scenarios is None
        and not subprocess
        and len(config.target) == 1
        and config.target[0] not in (LADDER, *SETS)
        and not config.randomise.enabled
    )


def make_vec_env(
    config: TrainConfig,
    *,
    subprocess: bool = False,
    scenarios=None,
    n=None,
    dummy: bool = False,
):
    """The training envs (or, with ``scenarios``, the evaluation envs), monitored.

    One scenario trains on :class:`~trax_gym.rl.vec.SB3VecEnv` (n chairs in one vector env,
    the very episodes of the DummyVecEnv stack, faster); mixes, the ladder, ``subprocess`` and
    ``dummy`` use a DummyVecEnv (SubprocVecEnv) of ScenarioMix envs.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    n = n or config.n_envs
    if not dummy and uses_vector_env(config, subprocess=subprocess, scenarios=scenarios):
        from trax_gym.rl.vec import make_sb3_vec

        inner = make_sb3_vec(
            config.target[0],
            n,
            action_low=config.action_low,
            action_high=config.action_high,
            observation=config.observation,
        )
        return VecMonitor(inner, info_keywords=("is_success",))
    from trax_gym.rl.envs import new_pool

    factory = make_env_factory(config, scenarios)
    # The mixes of this vector env share one pool of envs (trax_gym.rl.envs).
    factory = _Factory(factory.cls, {**factory.kwargs, "pool": new_pool()})
    vec_cls = SubprocVecEnv if subprocess and n > 1 else DummyVecEnv
    venv = VecMonitor(vec_cls([factory] * n), info_keywords=("is_success",))
    return venv


def make_model(config: TrainConfig, venv, tensorboard: str | None):
    return algo_class(config.algo)(
        "MlpPolicy",
        venv,
        seed=config.seed,
        verbose=0,
        device="cpu",
        tensorboard_log=tensorboard,
        policy_kwargs={"net_arch": list(config.net_arch)},
        **config.algo_kwargs,
    )


def _tensorboard_dir(run_dir: Path) -> str | None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return None
    return str(run_dir / "tb")


# -- training ------------------------------------------------------------------------------------


def train(
    run_dir: str | Path,
    config: TrainConfig | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    subprocess: bool = False,
    dummy: bool = False,
    command: str | None = None,
) -> Path:
    """Train (or, with ``resume``, continue) the run in ``run_dir``; returns the policy folder.

    A new run refuses a folder that already holds one; ``resume`` reads the configuration from
    the folder's ``run.yaml`` and continues from the newest checkpoint. A single scenario
    trains on the one-process vector env unless ``dummy`` (the DummyVecEnv stack, which gives
    the same episodes) or ``subprocess`` (see :func:`make_vec_env`).
    """
    import torch

    from trax_gym.rl import callbacks

    run_dir = Path(run_dir)
    run_file = run_dir / "run.yaml"
    if resume:
        if not run_file.is_file():
            raise FileNotFoundError(f"{run_dir}: no run to resume (no run.yaml)")
        record = yaml.safe_load(run_file.read_text(encoding="utf-8"))
        config = from_mapping(TrainConfig, record["config"], source=run_file)
    else:
        if config is None:
            raise ValueError("a new run needs a configuration")
        from trax_gym.rl.envs import check_scenarios

        check_scenarios([*config.scenarios(), *config.evaluation(), *config.curve()])
        record = start_run(run_dir, to_mapping(config), command)
    torch.set_num_threads(config.torch_threads)
    venv = make_vec_env(config, subprocess=subprocess, dummy=dummy)
    eval_env = make_vec_env(config, scenarios=config.evaluation(), n=1)
    tb = _tensorboard_dir(run_dir)
    checkpoint = latest_checkpoint(run_dir) if resume else None
    level = config.curriculum.start
    if checkpoint is not None:
        path = checkpoint[1]
        model = algo_class(config.algo).load(str(path), env=venv, device="cpu", tensorboard_log=tb)
        replay = path.with_suffix(".replay.pkl")
        if config.algo == "sac" and replay.is_file():
            model.load_replay_buffer(str(replay))  # type: ignore[attr-defined]
        state_file = path.with_suffix(".state.yaml")
        if state_file.is_file():
            level = int(yaml.safe_load(state_file.read_text(encoding="utf-8")).get("level", level))
    else:
        model = make_model(config, venv, tb)
    if config.ladder:
        venv.env_method("set_level", level)
    done = int(model.num_timesteps)
    remaining = config.total_timesteps - done
    started = time.perf_counter()
    if remaining > 0:
        cbs, saver = callbacks.training_callbacks(config, run_dir, eval_env, progress=progress)
        try:
            model.learn(
                remaining,
                callback=cbs,
                reset_num_timesteps=checkpoint is None,
                tb_log_name=config.algo,
            )
        except KeyboardInterrupt:
            saver.save()  # Ctrl-C: keep every step so far; --resume continues from here
            raise Interrupted(run_dir, int(model.num_timesteps)) from None
        finally:
            _timed(record, started)
            record.setdefault("resumed", [])
            if checkpoint is not None:
                record["resumed"].append({"from_step": done, "command": shlex.join(sys.argv)})
            _write_yaml(run_file, record)
    tmp = run_dir / "model.tmp.zip"
    model.save(str(tmp))
    os.replace(tmp, run_dir / MODEL_FILE)
    record.update(finished=True, timesteps=int(model.num_timesteps))
    _write_yaml(run_file, record)
    write_policy_card(run_dir, config, record)
    export_numpy_policy(model).save(run_dir / NUMPY_FILE)  # the actor for installs without torch
    venv.close()
    eval_env.close()
    return run_dir


def write_policy_card(run_dir: Path, config: TrainConfig, record: dict[str, Any]) -> None:
    """``policy.yaml``: what an agent needs to run the policy, and how it was made."""
    card = {
        "algo": config.algo,
        "observation": config.observation,
        "action_low": list(config.action_low),
        "action_high": list(config.action_high),
        "target": list(config.target),
        "timesteps": record.get("timesteps"),
        "wall_seconds": record.get("wall_seconds"),
        "machine": record.get("machine"),
        "command": record.get("command"),
        "versions": record.get("versions"),
        "config": to_mapping(config),
    }
    _write_yaml(run_dir / POLICY_FILE, card)


def _train_one(run_dir: str, config: TrainConfig, subprocess: bool, command: str) -> str:
    """One run of :func:`train_seeds` in a worker process (a pool's or a Ray worker's)."""
    return str(train(run_dir, config, progress=False, subprocess=subprocess, command=command))


def train_seeds(
    folders: list[Path],
    configs: list[TrainConfig],
    *,
    executor: str = "pool",
    workers: int = 1,
    address: str | None = None,
    subprocess: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> list[Path]:
    """Independent runs (typically one configuration over several seeds), ``folders[k]`` written
    by ``configs[k]`` exactly as :func:`train` run on its own writes it; returns the folders.

    ``executor`` ``pool`` runs ``workers`` of them at once in spawned processes (one: one after
    another, here); ``ray`` runs each as one Ray task (:mod:`trax_gym.cluster`), as many at once
    as the local Ray of ``workers`` CPUs, or the cluster at ``address``, has CPUs for (a run
    takes ``torch_threads`` CPUs, or ``n_envs`` with ``subprocess``). On a cluster the node that
    trains a run writes its folder: give folders on a filesystem every node sees. Everything is
    checked before any run starts; a progress bar counts the finished runs.
    """
    from tqdm import tqdm

    from trax_gym.rl.envs import check_scenarios

    if len(folders) != len(configs):
        raise ValueError(f"{len(folders)} folders for {len(configs)} configurations")
    for config in configs:
        ladder = config.target == (LADDER,)
        check_scenarios([*([] if ladder else config.target), *config.evaluation()])
    for folder in folders:
        if (Path(folder) / "run.yaml").exists():
            raise FileExistsError(f"{folder}: holds a run already (use --resume, or a new --out)")
    command = command or shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    calls = [(str(f), c, subprocess, command) for f, c in zip(folders, configs)]
    if executor not in ("pool", "ray"):
        raise ValueError(f"executor must be 'pool' or 'ray' (got {executor!r})")
    session = None
    if executor == "ray":
        from trax_gym import cluster

        session = cluster.Session(address, workers, "--executor ray")
    try:
        with tqdm(total=len(calls), desc="training runs", unit="run", disable=not progress) as bar:
            if session is not None:
                cpus = max(1, max((c.n_envs if subprocess else c.torch_threads) for c in configs))
                if cpus > session.cpus():
                    raise ValueError(
                        f"a run takes {cpus} CPUs and the Ray cluster has {session.cpus()}: "
                        "raise --workers (a local Ray's CPUs) or use fewer --envs"
                    )
                for k, _ in cluster.tasks(session, _train_one, calls, cpus=cpus):
                    bar.set_postfix_str(f"seed {configs[k].seed} done")
                    bar.update()
            elif workers == 1:
                for call in calls:
                    _train_one(*call)
                    bar.update()
            else:
                from concurrent.futures import ProcessPoolExecutor, as_completed
                from multiprocessing import get_context

                with ProcessPoolExecutor(min(workers, len(calls)), get_context("spawn")) as pool:
                    futures = [pool.submit(_train_one, *call) for call in calls]
                    for fut in as_completed(futures):
                        fut.result()
                        bar.update()
    finally:
        if session is not None:
            session.close()
    return [Path(f) for f in folders]
