"""A benchmark run's episodes as MCAP with Foxglove's schemas: one file per episode.

    trax-gym export RUN --to mcap [--out DIR]

RUN is a run's folder (or its ``episodes.jsonl``, :mod:`trax_gym.benchmark.runner`); every
finished episode becomes ``DIR/<scenario>-<agent>-<index>.mcap`` (DIR defaults to ``RUN/mcap``).
One file per episode, not one file with a topic namespace per episode: each episode has its own
clock from 0 and its own map, Foxglove plays one timeline per file, and a file of many episodes
would draw every episode's map and route at once in one 3D panel. Foxglove opens several files
side by side where episodes are to be compared.

What a run's record holds, and so what is written (channels, one message unless said):

================ ======================== ========================================================
topic            schema                   content
================ ======================== ========================================================
/map             foxglove.Grid            the scenario's occupancy grid (0 free, 100 occupied,
                                          −1 unknown)
/path            foxglove.PosesInFrame    the global path through the checkpoint centres
/checkpoints     foxglove.SceneUpdate     the checkpoint circles as flat cylinders
/obstacles       foxglove.SceneUpdate     the unmapped obstacles at reset (boxes as cubes,
                                          circles as cylinders), where the episode had any
/truth/trace     foxglove.SceneUpdate     the whole true trace as one line strip
/truth/position  foxglove.Point3InFrame   the true position at every control period (the
                                          start and one per step)
/events          foxglove.Log             the outcome, at the episode's end
================ ======================== ========================================================

A record keeps the true *positions* only, every control period: no heading, no odometry, no
laser scans and no commands are recorded by the benchmark, so none is written here (a drive log
has them all: ``trax-gym export LOG --to mcap``). The record's scalar fields (outcome, seed,
metrics, the agent's counts) are the file's metadata ``trax-gym episode``. Times: control period
k at k · P from 0 (P = 1 / the scenario profile's control rate). The map and route are the
scenario's as loaded now; a scenario whose content changed since the run (another identity) is
refused, since its map would not be the one driven in.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from trax_gym.formats import require_formats
from trax_gym.formats.mcap_export import McapOut, planar_pose, stamp_ns, static_messages


class RunExportError(ValueError):
    """A run that cannot be exported: one line naming the file, the episode or the scenario."""


def is_run(path: str | Path) -> bool:
    """Whether ``path`` is a benchmark run: a folder with ``episodes.jsonl``, or a file whose
    first line is a run's header."""
    from trax_gym.benchmark.runner import KIND

    p = Path(path)
    if p.is_dir():
        return (p / "episodes.jsonl").is_file()
    if not p.is_file():
        return False
    with p.open("rb") as fh:
        first = fh.readline(1 << 20)
    try:
        head = json.loads(first)
    except ValueError:
        return False
    return isinstance(head, dict) and head.get("kind") == KIND


def episode_file_name(record: dict[str, Any]) -> str:
    """``<scenario>-<agent>-<index>.mcap`` with anything but letters, digits, '.', '_', '-'
    (a policy folder's slashes, say) replaced by '_'."""
    name = f"{record['scenario']}-{record['agent']}-{record['index']}"
    return re.sub(r"[^A-Za-z0-9._-]", "_", name) + ".mcap"


def _scenarios(header: dict[str, Any], where: Path) -> dict[str, Any]:
    """{identity: Scenario} of the run's header, each checked against its identity."""
    from trax_gym.benchmark.identity import scenario_id
    from trax_gym.envs.trax_env import resolve_scenario

    out = {}
    for identity, entry in header.get("scenarios", {}).items():
        spec = str(entry.get("given_as") or entry.get("name"))
        try:
            sc = resolve_scenario(spec)
        except (FileNotFoundError, ValueError) as exc:
            raise RunExportError(f"{where}: scenario {spec!r} of the run: {exc}") from None
        if scenario_id(sc) != identity:
            raise RunExportError(
                f"{where}: scenario {spec!r} is now {scenario_id(sc)}, not the run's {identity} "
                "(its content changed since the run)"
            )
        out[identity] = sc
    return out


def _obstacle_update(obstacles: list[dict[str, Any]], ts: Any) -> Any:
    from foxglove_schemas_protobuf.Color_pb2 import Color
    from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
    from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    colour = Color(r=0.9, g=0.5, b=0.1, a=0.8)
    height = 0.5
    cubes = [
        CubePrimitive(
            pose=planar_pose(o["x"], o["y"], o.get("yaw", 0.0)),
            size=Vector3(x=o["length"], y=o["width"], z=height),
            color=colour,
        )
        for o in obstacles
        if o["kind"] == "box"
    ]
    cylinders = [
        CylinderPrimitive(
            pose=planar_pose(o["x"], o["y"], 0.0),
            size=Vector3(x=2 * o["radius"], y=2 * o["radius"], z=height),
            bottom_scale=1.0,
            top_scale=1.0,
            color=colour,
        )
        for o in obstacles
        if o["kind"] == "circle"
    ]
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=ts, frame_id="map", id="obstacles", cubes=cubes, cylinders=cylinders
            )
        ]
    )


def _trace_update(trace: list[list[float]], ts: Any) -> Any:
    from foxglove_schemas_protobuf.Color_pb2 import Color
    from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
    from foxglove_schemas_protobuf.Point3_pb2 import Point3
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    line = LinePrimitive(
        type=LinePrimitive.Type.LINE_STRIP,
        pose=planar_pose(0.0, 0.0, 0.0),
        thickness=0.03,
        scale_invariant=False,
        points=[Point3(x=float(x), y=float(y), z=0.0) for x, y in trace],
        color=Color(r=0.2, g=0.4, b=1.0, a=1.0),
    )
    return SceneUpdate(
        entities=[SceneEntity(timestamp=ts, frame_id="map", id="trace", lines=[line])]
    )


def export_episode(record: dict[str, Any], scenario: Any, out: Path) -> dict[str, int]:
    """Write one episode's record (a finished episode of a run) as MCAP to ``out``; returns
    messages per topic."""
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.Point3_pb2 import Point3
    from foxglove_schemas_protobuf.Point3InFrame_pb2 import Point3InFrame

    period = 1.0 / scenario.profile.rates.control_hz
    trace = record["trace"]
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as fh:
        mc = McapOut(fh)
        meta = {k: v for k, v in record.items() if k not in ("trace", "obstacles")}
        mc.writer.add_metadata(
            "trax-gym episode",
            {k: v if isinstance(v, str) else json.dumps(v) for k, v in meta.items()},
        )
        ns0, ts0 = stamp_ns(0)
        for topic, message in static_messages(scenario.grid, scenario.path, ts0):
            mc.put(topic, message, ns0)
        if record.get("obstacles"):
            mc.put("/obstacles", _obstacle_update(record["obstacles"], ts0), ns0)
        mc.put("/truth/trace", _trace_update(trace, ts0), ns0)
        ns = ns0
        for k, (x, y) in enumerate(trace):
            ns, ts = stamp_ns(round(k * period * 1e9))
            point = Point3(x=float(x), y=float(y), z=0.0)
            mc.put("/truth/position", Point3InFrame(timestamp=ts, frame_id="map", point=point), ns)
        level = Log.Level.INFO if record["outcome"] == "success" else Log.Level.WARNING
        text = (
            f"{record['outcome']} after {record.get('time', 0.0):.1f} s, "
            f"{record.get('steps', 0)} steps"
        )
        _, ts = stamp_ns(ns)
        mc.put("/events", Log(timestamp=ts, level=level, message=text, name="trax-gym"), ns)
        return mc.finish()


def export_run_mcap(
    run: str | Path, out: str | Path | None = None, *, progress: bool = True
) -> dict[Path, dict[str, int]]:
    """Write every finished episode of the run at ``run`` (folder or ``episodes.jsonl``) into
    ``out`` (default ``RUN/mcap``), one MCAP file each (see the module); returns {file: messages
    per topic}. Errored episodes have no trace and are left out."""
    require_formats("mcap", "export --to mcap")
    require_formats("mcap_protobuf", "export --to mcap")
    require_formats("foxglove_schemas_protobuf", "export --to mcap")
    from trax_gym.benchmark.runner import read_run

    run = Path(run)
    jsonl = run / "episodes.jsonl" if run.is_dir() else run
    header, records, _ = read_run(jsonl)
    if header is None:
        raise RunExportError(f"{jsonl}: an empty run (no header, no episodes)")
    folder = Path(out) if out is not None else jsonl.parent / "mcap"
    scenarios = _scenarios(header, jsonl)
    done = [r for r in records if r["outcome"] != "error"]
    if not done:
        raise RunExportError(f"{jsonl}: no finished episode to export")
    from tqdm import tqdm

    written: dict[Path, dict[str, int]] = {}
    for record in tqdm(done, desc="episodes", unit="ep", disable=not progress):
        where = f"{jsonl}: episode {record['scenario']}/{record['agent']}/{record['index']}"
        sc = scenarios.get(record["scenario_id"])
        if sc is None:
            raise RunExportError(f"{where}: scenario {record['scenario_id']} not in the header")
        trace = record.get("trace")
        if not isinstance(trace, list) or not trace:
            raise RunExportError(f"{where}: field 'trace' must be a list of [x, y]")
        path = folder / episode_file_name(record)
        written[path] = export_episode(record, sc, path)
    return written
