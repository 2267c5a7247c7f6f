"""Training speed: PPO with the project's settings on our vector env against PPO on CartPole-v1.

    python benchmarks/rl_speed.py [--scenario StraightCorridor] [--steps 2048] [--rounds 5]
                                  [--no-dummy]

PPO (stable-baselines3) with baselines/rl/ppo.yaml's settings for the scenario (8 envs, n_steps
256, batch 256, 10 epochs, a 64×64 MLP, one torch thread) trains on ``trax-gym train``'s envs:
the one-process vector env (:mod:`trax_gym.rl.vec`). The reference is the same PPO on
CartPole-v1 with 8 envs in a DummyVecEnv — a trivially cheap env, so its fps is what
learning alone costs; the ratio ours / CartPole is the share of that speed we keep (the aim
of issue 14: ≥ 0.7). Also timed, unless ``--no-dummy``: the old DummyVecEnv stack of our env
(``--dummy-vec``). The contenders take turns in every round (``--steps`` env steps each,
after one warm-up round); prints each one's median fps, the ratio of the medians and the
median of the per-round ratios, and one JSON line last. Each figure is given twice: per second
of wall time, and per second of the process's CPU time (one torch and one numba thread, so
this is the work alone — on a machine shared with other jobs, wall time also counts the waits
for a core).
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
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from trax_gym.rl.train import make_model, make_vec_env, resolve_config


def cartpole_env():
    return gym.make("CartPole-v1")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="StraightCorridor")
    parser.add_argument("--steps", type=int, default=2048, help="env steps per round and model")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--no-dummy", action="store_true", help="skip the DummyVecEnv stack")
    args = parser.parse_args()
    config = resolve_config("ppo", [args.scenario], overrides={"seed": 0})
    torch.set_num_threads(config.torch_threads)
    contenders = {"ours": make_model(config, make_vec_env(config), None)}
    if not args.no_dummy:
        contenders["ours_dummy"] = make_model(config, make_vec_env(config, dummy=True), None)
    cartpole = VecMonitor(DummyVecEnv([cartpole_env] * config.n_envs))
    contenders["cartpole"] = make_model(config, cartpole, None)
    fps: dict[str, list[float]] = {name: [] for name in contenders}
    cpu_fps: dict[str, list[float]] = {name: [] for name in contenders}
    for model in contenders.values():  # warm-up: compiled kernels, torch's first calls
        model.learn(args.steps)
    for k in range(args.rounds):
        for name, model in contenders.items():
            start, cpu = time.perf_counter(), time.process_time()
            done = model.num_timesteps
            model.learn(args.steps, reset_num_timesteps=False)
            steps = model.num_timesteps - done
            fps[name].append(steps / (time.perf_counter() - start))
            cpu_fps[name].append(steps / (time.process_time() - cpu))
        print(
            f"round {k + 1}: "
            + ", ".join(
                f"{name} {fps[name][-1]:,.0f} fps ({cpu_fps[name][-1]:,.0f} per CPU s)"
                for name in contenders
            ),
            flush=True,
        )
    result: dict = {"scenario": args.scenario}
    print(f"\nPPO, {config.n_envs} envs, {args.rounds} rounds of {args.steps} steps (medians):")
    for clock, rates in (("wall", fps), ("cpu", cpu_fps)):
        median = {name: statistics.median(v) for name, v in rates.items()}
        ratio = median["ours"] / median["cartpole"]
        per_round = statistics.median(a / b for a, b in zip(rates["ours"], rates["cartpole"]))
        unit = "fps" if clock == "wall" else "steps per CPU second"
        print(f"  {clock} time:")
        print(f"    {args.scenario} on the vector env: {median['ours']:,.0f} {unit}")
        if "ours_dummy" in median:
            print(f"    {args.scenario} on DummyVecEnv:    {median['ours_dummy']:,.0f} {unit}")
        print(f"    CartPole-v1 on DummyVecEnv:   {median['cartpole']:,.0f} {unit}")
        print(
            f"    ratio ours / CartPole: {ratio:.2f} (per-round median {per_round:.2f}; aim >= 0.7)"
        )
        result[clock] = {
            "fps": {name: round(v) for name, v in median.items()},
            "ratio": round(ratio, 3),
            "ratio_per_round": round(per_round, 3),
        }
        if "ours_dummy" in median:
            result[clock]["ratio_dummy"] = round(median["ours_dummy"] / median["cartpole"], 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
