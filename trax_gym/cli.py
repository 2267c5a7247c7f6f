"""trax-gym: simulate, benchmark, train, calibrate and drive the Trax UGV.

    trax-gym show SCENARIO [--out FILE.png] [--seed 0] [--steps 0]
    trax-gym scenarios
    trax-gym calibration-drives --profile P --out DIR [--seed N]
    trax-gym calibrate LOG... --profile P --out calibrated.yaml [--plots DIR]
    trax-gym identify LOG... --profile P --out identified.yaml [--plots DIR]
    trax-gym benchmark [--suite default|thesis|ladder|buildings|real|all]
                       [--scenario NAME|FILE|DIR ...] [--agents a,b|policy:DIR] [--seeds 3]
                       [--workers 2] [--out DIR] [--resume] [--reference-speed M/S]
                       [--executor pool|ray] [--address HOST:PORT]
    trax-gym report RUN_DIR
    trax-gym compare RUN_A RUN_B [--out FILE.md]
    trax-gym generate buildings --seeds 0:1000 --out DIR [--corridor-width 1.5:2.6 ...]
                                [--workers 2]
    trax-gym train --algo ppo|sac --scenario NAME ... | --ladder [--steps N] [--out DIR]
                   [--resume]
    trax-gym player-server --scenario NAME|FILE [--port 6665] [--generation 2|3]
                           [--clock realtime|lockstep] [--seed 0]
    trax-gym drive --backend player://HOST:PORT --scenario NAME|FILE --log FILE
                   [--agent base-trajectory] [--arm-prompt | --yes] [--max-seconds S]

The calibration commands (thesis §3–§4) live in :mod:`trax_gym.calibration.cli`.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _show(args: argparse.Namespace) -> int:
    from trax_gym.envs import TraxEnv

    env = TraxEnv(args.scenario, render_mode="rgb_array")
    env.reset(seed=args.seed)
    for _ in range(args.steps):  # optional: a few steps straight ahead, to show the laser live
        _, _, terminated, truncated, _ = env.step(np.array([0.15, 0.0], dtype=np.float32))
        if terminated or truncated:
            break
    from PIL import Image

    out = args.out or f"{env.scenario.name}.png"
    from pathlib import Path

    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(env.render()).save(out)
    s = env.scenario
    from trax_gym.chair import SimChair

    n_obstacles = len(env.chair.world.obstacles) if isinstance(env.chair, SimChair) else 0
    print(
        f"wrote {out}: {s.name} ({s.grid}, path {s.path.length:.1f} m through "
        f"{len(s.path.checkpoints)} checkpoints, {n_obstacles} obstacles)"
    )
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    from trax_gym.envs import shipped_scenarios
    from trax_gym.scenarios import load_scenario

    for name, path in sorted(shipped_scenarios().items()):
        s = load_scenario(path)
        print(f"trax_gym/{name}-v0  {s.path.length:5.1f} m  {s.time_limit:5.0f} s  {s.description}")
    return 0


def _count(text: str) -> int:
    """An argparse type: a whole number >= 0 (a seed or a step count)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0 (got {text!r})") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0 (got {value})")
    return value


class _BenchmarkHelp(argparse.Action):
    """``benchmark --help``: names the registered agents (found only when help is asked for:
    registering them imports the planner and, for ppo/sac, stable-baselines3)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from trax_gym.benchmark.runner import DEFAULT_WRAPPED, agent_help

        for action in parser._actions:
            if action.dest == "agents":
                action.help = (
                    f"comma-separated agent names: {agent_help()}; or policy:DIR for a trained "
                    "policy folder (default: every registered agent and "
                    f"{', '.join(DEFAULT_WRAPPED)})"
                )
        parser.print_help()
        parser.exit()


def _range_arg(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        return (float(lo), float(hi)) if sep else (float(lo), float(lo))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH, got {text!r}") from None


def seed_range(text: str) -> range:
    """``START:STOP`` (or one seed) as a range, for argparse (``--seeds``)."""
    lo, sep, hi = text.partition(":")
    try:
        a, b = (int(lo), int(hi)) if sep else (int(lo), int(lo) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP, got {text!r}") from None
    if not 0 <= a < b:
        raise argparse.ArgumentTypeError(f"expected 0 <= START < STOP, got {text!r}")
    return range(a, b)


_KNOB_RANGES = (
    "floor_length",
    "corridor_width",
    "door_width",
    "room_width",
    "room_depth",
    "wall_thickness",
    "clutter",
)


def _generate(args: argparse.Namespace) -> int:
    from trax_gym.scenarios.buildings import generate, knobs_from

    values: dict = {k: getattr(args, k) for k in _KNOB_RANGES if getattr(args, k) is not None}
    for k in ("resolution", "diagonal", "specks"):
        if getattr(args, k) is not None:
            values[k] = getattr(args, k)
    for k in ("unknown", "ragged", "door_leaves"):
        if getattr(args, f"no_{k}"):
            values[k] = False
    knobs = knobs_from(values)  # impossible knobs: ConfigError (a ValueError) before writing
    started = time.perf_counter()
    rows = generate(args.seeds, knobs, args.out, workers=args.workers)
    feasible = sum(r["feasible"] == "yes" for r in rows)
    print(
        f"wrote {len(rows)} worlds to {args.out} ({feasible} feasible, "
        f"{len(rows) - feasible} infeasible) in {time.perf_counter() - started:.0f} s; "
        f"table {args.out}/buildings.csv"
    )
    return 0


def _add_generate_parser(sub) -> None:
    gen = sub.add_parser("generate", help="generate a world set (buildings) into a folder")
    gen.add_argument("kind", choices=["buildings"], help="what to generate")
    gen.add_argument("--seeds", type=seed_range, required=True, help="START:STOP seeds")
    gen.add_argument("--out", required=True, help="output folder")
    gen.add_argument("--workers", type=int, default=1, help="worker processes")
    for k in _KNOB_RANGES:
        gen.add_argument(
            f"--{k.replace('_', '-')}", type=_range_arg, metavar="LOW:HIGH", help=f"{k} range"
        )
    gen.add_argument("--resolution", type=float, help="map resolution [m/cell]")
    gen.add_argument("--diagonal", type=float, help="probability of a floor drawn at an angle")
    gen.add_argument("--specks", type=float, help="SLAM specks per m² of free space")
    gen.add_argument("--no-unknown", action="store_true", help="no unknown cells")
    gen.add_argument("--no-ragged", action="store_true", help="straight wall faces")
    gen.add_argument("--no-door-leaves", action="store_true", help="no open door leaves")
    gen.set_defaults(handler=_generate)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="trax-gym", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--version",
        action="store_true",
        help="print the versions of trax-gym, its dependencies and extras, and exit",
    )
    sub = parser.add_subparsers(dest="command")
    show = sub.add_parser("show", help="write a PNG picture of a scenario")
    show.add_argument("scenario", help="shipped scenario name (e.g. LTurn) or a scenario YAML")
    show.add_argument("--out", help="PNG file to write (default: <Name>.png)")
    show.add_argument("--seed", type=_count, default=0, help="seed for random obstacles (>= 0)")
    show.add_argument("--steps", type=_count, default=0, help="drive this many steps first")
    sub.add_parser("scenarios", help="list the shipped scenarios")
    from trax_gym.benchmark.runner import SUITES

    bench = sub.add_parser(
        "benchmark",
        help="score agents on scenarios over seeds",
        description="Run agents × scenarios × seeds; write episodes.jsonl, summary.md/.csv and "
        "pictures. Exit status 0 when every episode ran, 1 when any errored, 2 for bad "
        "arguments, 130 on Ctrl-C.",
        add_help=False,
    )
    bench.add_argument("-h", "--help", action=_BenchmarkHelp, help="show this help and exit")
    bench.add_argument(
        "--suite",
        default="default",
        choices=SUITES,
        help="default: the eight thesis-style scenarios and ladder levels 0, 15, 30, 45, 55; "
        "thesis: the eight; ladder: all 60 levels; buildings: the 50 test worlds of the "
        "buildings set; real: the routes through the real building maps; all: thesis and "
        "ladder (default: default)",
    )
    bench.add_argument(
        "--scenario",
        action="append",
        help="a scenario name, a scenario YAML file or a folder of them (repeatable; replaces "
        "--suite)",
    )
    bench.add_argument(
        "--agents",
        help="comma-separated agent names, or policy:DIR for a trained policy folder "
        "(default: every registered agent and base-trajectory+loc)",
    )
    bench.add_argument(
        "--seeds", type=int, default=3, help="episodes per agent and scenario (default: 3)"
    )
    bench.add_argument(
        "--workers",
        type=int,
        help="worker processes (default: 2); with --executor ray the CPUs of the local Ray, or "
        "with --address the workers on the cluster (there the default is one per CPU of it)",
    )
    bench.add_argument(
        "--executor",
        choices=["pool", "ray"],
        default="pool",
        help="where episodes run: pool, worker processes here; ray, Ray tasks on a local Ray or "
        "the cluster at --address (needs the cluster extra; see docs/cluster.md) (default: pool)",
    )
    bench.add_argument(
        "--address",
        metavar="HOST:PORT",
        help="with --executor ray: the head of a running Ray cluster (ray start --head), or "
        "auto for the one started on this machine (default: a local Ray for this run)",
    )
    bench.add_argument("--out", help="output folder (default: results/<date-time>)")
    bench.add_argument("--resume", action="store_true", help="complete an interrupted run in --out")
    bench.add_argument(
        "--reference-speed",
        type=float,
        metavar="M/S",
        help="speed of the BARN score's optimal time OT = route length / speed (default: the "
        "top speed the action bounds allow for each scenario's profile, 2.78 m/s for trax)",
    )
    from trax_gym.benchmark.compare import add_parser as _add_compare
    from trax_gym.benchmark.report import add_parser as _add_report
    from trax_gym.calibration.cli import add_commands as _add_calibration
    from trax_gym.hardware.cli import add_drive_parser
    from trax_gym.hardware.player.cli import add_player_server_parser
    from trax_gym.rl.cli import add_train_parser

    _add_generate_parser(sub)
    _add_report(sub)
    _add_compare(sub)
    add_train_parser(sub)
    _add_calibration(sub)
    add_player_server_parser(sub)
    add_drive_parser(sub)
    args = parser.parse_args(argv)
    if args.version:
        from trax_gym.extras import version_report

        print(version_report())
        return 0
    if args.command is None:
        parser.error("a command is required (see trax-gym --help)")
    from trax_gym.benchmark.runner import main as _benchmark
    from trax_gym.extras import MissingExtra

    commands = {"show": _show, "scenarios": _scenarios, "benchmark": _benchmark}
    try:
        return commands[args.command](args) if args.command in commands else args.handler(args)
    except (ValueError, FileNotFoundError, FileExistsError, MissingExtra) as exc:
        print(f"trax-gym: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
