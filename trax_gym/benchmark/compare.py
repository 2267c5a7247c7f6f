"""``trax-gym compare RUN_A RUN_B``: what changed between two benchmark runs, and whether it is
more than chance.

Episodes are paired by identity — (scenario identity, agent, episode index), so the two of a
pair had the same scenario content and the same seed (:mod:`trax_gym.benchmark.identity`) —
and an errored episode in either run drops its pair. Per agent and scenario, and per agent over
all its scenarios, each metric's difference B − A of the statistic the summary shows (the rate
for outcomes, the interquartile mean otherwise) comes with a paired bootstrap 95% interval
(:func:`trax_gym.benchmark.metrics.paired_bootstrap_ci`); a difference is *significant* when
its interval excludes 0. Time to goal and path length are compared over the pairs that reached
the goal in both runs, as the summary takes them over successful episodes.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from trax_gym.benchmark import metrics

Key = tuple[str, str, int]

METRICS: list[tuple[str, str, str, str]] = [
    ("success rate", "success", "rate", "{:+.0%}"),
    ("collision rate", "collision", "rate", "{:+.0%}"),
    ("stopped rate", "stopped", "rate", "{:+.0%}"),
    ("timeout rate", "timeout", "rate", "{:+.0%}"),
    ("BARN score", "barn_score", "all", "{:+.3f}"),
    ("time to goal [s]", "time", "both succeeded", "{:+.1f}"),
    ("path length [m]", "path_length", "both succeeded", "{:+.2f}"),
    ("RMS Δl [m]", "rms_cross_track", "all", "{:+.3f}"),
    ("max Δl [m]", "max_cross_track", "all", "{:+.3f}"),
    ("min clearance [m]", "min_clearance", "all", "{:+.3f}"),
    ("u2 rate RMS [1/s]", "u2_smoothness", "all", "{:+.3f}"),
    ("compute median [ms/step]", "compute_ms_median", "all", "{:+.2f}"),
]
"""(label, record field or outcome, which pairs, format): rates are outcome shares over every
pair; "all" an IQM over every pair; "both succeeded" an IQM over pairs successful in both."""


def _load(spec: str | Path) -> tuple[Path, dict[Key, dict[str, Any]]]:
    """A run folder (or its episodes.jsonl) → (the file, {identity key: record})."""
    from trax_gym.benchmark.runner import RunError, read_run

    path = Path(spec)
    if path.is_dir():
        path = path / "episodes.jsonl"
    if not path.is_file():
        raise RunError(f"{spec}: not a benchmark run (no {path.name} there)")
    header, records, _ = read_run(path)
    if header is None or not records:
        raise RunError(f"{path}: holds no episodes")
    return path, {(r["scenario_id"], r["agent"], r["index"]): r for r in records}


def _value(record: dict[str, Any], field: str, kind: str) -> float:
    if kind == "rate":
        return float(record["outcome"] == field)
    value = record.get(field)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return math.nan
    return float(value)


def differences(
    a: dict[Key, dict[str, Any]], b: dict[Key, dict[str, Any]], *, seed: int = 0
) -> list[dict[str, Any]]:
    """One row per (agent, scenario identity or "all", metric) over the pairs of ``a`` and ``b``
    ({identity key: record}, errored episodes left out): the statistic in A and in B, B − A, its
    paired bootstrap 95% interval (``lo``, ``hi``), ``pairs`` and ``significant``."""
    common = [k for k in a if k in b and "error" not in (a[k]["outcome"], b[k]["outcome"])]
    groups: dict[tuple[str, str], list[Key]] = {}
    for key in common:
        identity, agent, _ = key
        groups.setdefault((agent, identity), []).append(key)
    for agent in dict.fromkeys(agent for agent, _ in list(groups)):
        identities = [s for g, s in groups if g == agent]
        if len(identities) > 1:
            groups[(agent, "all")] = [k for s in identities for k in groups[(agent, s)]]
    rows = []
    for (agent, identity), keys in groups.items():
        for label, field, which, _ in METRICS:
            kind = "rate" if which == "rate" else "value"
            pairs = keys
            if which == "both succeeded":
                pairs = [k for k in keys if a[k]["outcome"] == b[k]["outcome"] == "success"]
            x = np.array([_value(a[k], field, kind) for k in pairs])
            y = np.array([_value(b[k], field, kind) for k in pairs])
            ok = np.isfinite(x) & np.isfinite(y)
            x, y = x[ok], y[ok]
            statistic = np.mean if kind == "rate" else metrics.iqm
            if x.size:
                sa, sb = float(statistic(x)), float(statistic(y))
                lo, hi = metrics.paired_bootstrap_ci(x, y, statistic, seed=seed)
            else:
                sa = sb = lo = hi = math.nan
            rows.append(
                {
                    "agent": agent,
                    "scenario_id": identity,
                    "scenario": "all"
                    if identity == "all"
                    else a[pairs[0]]["scenario"]
                    if pairs
                    else identity.rsplit("-", 1)[0],
                    "metric": label,
                    "pairs": int(x.size),
                    "a": sa,
                    "b": sb,
                    "difference": sb - sa,
                    "lo": lo,
                    "hi": hi,
                    "significant": bool(x.size and (lo > 0 or hi < 0)),
                }
            )
    return rows


def _no_common_message(a_path: Path, a: dict, b_path: Path, b: dict) -> str:
    """Why two runs share no episode: their scenarios and agents side by side."""

    def parts(run: dict) -> tuple[set, set, set]:
        return {k[0] for k in run}, {k[1] for k in run}, {k[0].rsplit("-", 1)[0] for k in run}

    sa, ga, na = parts(a)
    sb, gb, nb = parts(b)
    hints = []
    if not sa & sb and na & nb:
        hints.append(
            f"scenarios {sorted(na & nb)} are in both by name but with other content (identities "
            f"{sorted(s for s in sa if s.rsplit('-', 1)[0] in nb)} vs "
            f"{sorted(s for s in sb if s.rsplit('-', 1)[0] in na)})"
        )
    elif not sa & sb:
        hints.append(f"no scenario in common: {sorted(sa)} vs {sorted(sb)}")
    if not ga & gb:
        hints.append(f"no agent in common: {sorted(ga)} vs {sorted(gb)}")
    if not hints:
        hints.append("the episodes they share errored in one of them")
    return (
        f"{a_path} and {b_path} have no episode in common (paired by scenario identity, agent "
        f"and episode index): " + "; ".join(hints)
    )


def markdown(rows: list[dict[str, Any]]) -> str:
    """The differences as a Markdown table, significant ones marked."""
    formats = {label: fmt for label, _, _, fmt in METRICS}
    plain = {label: fmt.replace("+", "") for label, fmt in formats.items()}
    lines = [
        "| agent | scenario | metric | pairs | A | B | B − A | 95% CI | significant |",
        "|---|---|---|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        fmt, show = formats[r["metric"]], plain[r["metric"]]
        if r["pairs"] == 0:
            cells = ["–"] * 5
        else:
            cells = [
                show.format(r["a"]),
                show.format(r["b"]),
                fmt.format(r["difference"]),
                f"[{fmt.format(r['lo'])}, {fmt.format(r['hi'])}]",
                "**yes**" if r["significant"] else "no",
            ]
        lines.append(
            "| "
            + " | ".join([r["agent"], r["scenario"], r["metric"], str(r["pairs"]), *cells])
            + " |"
        )
    return "\n".join(lines)


def compare(run_a: str | Path, run_b: str | Path) -> tuple[str, list[dict[str, Any]]]:
    """(the report as Markdown, its rows) of run B against run A (see the module)."""
    from trax_gym.benchmark.runner import RunError

    a_path, a = _load(run_a)
    b_path, b = _load(run_b)
    rows = differences(a, b)
    if not rows:
        raise RunError(_no_common_message(a_path, a, b_path, b))
    paired = {k for k in a if k in b}
    errored = sum(1 for k in paired if "error" in (a[k]["outcome"], b[k]["outcome"]))
    only_a, only_b = len(a.keys() - b.keys()), len(b.keys() - a.keys())
    speeds = {
        (k, a[k].get("reference_speed"), b[k].get("reference_speed"))
        for k in paired
        if a[k].get("reference_speed") != b[k].get("reference_speed")
    }
    significant = [r for r in rows if r["significant"]]
    lines = [
        f"# {b_path.parent.name} (B) against {a_path.parent.name} (A)",
        "",
        f"A: {a_path}  ",
        f"B: {b_path}",
        "",
        f"{len(paired) - errored} episodes paired by (scenario identity, agent, episode index)"
        + (f"; {errored} pairs left out where either errored" if errored else "")
        + (f"; {only_a} episodes only in A" if only_a else "")
        + (f"; {only_b} only in B" if only_b else "")
        + ". B − A per metric with a paired bootstrap 95% interval (2000 resamples); "
        "significant where the interval excludes 0. Rates over every pair, the others as "
        "interquartile means; time to goal and path length over the pairs that reached the goal "
        "in both runs.",
        "",
    ]
    if speeds:
        lines += [
            f"Note: {len(speeds)} pairs took OT at different reference speeds in A and B: their "
            "BARN scores are not on one scale.",
            "",
        ]
    lines.append(
        f"{len(significant)} of {sum(r['pairs'] > 0 for r in rows)} differences are significant"
        + (":" if significant else ".")
    )
    formats = {label: fmt for label, _, _, fmt in METRICS}
    for r in significant:
        fmt = formats[r["metric"]]
        lines.append(
            f"- {r['agent']} on {r['scenario']}: {r['metric']} {fmt.format(r['difference'])} "
            f"[{fmt.format(r['lo'])}, {fmt.format(r['hi'])}] over {r['pairs']} pairs"
        )
    lines += ["", markdown(rows)]
    return "\n".join(lines) + "\n", rows


def main(args) -> int:
    """Entry of ``trax-gym compare RUN_A RUN_B [--out FILE.md]``."""
    from trax_gym.benchmark.runner import RunError

    text, _ = compare(args.run_a, args.run_b)
    print(text, end="")
    if args.out:
        out = Path(args.out)
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise RunError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
        print(f"wrote {out}", file=sys.stderr)
    return 0


def add_parser(sub) -> None:
    """``trax-gym compare`` on the CLI's subcommands."""
    cmp = sub.add_parser(
        "compare",
        help="compare two benchmark runs episode by episode",
        description="Pair the episodes of two runs by identity (scenario, agent, index) and give, "
        "per agent and scenario, each metric's difference B − A with a paired bootstrap 95% "
        "interval; significant where it excludes 0.",
    )
    cmp.add_argument("run_a", metavar="RUN_A", help="the first run's folder (the baseline)")
    cmp.add_argument("run_b", metavar="RUN_B", help="the second run's folder")
    cmp.add_argument("--out", metavar="FILE.md", help="also write the comparison here")
    cmp.set_defaults(handler=main)
