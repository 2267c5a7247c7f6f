"""Benchmark throughput by executor: episodes per second on the process pool with 1 and 2
workers and on a local Ray of 2 CPUs (``--executor ray``), for the default suite and for a
large real map.

    python benchmarks/benchmark_scale.py [--agents pure-pursuit,stanley] [--seeds 1]
                                         [--real RealRilo] [--real-seeds 3] [--repeats 2]

Each contender runs the whole ``trax_gym.benchmark.runner.run`` into a fresh folder (worker
start-up, scenario loading and world building in the workers, writing records, summary and
pictures: what a user waits for), and the contenders take turns, round after round, each round
in another order, so a busy machine slows them alike; the figures are medians over the rounds.
Ray's own start (``ray.init``, once, before the rounds) is timed apart and not in its figures;
on a cluster it is paid once per cluster, not per run. Every contender's records are checked
equal to the first's (but the timing fields), so a figure never comes from a run that computed
something else.

Prints one row per workload (episodes/s per contender, and Ray's against the 2-process pool),
then one line of JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

TIMING = ("wall_s", "compute_ms_median", "compute_ms_p95")


def untimed(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in records]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", default="pure-pursuit,stanley", help="comma-separated")
    parser.add_argument("--seeds", type=int, default=1, help="seeds per agent, default suite")
    parser.add_argument("--real", default="RealRilo", help="the large real-map scenario")
    parser.add_argument("--real-seeds", type=int, default=3, help="seeds per agent, real map")
    parser.add_argument("--repeats", type=int, default=2, help="rounds of every contender")
    parser.add_argument("--workers", type=int, default=2, help="the larger pool and Ray's CPUs")
    args = parser.parse_args()

    from trax_gym import cluster
    from trax_gym.benchmark.runner import run, suite
    from trax_gym.envs import resolve_scenario
    from trax_gym.extras import installed

    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    sc = resolve_scenario(args.real)
    workloads = {
        "default": (suite("default"), args.seeds),
        args.real: ([args.real], args.real_seeds),
    }
    contenders = [("pool", 1), ("pool", args.workers)]
    ray_start = None
    session = None
    if installed("cluster"):
        started = time.perf_counter()
        session = cluster.Session(None, args.workers, "benchmark_scale")
        ray_start = time.perf_counter() - started
        contenders.append(("ray", args.workers))
    else:
        print("(ray is not installed: pip install 'trax-gym[cluster]'; Ray left out)")
    label = {c: f"{c[0]} x{c[1]}" for c in contenders}
    print(
        f"agents {', '.join(agents)}; default suite: {len(workloads['default'][0])} scenarios x "
        f"{args.seeds} seed(s); {args.real}: a {sc.grid.size[0]:.0f} x {sc.grid.size[1]:.0f} m "
        f"map, {sc.path.length:.0f} m route, {args.real_seeds} seed(s); {args.repeats} rounds"
    )
    if ray_start is not None:
        print(f"Ray start (ray.init, {args.workers} CPUs, once): {ray_start:.1f} s")
    rates: dict[str, dict[str, list[float]]] = {
        w: {label[c]: [] for c in contenders} for w in workloads
    }
    episodes = {}
    base = Path(tempfile.mkdtemp(prefix="trax-scale-"))
    try:
        for rnd in range(args.repeats):
            for name, (scenarios, seeds) in workloads.items():
                reference = None
                turn = contenders[rnd % len(contenders) :] + contenders[: rnd % len(contenders)]
                for executor, workers in turn:
                    out = base / f"{name}-{executor}{workers}-{rnd}"
                    started = time.perf_counter()
                    records = run(scenarios, agents, seeds, out, workers=workers, executor=executor)
                    wall = time.perf_counter() - started
                    shutil.rmtree(out)
                    if reference is None:
                        reference = untimed(records)
                    elif untimed(records) != reference:
                        print(
                            f"{name}: {executor} x{workers} computed other records", file=sys.stderr
                        )
                        return 1
                    episodes[name] = len(records)
                    rates[name][label[(executor, workers)]].append(len(records) / wall)
                    print(
                        f"  round {rnd + 1} {name:>14s} {label[(executor, workers)]:>8s}: "
                        f"{len(records)} episodes in {wall:6.1f} s",
                        flush=True,
                    )
    finally:
        shutil.rmtree(base, ignore_errors=True)
        if session is not None:
            session.ray.shutdown()
    medians = {w: {c: statistics.median(v) for c, v in r.items()} for w, r in rates.items()}
    names = [label[c] for c in contenders]
    print()
    print(f"{'episodes/s (median)':>22s}" + "".join(f"{n:>10s}" for n in names) + "   ray/pool x2")
    for w, m in medians.items():
        ratio = m.get(f"ray x{args.workers}", float("nan")) / m[f"pool x{args.workers}"]
        print(
            f"{w + f' ({episodes[w]} ep)':>22s}"
            + "".join(f"{m[n]:10.3f}" for n in names)
            + f"{ratio:14.2f}"
        )
    print(
        json.dumps(
            {
                "benchmark": "benchmark_scale",
                "agents": agents,
                "episodes": episodes,
                "episodes_per_s": medians,
                "ray_start_s": None if ray_start is None else round(ray_start, 2),
                "repeats": args.repeats,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
