"""Env steps per second of ``trax_gym.make_vec`` against gymnasium's SyncVectorEnv of the same
envs, for n = 1, 2 and 8, side by side.

    python benchmarks/vec_speed.py [--env StraightCorridor] [--steps 400] [--rounds 5]

Both run the same seeded random actions (drawn before the timed loop) with SAME_STEP autoresets
(the resets are timed: they are part of the cost); SyncVectorEnv steps n ``gymnasium.make`` envs
(order enforcing, env checker, time limit) one by one, make_vec steps the n chairs and computes
their scans, observations and rewards in one compiled call. Each round times every contender
once (interleaved); prints the median env steps/s (n × vector steps / s) and the speed-up per n,
per second of wall time and per second of the process's CPU time (the work alone, where other
jobs share the machine), and one JSON line last.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import trax_gym


def run(venv, actions: list[np.ndarray], seed: int) -> tuple[float, float]:
    """(env steps per wall second, per CPU second of this process)."""
    venv.reset(seed=seed)
    start, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        venv.step(a)
    steps = len(actions) * venv.num_envs
    return steps / (time.perf_counter() - start), steps / (time.process_time() - cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="StraightCorridor")
    parser.add_argument("--steps", type=int, default=400, help="vector steps per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 8])
    args = parser.parse_args()
    env_id = f"trax_gym/{args.env}-v0"
    contenders = {}
    for n in args.sizes:
        contenders[("make_vec", n)] = trax_gym.make_vec(args.env, n)
        contenders[("SyncVectorEnv", n)] = SyncVectorEnv(
            [lambda: gym.make(env_id)] * n, autoreset_mode=AutoresetMode.SAME_STEP
        )
    rng = np.random.default_rng(0)
    actions = {}
    for (_, n), venv in contenders.items():
        venv.action_space.seed(int(rng.integers(2**31)))
        actions[n] = [venv.action_space.sample() for _ in range(args.steps)]
    rates: dict[tuple[str, int], list[tuple[float, float]]] = {key: [] for key in contenders}
    for key, venv in contenders.items():  # warm-up
        run(venv, actions[key[1]][:50], seed=0)
    for k in range(args.rounds):
        for key, venv in contenders.items():
            rates[key].append(run(venv, actions[key[1]], seed=k + 1))
    print(f"{args.env}: env steps/s, median of {args.rounds} rounds of {args.steps} vector steps")
    print(f"{'':>3}  {'per wall second':^38}  {'per CPU second':^38}")
    print(f"{'n':>3}" + f"  {'make_vec':>10}  {'SyncVectorEnv':>13}  {'speed-up':>9}" * 2)
    table: dict[str, dict] = {}
    for n in args.sizes:
        row = f"{n:>3}"
        table[str(n)] = {}
        for clock, k in (("wall", 0), ("cpu", 1)):
            ours = statistics.median(r[k] for r in rates[("make_vec", n)])
            sync = statistics.median(r[k] for r in rates[("SyncVectorEnv", n)])
            row += f"  {ours:>10,.0f}  {sync:>13,.0f}  {ours / sync:>8.2f}x"
            table[str(n)][clock] = {
                "make_vec": round(ours),
                "sync": round(sync),
                "speedup": round(ours / sync, 2),
            }
        print(row)
    for venv in contenders.values():
        venv.close()
    print(json.dumps({"env": args.env, "env_steps_per_s": table}))


if __name__ == "__main__":
    main()
