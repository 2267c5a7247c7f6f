"""``trax-gym train``: argument parsing (the work is in trax_gym.rl.train)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_train_parser(sub) -> None:
    p = sub.add_parser(
        "train",
        help="train a PPO, SAC or DAgger policy (needs the rl extra)",
        description="Train PPO or SAC on scenarios or the ladder curriculum, or imitate the "
        "base-trajectory planner by DAgger (--algo dagger); every run folder keeps its "
        "configuration, command, checkpoints and evaluations.",
    )
    p.add_argument(
        "--algo",
        choices=("ppo", "sac", "dagger"),
        default="ppo",
        help="ppo, sac (reinforcement learning), or dagger (imitating the planner, "
        "trax_gym.rl.imitation) (default: ppo)",
    )
    p.add_argument(
        "--scenario",
        action="append",
        help="scenario name, YAML file or set (buildings-train: the feasible worlds of the "
        "buildings train split); repeatable: a mix, one drawn per episode",
    )
    p.add_argument(
        "--ladder",
        action="store_true",
        help="the difficulty ladder as a curriculum (with --scenario: half the episodes on those)",
    )
    p.add_argument("--steps", type=int, help="total environment steps (default: from the file)")
    p.add_argument("--envs", type=int, help="parallel environments (default: from the file)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--seeds",
        type=_seed_range,
        metavar="START:STOP",
        help="independent runs, one per seed START…STOP-1 (replaces --seed): each writes the "
        "folder a run of that --seed would, <out>/seed-<k> with --out",
    )
    p.add_argument(
        "--executor",
        choices=["pool", "ray"],
        default="pool",
        help="with --seeds, where the runs go: pool, --workers processes here; ray, one Ray task "
        "each on a local Ray or the cluster at --address (cluster extra; docs/cluster.md)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="with --seeds: runs at once (pool: processes; local Ray: its CPUs) (default: 1); "
        "with --algo dagger: processes collecting episodes (default: from the file)",
    )
    p.add_argument("--address", metavar="HOST:PORT", help="with --executor ray: a running cluster")
    p.add_argument("--hyperparameters", help="YAML file (default: baselines/rl/<algo>.yaml)")
    p.add_argument("--out", help="run folder (default: runs/<algo>-<target>-<seed>-<time>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--subprocess", action="store_true", help="one process per env (SubprocVecEnv)")
    p.add_argument(
        "--dummy-vec",
        action="store_true",
        help="a DummyVecEnv of Python envs instead of the one-process vector env "
        "(the same episodes, slower)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run_train)
    e = sub.add_parser(
        "export-policy",
        help="write a policy folder's actor as policy.npz (runs without torch; needs the rl extra)",
        description="Export the deterministic actor of a trained PPO or SAC policy (model.zip) "
        "to plain numpy (policy.npz beside it), so policy:DIR agents run on installs without "
        "torch. trax-gym train writes it at the end of every run.",
    )
    e.add_argument("folder", help="policy folder (policy.yaml + model.zip)")
    e.set_defaults(handler=run_export)


def _seed_range(text: str) -> range:
    from trax_gym.cli import seed_range

    return seed_range(text)


def run_export(args: argparse.Namespace) -> int:
    from trax_gym.rl.agent import export_policy

    path = export_policy(args.folder)
    print(f"wrote {path}")
    return 0


def run_train(args: argparse.Namespace) -> int:
    try:
        return _run_train(args)
    except KeyboardInterrupt as exc:
        from trax_gym.rl.train import Interrupted

        if isinstance(exc, Interrupted):
            print(f"\n{exc}; continue with: trax-gym train --resume --out {exc.run_dir}")
        else:
            print("\ninterrupted before training started")
        return 130


def _run_train(args: argparse.Namespace) -> int:
    from trax_gym.extras import require

    require("rl", "trax-gym train")
    from trax_gym.rl.train import LADDER, resolve_config, train

    if args.algo == "dagger" or (args.resume and _is_dagger_run(args.out)):
        return _run_dagger(args)
    if args.seeds is not None or args.executor != "pool" or args.address:
        return _run_seeds(args)
    if args.resume:
        if not args.out:
            raise SystemExit("--resume needs --out RUN_FOLDER")
        folder = train(args.out, resume=True, progress=not args.no_progress, dummy=args.dummy_vec)
    else:
        if not args.scenario and not args.ladder:
            raise SystemExit("give --scenario NAME (repeatable), --ladder, or both")
        target = ([LADDER] if args.ladder else []) + list(args.scenario or [])
        overrides = {"seed": args.seed}
        if args.steps is not None:
            overrides["total_timesteps"] = args.steps
        if args.envs is not None:
            overrides["n_envs"] = args.envs
        config = resolve_config(
            args.algo, target, hyperparameters=args.hyperparameters, overrides=overrides
        )
        out = args.out or time.strftime(f"runs/{args.algo}-{config.key}-{args.seed}-%Y%m%d-%H%M%S")
        folder = train(
            out,
            config,
            progress=not args.no_progress,
            subprocess=args.subprocess,
            dummy=args.dummy_vec,
        )
    print(f"policy: {Path(folder) / 'model.zip'}  (card: policy.yaml; run: run.yaml)")
    print(f"benchmark it: trax-gym benchmark --agents policy:{folder} --scenario NAME")
    return 0


def _is_dagger_run(out: str | None) -> bool:
    import yaml

    run_file = Path(out or "") / "run.yaml"
    if not out or not run_file.is_file():
        return False
    record = yaml.safe_load(run_file.read_text(encoding="utf-8")) or {}
    return isinstance(record, dict) and record.get("algo") == "dagger"


def _run_dagger(args: argparse.Namespace) -> int:
    """``--algo dagger``: imitate the planner (:func:`trax_gym.rl.imitation.train_imitation`)."""
    from trax_gym.rl.imitation import resolve_config, train_imitation

    unused = {
        "--steps": args.steps is not None,
        "--envs": args.envs is not None,
        "--seeds": args.seeds is not None,
        "--ladder": args.ladder,
        "--subprocess": args.subprocess,
        "--dummy-vec": args.dummy_vec,
        "--executor": args.executor != "pool",
        "--address": bool(args.address),
    }
    given = [name for name, used in unused.items() if used]
    if given:
        raise SystemExit(
            f"--algo dagger does not take {', '.join(given)}: it runs by iterations of collected "
            "episodes (iterations, episodes, workers in baselines/rl/dagger.yaml)"
        )
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"--workers must be a whole number >= 1 (got {args.workers})")
    progress = not args.no_progress
    try:
        if args.resume:
            if not args.out:
                raise SystemExit("--resume needs --out RUN_FOLDER")
            folder = train_imitation(args.out, resume=True, progress=progress)
        else:
            if not args.scenario:
                raise SystemExit("give --scenario NAME (repeatable), e.g. buildings-train")
            overrides = {"seed": args.seed}
            if args.workers is not None:
                overrides["workers"] = args.workers
            config = resolve_config(
                list(args.scenario), hyperparameters=args.hyperparameters, overrides=overrides
            )
            out = args.out or time.strftime(f"runs/dagger-{config.key}-{args.seed}-%Y%m%d-%H%M%S")
            folder = train_imitation(out, config, progress=progress)
    except KeyboardInterrupt:
        out = args.out or "RUN_FOLDER"
        print(f"\ninterrupted; finished episodes are kept: trax-gym train --resume --out {out}")
        return 130
    print(f"policy: {Path(folder) / 'model.zip'}  (card: policy.yaml; run: run.yaml)")
    print(f"benchmark it: trax-gym benchmark --agents policy:{folder} --scenario NAME")
    return 0


def _run_seeds(args: argparse.Namespace) -> int:
    """``--seeds A:B``: one independent run per seed, on a process pool or on Ray
    (:func:`trax_gym.rl.train.train_seeds`)."""
    import shlex
    import sys

    from trax_gym.rl.train import LADDER, resolve_config, train_seeds

    if args.seeds is None:
        raise SystemExit(f"--executor {args.executor} and --address go with --seeds START:STOP")
    if args.resume:
        raise SystemExit("--resume continues one run: --resume --out RUN_FOLDER, without --seeds")
    if args.address and args.executor != "ray":
        raise SystemExit(f"--address {args.address}: needs --executor ray")
    args.workers = 1 if args.workers is None else args.workers
    if args.workers < 1:
        raise SystemExit(f"--workers must be a whole number >= 1 (got {args.workers})")
    if bool(args.scenario) == bool(args.ladder):
        raise SystemExit("give --scenario NAME (repeatable) or --ladder")
    target = [LADDER] if args.ladder else list(args.scenario)
    configs = []
    for seed in args.seeds:
        overrides = {"seed": seed}
        if args.steps is not None:
            overrides["total_timesteps"] = args.steps
        if args.envs is not None:
            overrides["n_envs"] = args.envs
        configs.append(
            resolve_config(
                args.algo, target, hyperparameters=args.hyperparameters, overrides=overrides
            )
        )
    stamp = time.strftime("%Y%m%d-%H%M%S")
    folders = [
        Path(args.out) / f"seed-{c.seed}"
        if args.out
        else Path(f"runs/{args.algo}-{c.key}-{c.seed}-{stamp}")
        for c in configs
    ]
    command = shlex.join(["trax-gym", *sys.argv[1:]])
    done = train_seeds(
        folders,
        configs,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        subprocess=args.subprocess,
        progress=not args.no_progress,
        command=command,
    )
    for folder in done:
        print(f"policy: {folder / 'model.zip'}")
    print(f"benchmark them: trax-gym benchmark --agents policy:{done[0]},… --scenario NAME")
    return 0
