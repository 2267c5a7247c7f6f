"""Map-based localisation against the simulator's truth: odometry alone vs localised.

    python benchmarks/localization.py [--routes thesis,real,buildings:5] [--profiles trax,...]
                                      [--agent base-trajectory] [--seeds 1] [--map-noise 0]

Each route (a scenario) is driven by ``--agent`` (default the planner, on its own pose estimate
— odometry, or the localised pose for a ``+loc`` agent) until it ends; beside it a
:class:`~trax_gym.localization.MapLocalizer`, reset at the start pose, is fed every observation
and nothing else. Per route, profile and seed it prints the RMS and the largest position error
[m] and the RMS heading error [°] of the odometry pose and of the localised pose against the
truth (``info["true_pose"]``, read only here), the drive's outcome, and the median time of one
``update`` [µs]. Routes: ``thesis``, ``real`` (the suites of ``trax-gym``), ``buildings:N`` (the
first N worlds of the buildings test split) or scenario names. Profiles: the chair the
simulator drives — ``trax`` (calibrated, as the thesis's chair, §3) and ``trax_uncalibrated``
(wheel radii and track off, so odometry drifts); the prior is the same profile's nominal part.
``--map-noise F`` gives the localiser (not the agent) a map whose wall faces are rough: each
cell on a boundary between free and occupied flips with probability F, a one-cell error as a
SLAM map has, while the simulated world keeps the true walls. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np
from tqdm import tqdm

from trax_gym.agents import Prior, Status
from trax_gym.agents.registry import make_agent
from trax_gym.benchmark.episodes import episode_seed
from trax_gym.benchmark.runner import suite
from trax_gym.envs import TraxEnv, resolve_scenario
from trax_gym.localization import MapLocalizer
from trax_gym.maps import FREE, OCCUPIED, GridMap
from trax_gym.vehicle import load_profile


def routes(text: str) -> list[str]:
    names: list[str] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        if part.startswith("buildings:"):
            names += suite("buildings")[: int(part.split(":", 1)[1])]
        elif part in ("thesis", "real", "buildings", "ladder"):
            names += suite(part)
        else:
            names.append(part)
    return names


def errors(estimate, truth) -> tuple[float, float]:
    """(position error [m], |heading error| [rad])."""
    dth = (float(estimate[2]) - float(truth[2]) + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(float(estimate[0]) - truth[0], float(estimate[1]) - truth[1]), abs(dth)


def rough(grid: GridMap, fraction: float, seed: int) -> GridMap:
    """``grid`` with each cell on a free/occupied boundary flipped with probability
    ``fraction`` (unknown cells count as occupied)."""
    occ = grid.occupied
    padded = np.pad(occ, 1, mode="edge")
    differs = np.zeros_like(occ)
    for dr, dc in ((0, 1), (2, 1), (1, 0), (1, 2)):
        differs |= padded[dr : dr + occ.shape[0], dc : dc + occ.shape[1]] != occ
    flip = differs & (np.random.default_rng(seed).random(occ.shape) < fraction)
    cells = np.where(occ ^ flip, OCCUPIED, FREE)
    return GridMap(cells, grid.resolution, grid.origin, name=f"{grid.name} (rough)")


def drive(
    name: str, profile_name: str, agent_name: str, index: int, map_noise: float = 0.0
) -> dict:
    scenario = resolve_scenario(name)
    scenario = dataclasses.replace(scenario, profile=load_profile(profile_name))
    env = TraxEnv(scenario)
    prior = Prior.from_scenario(scenario)
    agent = make_agent(agent_name, prior)
    agent.reset()
    obs, info = env.reset(seed=episode_seed(name, f"localization|{profile_name}", index))
    localizer = MapLocalizer()
    if map_noise > 0:
        prior = dataclasses.replace(prior, grid=rough(scenario.grid, map_noise, index))
    localizer.reset(prior, obs["pose"])
    odo, loc, micro = [], [], []
    outcome = "timeout"
    while True:
        start = time.perf_counter()
        estimate = localizer.update(obs)
        micro.append((time.perf_counter() - start) * 1e6)
        odo.append(errors(obs["pose"], info["true_pose"]))
        loc.append(errors(estimate, info["true_pose"]))
        action, _ = agent.predict(obs)
        if agent.status is not Status.DRIVING:
            outcome = agent.status.value
            break
        obs, _, terminated, truncated, info = env.step(action)
        if info["is_success"] or info["collision"] or terminated or truncated:
            outcome = (
                "success" if info["is_success"] else "collision" if info["collision"] else outcome
            )
            break
    env.close()
    o, e = np.array(odo), np.array(loc)

    def rms(a):
        return float(np.sqrt(np.mean(a**2)))

    return {
        "route": name,
        "profile": profile_name,
        "index": index,
        "steps": len(o),
        "outcome": outcome,
        "odometry_rms_m": round(rms(o[:, 0]), 4),
        "odometry_max_m": round(float(o[:, 0].max()), 4),
        "odometry_rms_deg": round(math.degrees(rms(o[:, 1])), 3),
        "localized_rms_m": round(rms(e[:, 0]), 4),
        "localized_max_m": round(float(e[:, 0].max()), 4),
        "localized_rms_deg": round(math.degrees(rms(e[:, 1])), 3),
        "update_us_median": round(statistics.median(micro[1:] or micro), 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--routes", default="thesis,real,buildings:5")
    parser.add_argument("--profiles", default="trax,trax_uncalibrated")
    parser.add_argument("--agent", default="base-trajectory")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--map-noise", type=float, default=0.0)
    args = parser.parse_args()
    names = routes(args.routes)
    profiles = [p for p in args.profiles.split(",") if p]
    jobs = [(n, p, i) for n in names for p in profiles for i in range(args.seeds)]
    rows = []
    print(
        f"{'route':26s} {'profile':18s} {'steps':>5s} {'outcome':10s} "
        f"{'odo rms/max [m]':>16s} {'odo [°]':>7s}   {'loc rms/max [m]':>16s} {'loc [°]':>7s} "
        f"{'µs':>6s}"
    )
    for name, profile, index in tqdm(jobs, desc="drives", unit="drive", file=sys.stderr):
        r = drive(name, profile, args.agent, index, args.map_noise)
        rows.append(r)
        tqdm.write(
            f"{name:26s} {profile:18s} {r['steps']:5d} {r['outcome']:10s} "
            f"{r['odometry_rms_m']:7.4f}/{r['odometry_max_m']:7.4f} {r['odometry_rms_deg']:7.3f}   "
            f"{r['localized_rms_m']:7.4f}/{r['localized_max_m']:7.4f} "
            f"{r['localized_rms_deg']:7.3f} {r['update_us_median']:6.0f}",
            file=sys.stdout,
        )
    worst_m = max(r["localized_rms_m"] for r in rows)
    worst_deg = max(r["localized_rms_deg"] for r in rows)
    us = statistics.median(r["update_us_median"] for r in rows)
    print(
        f"worst localised RMS over {len(rows)} drives: {worst_m:.4f} m, {worst_deg:.3f}°; "
        f"worst odometry RMS {max(r['odometry_rms_m'] for r in rows):.4f} m; "
        f"median update {us:.0f} µs ({1e6 / 10 / us:.0f}× inside a 10 Hz period)"
    )
    print(
        json.dumps(
            {
                "agent": args.agent,
                "map_noise": args.map_noise,
                "drives": rows,
                "worst_localized_rms_m": worst_m,
                "worst_localized_rms_deg": worst_deg,
                "worst_odometry_rms_m": max(r["odometry_rms_m"] for r in rows),
                "update_us_median": us,
            }
        )
    )


if __name__ == "__main__":
    main()
