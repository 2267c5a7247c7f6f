"""Replanning speed of the base-trajectory planner, on one core.

    python benchmarks/planner_speed.py [--cycles 200]

One replanning cycle = the local obstacle layer from a laser scan plus the rollout, footprint
check and criterion of every candidate (BaseTrajectoryPlanner.replan). Scene: ChairsInCorridor
(seed 3) a few metres in, the trax profile. Three sizes: 2,000 candidates over a 56-step horizon
(the first 2,000 of a 7-angle, 4-piece tree) and the default tree, each with one check of the
tree (no preferred margin), also ``delay_aware`` (the wheels predicted behind the steering
delay and slew), and as shipped (``_shipped``: delay-aware, the tree checked a second time
with the preferred margin); the thesis-sized tree (THESIS_SIZED); the default tree's check
(points all round the outline, ``point_spacing``, 3 times a step) against the side points it
replaced, and without the clearance term (``j4`` = 0; every other row has it as shipped).
MPPI (:mod:`trax_gym.agents.mppi`) at 2,000 samples × 56 steps and at its shipped 1,000: one
cycle is its obstacle layer from the scan and one MPPI update. Medians over ``--cycles``
cycles; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import replace

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

import numpy as np

from trax_gym.agents import Prior
from trax_gym.agents.base import laser_returns
from trax_gym.agents.mppi import Mppi, MppiParams
from trax_gym.envs import TraxEnv
from trax_gym.planner import THESIS_SIZED, BaseTrajectoryPlanner, PlannerParams
from trax_gym.resources import data_dir


def scene():
    env = TraxEnv("ChairsInCorridor")
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.15, 0.0], np.float32))
    return env, obs


def truncated(planner: BaseTrajectoryPlanner, n: int) -> BaseTrajectoryPlanner:
    """The planner with only the first ``n`` base trajectories of its tree."""
    planner._tree_u2 = planner._tree_u2[:n]
    planner._tree_phi = planner._tree_phi[:n].copy()
    planner._tree_tan = planner._tree_tan[:n].copy()
    planner._score, planner._collided = np.empty(n), np.empty(n, dtype=np.bool_)
    planner._end, planner._switched = np.empty((n, 3)), np.empty(n, dtype=np.bool_)
    return planner


def time_cycles(planners: dict[str, BaseTrajectoryPlanner], obs, cycles: int) -> dict[str, float]:
    """Median time [ms] of one replanning cycle of each planner, timed in turn, cycle by cycle
    (interleaved, so that a busy machine slows every contender alike)."""
    pose = obs["pose"].astype(float)
    laser = obs["laser"].astype(float)
    for planner in planners.values():
        planner.replan(pose, laser, 0.0)  # compile / warm
    times: dict[str, list[float]] = {key: [] for key in planners}
    for _ in range(cycles):
        for key, planner in planners.items():
            start = time.perf_counter()
            planner.replan(pose, laser, 0.0)
            times[key].append(time.perf_counter() - start)
    return {key: statistics.median(t) * 1e3 for key, t in times.items()}


def time_mppi(prior: Prior, obs, cycles: int) -> dict[str, float]:
    """Median time [ms] of one MPPI cycle (the layer from the scan, one update) at 2,000 and at
    the shipped 1,000 samples, in turns."""
    agents = {
        "mppi_ms_2000x56": Mppi(prior, MppiParams(samples=2000, horizon=56)),
        "mppi_ms_shipped": Mppi(prior, MppiParams.from_yaml(data_dir("baselines") / "mppi.yaml")),
    }
    pose = obs["pose"].astype(float)
    speed = float(obs["velocity"][0])

    def cycle(agent: Mppi) -> None:
        points = laser_returns(prior.profile, pose, obs["laser"], agent.params.neighbour_tolerance)
        agent.plan(pose, speed, agent._layer(points))

    for agent in agents.values():
        cycle(agent)  # compile / warm
    times: dict[str, list[float]] = {key: [] for key in agents}
    for _ in range(cycles):
        for key, agent in agents.items():
            start = time.perf_counter()
            cycle(agent)
            times[key].append(time.perf_counter() - start)
    for key, agent in agents.items():
        print(
            f"{key:30s} {agent.params.samples:6d} samples    x {agent.params.horizon} steps: "
            f"{statistics.median(times[key]) * 1e3:7.2f} ms"
        )
    return {key: round(statistics.median(t) * 1e3, 3) for key, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=200)
    args = parser.parse_args()
    env, obs = scene()
    prior = Prior.from_scenario(env.scenario)
    # One check of the tree each (no preferred margin, whose second check doubles a cycle: the
    # "_shipped" rows have it, as the shipped parameters do).
    plain = replace(PlannerParams(), delay_aware=False, preferred_margin=0.0)
    sized = replace(plain, levels=(-0.55, -0.3, -0.1, 0.0, 0.1, 0.3, 0.6))
    planners = {
        "replan_ms_2000x56": truncated(BaseTrajectoryPlanner(prior, sized), 2000),
        "replan_ms_2000x56_delay_aware": truncated(
            BaseTrajectoryPlanner(prior, replace(sized, delay_aware=True)), 2000
        ),
        "replan_ms_2000x56_shipped": truncated(
            BaseTrajectoryPlanner(prior, replace(PlannerParams(), levels=sized.levels)), 2000
        ),
        "replan_ms_default": BaseTrajectoryPlanner(prior, plain),
        "replan_ms_default_delay_aware": BaseTrajectoryPlanner(
            prior, replace(plain, delay_aware=True)
        ),
        "replan_ms_default_shipped": BaseTrajectoryPlanner(prior, PlannerParams()),
        "replan_ms_default_side_points": BaseTrajectoryPlanner(
            prior,
            replace(plain, point_spacing=0.0, check_substeps=1, obstacle_radius=0.08),
        ),
        "replan_ms_default_no_clearance": BaseTrajectoryPlanner(prior, replace(plain, j4=0.0)),
        "replan_ms_thesis": BaseTrajectoryPlanner(prior, THESIS_SIZED),
    }
    results = {}
    for key, ms in time_cycles(planners, obs, args.cycles).items():
        planner = planners[key]
        n = len(planner._tree_u2) + 2
        plan = planner.plan or planner.replan(
            obs["pose"].astype(float), obs["laser"].astype(float), 0.0
        )
        print(
            f"{key:30s} {n:6d} candidates x {planner.params.horizon} steps: {ms:7.2f} ms "
            f"({planner.params.replan_steps * 0.1:.1f} s between replans); "
            f"{plan.clear if plan else 0} clear"
        )
        results[key] = round(ms, 3)
    results.update(time_mppi(prior, obs, args.cycles))
    for size in ("2000x56", "default"):
        ratio = results[f"replan_ms_{size}_delay_aware"] / results[f"replan_ms_{size}"]
        print(f"delay-aware / thesis rollout, {size}: {ratio:.2f}")
        results[f"delay_aware_ratio_{size}"] = round(ratio, 3)
    ratios = {
        "outline_ratio_default": results["replan_ms_default"]
        / results["replan_ms_default_side_points"],
        "clearance_ratio_default": results["replan_ms_default"]
        / results["replan_ms_default_no_clearance"],
    }
    print(
        f"outline (the default) / side points, default tree: {ratios['outline_ratio_default']:.2f}"
    )
    print(f"with J4 / without, default tree: {ratios['clearance_ratio_default']:.2f}")
    results.update({k: round(v, 3) for k, v in ratios.items()})
    print(json.dumps(results))


if __name__ == "__main__":
    main()
