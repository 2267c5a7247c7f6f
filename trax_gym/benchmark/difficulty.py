"""``difficulty.png``: success against each difficulty metric, for worlds that carry them.

The buildings set and the real suite write BARN's five difficulty metrics (Perille et al.
2020) and the route's narrowest places into each scenario's ``assessment``
(:func:`trax_gym.scenarios.route_check.route_metrics`); they reach the run as the scenario's
``params``. A run over such worlds gets one panel per metric: the worlds called feasible are
grouped into bins of equal count along the metric (quantile bins, so each point stands on about
the same number of worlds), and each agent's success rate over a bin's episodes is drawn at the
bin's median metric value. Infeasible worlds are left out (no agent should finish them; their
outcomes are in the summary). Like the ladder's plot, each agent keeps its colour and marker.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

METRICS: tuple[tuple[str, str, bool], ...] = (
    ("distance_to_closest_obstacle", "distance to closest obstacle [m]", True),
    ("average_visibility", "average visibility [m]", True),
    ("dispersion", "dispersion [-]", False),
    ("characteristic_dimension", "characteristic dimension [m]", True),
    ("tortuosity", "tortuosity [-]", False),
    ("narrowest_corridor", "narrowest corridor [m]", True),
)
"""(key in the scenario's params, axis label, whether larger is easier). Axes where larger is
easier are inverted, so that harder is always to the right."""

MIN_WORLDS = 4
"""Fewest feasible worlds with metrics in a run for the plot to be drawn."""


def world_metrics(loaded: dict[str, Any]) -> dict[str, dict[str, float]]:
    """{scenario identity: {metric: value}} of the feasible worlds whose params carry metrics."""
    out: dict[str, dict[str, float]] = {}
    for identity, (_, sc) in loaded.items():
        params = getattr(sc, "params", None) or {}
        if params.get("feasible") is not True:
            continue
        values = {
            key: float(params[key])
            for key, _, _ in METRICS
            if isinstance(params.get(key), (int, float))
        }
        if values:
            out[identity] = values
    return out


def binned_success(
    records: list[dict[str, Any]],
    metrics_by_world: dict[str, dict[str, float]],
    key: str,
    bins: int,
) -> dict[str, list[tuple[float, float, int]]]:
    """Per agent, (bin's median metric value, success rate, episodes) for ``bins`` quantile bins
    of the worlds along ``key``; every agent gets the same bins."""
    worlds = sorted(
        (v[key], w) for w, v in metrics_by_world.items() if key in v and np.isfinite(v[key])
    )
    if not worlds:
        return {}
    groups = [g for g in np.array_split(np.arange(len(worlds)), min(bins, len(worlds))) if g.size]
    per_world: dict[tuple[str, str], list[float]] = {}
    for r in records:
        if r["scenario_id"] in metrics_by_world and r.get("outcome") != "error":
            per_world.setdefault((r["agent"], r["scenario_id"]), []).append(
                float(r["outcome"] == "success")
            )
    agents = sorted({a for a, _ in per_world})
    out: dict[str, list[tuple[float, float, int]]] = {}
    for agent in agents:
        points = []
        for g in groups:
            outcomes = [o for i in g for o in per_world.get((agent, worlds[i][1]), [])]
            if outcomes:
                centre = float(np.median([worlds[i][0] for i in g]))
                points.append((centre, float(np.mean(outcomes)), len(outcomes)))
        if points:
            out[agent] = points
    return out


def plot_difficulty(
    records: list[dict[str, Any]],
    loaded: dict[str, Any],
    out: Path,
    agents: list[str] | None = None,
    bins: int = 5,
) -> Path | None:
    """Write ``difficulty.png`` for the worlds of the run that carry metrics; None when there
    are fewer than :data:`MIN_WORLDS` of them, or without matplotlib."""
    by_world = world_metrics(loaded)
    if len(by_world) < MIN_WORLDS:
        return None
    from trax_gym.benchmark.runner import save_plot

    return save_plot(
        out / "difficulty.png",
        "difficulty plot",
        lambda: difficulty_figure(records, by_world, agents, bins),
    )


def difficulty_figure(records, by_world, agents=None, bins: int = 5):
    """The matplotlib figure of :func:`plot_difficulty`."""
    import matplotlib.pyplot as plt

    from trax_gym.benchmark.runner import plot_agent_line

    present = sorted({r["agent"] for r in records if r["scenario_id"] in by_world})
    order = list(agents) if agents else present
    order += [a for a in present if a not in order]
    drawn = [a for a in order if a in present]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), sharey=True)
    for ax, (key, label, easier_high) in zip(axes.flat, METRICS):
        series = binned_success(records, by_world, key, bins)
        values = [p[0] for pts in series.values() for p in pts]
        span = (max(values) - min(values)) if values else 1.0
        step = 0.01 * (span or 1.0)  # sideways offset between agents
        for agent in drawn:
            if agent in series:
                arr = np.array(series[agent])
                plot_agent_line(ax, order, drawn, agent, arr[:, 0], arr[:, 1], step)
        ax.set_xlabel(label)
        if easier_high:
            ax.invert_xaxis()
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate")
    axes[0, 0].set_ylim(-0.05, 1.05)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", title="agent", frameon=False)
    fig.suptitle(
        f"Success against difficulty: {len(by_world)} feasible worlds in {bins} quantile bins "
        "per metric (harder to the right)"
    )
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    return fig
