"""Closed-loop results of an agent over seeds on scenarios (trax profile, noise on).

    python benchmarks/planner_closed_loop.py [--agent base-trajectory] [--seeds 20]
        [--scenarios StraightCorridor,LTurn,...] [--workers 2]

Prints one row per scenario: success, collision, stopped (called for help), timeout and
finished-off-goal counts, and the median time to goal; then a JSON line of success rates.
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from trax_gym.benchmark import run_episode

THESIS = [
    "StraightCorridor",
    "LTurn",
    "CorridorToDoor",
    "DoorToCorridor",
    "DoubleSharpRight",
    "ObstacleBeforeCheckpoint",
    "ChairsInCorridor",
    "OfficeLoop",
]
OUTCOMES = ["success", "collision", "stopped", "timeout", "finished-off-goal"]


def _one(job):
    scenario, agent, index = job
    rec = run_episode(scenario, agent, index)
    return scenario, rec.outcome, rec.time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", default="base-trajectory")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--scenarios", default=",".join(THESIS))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    scenarios = args.scenarios.split(",")
    jobs = [(s, args.agent, i) for s in scenarios for i in range(args.seeds)]
    results: dict[str, list] = {s: [] for s in scenarios}
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        for scenario, outcome, t in pool.map(_one, jobs):
            results[scenario].append((outcome, t))
    print(f"| scenario | n | {' | '.join(OUTCOMES)} | median time to goal [s] |")
    print("|---|---:|" + "---:|" * len(OUTCOMES) + "---:|")
    rates = {}
    for s in scenarios:
        outs = [o for o, _ in results[s]]
        times = [t for o, t in results[s] if o == "success"]
        med = f"{statistics.median(times):.1f}" if times else "–"
        counts = " | ".join(str(outs.count(o)) for o in OUTCOMES)
        print(f"| {s} | {len(outs)} | {counts} | {med} |")
        rates[s] = outs.count("success") / len(outs)
    print(json.dumps({"agent": args.agent, "seeds": args.seeds, "success_rate": rates}))


if __name__ == "__main__":
    main()
