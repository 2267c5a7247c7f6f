"""Benchmark runs made by hand, for the report and compare tests: records shaped like the
runner's, on a shipped scenario, with a trace along its route and the metrics chosen by the
test (no episode is simulated)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from trax_gym.benchmark.episodes import episode_seed
from trax_gym.benchmark.identity import scenario_id
from trax_gym.benchmark.runner import KIND, SCHEMA
from trax_gym.envs import resolve_scenario


def route_trace(scenario: str, step: float = 0.1) -> tuple[list, list]:
    """(points, headings): the route's polyline every ``step`` metres, heading along it."""
    sc = resolve_scenario(scenario)
    pts, headings = [], []
    for a, b in zip(sc.path.points[:-1], sc.path.points[1:]):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step))
        theta = math.atan2(b[1] - a[1], b[0] - a[0])
        for t in np.linspace(0.0, 1.0, n, endpoint=False):
            pts.append((a + t * (b - a)).round(4).tolist())
            headings.append(round(theta, 4))
    pts.append(sc.path.points[-1].round(4).tolist())
    headings.append(headings[-1])
    return pts, headings


def record(
    scenario: str,
    agent: str,
    index: int,
    outcome: str = "success",
    *,
    time: float = 50.0,
    path_length: float = 13.0,
    barn_score: float = 0.125,
    min_clearance: float = 0.3,
    steps: int | None = None,
    headings: bool = True,
) -> dict:
    """One episode record of ``agent`` on ``scenario`` with these metrics."""
    sc = resolve_scenario(scenario)
    identity = scenario_id(sc)
    trace, theta = route_trace(scenario)
    if outcome != "success":  # ended part-way
        cut = max(2, len(trace) // 2)
        trace, theta = trace[:cut], theta[:cut]
    rec = {
        "scenario": sc.name,
        "scenario_id": identity,
        "agent": agent,
        "index": index,
        "seed": episode_seed(identity, agent, index),
        "outcome": outcome,
        "time": time,
        "steps": len(trace) - 1 if steps is None else steps,
        "path_length": path_length,
        "max_cross_track": 0.2,
        "rms_cross_track": 0.1,
        "min_clearance": min_clearance,
        "compute_ms_median": 1.0,
        "compute_ms_p95": 2.0,
        "u2_smoothness": 0.1,
        "optimal_time": 4.0,
        "reference_speed": 2.78,
        "barn_score": barn_score,
        "trace": trace,
        "obstacles": [],
        "agent_stats": {},
        "wall_s": 1.0,
    }
    if headings:
        rec["headings"] = theta
    return rec


def write_run(folder: Path, records: list[dict], agents: list[str] | None = None) -> Path:
    """A run folder with an ``episodes.jsonl`` of these records (header first); its path."""
    folder.mkdir(parents=True, exist_ok=True)
    agents = agents or list(dict.fromkeys(r["agent"] for r in records))
    scenarios = {}
    for r in records:
        scenarios.setdefault(
            r["scenario_id"], {"name": r["scenario"], "given_as": r["scenario"], "profile": "trax"}
        )
    header = {
        "schema": SCHEMA,
        "kind": KIND,
        "command": "trax-gym benchmark (made by hand for a test)",
        "agents": agents,
        "run": {"scenarios": list(scenarios), "agents": agents, "seeds": 0},
        "scenarios": scenarios,
    }
    lines = [json.dumps(header)] + [json.dumps(r) for r in records]
    (folder / "episodes.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return folder
