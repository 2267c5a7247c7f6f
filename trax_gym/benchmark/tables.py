"""Comparisons the plain summary (a row per agent and scenario) does not make: every agent
side by side per scenario (success with collisions, and the BARN score), learned policies on
seen against unseen worlds, and agents with the shield against the same agents without it.

Both read only the run's records and its header (which keeps every agent's parameters as
used, a policy's training target among them), so ``trax-gym benchmark`` writes them into
``tables.md`` and they can be rebuilt from any finished run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trax_gym.benchmark import metrics
from trax_gym.benchmark.episodes import SHIELDED

PLANNER = "base-trajectory"
"""The agent the learned policies are set beside."""


def seen(scenario: str, target: list[str] | str | None) -> bool:
    """Whether a policy trained on ``target`` (its card's list of scenario names, as
    ``trax-gym train`` writes it) saw ``scenario`` in training.

    Besides names, a target may hold a set: ``ladder`` (the curriculum over every ladder level)
    or ``buildings-train`` (the buildings set's train split)."""
    names = [target] if isinstance(target, str) else list(target or [])
    if scenario in names:
        return True
    if "ladder" in names and scenario.startswith("Ladder") and scenario[6:].isdigit():
        return True
    if "buildings-train" in names and scenario.startswith("Building") and scenario[8:].isdigit():
        from trax_gym.scenarios.buildings import world_split

        return world_split(int(scenario[8:])) == "train"
    return False


def _targets(header: dict[str, Any] | None) -> dict[str, Any]:
    """{agent: its training target} for the agents whose parameters name one."""
    out: dict[str, Any] = {}
    for entry in (header or {}).get("scenarios", {}).values():
        for agent, params in entry.get("agents", {}).items():
            if isinstance(params, dict) and "target" in params:
                out.setdefault(agent, params["target"])
    return out


def _rate(records: list[dict[str, Any]], outcome: str) -> tuple[float, float, float, int]:
    """(rate, 95 % bootstrap low, high, episodes) of ``outcome`` over ``records``."""
    hits = [float(r["outcome"] == outcome) for r in records]
    if not hits:
        return (float("nan"),) * 3 + (0,)  # type: ignore[return-value]
    lo, hi = metrics.bootstrap_ci(hits, np.mean)
    return float(np.mean(hits)), lo, hi, len(hits)


def _cell(rate: tuple[float, float, float, int]) -> str:
    value, lo, hi, n = rate
    if n == 0:
        return "–"
    return f"{value:.0%} [{lo:.0%}, {hi:.0%}] (n={n})"


def generalisation(
    records: list[dict[str, Any]], header: dict[str, Any] | None
) -> list[dict[str, Any]]:
    """Per learned policy (with or without the shield): success and collision rates on the
    scenarios of the run it was trained on and on those it was not, with the planner's success
    on the same two sets of scenarios beside it."""
    targets = _targets(header)
    rows = []
    for agent, target in targets.items():
        mine = [r for r in records if r["agent"] == agent]
        for part, want in (("seen", True), ("unseen", False)):
            recs = [r for r in mine if seen(r["scenario"], target) == want]
            if not recs:
                continue
            names = {r["scenario_id"] for r in recs}
            planner = [r for r in records if r["agent"] == PLANNER and r["scenario_id"] in names]
            rows.append(
                {
                    "agent": agent,
                    "part": part,
                    "scenarios": len(names),
                    "success": _rate(recs, "success"),
                    "collision": _rate(recs, "collision"),
                    "planner_success": _rate(planner, "success"),
                }
            )
    return rows


def shield_effect(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per agent run both with and without the shield, over the scenarios both ran: success and
    collision rates side by side, and how often the shield stepped in (the share of control
    periods it replaced the action or stopped the chair, and the episodes it stopped in)."""
    agents = {r["agent"] for r in records}
    rows = []
    for shielded in sorted(a for a in agents if a.endswith(SHIELDED)):
        plain = shielded.removesuffix(SHIELDED)
        if plain not in agents:
            continue
        both = {r["scenario_id"] for r in records if r["agent"] == plain} & {
            r["scenario_id"] for r in records if r["agent"] == shielded
        }
        p = [r for r in records if r["agent"] == plain and r["scenario_id"] in both]
        s = [r for r in records if r["agent"] == shielded and r["scenario_id"] in both]
        stats = [r.get("agent_stats") or {} for r in s]
        periods = sum(
            st.get("passed", 0) + st.get("replaced", 0) + st.get("stopped", 0) for st in stats
        )
        replaced = sum(st.get("replaced", 0) for st in stats)
        stopped = sum(st.get("stopped", 0) for st in stats)
        rows.append(
            {
                "agent": plain,
                "scenarios": len(both),
                "success": _rate(p, "success"),
                "success_shielded": _rate(s, "success"),
                "collision": _rate(p, "collision"),
                "collision_shielded": _rate(s, "collision"),
                "replaced_share": replaced / periods if periods else float("nan"),
                "stopped_share": stopped / periods if periods else float("nan"),
                "episodes_stopped": sum(st.get("stopped", 0) > 0 for st in stats),
                "episodes": len(s),
            }
        )
    return rows


def by_scenario(records: list[dict[str, Any]]) -> tuple[list[str], list[str], dict]:
    """The run as a matrix: (scenarios, agents, {(scenario, agent): (success rate, collision
    rate, BARN score's IQM over the episodes, episodes)}), scenarios and agents in the order
    they first appear in the records (the run's order)."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in records))
    agents = list(dict.fromkeys(r["agent"] for r in records))
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["scenario"], r["agent"]), []).append(r)
    cells: dict[tuple[str, str], tuple[float, float, float, int]] = {}
    for key, recs in groups.items():
        barn = [float(r.get("barn_score") or 0.0) for r in recs]
        cells[key] = (
            float(np.mean([r["outcome"] == "success" for r in recs])),
            float(np.mean([r["outcome"] == "collision" for r in recs])),
            float(metrics.iqm(barn)),
            len(recs),
        )
    return scenarios, agents, cells


def _matrix(records: list[dict[str, Any]]) -> list[str]:
    """The two by-scenario tables as Markdown lines."""
    scenarios, agents, cells = by_scenario(records)
    head = ["| scenario | " + " | ".join(agents) + " |", "|---|" + "---:|" * len(agents)]

    def success(cell: tuple[float, float, float, int] | None) -> str:
        if cell is None:
            return "–"
        return f"{cell[0]:.0%}" + (f" ({cell[1]:.0%} coll.)" if cell[1] > 0 else "")

    lines = [
        "## Success by scenario",
        "",
        "The share of episodes that arrived, with the share that collided in brackets (the rest "
        "stopped and called for help, or timed out).",
        "",
        *head,
    ]
    lines += [
        f"| {sc} | " + " | ".join(success(cells.get((sc, a))) for a in agents) + " |"
        for sc in scenarios
    ]
    scored = [sc for sc in scenarios if any(cells.get((sc, a), (0, 0, 0.0))[2] > 0 for a in agents)]
    if scored:
        lines += [
            "",
            "## BARN score by scenario",
            "",
            "The interquartile mean over the episodes (0 for a failure); scenarios where every "
            "agent scores 0 are left out.",
            "",
            *head,
        ]
        lines += [
            f"| {sc} | "
            + " | ".join(f"{cells[(sc, a)][2]:.3f}" if (sc, a) in cells else "–" for a in agents)
            + " |"
            for sc in scored
        ]
    return [*lines, ""]


def markdown(records: list[dict[str, Any]], header: dict[str, Any] | None) -> str:
    """The tables as Markdown (an empty string for a run without records)."""
    if not records:
        return ""
    parts = _matrix(records)
    gen = generalisation(records, header)
    if gen:
        parts += [
            "## Learned policies on seen and unseen worlds",
            "",
            "| policy | worlds | scenarios | success [95% CI] | collision [95% CI] "
            f"| {PLANNER} success [95% CI] |",
            "|---|---|---|---|---|---|",
        ]
        parts += [
            f"| {r['agent']} | {r['part']} | {r['scenarios']} | {_cell(r['success'])} "
            f"| {_cell(r['collision'])} | {_cell(r['planner_success'])} |"
            for r in gen
        ]
        parts.append("")
    shield = shield_effect(records)
    if shield:
        parts += [
            "## The shield: agents with and without it",
            "",
            "| agent | scenarios | success | success, shielded | collision "
            "| collision, shielded | periods replaced | periods stopped | episodes it stopped in |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        parts += [
            f"| {r['agent']} | {r['scenarios']} | {_cell(r['success'])} "
            f"| {_cell(r['success_shielded'])} | {_cell(r['collision'])} "
            f"| {_cell(r['collision_shielded'])} | {r['replaced_share']:.1%} "
            f"| {r['stopped_share']:.1%} | {r['episodes_stopped']} of {r['episodes']} |"
            for r in shield
        ]
        parts.append("")
    return "\n".join(parts)
