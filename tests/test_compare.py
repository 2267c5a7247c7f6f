"""trax-gym compare: episodes of two runs paired by identity, each metric's difference with a
paired bootstrap interval, significant ones marked; clear errors for runs with nothing in common.
Two synthetic runs with known differences (tests/synthetic_runs.py)."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import record, write_run

from trax_gym.benchmark.compare import compare
from trax_gym.benchmark.metrics import bootstrap_ci, iqm, paired_bootstrap_ci
from trax_gym.benchmark.runner import RunError
from trax_gym.cli import main

N = 24


def two_runs(tmp_path):
    """A and B of two agents on LTurn, N episodes each (B has two more for 'stanley').

    stanley: B 1.0 s slower on every episode (± 0.2 s), where episodes spread by ± 5 s; the same
    path; B collides in the first 12 episodes. dwa: B differs from A only by noise (± 1 s).
    """
    rng = np.random.default_rng(7)
    base = 40.0 + 5.0 * rng.standard_normal(N)
    slower = base + 1.0 + 0.2 * rng.standard_normal(N)
    noisy = base + 1.0 * rng.standard_normal(N)
    paths = 13.0 + 0.3 * rng.standard_normal(N)
    a, b = [], []
    for i in range(N):
        a.append(record("LTurn", "stanley", i, time=base[i], path_length=paths[i]))
        outcome = "collision" if i < 12 else "success"
        b.append(record("LTurn", "stanley", i, outcome, time=slower[i], path_length=paths[i]))
        a.append(record("LTurn", "dwa", i, time=base[i], path_length=paths[i]))
        b.append(record("LTurn", "dwa", i, time=noisy[i], path_length=paths[i]))
    b += [record("LTurn", "stanley", N + k) for k in range(2)]  # only in B
    return write_run(tmp_path / "A", a), write_run(tmp_path / "B", b), (base, slower, noisy)


def row(rows, agent, metric):
    (r,) = [r for r in rows if r["agent"] == agent and r["metric"] == metric]
    return r


def test_a_known_difference_is_found_and_no_difference_is_not(tmp_path):
    run_a, run_b, (base, slower, _) = two_runs(tmp_path)
    text, rows = compare(run_a, run_b)
    # stanley is 1 s slower per episode: the paired interval holds +1 s and excludes 0,
    # although the episodes spread five times wider than that
    t = row(rows, "stanley", "time to goal [s]")
    assert t["pairs"] == 12  # the pairs successful in both
    ok = slice(12, None)
    assert t["difference"] == pytest.approx(iqm(slower[ok]) - iqm(base[ok]))
    assert t["lo"] < 1.0 < t["hi"] and t["lo"] > 0 and t["significant"]
    lo, hi = bootstrap_ci(base[ok])  # unpaired, A alone spans more than the difference
    assert hi - lo > 2.0
    # half its episodes collide in B: success −50 %, collision +50 %, both significant
    s = row(rows, "stanley", "success rate")
    assert s["pairs"] == N and s["difference"] == pytest.approx(-0.5) and s["significant"]
    assert s["lo"] < -0.5 < s["hi"] < 0
    assert row(rows, "stanley", "collision rate")["difference"] == pytest.approx(0.5)
    # the same paths: no difference, nothing significant
    p = row(rows, "stanley", "path length [m]")
    assert p["difference"] == 0.0 and (p["lo"], p["hi"]) == (0.0, 0.0) and not p["significant"]
    # dwa: B is A plus noise of mean 0; the interval holds 0
    d = row(rows, "dwa", "time to goal [s]")
    assert d["lo"] < 0.0 < d["hi"] and not d["significant"]
    assert row(rows, "dwa", "success rate")["difference"] == 0.0
    # the text says what was paired and names the significant differences
    assert f"{2 * N} episodes paired" in text and "2 only in B" in text
    assert "- stanley on LTurn: time to goal [s] +1." in text
    assert "dwa on LTurn" not in text.split("| agent |")[0]
    assert "| stanley | LTurn | success rate | 24 | 100% | 50% | -50% |" in text


def test_the_command_prints_and_writes_the_comparison(tmp_path, capsys):
    run_a, run_b, _ = two_runs(tmp_path)
    out = tmp_path / "cmp" / "a-vs-b.md"
    assert main(["compare", str(run_a), str(run_b / "episodes.jsonl"), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert out.read_text(encoding="utf-8") == said
    assert "significant" in said


def test_runs_without_a_common_episode_are_refused_with_the_reason(tmp_path, capsys):
    a = write_run(tmp_path / "A", [record("LTurn", "stanley", 0)])
    b = write_run(tmp_path / "B", [record("LTurn", "dwa", 0)])
    with pytest.raises(RunError, match=r"no episode in common.*no agent in common"):
        compare(a, b)
    other = record("LTurn", "stanley", 0)
    other["scenario_id"] = "LTurn-000000000000"  # LTurn of other content
    c = write_run(tmp_path / "C", [other])
    with pytest.raises(RunError, match=r"\['LTurn'\] are in both by name but with other content"):
        compare(a, c)
    assert main(["compare", str(a), str(tmp_path / "nowhere")]) == 2
    assert "not a benchmark run" in capsys.readouterr().err
    errored = {k: v for k, v in record("LTurn", "stanley", 0).items() if k != "trace"}
    errored["outcome"] = "error"
    d = write_run(tmp_path / "D", [errored])
    with pytest.raises(RunError, match="errored in one of them"):
        compare(a, d)


def test_the_paired_interval_of_a_shift_is_the_shift():
    x = np.random.default_rng(1).normal(size=30)
    assert paired_bootstrap_ci(x, x + 2.5) == pytest.approx((2.5, 2.5))
    assert paired_bootstrap_ci(x, x + 2.5, np.mean) == pytest.approx((2.5, 2.5))
    lo, hi = paired_bootstrap_ci(x, -x, np.mean)  # B − A = −2x: around −2·mean(x)
    assert lo < -2 * x.mean() < hi
    with pytest.raises(ValueError, match="one shape"):
        paired_bootstrap_ci(x, x[:-1])
    assert np.isnan(paired_bootstrap_ci([], [])).all()
