"""``trax-gym benchmark``: agents × scenarios × seeds → records, a summary, pictures.

A run writes into its output folder:

- ``episodes.jsonl`` — line 1 a header (schema version, package versions, the exact command, the
  run: scenario identities, agents, seeds, reference speed; per scenario its name, profile, time
  limit, reference speed and every agent's parameters as used), then one JSON record per
  finished episode, appended as it finishes: an interrupted run keeps everything finished, and
  ``--resume`` runs only what is missing or errored (after cutting off a torn last line). Seeds
  derive from (scenario identity, agent, episode index), so results depend neither on the number
  of workers, nor on the order, nor on the path a scenario file was given by;
- ``summary.md`` and ``summary.csv`` — per agent and scenario: episodes; success (with a 95%
  bootstrap CI), collision, stopped (called for help), timeout and error rates; the BARN score
  success · OT / clip(AT, 2 OT, 8 OT) with OT = route length / reference speed (by default the
  top speed the action bounds allow for the profile); and, as interquartile means over the seeds
  with 95% bootstrap intervals, time to goal, path length, RMS and largest cross-track error to
  the global path, RMS rate of u2; the least clearance; compute time per step (median and 95th
  percentile). Every metric is a function in :mod:`trax_gym.benchmark.metrics`;
- ``<scenario>.png`` — the map (north up, in the world frame) with every episode's true trace per
  agent, the unmapped obstacles, collisions (red x) and stops (magenta) marked, a legend below;
  ``ladder.png`` when the run has ladder levels; ``difficulty.png`` (success against each
  difficulty metric, :mod:`trax_gym.benchmark.difficulty`) when it has worlds that carry BARN's
  metrics;
- ``tables.md`` — every agent side by side per scenario (success with collisions, and the
  BARN score), learned policies on seen and unseen worlds, and agents with and without the
  shield when the run has them (:mod:`trax_gym.benchmark.tables`);
- ``report.html`` — all of it to browse offline: sortable, filterable tables, the pictures and a
  replay of each episode (:mod:`trax_gym.benchmark.report`; ``trax-gym report DIR`` rewrites it).

The exit status of :func:`main` is 0 when every episode ran, 1 when any errored, 2 for bad
arguments or output paths (:class:`RunError`, one line, before anything is written), 130 on
Ctrl-C. Workers end with the main process however it ends.
"""

from __future__ import annotations

import json
import math
import shlex
import signal
import statistics
import sys
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from trax_gym.benchmark import metrics, tables
from trax_gym.benchmark.difficulty import plot_difficulty
from trax_gym.cluster import EXECUTORS, WorkerLost
from trax_gym.extras import versions

SCHEMA = 3
THESIS = [
    "StraightCorridor",
    "LTurn",
    "CorridorToDoor",
    "DoorToCorridor",
    "DoubleSharpRight",
    "ObstacleBeforeCheckpoint",
    "ChairsInCorridor",
    "OfficeLoop",
]
DEFAULT_LADDER = ["Ladder00", "Ladder15", "Ladder30", "Ladder45", "Ladder55"]


SUITES = ("default", "thesis", "ladder", "buildings", "real", "all")
"""The suites' names (:func:`suite`)."""


def suite(name: str) -> list[str]:
    """Scenario names of a suite: ``default``, ``thesis``, ``ladder``, ``buildings`` (the 50
    test worlds), ``real`` (the routes through real maps) or ``all``."""
    from trax_gym.envs.registry import shipped_scenarios
    from trax_gym.scenarios.buildings import suite_worlds
    from trax_gym.scenarios.ladder import LADDER_LEVELS

    ladder = [f"Ladder{i:02d}" for i in range(LADDER_LEVELS)]
    buildings = suite_worlds()
    real = sorted(n for n in shipped_scenarios() if n.startswith("Real"))
    suites = {
        "default": THESIS + DEFAULT_LADDER,
        "thesis": THESIS,
        "ladder": ladder,
        "buildings": buildings,
        "real": real,
        "all": THESIS + ladder,
    }
    assert tuple(suites) == SUITES
    if name not in suites:
        raise ValueError(f"unknown suite {name!r}; suites: {sorted(suites)}")
    return suites[name]


class RunError(ValueError):
    """A benchmark that cannot start or go on: one line naming the file or option and value."""


class Interrupted(Exception):
    """Ctrl-C during a run: the records so far are kept (``recorded`` of them)."""

    def __init__(self, path: Path, recorded: int):
        super().__init__(f"{path}: {recorded} episodes recorded")
        self.path, self.recorded = path, recorded


KIND = "trax-gym benchmark episodes"
REQUIRED = {"scenario": str, "scenario_id": str, "agent": str, "index": int, "outcome": str}
"""Fields every record has, with their types (an errored episode has only these and ``error``)."""


def _job(
    spec: str, identity: str, agent: str, index: int, speed: float | None = None
) -> dict[str, Any]:
    """One episode in a worker: its record, or an error record with the traceback."""
    from trax_gym.benchmark.episodes import run_episode

    started = time.perf_counter()
    try:
        record = run_episode(spec, agent, index, speed).to_dict()
        if record["scenario_id"] != identity:  # the file changed since the run began
            raise RuntimeError(
                f"{spec}: scenario identity {record['scenario_id']} is not the run's {identity}"
                " (its content changed during the run)"
            )
    except Exception:  # one failing episode is recorded, the run goes on
        record = {
            "scenario": identity.rsplit("-", 1)[0],
            "scenario_id": identity,
            "agent": agent,
            "index": index,
            "outcome": "error",
            "error": traceback.format_exc(),
        }
    record["wall_s"] = round(time.perf_counter() - started, 3)
    return record


def _init_worker(parent: int) -> None:
    """A worker ends with the main process, however that ends, and leaves Ctrl-C to it.

    On Linux the kernel kills the worker when its parent dies (``PR_SET_PDEATHSIG``); on every
    system a daemon thread polls the parent id every 0.2 s as well. Once the main process and
    its workers are gone, multiprocessing's resource tracker reads end-of-file and exits too.
    """
    import os
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what has not started and kill the workers mid-episode."""
    processes = dict(getattr(pool, "_processes", None) or {})  # the executor has no public way
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes.values():
        proc.kill()
    for proc in processes.values():
        proc.join(timeout=2)


def _start_file(path: Path, torn, header, loaded, agents, seeds, command, speed) -> dict:
    """Cut off a torn last line (and say so), or write the header of a new run; returns the
    run's header."""
    try:
        if torn is not None:
            dropped = path.stat().st_size - torn
            with path.open("r+b") as f:
                f.truncate(torn)
            print(
                f"{path}: repaired a torn last line ({dropped} bytes of an unfinished record "
                "dropped; that episode runs again)",
                file=sys.stderr,
            )
        if header is None:
            header = _header(loaded, agents, seeds, command, speed)
            line = json.dumps(header) + "\n"
            with path.open("w", encoding="utf-8") as f:
                f.write(line)
    except OSError as exc:
        raise RunError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return header


def _collect(results, path: Path, total: int, records: list[dict[str, Any]]) -> None:
    """Append each record of ``results`` to ``path`` as it arrives (flushed: a killed run keeps
    it) and to ``records``, with a progress bar over the finished episodes."""
    from tqdm import tqdm

    try:
        with (
            path.open("a", encoding="utf-8") as f,
            tqdm(total=total, desc="episodes", unit="ep", file=sys.stderr) as bar,
        ):
            for rec in results:
                f.write(json.dumps(rec) + "\n")
                f.flush()
                records.append(rec)
                bar.set_postfix_str(f"{rec['scenario']} {rec['agent']}: {rec['outcome']}")
                bar.update()
    except KeyboardInterrupt:
        raise Interrupted(path, len(records)) from None
    except (BrokenProcessPool, WorkerLost) as exc:
        raise RunError(
            f"a worker process died ({exc}); {len(records)} episodes recorded in {path}, "
            "--resume runs the rest"
        ) from None
    except OSError as exc:
        raise RunError(
            f"{path}: cannot write ({exc.strerror or exc}); {len(records)} episodes recorded"
        ) from None


def _pool_results(calls: list[tuple], workers: int, job: Callable[..., Any] | None = None):
    """(episode records as they finish, stop) on a pool of spawned worker processes, each
    record ``job(*call)`` (default: :func:`_job`, one benchmark episode); ``stop`` shuts the
    pool down, or kills its workers mid-episode when the records were not all read."""
    import os

    pool = ProcessPoolExecutor(
        min(workers, len(calls)),
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )
    left = [len(calls)]

    def results():
        # The workers are spawned by these submits; they start with Ctrl-C ignored (a spawned
        # process keeps an ignored SIGINT), so that one still importing when the terminal's
        # Ctrl-C reaches the whole group prints no traceback: the main process ends them.
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            futures = [pool.submit(job or _job, *call) for call in calls]
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        for fut in as_completed(futures):
            rec = fut.result()
            left[0] -= 1
            yield rec

    def stop() -> None:
        if left[0] == 0:
            pool.shutdown()
        else:
            _kill_workers(pool)

    return results(), stop


def _ray_results(session, calls: list[tuple], workers: int | None):
    """(episode records as they finish, stop) on Ray actors (:mod:`trax_gym.cluster`):
    ``workers`` of them, or one per CPU of the cluster when None; ``stop`` kills the actors."""
    from trax_gym import cluster

    size = min(workers or session.cpus(), session.cpus(), len(calls))
    print(
        f"ray: {size} workers on {session.nodes()} node(s), {session.cpus()} CPUs", file=sys.stderr
    )
    results = cluster.unordered(session, _job, calls, size)
    return results, results.close


def load_scenarios(specs: list[str]) -> dict[str, Any]:
    """Scenario specs (names, files) → {identity: (spec, Scenario)}, in order; specs of one
    identity (the same content under other paths) count once, at their first place."""
    from trax_gym.benchmark.identity import scenario_id
    from trax_gym.envs import resolve_scenario

    loaded: dict[str, Any] = {}
    for spec in specs:
        sc = resolve_scenario(spec)
        loaded.setdefault(scenario_id(sc), (spec, sc))
    return loaded


def _reference_speed(scenario, speed: float | None) -> float:
    from trax_gym.envs.trax_env import U1_RANGE

    return metrics.reference_speed(scenario.profile, U1_RANGE[1]) if speed is None else speed


def _header(
    loaded: dict[str, Any],
    agents: list[str],
    seeds: int,
    command: str,
    speed: float | None,
) -> dict[str, Any]:

    from trax_gym.agents import Prior
    from trax_gym.benchmark.episodes import make_agent

    def scenario_entry(spec: str, sc) -> dict[str, Any]:
        prior = Prior.from_scenario(sc)
        return {
            "name": sc.name,
            "given_as": spec,
            "profile": sc.profile.name,
            "time_limit": sc.time_limit,
            "route_length": sc.path.length,
            "reference_speed": _reference_speed(sc, speed),
            "agents": {a: make_agent(a, prior).parameters() for a in agents},
        }

    return {
        "schema": SCHEMA,
        "kind": KIND,
        "command": command,
        "versions": versions(),
        "run": _run_spec(list(loaded), agents, seeds, speed),
        "reference_speed": "the top speed the action bounds allow for each scenario's profile"
        if speed is None
        else speed,
        "scenarios": {identity: scenario_entry(*pair) for identity, pair in loaded.items()},
        "agents": list(agents),
        "fields": [
            "scenario",
            "scenario_id",
            "agent",
            "index",
            "seed",
            "outcome",
            "time",
            "steps",
            "path_length",
            "max_cross_track",
            "rms_cross_track",
            "min_clearance",
            "compute_ms_median",
            "compute_ms_p95",
            "u2_smoothness",
            "optimal_time",
            "reference_speed",
            "barn_score",
            "trace",
            "headings",
            "obstacles",
            "wall_s",
        ],
    }


def _check_record(record: Any, where: str) -> None:
    if not isinstance(record, dict):
        raise RunError(f"{where}: not a record (a JSON object), got {type(record).__name__}")
    for field, kind in REQUIRED.items():
        if field not in record:
            raise RunError(f"{where}: field {field!r} is missing")
        value = record[field]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise RunError(f"{where}: field {field!r} must be a {kind.__name__} (got {value!r})")


def read_run(path: Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], int | None]:
    """(header, records, torn) of an ``episodes.jsonl``.

    ``header`` is None for an empty file; ``torn`` is the byte offset of a torn last line (one
    without its newline that is not a whole record: the end of a killed run or a full disk),
    else None. A later record of the same (scenario, agent, index) replaces an earlier one (a
    retried error). Anything else that is not a header and records raises :class:`RunError`
    naming the file, the line and the field.
    """
    data = path.read_bytes()
    if not data.strip():
        return None, [], None
    lines = data.split(b"\n")
    torn = None
    if not data.endswith(b"\n"):
        try:
            _check_record(json.loads(lines[-1]), "")
        except (ValueError, RunError):
            torn = len(data) - len(lines[-1])
            lines = lines[:-1]
    header = None
    latest: dict[tuple[str, str, int], dict[str, Any]] = {}
    for number, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        where = f"{path}: line {number}"
        try:
            item = json.loads(raw)
        except (UnicodeDecodeError, ValueError) as exc:
            raise RunError(f"{where}: not a JSON line ({exc})") from None
        if header is None:
            if not (isinstance(item, dict) and item.get("kind") == KIND):
                raise RunError(
                    f"{where}: not a benchmark header (the first line must have "
                    f"kind {KIND!r}); this file is not a run's episodes.jsonl"
                )
            header = item
            continue
        _check_record(item, where)
        latest[(item["scenario_id"], item["agent"], item["index"])] = item
    return header, list(latest.values()), torn


def read_records(path: Path) -> list[dict[str, Any]]:
    """The episode records of an ``episodes.jsonl`` (a torn last line is skipped; a retried
    episode's newest record replaces its error)."""
    return read_run(Path(path))[1]


def _resume_check(header: dict[str, Any], want: dict[str, Any], path: Path) -> None:
    if header.get("schema") != SCHEMA:
        raise RunError(
            f"{path}: written by schema {header.get('schema')!r}, this is schema {SCHEMA}; "
            "start a new run with another --out"
        )
    have = header.get("run", {})
    for key in ("agents", "scenarios", "seeds", "reference_speed"):
        if have.get(key) != want[key]:
            raise RunError(
                f"{path}: --resume of a different run: {key} {want[key]!r} here, "
                f"{have.get(key)!r} in the file; resume with the same arguments or use another "
                "--out"
            )


def _run_spec(identities: list[str], agents: list[str], seeds: int, speed) -> dict[str, Any]:
    """What makes two runs the same run (``--resume`` refuses any other)."""
    return {"scenarios": identities, "agents": agents, "seeds": seeds, "reference_speed": speed}


def _prepare(out: Path) -> None:
    """Create ``out`` (a folder) or say in one line why it cannot be."""
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"--out {out}: cannot create the folder ({exc.strerror or exc})") from None
    probe = out / ".trax-gym-write-test"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RunError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None


def run(
    scenarios: list[str],
    agents: list[str],
    seeds: int,
    out: Path,
    *,
    workers: int | None = 2,
    resume: bool = False,
    command: str = "",
    reference_speed: float | None = None,
    executor: str = "pool",
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Run what is missing, append records, write the summary and pictures; return records.

    Checks every argument before it writes anything. With ``resume`` it completes the run in
    ``out``: errored episodes run again, a torn last line is cut off first (and said so), and a
    file of another run (other agents, scenarios or seeds) is refused. Raises
    :class:`RunError` for bad arguments, files or output paths, :class:`Interrupted` on Ctrl-C
    (the workers killed, the records so far kept). Scenarios are keyed by their identity
    (:mod:`trax_gym.benchmark.identity`): one file under two paths runs once. OT is taken at
    ``reference_speed`` [m/s], by default each profile's top speed within the action bounds.

    ``executor`` ``pool`` runs the episodes on ``workers`` spawned processes; ``ray`` on Ray
    (:mod:`trax_gym.cluster`): a local Ray of ``workers`` CPUs, or the cluster at ``address``
    with ``workers`` workers (None: one per CPU of the cluster). The records do not depend on
    the executor, and a run begun on one can be resumed on the other.
    """
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise RunError(f"--seeds must be a whole number >= 1 (got {seeds!r})")
    if executor not in EXECUTORS:
        raise RunError(f"--executor must be one of {list(EXECUTORS)} (got {executor!r})")
    if address is not None and executor != "ray":
        raise RunError(f"--address {address}: needs --executor ray")
    if workers is None and executor == "pool":
        workers = 2
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise RunError(f"--workers must be a whole number >= 1 (got {workers!r})")
    if not scenarios:
        raise RunError("no scenarios to run")
    if not agents:
        raise RunError("no agents to run")
    if reference_speed is not None and not (math.isfinite(reference_speed) and reference_speed > 0):
        raise RunError(f"--reference-speed must be a speed > 0 [m/s] (got {reference_speed})")
    out = Path(out)
    path = out / "episodes.jsonl"
    loaded = load_scenarios(list(scenarios))
    want = _run_spec(list(loaded), list(agents), seeds, reference_speed)
    if path.exists() and not resume:
        raise FileExistsError(f"{path} exists: pass --resume to complete it, or another --out")
    if path.is_dir():
        raise RunError(f"{path}: is a folder, not a file")
    header, done, torn = read_run(path) if path.exists() else (None, [], None)
    if header is not None:
        _resume_check(header, want, path)
    order = [(s, a, i) for s in loaded for a in agents for i in range(seeds)]
    rank = {key: n for n, key in enumerate(order)}
    kept = {(r["scenario_id"], r["agent"], r["index"]): r for r in done if r["outcome"] != "error"}
    jobs = [key for key in order if key not in kept]
    records = list(kept.values())
    session = None
    if executor == "ray" and jobs:  # joined before anything is written: a bad --address or
        from trax_gym.cluster import Session  # a missing extra leaves no folder behind

        session = Session(address, workers or 2, "--executor ray")
    try:
        _prepare(out)
        header = _start_file(path, torn, header, loaded, agents, seeds, command, reference_speed)
        if jobs:
            calls = [(loaded[s][0], s, a, i, reference_speed) for s, a, i in jobs]
            if session is not None:
                results, stop = _ray_results(session, calls, workers)
            else:
                results, stop = _pool_results(calls, workers or 2)
            try:
                _collect(results, path, len(jobs), records)
            finally:
                stop()
    finally:
        if session is not None:
            session.close()
    records = sorted(
        (r for r in records if (r["scenario_id"], r["agent"], r["index"]) in rank),
        key=lambda r: rank[(r["scenario_id"], r["agent"], r["index"])],
    )
    rows = summarise(records)
    try:
        (out / "summary.md").write_text(markdown(rows) + "\n", encoding="utf-8")
        (out / "summary.csv").write_text(csv(rows), encoding="utf-8")
        pictures = draw(records, loaded, agents, out)
        ladder = plot_ladder(rows, out, agents)
        difficulty = plot_difficulty(records, loaded, out, agents)
        comparisons = tables.markdown(records, header)
        if comparisons:
            (out / "tables.md").write_text(comparisons, encoding="utf-8")
    except OSError as exc:
        raise RunError(f"{out}: cannot write the summary ({exc.strerror or exc})") from None
    keep = {*pictures, *(p for p in (ladder, difficulty) if p)}
    for stale in out.glob("*.png"):  # pictures of an earlier, partial state of this run
        if stale not in keep:
            stale.unlink()
    from trax_gym.benchmark.report import write_report

    try:
        write_report(out, records, header, {i: sc for i, (_, sc) in loaded.items()})
    except OSError as exc:
        raise RunError(f"{out}: cannot write the report ({exc.strerror or exc})") from None
    return records


OUTCOMES = ("success", "collision", "stopped", "timeout", "finished-off-goal", "error")


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (agent, scenario identity): outcome rates (success with its 95% bootstrap
    interval), and interquartile means with 95% bootstrap intervals (``<key>_lo``/``_hi``) of
    the BARN score, time to goal, path length, cross-track errors and the u2 rate; the least
    clearance; median compute times. Errored episodes count in the rates only."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["agent"], r["scenario_id"]), []).append(r)
    rows = []
    for (agent, identity), recs in groups.items():
        ok = [r for r in recs if r["outcome"] != "error"]
        wins = [r for r in ok if r["outcome"] == "success"]

        def agg(field: str, rs: list[dict[str, Any]] = ok) -> float:
            return float(metrics.iqm([r[field] for r in rs])) if rs else math.nan

        row: dict[str, Any] = {
            "agent": agent,
            "scenario": recs[0]["scenario"],
            "scenario_id": identity,
            "episodes": len(recs),
        }
        for o in OUTCOMES:
            row[o] = sum(r["outcome"] == o for r in recs) / len(recs)
        success = [float(r["outcome"] == "success") for r in recs]
        row["success_lo"], row["success_hi"] = metrics.bootstrap_ci(success, np.mean)
        barn = [r.get("barn_score", 0.0) for r in ok]
        row["barn_score"] = metrics.iqm(barn) if barn else math.nan
        row["barn_lo"], row["barn_hi"] = metrics.bootstrap_ci(barn)
        for key, field, rs in zip(
            _WITH_CI,
            ("time", "path_length", "rms_cross_track", "max_cross_track", "u2_smoothness"),
            (wins, wins, ok, ok, ok),
        ):
            row[key] = agg(field, rs)
            row[f"{key}_lo"], row[f"{key}_hi"] = metrics.bootstrap_ci([r[field] for r in rs])
        row.update(
            min_clearance=min((r["min_clearance"] for r in ok), default=math.nan),
            compute_ms=statistics.median(r["compute_ms_median"] for r in ok) if ok else math.nan,
            compute_ms_p95=statistics.median(r["compute_ms_p95"] for r in ok) if ok else math.nan,
        )
        rows.append(row)
    return rows


_WITH_CI = ("time_to_goal", "path_length", "rms_cross_track", "max_cross_track", "u2_smoothness")
_COLUMNS = [
    ("agent", "agent", "{}"),
    ("scenario", "scenario", "{}"),
    ("n", "episodes", "{}"),
    ("success", "success", "{:.0%}"),
    ("success 95% CI", "success_ci", "{}"),
    ("BARN score (IQM, 95% CI)", "barn", "{}"),
    ("collision", "collision", "{:.0%}"),
    ("stopped", "stopped", "{:.0%}"),
    ("timeout", "timeout", "{:.0%}"),
    ("error", "error", "{:.0%}"),
    ("time to goal [s] (IQM, 95% CI)", "time_to_goal", "{:.1f}"),
    ("path [m] (IQM, 95% CI)", "path_length", "{:.1f}"),
    ("RMS Δl [m] (IQM, 95% CI)", "rms_cross_track", "{:.2f}"),
    ("max Δl [m] (IQM, 95% CI)", "max_cross_track", "{:.2f}"),
    ("min clearance [m]", "min_clearance", "{:.3f}"),
    ("u2 rate RMS [1/s] (IQM, 95% CI)", "u2_smoothness", "{:.3f}"),
    ("compute median [ms/step]", "compute_ms", "{:.2f}"),
    ("compute p95 [ms/step]", "compute_ms_p95", "{:.2f}"),
]


def markdown(rows: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table."""
    head = "| " + " | ".join(c[0] for c in _COLUMNS) + " |"
    rule = "|" + "|".join("---" if i < 2 else "---:" for i in range(len(_COLUMNS))) + "|"
    lines = [head, rule]
    for row in rows:
        lines.append("| " + " | ".join(summary_cells(row)) + " |")
    return "\n".join(lines)


def summary_cells(row: dict[str, Any]) -> list[str]:
    """The cells of one summary row as text, in the order of the summary's columns (an IQM
    with its interval, "–" where there is no value); summary.md and report.html show these."""
    row = {
        **row,
        "success_ci": f"[{row['success_lo']:.0%}, {row['success_hi']:.0%}]",
        "barn": f"{row['barn_score']:.3f} [{row['barn_lo']:.3f}, {row['barn_hi']:.3f}]",
    }
    cells = []
    for _, key, fmt in _COLUMNS:
        v = row[key]
        if isinstance(v, float) and math.isnan(v):
            cells.append("–")
        elif key in _WITH_CI:  # an IQM with its interval
            lo, hi = (fmt.format(row[f"{key}_{end}"]) for end in ("lo", "hi"))
            cells.append(f"{fmt.format(v)} [{lo}, {hi}]")
        else:
            cells.append(fmt.format(v))
    return cells


def csv(rows: list[dict[str, Any]]) -> str:
    """The summary as CSV with named columns."""
    keys = list(rows[0]) if rows else []
    out = [",".join(keys)]
    out += [",".join(str(row[k]) for k in keys) for row in rows]
    return "\n".join(out) + "\n"


PICTURE_PPM = 20.0
"""Least picture resolution [px/m]: a stop or a collision stays visible on a large map."""


def picture_ppm(grid) -> float:
    """Scale of a scenario picture [px/m]: the longer side of the map's world box 900 px, but
    never under :data:`PICTURE_PPM` (a 70 m floor is 1400 px wide)."""
    from trax_gym.render import world_bounds

    x0, y0, x1, y1 = world_bounds(grid)
    return max(PICTURE_PPM, 900.0 / max(x1 - x0, y1 - y0))


INSET_SIZE = 5.0
"""Side of a zoomed inset around a collision or a stop [m]."""
INSET_PPM = 60.0
"""Scale of a zoomed inset [px/m] (a 5 m square is 300 px)."""
INSETS = 6
"""Most zoomed insets per picture; failures within a quarter inset of one another share one."""


def _failures(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The collisions and stops of ``recs`` grouped by place: one group per inset, in record
    order, each {"centre", "ends": [(record, x, y, θ)]} (θ the heading at the end)."""
    from trax_gym.benchmark.report import headings_of

    groups: list[dict[str, Any]] = []
    for r in recs:
        if r["outcome"] not in ("collision", "stopped"):
            continue
        x, y = (float(v) for v in r["trace"][-1])
        theta = headings_of(r)[0][-1]
        for g in groups:
            if math.hypot(x - g["centre"][0], y - g["centre"][1]) < INSET_SIZE / 4:
                g["ends"].append((r, x, y, theta))
                break
        else:
            groups.append({"centre": (x, y), "ends": [(r, x, y, theta)]})
    return groups


def failure_insets(sc, groups: list[dict[str, Any]], agents: list[str], view) -> list:
    """Zoomed insets of the first :data:`INSETS` places in ``groups`` (:func:`_failures`):
    (image, caption, centre) each, the scenario's :class:`SceneView` ``view`` drawn on the
    :data:`INSET_SIZE` m square of the map around the place at :data:`INSET_PPM`, with the
    chair's footprint (the profile's rectangle) outlined in the agent's colour at the pose
    where each of its episodes ended."""
    import dataclasses

    from trax_gym.render import Renderer, crop

    corners = sc.profile.geometry.corners
    insets = []
    for g in groups[:INSETS]:
        part = crop(sc.grid, g["centre"], INSET_SIZE)
        if part is None:  # the place is off the map
            continue
        chairs = []
        for r, x, y, theta in g["ends"]:
            c, s = math.cos(theta), math.sin(theta)
            body = np.column_stack(
                (
                    x + c * corners[:, 0] - s * corners[:, 1],
                    y + s * corners[:, 0] + c * corners[:, 1],
                )
            )
            chairs.append((body, agent_colour(agents, r["agent"])))
        zoom = dataclasses.replace(view, grid=part, outlines=(*view.outlines, *chairs))
        caption = ", ".join(
            f"{'collision' if r['outcome'] == 'collision' else 'stop'} {r['agent']} #{r['index']}"
            for r, *_ in g["ends"]
        )
        insets.append((Renderer(part, pixels_per_metre=INSET_PPM).draw(zoom), caption, g["centre"]))
    return insets


def draw(records, scenarios: dict[str, Any], agents, out: Path) -> list[Path]:
    """One picture per scenario, north up in the world frame at :func:`picture_ppm`: every
    episode's trace by agent; collisions and stops marked; the scenario's fixed unmapped
    obstacles filled, those drawn at each reset outlined in the episode's agent colour; below
    the map, numbered zoomed insets (:data:`INSET_SIZE` m at :data:`INSET_PPM` px/m) around
    the collisions and stops with the chair's footprint where each episode ended, then the
    legend. ``scenarios`` as :func:`load_scenarios` gives them; a picture is ``<name>.png``,
    or ``<identity>.png`` where two scenarios of the run share a name. Returns the files
    written."""
    from PIL import Image, ImageDraw

    from trax_gym.render import (
        CHECKPOINT_RGB,
        LABEL_BOX_RGB,
        OBSTACLE_RGB,
        OUTLINE_RGB,
        PATH_RGB,
        TEXT_RGB,
        Renderer,
        SceneView,
        _font,
        with_insets,
        with_legend,
    )
    from trax_gym.scenarios.scenario import obstacle_outline
    from trax_gym.sim.world import Obstacle

    written = []
    names = [sc.name for _, sc in scenarios.values()]
    for identity, (_, sc) in scenarios.items():
        recs = [r for r in records if r["scenario_id"] == identity and r.get("trace")]
        if not recs:
            continue
        fixed = set(sc.obstacles)
        traces, markers, outlines = [], [], []
        for r in recs:
            colour = agent_colour(agents, r["agent"])
            pts = np.asarray(r["trace"])
            traces.append((pts, colour))
            for fields in r.get("obstacles", ()):
                ob = Obstacle(**fields)
                if ob not in fixed:
                    outlines.append((obstacle_outline(ob, n=24), colour))
            if r["outcome"] == "collision":
                markers.append((float(pts[-1, 0]), float(pts[-1, 1]), "collision"))
            elif r["outcome"] == "stopped":
                markers.append((float(pts[-1, 0]), float(pts[-1, 1]), "stop"))
        present = [a for a in agents if any(r["agent"] == a for r in recs)]
        entries = [("line", agent_colour(agents, a), a) for a in present]
        entries += [("path", PATH_RGB, "global path"), ("checkpoint", CHECKPOINT_RGB, "checkpoint")]
        if sc.obstacles:
            entries.append(("obstacle", OBSTACLE_RGB, "unmapped obstacle"))
        if outlines:
            entries.append(("outline", (0, 0, 0), "drawn at reset (agent colour)"))
        entries += [("collision", (0, 0, 0), "collision"), ("stop", (0, 0, 0), "stopped")]
        markers.sort(key=lambda m: m[2] == "collision")  # a thin x over a square, not under
        obstacles = tuple(obstacle_outline(ob, n=24) for ob in sc.obstacles)
        view = SceneView(
            grid=sc.grid,
            path=sc.path,
            obstacles=obstacles,
            outlines=tuple(outlines),
            traces=tuple(traces),
            markers=tuple(markers),
        )
        renderer = Renderer(sc.grid, pixels_per_metre=picture_ppm(sc.grid))
        frame = renderer.draw(view)
        groups = _failures(recs)
        insets = failure_insets(sc, groups, agents, view)
        if insets:
            canvas = Image.fromarray(frame)
            pen = ImageDraw.Draw(canvas)
            for number, (_, _, centre) in enumerate(insets, 1):  # the inset's number at its place
                col, row = renderer.to_pixels(np.asarray(centre))
                label = str(number)
                box = pen.textbbox((col + 9, row - 22), label, font=_font())
                pen.rectangle(
                    (box[0] - 2, box[1] - 1, box[2] + 2, box[3] + 1),
                    fill=LABEL_BOX_RGB,
                    outline=OUTLINE_RGB,
                )
                pen.text((col + 9, row - 22), label, fill=TEXT_RGB, font=_font())
            frame = np.array(canvas)
            entries.append(("outline", (0, 0, 0), "chair at the end, in the insets (agent colour)"))
        title = f"{sc.name}: {len(recs)} episodes"
        if len(groups) > INSETS:
            title += f" ({len(groups) - INSETS} more places of collisions or stops not zoomed)"
        shown = [(im, f"{n}: {caption}") for n, (im, caption, _) in enumerate(insets, 1)]
        image = with_legend(with_insets(frame, shown), entries, title)
        path = out / f"{sc.name if names.count(sc.name) == 1 else identity}.png"
        Image.fromarray(image).save(path)
        written.append(path)
    return written


AGENT_COLOURS = [
    (0, 0, 0),
    (0, 158, 115),
    (86, 180, 233),
    (213, 94, 0),
    (204, 121, 167),
    (0, 114, 178),
    (230, 159, 0),
    (240, 228, 66),
    (128, 128, 128),
    (136, 34, 85),
    (17, 119, 51),
    (68, 170, 153),
]
"""Agent colours: the Okabe–Ito palette (told apart with every common colour-vision
deficiency): black, bluish green, sky blue, vermillion, reddish purple, blue, orange, yellow;
then, for runs of more than eight agents, grey and three of Paul Tol's (wine, green, teal)."""
AGENT_MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">", "p"]
"""Matplotlib markers per agent in ``ladder.png``, so agents with equal rates stay apart."""


def agent_colour(agents: list[str], agent: str) -> tuple[int, int, int]:
    """The colour of ``agent``: by its place in the run's agent list (the same in every
    picture of the run)."""
    return AGENT_COLOURS[agents.index(agent) % len(AGENT_COLOURS)]


def scenario_list(specs: list[str]) -> list[str]:
    """``--scenario`` values → the run's scenarios, each loaded once here so that a bad or
    mistyped one is refused before any episode starts.

    A value is a shipped name (``LTurn``, ``Ladder07``), a scenario file, or a folder: its
    scenario files (``*.yaml``/``*.yml`` with a ``map`` and ``checkpoints``; map and route
    files beside them are skipped), sorted by name. Repeats — also the same file under another
    path, or another file of the same content: one scenario identity — count once, at their
    first place.
    """
    import difflib

    import yaml

    from trax_gym.envs import resolve_scenario, shipped_scenarios
    from trax_gym.scenarios.ladder import LADDER_LEVELS

    items: list[str] = []
    for spec in specs:
        folder = Path(spec)
        if folder.is_dir():
            files = []
            for f in sorted([*folder.glob("*.yaml"), *folder.glob("*.yml")]):
                try:
                    data = yaml.safe_load(f.read_text(encoding="utf-8"))
                except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
                    raise RunError(f"--scenario {spec}: {f}: not a YAML file ({exc})") from None
                if isinstance(data, dict) and "map" in data and "checkpoints" in data:
                    files.append(str(f))
            if not files:
                raise RunError(
                    f"--scenario {spec}: the folder holds no scenario files (*.yaml with a map "
                    "and checkpoints)"
                )
        else:
            files = [spec]
        items.extend(files)
    names = [*shipped_scenarios(), *(f"Ladder{i:02d}" for i in range(LADDER_LEVELS))]
    for item in items:
        try:
            resolve_scenario(item)
        except (ValueError, OSError) as exc:
            close = difflib.get_close_matches(item, names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise RunError(f"--scenario {item}: {exc}{hint}") from None
    items = [spec for spec, _ in load_scenarios(items).values()]
    return items


DEFAULT_WRAPPED = ("base-trajectory+loc",)
"""Wrapped agents the default run adds to the registered ones: the planner on the map-localised
pose, the best agent of the buildings test split and of the real routes (README)."""


def agent_list(text: str | None) -> list[str]:
    """``--agents`` → the run's agents: every registered one and :data:`DEFAULT_WRAPPED` if None,
    else the comma-separated names, repeats counted once; each checked as :func:`make_agent`
    would make it (``policy:DIR`` included) before any episode starts."""
    from trax_gym.benchmark.episodes import AGENTS, _register_defaults, check_agent

    _register_defaults()
    if text is None:
        return sorted(AGENTS) + list(DEFAULT_WRAPPED)
    agents = list(dict.fromkeys(a.strip() for a in text.split(",")))
    if not any(agents):
        raise RunError(f"--agents {text!r}: names no agent; known agents: {sorted(AGENTS)}")
    for name in agents:
        if not name:
            raise RunError(f"--agents {text!r}: an empty name between commas")
        try:
            check_agent(name)
        except (ValueError, OSError) as exc:
            raise RunError(f"--agents: {exc}") from None
    return agents


def agent_help() -> str:
    """The registered agents' names, for ``trax-gym benchmark --help``."""
    from trax_gym.benchmark.episodes import AGENTS, _register_defaults

    _register_defaults()
    return ", ".join(sorted(AGENTS))


def first_error(records: list[dict[str, Any]]) -> str | None:
    """One line on the errored episodes of ``records`` (None if none): how many, and the first
    one's place and message (the last line of its traceback)."""
    errors = [r for r in records if r["outcome"] == "error"]
    if not errors:
        return None
    e = errors[0]
    lines = [ln for ln in str(e.get("error", "")).strip().splitlines() if ln.strip()]
    message = lines[-1].strip() if lines else "(no message)"
    return (
        f"{len(errors)} of {len(records)} episodes errored; the first, {e['scenario']} / "
        f"{e['agent']} / episode {e['index']}: {message} (tracebacks in episodes.jsonl; "
        "--resume runs them again)"
    )


def main(args) -> int:
    """Entry of ``trax-gym benchmark`` (arguments parsed by trax_gym.cli).

    Exit status: 0 when every episode ran, 1 when any errored (the table has an error column,
    and the first error's message is printed), 2 for bad arguments or output paths, 130 on
    Ctrl-C (one line; the records so far are kept for ``--resume``).
    """
    try:
        return _main(args)
    except Interrupted as exc:
        _exit_interrupted(
            f"trax-gym: interrupted; {exc.recorded} episodes recorded in {exc.path}: complete "
            "the run with the same arguments and --resume"
        )
    except KeyboardInterrupt:
        _exit_interrupted("trax-gym: interrupted before any episode ran")
    return 130  # not reached


def _exit_interrupted(line: str) -> None:
    """Say ``line`` and end the process now with status 130.

    The records file is closed and the workers are killed by then; what is left is the
    interpreter's own shutdown, which with torch loaded (the policy agents) takes seconds on a
    busy machine, so it is skipped — all but multiprocessing's exit step, which releases the
    pool's semaphores (else the resource tracker warns of leaked ones after the line) — and
    then waits for the resource tracker to end, so that whatever it still has to say (a killed
    worker's semaphore, on a loaded machine) comes before the line, not after it.
    """
    import contextlib
    import os
    from multiprocessing import resource_tracker, util

    util._exit_function()  # type: ignore[attr-defined]  # what a normal exit runs
    stop = getattr(resource_tracker._resource_tracker, "_stop", None)
    if stop is not None:  # the line and the exit matter more than the tracker's errors
        with contextlib.suppress(Exception):
            stop()  # closes its pipe: it cleans up, says what it must and exits
    print(line, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def _main(args) -> int:
    for option in ("seeds", "workers"):
        value = getattr(args, option)
        if value is not None and value < 1:
            raise RunError(f"--{option} must be a whole number >= 1 (got {value})")
    agents = agent_list(args.agents)
    scenarios = scenario_list(args.scenario) if args.scenario else suite(args.suite)
    out = Path(args.out or time.strftime("results/%Y%m%d-%H%M%S"))
    command = "trax-gym " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    started = time.perf_counter()
    records = run(
        scenarios,
        agents,
        args.seeds,
        out,
        workers=args.workers,
        resume=args.resume,
        command=command,
        reference_speed=args.reference_speed,
        executor=args.executor,
        address=args.address,
    )
    print(markdown(summarise(records)))
    print(
        f"\n{len(records)} episodes in {time.perf_counter() - started:.0f} s; wrote "
        f"{out / 'episodes.jsonl'}, {out / 'summary.md'}, {out / 'summary.csv'}, one "
        f"picture per scenario in {out}/ and {out / 'report.html'} to browse them"
    )
    error = first_error(records)
    if error:
        print(f"trax-gym: {error}", file=sys.stderr)
        return 1
    return 0


def plot_ladder(
    rows: list[dict[str, Any]], out: Path, agents: list[str] | None = None
) -> Path | None:
    """``ladder.png``: success rate against door width and corridor width, per agent, for the
    ladder levels in the run (needs two or more levels, and matplotlib).

    Both width axes run from wide on the left to narrow on the right (each inverted once). Each
    agent has its colour (as in the scenario pictures, by its place in ``agents``), its marker
    and a small sideways offset, so agents with equal rates do not hide one another.
    """
    from trax_gym.scenarios.ladder import LADDER_LEVELS, ladder_specs

    specs = ladder_specs(LADDER_LEVELS)
    points: dict[str, list[tuple[float, float, float]]] = {}
    for row in rows:
        name = row["scenario"]
        if name.startswith("Ladder") and name[6:].isdigit():
            spec = specs[int(name[6:])]
            points.setdefault(row["agent"], []).append(
                (spec.door_width, spec.corridor_width, row["success"])
            )
    if sum(len(v) for v in points.values()) < 2 * max(len(points), 1):
        return None
    return save_plot(out / "ladder.png", "ladder plot", lambda: ladder_figure(points, agents))


def plot_agent_line(ax, order: list[str], drawn: list[str], agent: str, x, y, step: float) -> None:
    """One agent's success line on a matplotlib axis: its colour and marker by its place in
    ``order``, hollow markers on every other drawn agent, and shifted sideways by ``step``
    times its place among the ``drawn`` agents (centred), so equal rates do not hide."""
    k = drawn.index(agent)
    ax.plot(
        np.asarray(x) + (k - (len(drawn) - 1) / 2) * step,
        y,
        marker=AGENT_MARKERS[order.index(agent) % len(AGENT_MARKERS)],
        linestyle="-",
        color=np.array(agent_colour(order, agent)) / 255,
        markerfacecolor="none" if k % 2 else None,
        label=agent,
    )


def save_plot(path: Path, what: str, build) -> Path | None:
    """Write the matplotlib figure ``build()`` makes to ``path`` (PNG, 100 dpi) and return the
    path; without matplotlib say that ``what`` was skipped and return None."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(f"({what} skipped: matplotlib is not installed)", file=sys.stderr)
        return None
    fig = build()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def ladder_figure(points: dict[str, list[tuple[float, float, float]]], agents=None):
    """The matplotlib figure of :func:`plot_ladder` from (door width [m], corridor width [m],
    success rate) per agent."""
    import matplotlib.pyplot as plt

    order = list(agents) if agents else sorted(points)
    order += [a for a in sorted(points) if a not in order]
    drawn = [a for a in order if a in points]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, col, label in ((axes[0], 0, "door width [m]"), (axes[1], 1, "corridor width [m]")):
        span = max(p[col] for pts in points.values() for p in pts) - min(
            p[col] for pts in points.values() for p in pts
        )
        step = 0.012 * (span or 1.0)  # sideways offset between agents [m]
        for agent in drawn:
            arr = np.array(sorted(points[agent], key=lambda p: p[col]))
            plot_agent_line(ax, order, drawn, agent, arr[:, col], arr[:, 2], step)
        ax.set_xlabel(label)
        ax.invert_xaxis()  # once per axis: narrower, harder, to the right
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.05, 1.05)
    fig.legend(
        *axes[0].get_legend_handles_labels(), loc="center right", title="agent", frameon=False
    )
    fig.suptitle("Difficulty ladder: success rate per agent (narrower to the right)")
    fig.tight_layout(rect=(0, 0, 0.84, 1))
    return fig
