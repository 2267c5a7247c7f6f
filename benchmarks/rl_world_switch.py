"""Reset cost of a training mix that switches buildings worlds every episode.

    python benchmarks/rl_world_switch.py [--worlds 40] [--mixes 8] [--resets 400]

A ``buildings-train`` run resets its mixes onto a new world almost every episode. Measured in
one process, interleaved (one reset of each kind in turn, so the load on a shared machine falls
on all alike):

- ``same``: a plain learning env reset on the world it is on (the floor: no switch at all);
- ``warm``: a :class:`~trax_gym.rl.envs.ScenarioMix` reset onto a world it drew before — what
  every reset costs once each world has been visited (the env comes from the process's pool);
- ``rebuild``: what a reset would cost if the env were built again for the world (a new
  ``LearningEnv`` over the cached scenario, its pymunk walls built again), the design avoided;
- ``cold``: the first visit of a world in the process (its scenario built: the floor plan,
  map, clearance and laser fields, then the env) — once per world and process.

``--mixes`` mixes (a run's envs) draw from the first ``--worlds`` feasible train worlds; every
world is visited once before timing starts (``cold`` is timed then). Medians and the ratios to
``same``; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=40, help="feasible train worlds drawn from")
    parser.add_argument("--mixes", type=int, default=8, help="mixes (a training run's envs)")
    parser.add_argument("--resets", type=int, default=400, help="timed resets of each kind")
    args = parser.parse_args()

    from tqdm import tqdm

    from trax_gym.rl.envs import ScenarioMix, make_learning_env
    from trax_gym.rl.targets import expand

    worlds = expand(["buildings-train"])[: args.worlds]
    settings = {"observation": "v2", "randomise": {"enabled": True}}
    cold = []
    mixes = [ScenarioMix(worlds, pool="run", **settings) for _ in range(args.mixes)]  # type: ignore[arg-type]
    for k, mix in enumerate(mixes):
        mix.reset(seed=k)
    for name in tqdm(worlds, desc="first visits", unit="world"):
        t = time.perf_counter()
        env = make_learning_env(name, **settings)  # type: ignore[arg-type]
        env.reset(seed=0)
        cold.append(time.perf_counter() - t)
        env.close()
    # Warm the pool: every mix visits worlds until each world has an idle env.
    for _ in tqdm(range(3 * args.worlds), desc="warming", unit="round"):
        for mix in mixes:
            mix.reset()
    same_env = make_learning_env(worlds[0], **settings)  # type: ignore[arg-type]
    same_env.reset(seed=0)
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {"same": [], "warm": [], "rebuild": []}
    switched = 0
    for i in tqdm(range(args.resets), desc="timed resets", unit="reset"):
        t = time.perf_counter()
        same_env.reset(seed=i)
        times["same"].append(time.perf_counter() - t)
        mix = mixes[i % len(mixes)]
        before = mix.current
        t = time.perf_counter()
        mix.reset()
        times["warm"].append(time.perf_counter() - t)
        switched += mix.current != before
        name = worlds[int(rng.integers(len(worlds)))]
        t = time.perf_counter()
        env = make_learning_env(name, **settings)  # type: ignore[arg-type]
        env.reset(seed=i)
        times["rebuild"].append(time.perf_counter() - t)
        env.close()
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    med["cold"] = statistics.median(cold) * 1e3
    print(f"{len(worlds)} worlds, {len(mixes)} mixes, {args.resets} timed resets of each kind")
    print(f"  mix resets that switched world: {switched / args.resets:.0%}")
    for key in ("same", "warm", "rebuild", "cold"):
        ratio = med[key] / med["same"]
        print(f"  {key:8s} median {med[key]:8.2f} ms   {ratio:7.1f} x same")
    result = {
        "worlds": len(worlds),
        "mixes": len(mixes),
        "resets": args.resets,
        "switched": switched / args.resets,
        **{f"{k}_ms": round(v, 3) for k, v in med.items()},
        "warm_over_same": round(med["warm"] / med["same"], 2),
        "rebuild_over_warm": round(med["rebuild"] / med["warm"], 1),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
