"""``--executor ray``: the benchmark's episodes and independent training runs on Ray.

One local Ray of 2 CPUs serves the module (its start-up costs seconds). Ray's records must be
the process pool's, byte for byte in the runner's order (the header, and each record but the
time it took: ``wall_s`` and the per-step compute times measure the machine, not the episode),
and so the summary (but its compute-time columns); a run resumes across executors, and a killed
Ray driver loses no finished episode.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from trax_gym import cluster
from trax_gym.benchmark.runner import read_records, run

pytestmark = pytest.mark.slow  # a Ray start, then a dozen episodes on it

SCENARIOS = ["StraightCorridor", "Ladder00"]
AGENTS = ["pure-pursuit", "stanley"]
SEEDS = 2
TIMING = (b"wall_s", b"compute_ms_median", b"compute_ms_p95")
TIMED = re.compile(rb'"(' + b"|".join(TIMING) + rb')": [-+0-9.eE]+')
TIMED_COLUMNS = ("compute_ms", "compute_ms_p95")


@pytest.fixture(scope="module")
def ray_local():
    session = cluster.Session(None, 2, "the tests")
    yield session
    session.ray.shutdown()


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    run(SCENARIOS, AGENTS, SEEDS, out, workers=2, command="test")
    return out


def ordered_lines(out: Path) -> list[bytes]:
    """The header line, then each record line in the runner's order (scenario, agent, episode),
    with the timing fields' values blanked."""
    header, *lines = (out / "episodes.jsonl").read_bytes().splitlines()
    run_spec = json.loads(header)["run"]
    rank = {
        (s, a, i): n
        for n, (s, a, i) in enumerate(
            (s, a, i) for s in run_spec["scenarios"] for a in AGENTS for i in range(SEEDS)
        )
    }

    def key(line: bytes) -> int:
        r = json.loads(line)
        return rank[(r["scenario_id"], r["agent"], r["index"])]

    return [header, *(TIMED.sub(rb'"\1": null', ln) for ln in sorted(lines, key=key))]


def untimed_summary(out: Path) -> tuple[list[list[str]], list[str]]:
    """summary.csv without its compute-time columns, and summary.md without its last two."""
    rows = [ln.split(",") for ln in (out / "summary.csv").read_text().splitlines()]
    keep = [k for k, name in enumerate(rows[0]) if name not in TIMED_COLUMNS]
    assert len(keep) == len(rows[0]) - 2
    table = [ln.rsplit("|", 3)[0] for ln in (out / "summary.md").read_text().splitlines()]
    return [[row[k] for k in keep] for row in rows], table


def test_a_ray_run_writes_the_pool_runs_records_and_summary(ray_local, pool_run, tmp_path):
    out = tmp_path / "ray"
    records = run(SCENARIOS, AGENTS, SEEDS, out, workers=2, command="test", executor="ray")
    assert len(records) == len(SCENARIOS) * len(AGENTS) * SEEDS
    assert {r["outcome"] for r in records} <= {"success", "collision", "stopped", "timeout"}
    lines = ordered_lines(out)
    assert lines == ordered_lines(pool_run)
    assert len(lines) == 1 + len(records) and all(b'"trace": [[' in ln for ln in lines[1:])
    assert untimed_summary(out) == untimed_summary(pool_run)
    # the pictures come from the same records: the same pixels
    for name in SCENARIOS:
        assert (out / f"{name}.png").read_bytes() == (pool_run / f"{name}.png").read_bytes()


def test_a_ray_worker_is_one_process_that_runs_call_after_call(ray_local):
    pids = list(cluster.unordered(ray_local, os.getpid, [()] * 6, 2))
    assert len(pids) == 6 and len(set(pids)) <= 2 and os.getpid() not in pids


def test_a_worker_that_dies_past_its_restarts_ends_the_calls_with_one_error(ray_local):
    with pytest.raises(cluster.WorkerLost, match="actor"):
        list(cluster.unordered(ray_local, os._exit, [(3,)], 1))


def test_a_pool_run_cut_short_is_completed_on_ray(ray_local, pool_run, tmp_path):
    header, *lines = (pool_run / "episodes.jsonl").read_text().splitlines()
    # as if the pool run had been killed after three episodes, in the middle of a fourth
    (tmp_path / "episodes.jsonl").write_text("\n".join([header, *lines[:3]]) + '\n{"scen')
    run(SCENARIOS, AGENTS, SEEDS, tmp_path, workers=2, resume=True, executor="ray")
    assert ordered_lines(tmp_path) == ordered_lines(pool_run)
    assert untimed_summary(tmp_path) == untimed_summary(pool_run)


def test_a_killed_ray_driver_loses_no_finished_episode_and_resumes(ray_local, pool_run, tmp_path):
    """The driver, joined to the module's Ray by --address, SIGKILLed after two episodes; the
    run then completed by the process pool equals the uninterrupted one."""
    out = tmp_path / "killed"
    address = ray_local.ray.get_runtime_context().gcs_address
    cmd = [
        sys.executable, "-m", "trax_gym.cli", "benchmark", "--executor", "ray", "--address",
        address, "--workers", "1", "--agents", ",".join(AGENTS), "--seeds", str(SEEDS), "--out",
        str(out), *(f"--scenario={s}" for s in SCENARIOS),
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    path = out / "episodes.jsonl"
    deadline = time.monotonic() + 240
    try:
        while not (path.exists() and len(path.read_bytes().splitlines()) >= 3):
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "no two episodes within 240 s"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
        if proc.stderr:
            proc.stderr.close()
    kept = read_records(path)
    total = len(SCENARIOS) * len(AGENTS) * SEEDS
    assert 2 <= len(kept) < total
    uninterrupted = ordered_lines(pool_run)[1:]
    written = path.read_bytes().splitlines()[1 : 1 + len(kept)]
    for line in written:  # every record the driver wrote before it died is whole and right
        assert TIMED.sub(rb'"\1": null', line) in uninterrupted
    run(SCENARIOS, AGENTS, SEEDS, out, workers=2, resume=True)  # on the pool
    assert ordered_lines(out)[1:] == ordered_lines(pool_run)[1:]
    assert untimed_summary(out) == untimed_summary(pool_run)


def test_training_runs_on_ray_write_what_each_seed_alone_writes(ray_local, tmp_path):
    """``train --seeds 1:3 --executor ray`` against ``train --seed 1``: the same folder, the
    same configuration, the same trained weights."""
    import numpy as np
    import yaml

    from trax_gym.cli import main

    tiny = ["train", "--scenario", "StraightCorridor", "--steps", "256", "--envs", "1"]
    assert main([*tiny, "--seeds", "1:3", "--executor", "ray", "--out", str(tmp_path / "r")]) == 0
    assert main([*tiny, "--seed", "1", "--out", str(tmp_path / "alone"), "--no-progress"]) == 0
    ray_dir, alone = tmp_path / "r" / "seed-1", tmp_path / "alone"

    def files(folder: Path) -> set[str]:  # TensorBoard names its files by time and process
        return {str(p.relative_to(folder)) for p in folder.rglob("*") if "tfevents" not in p.name}

    assert files(ray_dir) == files(alone) and "policy.npz" in files(alone)
    a, b = np.load(ray_dir / "policy.npz"), np.load(alone / "policy.npz")
    assert sorted(a.files) == sorted(b.files)
    assert all(np.array_equal(a[k], b[k]) for k in a.files)
    c = np.load(tmp_path / "r" / "seed-2" / "policy.npz")  # another seed, other weights
    assert not all(np.array_equal(a[k], c[k]) for k in a.files)
    cards = [yaml.safe_load((d / "run.yaml").read_text()) for d in (ray_dir, alone)]
    assert cards[0]["config"] == cards[1]["config"] and cards[0]["config"]["seed"] == 1
    assert cards[0]["finished"] and cards[0]["timesteps"] == cards[1]["timesteps"] >= 256
