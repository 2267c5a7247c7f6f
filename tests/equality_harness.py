"""Equality harness: seeded episodes of every agent on the default suite, recorded step by step,
compared with a stored reference recorded by the plain (unoptimised) simulator.

Every speed-up of the simulator, the laser or the env must leave these records as they are: the
true pose within 1e-6 m (1e-6 rad), the same contacts (count and what was touched, each step),
the same outcome and the same number of steps; rewards, clearances and observations within
1e-5 (float32 observations, laser ranges averaged over the scan).

    python tests/equality_harness.py --check          # compare this checkout with the reference
    python tests/equality_harness.py --write          # re-record it (only with the plain code!)
    python tests/equality_harness.py --rewrite NAME   # re-record one scenario's episodes
    python tests/equality_harness.py --rewrite-agent NAME   # ... or one agent's

The reference in ``tests/data/equality/`` was recorded by the plain code of commit 313a668
(main before issue 14, before any optimisation) with one correction on purpose: the laser's
jump bound (``Laser._safe``) fixed so that a jump cannot pass into an occupied cell's corner
(it changed the scans, and so the policies' drives, in 5 of the 78 episodes).

OfficeLoop's episodes were re-recorded (``--rewrite OfficeLoop``) by the code of the commit
that redrew its map (issue 17: room A's door from the corridor moved west, so the loop can be
driven without a 270° turn in the room), the optimised simulator of that day: the plain code
never ran that map, and again when its route was moved (issue 17: the start east of room A's
door, so the turn into it has a run-up). Its entries therefore pin the simulator from then on,
not against the plain one.

The learned policies' episodes (ppo, sac) were re-recorded (``--rewrite-agent``) by their
numpy actors once those ran in float64, by the optimised simulator of that day (issue 18): the
reference had driven them by their torch models, whose float32 kernels differ between CPUs in
the last bits, and on a CPU without AVX-512 17 of those 26 episodes drifted apart from the
recording, some into other contacts. Their entries pin the simulator from then on. MPPI's
episodes (:data:`PINNED_AGENTS`) were added the same way once its weighted mean was computed in
one order on every CPU.

Each episode is capped at ``STEPS`` control periods so that the whole set runs in about a
minute; the cap covers starts, turns, doors, obstacles and contacts.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import trax_gym  # noqa: F401  (registers the ids)
from trax_gym.agents import Prior, Status
from trax_gym.agents.registry import AGENTS, make_agent, register_defaults
from trax_gym.benchmark.episodes import episode_seed
from trax_gym.benchmark.runner import suite

REFERENCE = Path(__file__).parent / "data" / "equality"
STEPS = 120
"""Control periods per episode at most (12 s of driving)."""
POSE_TOL = 1e-6
"""Largest allowed difference of the true pose [m, m, rad]."""
VALUE_TOL = 1e-5
"""Largest allowed difference of rewards, clearances and observations."""
COLUMNS = (
    "x",
    "y",
    "theta",
    "reward",
    "clearance",
    "obs_x",
    "obs_y",
    "obs_theta",
    "obs_v",
    "obs_kappa",
    "obs_dl",
    "obs_dtheta",
    "obs_end",
    "obs_next",
    "laser_mean",
)


RECORDED_AGENTS = ("base-trajectory", "dwa", "ppo", "pure-pursuit", "sac", "stanley")
"""The agents the plain reference was recorded with (the planner, the trackers, the shipped
policies)."""
PINNED_AGENTS = ("mppi",)
"""Agents added later, recorded by the optimised simulator of their day (``--rewrite-agent``):
their entries pin the simulator and the agent from then on, and that the episodes are the same
on every CPU (MPPI's weighted mean once went through numpy's SIMD ``exp`` and BLAS, whose
kernels the CPU picks)."""


def agents() -> list[str]:
    """The benchmark agents of the reference (each still registered)."""
    register_defaults()
    names = RECORDED_AGENTS + PINNED_AGENTS
    assert set(names) <= set(AGENTS), sorted(AGENTS)
    return list(names)


def _row(obs: dict, info: dict, reward: float) -> list[float]:
    pose = info["true_pose"]
    return [
        float(pose[0]),
        float(pose[1]),
        float(pose[2]),
        float(reward),
        float(info["clearance"]),
        *(float(v) for v in obs["pose"]),
        *(float(v) for v in obs["velocity"]),
        *(float(v) for v in obs["path"]),
        float(np.mean(obs["laser"], dtype=np.float64)),
    ]


def first_tied_planner(prior: Prior, params):
    """The planner choosing as it did when the reference was recorded: of tied candidates the
    first in the tree's order, the feedback and the rest of the last plan only when strictly
    better. (It now breaks ties to the feedback rule, which changes its drives; what this
    harness compares is the simulator.)"""
    from trax_gym.planner import BaseTrajectoryPlanner

    class FirstTied(BaseTrajectoryPlanner):
        def _break_tie(self, score, s_extra, best_score, extras, phi_extra, phi_fb):
            best = int(np.argmax(score))
            top, choice = float(score[best]), ("tree", self._tree_u2[best])
            for extra, sc in zip(extras, s_extra):
                if sc > top:
                    top, choice = float(sc), extra
            return choice

    return FirstTied(prior, params)


PLANNER_PARAMS = REFERENCE / "base_trajectory.yaml"
"""The planner's parameters the reference was driven with: the shipped ones may be retuned since
(what this harness compares is the simulator, not the planner)."""


def make_reference_agent(agent_name: str, prior: Prior):
    """The agent as the reference drove: the planner with :data:`PLANNER_PARAMS` and the
    tie-break of then (:func:`first_tied_planner`), any other agent as registered (a learned
    policy by its numpy actor, whose actions are the same on every CPU)."""
    if agent_name == "base-trajectory":
        from trax_gym.planner import PlannerParams

        return first_tied_planner(prior, PlannerParams.from_yaml(PLANNER_PARAMS))
    return make_agent(agent_name, prior)


def record_episode(scenario: str, agent_name: str, index: int = 0, steps: int = STEPS) -> dict:
    """One seeded episode (the benchmark's seed), its per-step table and its events."""
    env = gym.make(f"trax_gym/{scenario}-v0")
    seed = episode_seed(scenario, agent_name, index)
    obs, info = env.reset(seed=seed)
    agent = make_reference_agent(agent_name, Prior.from_scenario(env.unwrapped.scenario))  # type: ignore[attr-defined]
    agent.reset()
    rows = [_row(obs, info, 0.0)]
    contacts: list[list] = []
    outcome = "capped"
    for k in range(steps):
        action, _ = agent.predict(obs)
        if agent.status is Status.STOPPED:
            outcome = "stopped"
            break
        obs, reward, terminated, truncated, info = env.step(action)
        rows.append(_row(obs, info, reward))
        contacts.extend([k, c[3]] for c in info["contacts"])
        if info["is_success"]:
            outcome = "success"
            break
        if info["collision"]:
            outcome = "collision"
            break
        if terminated or truncated:
            outcome = "ended"
            break
    env.close()
    return {"rows": np.array(rows), "contacts": contacts, "outcome": outcome}


def record_all(steps: int = STEPS) -> dict[str, dict]:
    """Every agent on every scenario of the default suite, keyed ``scenario|agent``."""
    return {f"{s}|{a}": record_episode(s, a, 0, steps) for s in suite("default") for a in agents()}


def write(records: dict[str, dict], folder: Path = REFERENCE) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        folder / "rows.npz", **{k.replace("|", "__"): r["rows"] for k, r in records.items()}
    )
    events = {k: {"contacts": r["contacts"], "outcome": r["outcome"]} for k, r in records.items()}
    (folder / "events.json").write_text(json.dumps(events, indent=0, sort_keys=True) + "\n")


def load(folder: Path = REFERENCE) -> dict[str, dict]:
    events = json.loads((folder / "events.json").read_text())
    with np.load(folder / "rows.npz") as rows:
        return {k: {**e, "rows": rows[k.replace("|", "__")]} for k, e in events.items()}


def differences(new: dict, ref: dict) -> list[str]:
    """Human-readable differences of one episode record from its reference (empty: equal)."""
    out = []
    if new["outcome"] != ref["outcome"]:
        out.append(f"outcome {new['outcome']} != {ref['outcome']}")
    if [list(c) for c in new["contacts"]] != [list(c) for c in ref["contacts"]]:
        out.append(f"contacts {new['contacts'][:4]}... != {ref['contacts'][:4]}...")
    a, b = new["rows"], ref["rows"]
    if a.shape != b.shape:
        out.append(f"steps {a.shape[0] - 1} != {b.shape[0] - 1}")
        return out
    pose = np.abs(a[:, :3] - b[:, :3]).max(initial=0.0)
    if pose > POSE_TOL:
        out.append(f"pose differs by {pose:.3g}")
    rest = np.abs(a[:, 3:] - b[:, 3:]).max(axis=0, initial=0.0)
    for name, d in zip(COLUMNS[3:], rest):
        if d > VALUE_TOL:
            out.append(f"{name} differs by {d:.3g}")
    return out


def largest_pose_difference(new: dict[str, dict], ref: dict[str, dict]) -> float:
    return max(
        float(np.abs(new[k]["rows"][:, :3] - ref[k]["rows"][:, :3]).max())
        for k in ref
        if new[k]["rows"].shape == ref[k]["rows"].shape
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="re-record the reference")
    parser.add_argument("--check", action="store_true", help="compare with the reference")
    parser.add_argument(
        "--rewrite",
        metavar="SCENARIO",
        action="append",
        help="re-record this scenario's episodes only, keeping the rest (its map changed)",
    )
    parser.add_argument(
        "--rewrite-agent",
        metavar="AGENT",
        action="append",
        help="re-record this agent's episodes only, keeping the rest (the agent changed)",
    )
    args = parser.parse_args()
    if args.rewrite or args.rewrite_agent:
        ref = load()
        scenarios, named = args.rewrite or [], args.rewrite_agent or []
        keys = {f"{s}|{a}" for s in scenarios for a in agents()}
        keys |= {f"{s}|{a}" for s in suite("default") for a in named}
        for key in sorted(keys):
            scenario, a = key.split("|")
            ref[key] = record_episode(scenario, a, 0, STEPS)
        write(ref)
        print(f"re-recorded {', '.join(scenarios + named)} in {REFERENCE}")
        return 0
    records = record_all()
    if args.write:
        write(records)
        print(f"wrote {len(records)} episodes to {REFERENCE}")
        return 0
    ref = load()
    bad = {k: d for k in ref if (d := differences(records[k], ref[k]))}
    for k, d in bad.items():
        print(f"{k}: {'; '.join(d)}")
    steps = sum(r["rows"].shape[0] - 1 for r in records.values())
    print(
        f"{len(ref) - len(bad)} of {len(ref)} episodes equal ({steps} steps); largest pose "
        f"difference {largest_pose_difference(records, ref):.3g}"
    )
    print(json.dumps({"episodes": len(ref), "unequal": len(bad), "steps": steps}))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
