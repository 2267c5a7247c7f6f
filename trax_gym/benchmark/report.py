"""``report.html``: one benchmark run to browse offline, and ``trax-gym report RUN_DIR``.

The page is a single self-contained file (no network: its style and script inline, the pictures
as ``data:`` URIs, the run's records as JSON in the page). It shows:

- the summary (:func:`trax_gym.benchmark.runner.summarise`, the cells of ``summary.md``) and one
  row per episode, both sortable by any column (click its header, again to reverse);
- a filter by agent, scenario and outcome that narrows both tables and the pictures;
- each scenario's picture (``<scenario>.png``), ``ladder.png`` and ``difficulty.png`` where the
  run has them;
- a replay of any episode on a ``<canvas>``: its true trace drawn over the map step by step, with
  the chair's footprint (the profile's rectangle, :attr:`Geometry.corners`) at each step's true
  pose, a play/pause button, a slider and the step and time. Records of older runs without
  ``headings`` take each heading from the direction between consecutive points (said so on the
  page).

The map under a replay is drawn by :class:`trax_gym.render.Renderer` (north-up world frame) at
:func:`trax_gym.benchmark.runner.picture_ppm`; the page gets its world-to-pixel transform.
``trax-gym report`` finds each scenario again by the header's ``given_as`` or its name and keeps
it only if its identity is the run's; a scenario not found is replayed without its map.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPORT = "report.html"
TEMPLATE = Path(__file__).with_name("report_template.html")
"""The page's HTML, style and script; ``/*DATA*/`` is replaced by the run's JSON."""

EPISODE_COLUMNS = [
    ("agent", "agent", "text"),
    ("scenario", "scenario", "text"),
    ("episode", "index", "int"),
    ("outcome", "outcome", "text"),
    ("time [s]", "time", "1"),
    ("steps", "steps", "int"),
    ("path [m]", "path_length", "1"),
    ("BARN score", "barn_score", "3"),
    ("min clearance [m]", "min_clearance", "3"),
    ("max Δl [m]", "max_cross_track", "2"),
    ("seed", "seed", "id"),
]
"""Columns of the episode table: (header, record field, format: text, int, decimals, or id: a
whole number kept exact as text, as a 63-bit seed is beyond a JavaScript number)."""

MAX_POINTS = 1_000_000
"""Most trace points the page holds over all its episodes (about 15 MB): a larger run keeps every
k-th point of each trace (and its last), with k the same for all, and says so."""

RUN_PICTURES = [("ladder", "difficulty ladder"), ("difficulty", "success against difficulty")]
"""The run's pictures beside the scenarios' (file stem, caption), shown where the run has them."""

_SORT_KEY = {"success_ci": "success_lo", "barn": "barn_score"}
"""Summary columns shown as text with an interval, sorted by this number of the row."""


def _number(value: Any) -> float | None:
    """A JSON number, or None (null) for a missing, NaN or infinite one."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def headings_of(record: dict[str, Any]) -> tuple[list[float], bool]:
    """(θ per trace point [rad], derived): the record's ``headings``, or for a record without
    them the direction of travel between consecutive points (held over standstill, the first
    point taking the first move's); ``derived`` says which."""
    trace = np.asarray(record.get("trace") or [], dtype=float).reshape(-1, 2)
    given = record.get("headings")
    if isinstance(given, list) and len(given) == len(trace):
        return [float(v) for v in given], False
    out = np.zeros(len(trace))
    step = np.diff(trace, axis=0)
    moving = np.hypot(step[:, 0], step[:, 1]) > 1e-4
    theta = np.arctan2(step[:, 1], step[:, 0])
    current = float(theta[moving][0]) if moving.any() else 0.0
    if len(trace):
        out[0] = current
    for k in range(1, len(trace)):
        if moving[k - 1]:
            current = float(theta[k - 1])
        out[k] = current
    return out.tolist(), True


def _png_uri(image: np.ndarray | Path) -> str:
    """A PNG as a ``data:`` URI, from an RGB array or a PNG file."""
    if isinstance(image, Path):
        data = image.read_bytes()
    else:
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="PNG", optimize=True)
        data = buf.getvalue()
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def find_scenarios(header: dict[str, Any] | None) -> dict[str, Any]:
    """{identity: Scenario} for the run's scenarios that load again here with the same
    identity (by the header's ``given_as``, else by name); the others are left out."""
    from trax_gym.benchmark.identity import scenario_id
    from trax_gym.envs import resolve_scenario

    found: dict[str, Any] = {}
    for identity, entry in ((header or {}).get("scenarios") or {}).items():
        if not isinstance(entry, dict):
            continue
        for spec in (entry.get("given_as"), entry.get("name")):
            if not isinstance(spec, str) or not spec:
                continue
            try:
                sc = resolve_scenario(spec)
            except (ValueError, OSError):
                continue
            if scenario_id(sc) == identity:
                found[identity] = sc
                break
    return found


def _scenario_view(sc) -> dict[str, Any]:
    """The map under a replay (grid, global path, fixed obstacles) and its transform."""
    from trax_gym.benchmark.runner import picture_ppm
    from trax_gym.render import Renderer, SceneView
    from trax_gym.scenarios.scenario import obstacle_outline

    renderer = Renderer(sc.grid, pixels_per_metre=picture_ppm(sc.grid))
    view = SceneView(
        grid=sc.grid,
        path=sc.path,
        obstacles=tuple(obstacle_outline(ob, n=24) for ob in sc.obstacles),
    )
    return {
        "map": _png_uri(renderer.draw(view)),
        "corner": list(renderer.corner),
        "ppm": renderer.pixels_per_metre,
        "width": renderer.width,
        "height": renderer.height,
        "footprint": sc.profile.geometry.corners.round(4).tolist(),
        "dt": 1.0 / sc.profile.rates.control_hz,
        "profile": sc.profile.name,
    }


def _profile_view(name: Any) -> dict[str, Any]:
    """Footprint and control period of a profile by name, for a scenario not found again."""
    from trax_gym.vehicle.profile import load_profile

    try:
        profile = load_profile(str(name))
    except (ValueError, OSError):
        profile = load_profile("trax")
    return {
        "footprint": profile.geometry.corners.round(4).tolist(),
        "dt": 1.0 / profile.rates.control_hz,
        "profile": profile.name,
    }


def _episode(number: int, record: dict[str, Any], stride: int = 1) -> dict[str, Any]:
    """One record as the page keeps it: its table fields, trace and headings (flat, mm), every
    ``stride``-th point and the last."""
    from trax_gym.scenarios.scenario import obstacle_outline
    from trax_gym.sim.world import Obstacle

    item: dict[str, Any] = {"id": number}
    for _, field, kind in EPISODE_COLUMNS:
        value = record.get(field)
        if kind == "id":
            item[field] = None if value is None else str(value)
        else:
            item[field] = value if kind == "text" or value is None else _number(value)
    item["scenario_id"] = record["scenario_id"]
    if record["outcome"] == "error":
        lines = [ln for ln in str(record.get("error", "")).strip().splitlines() if ln.strip()]
        item["error"] = lines[-1].strip() if lines else "(no message)"
    trace = np.asarray(record.get("trace") or [], dtype=float).reshape(-1, 2)
    if len(trace):
        headings, derived = headings_of(record)
        keep = np.unique(np.r_[np.arange(0, len(trace), stride), len(trace) - 1])
        item["xy"] = trace[keep].round(3).ravel().tolist()
        item["theta"] = np.round(np.asarray(headings)[keep], 3).tolist()
        item["step_of"] = keep.tolist() if stride > 1 else None
        item["derived_headings"] = derived
        outlines = []
        for fields in record.get("obstacles") or ():
            try:
                outlines.append(obstacle_outline(Obstacle(**fields), n=24).round(3).tolist())
            except (TypeError, ValueError):
                continue
        item["obstacles"] = outlines
    return item


def report_data(
    header: dict[str, Any] | None,
    records: list[dict[str, Any]],
    out: Path,
    scenarios: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Everything the page shows, as JSON-able data: run, summary, episodes, scenarios.

    ``scenarios`` {identity: Scenario} (the run's, or :func:`find_scenarios`'); the pictures are
    the run's PNG files in ``out``."""
    from trax_gym.benchmark.runner import _COLUMNS, agent_colour, summarise, summary_cells

    header = header or {}
    scenarios = scenarios or {}
    agents = list(header.get("agents") or [])
    agents += [a for a in dict.fromkeys(r["agent"] for r in records) if a not in agents]
    rows = summarise(records)
    summary = []
    for row in rows:
        cells = summary_cells(row)
        keys = [_SORT_KEY.get(key, key) for _, key, _ in _COLUMNS]
        summary.append(
            {
                "agent": row["agent"],
                "scenario_id": row["scenario_id"],
                "cells": cells,
                "sort": [row[k] if isinstance(row[k], str) else _number(row[k]) for k in keys],
            }
        )
    entries = (header.get("scenarios") or {}) if isinstance(header.get("scenarios"), dict) else {}
    identities = list(entries) + [
        s for s in dict.fromkeys(r["scenario_id"] for r in records) if s not in entries
    ]
    names = {}
    for identity in identities:
        entry = entries.get(identity) or {}
        names[identity] = entry.get("name") or identity.rsplit("-", 1)[0]
    scenario_items = []
    for identity in identities:
        entry = entries.get(identity) or {}
        name = names[identity]
        item: dict[str, Any] = {"id": identity, "name": name}
        sc = scenarios.get(identity)
        if sc is not None:
            item.update(_scenario_view(sc))
        else:
            item.update(_profile_view(entry.get("profile", "trax")))
            item["missing"] = str(entry.get("given_as") or name)
        unique = list(names.values()).count(name) == 1
        picture = out / f"{name if unique else identity}.png"
        if picture.is_file():
            item["picture"] = _png_uri(picture)
        scenario_items.append(item)
    extra = [(out / f"{name}.png", caption) for name, caption in RUN_PICTURES]
    points = sum(len(r.get("trace") or ()) for r in records)
    stride = max(1, math.ceil(points / MAX_POINTS))
    return {
        "title": f"trax-gym benchmark: {out.resolve().name}",
        "command": header.get("command", ""),
        "versions": header.get("versions", {}),
        "agents": agents,
        "colours": {a: "rgb({},{},{})".format(*agent_colour(agents, a)) for a in agents},
        "summary_columns": [label for label, _, _ in _COLUMNS],
        "summary": summary,
        "episode_columns": [[label, key, kind] for label, key, kind in EPISODE_COLUMNS],
        "episodes": [_episode(n, r, stride) for n, r in enumerate(records)],
        "stride": stride,
        "scenarios": scenario_items,
        "run_pictures": [[_png_uri(p), c] for p, c in extra if p.is_file()],
    }


def render_page(data: dict[str, Any]) -> str:
    """The page's HTML with ``data`` in it (as JSON that no ``</script>`` can end early)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    page = TEMPLATE.read_text(encoding="utf-8")
    return page.replace("/*TITLE*/", html.escape(data["title"])).replace("/*DATA*/", text)


def write_report(
    out: Path,
    records: list[dict[str, Any]],
    header: dict[str, Any] | None,
    scenarios: dict[str, Any] | None = None,
) -> Path:
    """Write ``out/report.html`` for the run's ``records`` and return its path (see module)."""
    out = Path(out)
    path = out / REPORT
    tmp = out / (REPORT + ".part")
    tmp.write_text(render_page(report_data(header, records, out, scenarios)), encoding="utf-8")
    tmp.replace(path)
    return path


def main(args) -> int:
    """``trax-gym report RUN_DIR``: (re)write RUN_DIR/report.html from its episodes.jsonl."""
    from trax_gym.benchmark.runner import RunError, read_run

    folder = Path(args.run_dir)
    path = folder / "episodes.jsonl"
    if not path.is_file():
        raise RunError(f"{folder}: no episodes.jsonl there (not a benchmark run's folder)")
    header, records, _ = read_run(path)
    if header is None or not records:
        raise RunError(f"{path}: holds no episodes")
    scenarios = find_scenarios(header)
    for identity in header.get("scenarios") or {}:
        if identity not in scenarios:
            print(
                f"trax-gym report: scenario {identity} not found again here (moved or changed): "
                "its episodes are replayed without the map",
                file=sys.stderr,
            )
    try:
        written = write_report(folder, records, header, scenarios)
    except OSError as exc:
        raise RunError(f"{folder}: cannot write {REPORT} ({exc.strerror or exc})") from None
    print(f"wrote {written} ({written.stat().st_size / 1e6:.1f} MB, {len(records)} episodes)")
    return 0


def add_parser(sub) -> None:
    """``trax-gym report RUN_DIR`` on the CLI's subcommands."""
    report = sub.add_parser(
        "report",
        help="(re)write a benchmark run's report.html from its episodes.jsonl",
        description="Write RUN_DIR/report.html: the summary and episodes as sortable, filterable "
        "tables, the scenario pictures and a replay of each episode; one file, no network.",
    )
    report.add_argument("run_dir", metavar="RUN_DIR", help="a trax-gym benchmark output folder")
    report.set_defaults(handler=main)
