"""Which observation learns better: TraxEnv's raw one (181 ranges, absolute pose) or ``v1``?

    python benchmarks/rl_observation.py [--scenario StraightCorridor --scenario LTurn]
                                        [--steps 200000] [--seeds 0 1] [--every 25000]

Trains PPO (baselines/rl/ppo.yaml's default section) with each observation variant, side by side,
the same seeds and the same step budget, and evaluates the deterministic policy every ``--every``
steps on 10 fixed episodes per scenario. Prints success rate and mean return per variant at each
evaluation point (medians over the seeds) and, last, one JSON object with the curves.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch

from trax_gym.rl.envs import ScenarioMix
from trax_gym.rl.train import make_model, make_vec_env, resolve_config


def evaluate(model, scenarios: list[str], observation: str, episodes: int) -> tuple[float, float]:
    successes, returns = [], []
    for name in scenarios:
        env = ScenarioMix([name], observation=observation)
        for k in range(episodes):
            obs, _ = env.reset(seed=10_000 + k)
            ret, done, info = 0.0, False, {}
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, r, terminated, truncated, info = env.step(action)
                ret += float(r)
                done = terminated or truncated
            successes.append(bool(info.get("is_success")))
            returns.append(ret)
        env.close()
    return float(np.mean(successes)), float(np.mean(returns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", action="append")
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--every", type=int, default=25_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    scenarios = args.scenario or ["StraightCorridor", "LTurn"]
    torch.set_num_threads(1)
    curves: dict[str, dict[int, list[tuple[float, float]]]] = {}
    for variant in ("raw", "v1"):
        curves[variant] = {}
        for seed in args.seeds:
            config = resolve_config(
                "ppo", scenarios, overrides={"observation": variant, "seed": seed}
            )
            venv = make_vec_env(config)
            model = make_model(config, venv, None)
            start = time.perf_counter()
            while model.num_timesteps < args.steps:
                model.learn(args.every, reset_num_timesteps=False)
                point = evaluate(model, scenarios, variant, args.episodes)
                curves[variant].setdefault(int(model.num_timesteps), []).append(point)
                print(
                    f"{variant:>4} seed {seed} {model.num_timesteps:>8} steps "
                    f"({time.perf_counter() - start:5.0f} s): success {point[0]:.2f} "
                    f"return {point[1]:6.2f}",
                    flush=True,
                )
            venv.close()
    print(f"\nPPO on {'+'.join(scenarios)}, medians over seeds {args.seeds}:")
    print(
        f"{'steps':>8}  {'raw success':>11}  {'v1 success':>10}  {'raw return':>10}  "
        f"{'v1 return':>9}"
    )
    summary = {}
    for steps in sorted(curves["v1"]):
        row = {}
        for variant in ("raw", "v1"):
            points = curves[variant].get(steps, [])
            row[variant] = (
                statistics.median(p[0] for p in points) if points else float("nan"),
                statistics.median(p[1] for p in points) if points else float("nan"),
            )
        summary[steps] = row
        print(
            f"{steps:>8}  {row['raw'][0]:>11.2f}  {row['v1'][0]:>10.2f}  "
            f"{row['raw'][1]:>10.2f}  {row['v1'][1]:>9.2f}"
        )
    print(json.dumps({"scenarios": scenarios, "curves": summary}))


if __name__ == "__main__":
    main()
