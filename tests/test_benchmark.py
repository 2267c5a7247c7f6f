"""The benchmark runner end to end: records with a schema, summary, pictures, resume."""

import json

import numpy as np
import pytest
from PIL import Image

from trax_gym.benchmark.runner import read_records, run, summarise

pytestmark = pytest.mark.slow

SCENARIOS = ["StraightCorridor", "Ladder00"]
TIMING = ("wall_s", "compute_ms_median", "compute_ms_p95")


def strip(records):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in records]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    records = run(SCENARIOS, ["base-trajectory"], 2, out, workers=2, command="test")
    return out, records


def test_records_have_a_header_and_a_schema(full_run):
    out, records = full_run
    lines = (out / "episodes.jsonl").read_text().splitlines()
    header = json.loads(lines[0])
    assert header["schema"] == 1 and header["command"] == "test"
    assert "base-trajectory" in header["agents"] and header["profile"] == "trax"
    assert len(lines) == 1 + len(SCENARIOS) * 2
    for r in records:
        assert set(header["fields"]) <= set(r)
        assert r["outcome"] in ("success", "collision", "stopped", "timeout", "finished-off-goal")


def test_summary_is_recomputed_from_the_records(full_run):
    out, records = full_run
    rows = summarise(read_records(out / "episodes.jsonl"))
    by = {(r["agent"], r["scenario"]): r for r in rows}
    for scen in SCENARIOS:
        recs = [r for r in records if r["scenario"] == scen]
        row = by[("base-trajectory", scen)]
        assert row["episodes"] == 2
        assert row["success"] == pytest.approx(np.mean([r["outcome"] == "success" for r in recs]))
        wins = [r["time"] for r in recs if r["outcome"] == "success"]
        if wins:
            assert row["time_to_goal"] == pytest.approx(np.median(wins))
    text = (out / "summary.md").read_text()
    assert "| base-trajectory | StraightCorridor | 2 |" in text
    assert (out / "summary.csv").read_text().startswith("agent,scenario,episodes,success")


def test_pictures_exist_and_are_not_blank(full_run):
    out, _ = full_run
    for scen in SCENARIOS:
        with Image.open(out / f"{scen}.png") as img:
            pixels = np.asarray(img.convert("RGB"))
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 5


def test_an_interrupted_run_resumes_to_the_same_records(full_run, tmp_path):
    out, records = full_run
    lines = (out / "episodes.jsonl").read_text().splitlines()
    # as if killed after two episodes, in the middle of writing a third
    (tmp_path / "episodes.jsonl").write_text("\n".join(lines[:3]) + '\n{"scenario": "Stra')
    with pytest.raises(FileExistsError, match="--resume"):
        run(SCENARIOS, ["base-trajectory"], 2, tmp_path, workers=1)
    resumed = run(SCENARIOS, ["base-trajectory"], 2, tmp_path, workers=1, resume=True)
    assert strip(resumed) == strip(records)
