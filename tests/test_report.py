"""report.html: one self-contained page per run (no network), its data, ``trax-gym report``, and
the page itself in a real headless Chromium: it loads without console errors, its filters and
sorting change the tables, and a replay plays with the chair's footprint at each step's pose."""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from synthetic_runs import record, write_run

from trax_gym.benchmark.report import REPORT, headings_of, write_report
from trax_gym.benchmark.runner import read_run
from trax_gym.cli import main
from trax_gym.envs import resolve_scenario
from trax_gym.render import OCCUPIED_RGB

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def sample_run(folder: Path) -> Path:
    """Two agents on LTurn and one on ObstacleBeforeCheckpoint: 7 episodes, four outcomes."""
    records = [
        record("LTurn", "base-trajectory", 0, time=47.0),
        record("LTurn", "base-trajectory", 1, time=49.0),
        record("LTurn", "stanley", 0, time=41.0, barn_score=0.2),
        record("LTurn", "stanley", 1, "collision", time=20.0, barn_score=0.0),
        record("ObstacleBeforeCheckpoint", "stanley", 0, "stopped", time=27.0, barn_score=0.0),
        record("ObstacleBeforeCheckpoint", "stanley", 1, "timeout", time=90.0, barn_score=0.0),
        {  # an errored episode: no trace, no metrics
            "scenario": "LTurn",
            "scenario_id": record("LTurn", "dwa", 0)["scenario_id"],
            "agent": "dwa",
            "index": 0,
            "outcome": "error",
            "error": "Traceback (most recent call last):\nRuntimeError: the planner broke",
        },
    ]
    return write_run(folder, records, ["base-trajectory", "stanley", "dwa"])


def page_data(page: str) -> dict:
    blob = re.search(r'<script type="application/json" id="data">(.*?)</script>', page, re.S)
    assert blob, "the records are in the page as JSON"
    return json.loads(blob.group(1))


def test_the_report_command_writes_one_self_contained_page(tmp_path, capsys):
    run = sample_run(tmp_path / "run")
    (run / "LTurn.png").write_bytes(b"\x89PNG\r\n\x1a\n not really a picture")
    assert main(["report", str(run)]) == 0
    assert "report.html" in capsys.readouterr().out
    page = (run / REPORT).read_text(encoding="utf-8")
    # nothing to fetch: no external script, style, picture or link
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", page)
    assert "http://" not in page and "https://" not in page
    data = page_data(page)
    _, records, _ = read_run(run / "episodes.jsonl")
    assert [(e["agent"], e["scenario_id"], e["index"], e["outcome"]) for e in data["episodes"]] == [
        (r["agent"], r["scenario_id"], r["index"], r["outcome"]) for r in records
    ]
    lturn = next(e for e in data["episodes"] if e["outcome"] == "collision")
    want = np.asarray(records[3]["trace"]).ravel()
    np.testing.assert_allclose(lturn["xy"], want, atol=5e-4)  # the trace, to the millimetre
    assert next(e for e in data["episodes"] if e["outcome"] == "error")["error"] == (
        "RuntimeError: the planner broke"
    )
    # each scenario found again by name, its map a PNG in the page; the picture on disk embedded
    by_name = {s["name"]: s for s in data["scenarios"]}
    assert by_name["LTurn"]["picture"].startswith("data:image/png;base64,")
    assert base64.b64decode(by_name["LTurn"]["picture"].split(",", 1)[1]).startswith(b"\x89PNG")
    assert "picture" not in by_name["ObstacleBeforeCheckpoint"]  # none on disk
    sc = resolve_scenario("LTurn")
    np.testing.assert_allclose(by_name["LTurn"]["footprint"], sc.profile.geometry.corners)
    assert by_name["LTurn"]["dt"] == pytest.approx(0.1)
    assert len(data["summary"]) == 4  # (agent, scenario) groups, dwa's errored one included


def test_report_refuses_a_folder_without_a_run(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no episodes.jsonl" in capsys.readouterr().err


def test_a_scenario_not_found_again_is_replayed_without_its_map(tmp_path, capsys):
    rec = record("LTurn", "stanley", 0)
    rec["scenario_id"] = "LTurn-000000000000"  # another LTurn than the shipped one
    run = write_run(tmp_path / "run", [rec])
    assert main(["report", str(run)]) == 0
    assert "not found again" in capsys.readouterr().err
    (item,) = page_data((run / REPORT).read_text(encoding="utf-8"))["scenarios"]
    assert "map" not in item and item["missing"] == "LTurn"
    corners = resolve_scenario("LTurn").profile.geometry.corners
    np.testing.assert_allclose(item["footprint"], corners)


def test_headings_come_from_the_record_or_from_the_direction_of_travel():
    rec = {"trace": [[0, 0], [1, 0], [1, 0], [1, 1], [0, 1]], "headings": [0.1] * 5}
    assert headings_of(rec) == ([0.1] * 5, False)
    del rec["headings"]
    theta, derived = headings_of(rec)
    assert derived
    # east, east, (standstill: still east), north, west
    np.testing.assert_allclose(theta, [0.0, 0.0, 0.0, math.pi / 2, math.pi])


def test_a_benchmark_record_has_a_heading_per_trace_point():
    from trax_gym.benchmark.runner import _job

    rec = _job("LTurn", record("LTurn", "stanley", 0)["scenario_id"], "stanley", 0)
    assert rec["outcome"] != "error", rec.get("error")
    assert len(rec["headings"]) == len(rec["trace"]) == rec["steps"] + 1
    assert rec["headings"][0] == pytest.approx(resolve_scenario("LTurn").start[2], abs=1e-4)
    # the heading turns with the route: east along the first leg, north after the turn
    trace = np.asarray(rec["trace"])
    step = np.diff(trace, axis=0)
    moving = np.hypot(*step.T) > 0.02  # [m] per control period (0.3 m/s at 10 Hz: 0.03)
    assert moving.sum() > 0.8 * len(step)
    travel = np.arctan2(step[moving, 1], step[moving, 0])
    heading = np.asarray(rec["headings"][:-1])[moving]
    assert np.abs(np.angle(np.exp(1j * (travel - heading)))).max() < 0.35  # no sideways drive
    assert abs(rec["headings"][-1] - math.pi / 2) < 0.35  # north at the goal


# -- in a real browser --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(
            "no Chromium at /usr/bin/chromium: install the distribution's package "
            "(`apt-get install -y chromium`; .ci/run does it) to run the report's browser test"
        )
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip(
            "playwright is not installed: `pip install -e '.[dev]'` (or `pip install "
            "playwright`); no `playwright install` is needed, the test drives /usr/bin/chromium"
        )
    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture(scope="module")
def report_file(tmp_path_factory):
    from trax_gym.benchmark.report import find_scenarios

    run = sample_run(tmp_path_factory.mktemp("report") / "run")
    header, records, _ = read_run(run / "episodes.jsonl")
    return write_report(run, records, header, find_scenarios(header))


@pytest.fixture
def page(browser, report_file):
    tab = browser.new_page(viewport={"width": 1300, "height": 900})
    problems: list[str] = []
    tab.on("console", lambda m: problems.append(f"{m.type}: {m.text}") if m.type == "error" else 0)
    tab.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    tab.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
    tab.goto(report_file.as_uri())
    tab.wait_for_load_state("load")
    tab.problems = problems  # type: ignore[attr-defined]
    yield tab
    tab.close()


def cells(page, table: str, column: int) -> list[str]:
    return page.eval_on_selector_all(
        f"#{table} tbody tr", f"rows => rows.map(r => r.cells[{column}].textContent)"
    )


def test_the_page_loads_without_console_errors(page, report_file):
    assert page.title().startswith("trax-gym benchmark")
    assert len(cells(page, "episodes", 0)) == 7
    _, records, _ = read_run(report_file.parent / "episodes.jsonl")
    seeds = [str(r["seed"]) if "seed" in r else "–" for r in records]
    assert cells(page, "episodes", 10) == seeds  # 63-bit seeds exact, not rounded to a double
    assert len(cells(page, "summary", 0)) == 4
    assert page.problems == []


def test_the_filters_change_the_tables(page):
    page.select_option("#f-agent", "stanley")
    assert set(cells(page, "episodes", 0)) == {"stanley"} and len(cells(page, "episodes", 0)) == 4
    assert cells(page, "summary", 0) == ["stanley", "stanley"]
    page.select_option("#f-scenario", label="ObstacleBeforeCheckpoint")
    assert cells(page, "episodes", 3) == ["stopped", "timeout"]
    assert cells(page, "summary", 1) == ["ObstacleBeforeCheckpoint"]
    page.select_option("#f-scenario", "")
    page.select_option("#f-agent", "")
    page.select_option("#f-outcome", "success")
    assert cells(page, "episodes", 3) == ["success"] * 3
    assert sorted(cells(page, "summary", 0)) == ["base-trajectory", "stanley"]  # LTurn only
    assert "3 of 7 episodes" in page.inner_text("#count")
    page.select_option("#f-outcome", "")
    assert len(cells(page, "episodes", 0)) == 7
    assert page.problems == []


def test_a_header_click_sorts_the_table_and_a_second_reverses_it(page):
    page.click("#episodes thead th:text-is('time [s]')")
    times = [float(t) if t != "–" else None for t in cells(page, "episodes", 4)]
    known = [t for t in times if t is not None]
    assert known == sorted(known) and times[-1] is None  # the errored one (no time) last
    page.click("#episodes thead th:text-is('time [s]')")
    times = [float(t) for t in cells(page, "episodes", 4) if t != "–"]
    assert times == sorted(times, reverse=True)
    page.click("#summary thead th:text-is('agent')")
    assert cells(page, "summary", 0) == sorted(cells(page, "summary", 0))


def pixel(page, x: float, y: float) -> list[int]:
    """The replay canvas's colour at world point (x, y) [m], through the page's own transform."""
    return page.evaluate(
        """([x, y]) => {
            const [c, r] = px(x, y);
            const rgba = ctx.getImageData(Math.floor(c), Math.floor(r), 1, 1).data;
            return Array.from(rgba).slice(0, 3);
        }""",
        [x, y],
    )


def green(rgb) -> bool:
    """The footprint's fill (60, 180, 75) at 75 % over the map."""
    return rgb[1] > 140 and rgb[1] > rgb[0] + 50 and rgb[1] > rgb[2] + 50


def test_a_replay_plays_with_the_footprint_at_each_steps_pose(page):
    page.click("#episodes tbody tr:nth-child(3) .replay-btn")  # stanley's success on LTurn
    page.wait_for_function(
        "() => +document.getElementById('slider').value > 5", timeout=10_000
    )  # it plays: the step counter advances
    before = page.inner_text("#step")
    page.wait_for_function(
        f"() => document.getElementById('step').textContent !== {json.dumps(before)}"
    )
    page.click("#play")  # pause
    assert page.inner_text("#play") == "play"
    shot = page.evaluate("() => canvas.toDataURL()")
    page.fill("#slider", "5")  # the slider moves the replay: another picture
    assert page.inner_text("#step").startswith("step 5 /")
    assert page.evaluate("() => canvas.toDataURL()") != shot
    # the map is under the replay: a wall cell in its colour
    sc = resolve_scenario("LTurn")
    assert sc.grid.is_occupied(np.array([2.0, 6.0])) and not sc.grid.is_occupied(sc.start[:2])
    assert pixel(page, 2.0, 6.0) == list(OCCUPIED_RGB)
    # the footprint: the profile's rectangle at the step's true pose, turned by its heading
    geo = sc.profile.geometry
    n = page.evaluate("() => steps()")
    for step in (30, n - 10):  # on the first leg (heading east), after the turn (north)
        page.fill("#slider", str(step))
        x, y, theta = page.evaluate(
            f"() => [current.xy[{2 * step}], current.xy[{2 * step + 1}], current.theta[{step}]]"
        )
        assert abs(theta - (0.0 if step == 30 else math.pi / 2)) < 1e-3
        ahead = np.array([math.cos(theta), math.sin(theta)])
        side = np.array([-ahead[1], ahead[0]])
        inside = np.array([x, y]) + 0.8 * geo.front * ahead
        beside = np.array([x, y]) + 0.8 * geo.front * side  # beyond the half width
        assert green(pixel(page, *inside)), (step, pixel(page, *inside))
        assert not green(pixel(page, *beside)), step
    assert page.problems == []


def test_a_large_run_keeps_every_kth_trace_point_and_each_last(tmp_path, monkeypatch):
    from trax_gym.benchmark import report

    run = sample_run(tmp_path / "run")
    header, records, _ = read_run(run / "episodes.jsonl")
    points = sum(len(r.get("trace") or ()) for r in records)
    monkeypatch.setattr(report, "MAX_POINTS", points // 3)
    data = report.report_data(header, records, run)
    assert data["stride"] == 4  # ceil(points / (points // 3))
    for e, r in zip(data["episodes"], records):
        if "trace" not in r:
            continue
        n = len(r["trace"])
        assert e["step_of"][:3] == [0, 4, 8] and e["step_of"][-1] == n - 1
        np.testing.assert_allclose(e["xy"][-2:], r["trace"][-1], atol=5e-4)  # where it ended
        assert len(e["xy"]) == 2 * len(e["theta"]) == 2 * len(e["step_of"])
