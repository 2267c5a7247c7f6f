"""A drive log as MCAP with Foxglove's schemas, to open and play in Foxglove.

    trax-gym export LOG --to mcap [--out FILE.mcap] [--scenario S]

Written with the ``mcap`` library, the protobuf messages from ``foxglove-schemas-protobuf``
(schemas registered by ``mcap-protobuf-support``). Channels, one message per record unless said:

============== ======================== ==========================================================
topic          schema                   content
============== ======================== ==========================================================
/map           foxglove.Grid            the occupancy grid (INT8 ``occupancy``: 0 free, 100
                                        occupied, −1 unknown), once, where a scenario or room
                                        names it
/path          foxglove.PosesInFrame    the global path through the checkpoint centres, once
/checkpoints   foxglove.SceneUpdate     the checkpoint circles as flat cylinders, once
/tf            foxglove.FrameTransform  map → base_link from the odometry; base_link → laser
                                        (the laser's mount) once at the start
/odom          foxglove.Odometry        odometry pose and velocity (V along x, ω about z)
/truth/pose    foxglove.PoseInFrame     the simulator's true pose (simulated logs only)
/scan          foxglove.LaserScan       the ranges, right to left, in frame ``laser``
/cmd           JSON (u1, u2)            the command held over the period ending at the frame
                                        (records with a command only)
/events        foxglove.Log             the log's events (safety stops, notes)
============== ======================== ==========================================================

A benchmark run's episodes are written by :mod:`trax_gym.formats.mcap_run` (``trax-gym export
RUN --to mcap``), with the helpers here. Frame ``map`` is the simulator's world frame; the
odometry starts at the start pose in it, as the simulator's does. Times: the log's ``created``
stamp plus each record's ``t``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from trax_gym.chair.drive_log import DriveLog, read_drive_log
from trax_gym.formats import require_formats
from trax_gym.maps.grid_map import GridMap
from trax_gym.maps.path import GlobalPath

COMMAND_SCHEMA = {
    "title": "trax_gym.Command",
    "description": "Joystick signals (u1 speed, u2 steering) held over the control period",
    "type": "object",
    "properties": {"u1": {"type": "number"}, "u2": {"type": "number"}},
    "required": ["u1", "u2"],
}


def quaternion_z(yaw: float):
    """The rotation by ``yaw`` [rad] about z as a Foxglove quaternion."""
    from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def planar_pose(x: float, y: float, yaw: float):
    """A Foxglove pose in the plane: (x, y) [m] and heading ``yaw`` [rad]."""
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    return Pose(position=Vector3(x=x, y=y, z=0.0), orientation=quaternion_z(yaw))


def static_messages(grid: GridMap | None, path: GlobalPath | None, ts) -> list[tuple[str, Any]]:
    """The messages written once at the start, stamped ``ts``: ``/map`` (the occupancy grid),
    ``/path`` (the global path through the checkpoint centres, each pose heading along its
    leg) and ``/checkpoints`` (the circles as flat cylinders), where there is a map and a path."""
    from foxglove_schemas_protobuf.Color_pb2 import Color
    from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
    from foxglove_schemas_protobuf.Grid_pb2 import Grid
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from foxglove_schemas_protobuf.Vector2_pb2 import Vector2
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    out: list[tuple[str, Any]] = []
    if grid is not None:
        ox, oy, oyaw = grid.origin
        cols = grid.shape[1]
        out.append(
            (
                "/map",
                Grid(
                    timestamp=ts,
                    frame_id="map",
                    pose=planar_pose(ox, oy, oyaw),
                    column_count=cols,
                    cell_size=Vector2(x=grid.resolution, y=grid.resolution),
                    row_stride=cols,
                    cell_stride=1,
                    fields=[
                        PackedElementField(
                            name="occupancy", offset=0, type=PackedElementField.NumericType.INT8
                        )
                    ],
                    data=np.ascontiguousarray(grid.cells, dtype=np.int8).tobytes(),
                ),
            )
        )
    if path is not None:
        cps = path.checkpoints
        xy = np.array([[c.x, c.y] for c in cps])
        seg = np.diff(xy, axis=0)
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        heading = np.append(heading, heading[-1])  # the goal keeps the last leg's heading
        out.append(
            (
                "/path",
                PosesInFrame(
                    timestamp=ts,
                    frame_id="map",
                    poses=[
                        planar_pose(float(x), float(y), float(h)) for (x, y), h in zip(xy, heading)
                    ],
                ),
            )
        )
        out.append(
            (
                "/checkpoints",
                SceneUpdate(
                    entities=[
                        SceneEntity(
                            timestamp=ts,
                            frame_id="map",
                            id="checkpoints",
                            cylinders=[
                                CylinderPrimitive(
                                    pose=planar_pose(c.x, c.y, 0.0),
                                    size=Vector3(x=2 * c.radius, y=2 * c.radius, z=0.02),
                                    bottom_scale=1.0,
                                    top_scale=1.0,
                                    color=Color(r=0.1, g=0.7, b=0.2, a=0.5),
                                )
                                for c in cps
                            ],
                        )
                    ]
                ),
            )
        )
    return out


class McapOut:
    """An MCAP writer with one protobuf channel per topic (schemas registered on first use), a
    JSON channel for the commands, and the count of messages per topic."""

    def __init__(self, fh: Any):
        from mcap.writer import Writer

        self.writer = Writer(fh)
        self.writer.start(profile="", library="trax-gym")
        self.channels: dict[str, int] = {}
        self.counts: Counter[str] = Counter()

    def put(self, topic: str, message: Any, ns: int) -> None:
        """Write a protobuf ``message`` on ``topic`` at ``ns`` [ns since the epoch]."""
        from mcap.well_known import MessageEncoding
        from mcap_protobuf.schema import register_schema

        if topic not in self.channels:
            sid = register_schema(self.writer, type(message))
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=MessageEncoding.Protobuf, schema_id=sid
            )
        self._add(self.channels[topic], topic, message.SerializeToString(), ns)

    def put_json(self, topic: str, schema: dict, value: Any, ns: int) -> None:
        """Write ``value`` as JSON on ``topic`` (JSON Schema ``schema``, registered once)."""
        from mcap.well_known import MessageEncoding, SchemaEncoding

        if topic not in self.channels:
            sid = self.writer.register_schema(
                name=schema["title"],
                encoding=SchemaEncoding.JSONSchema,
                data=json.dumps(schema).encode(),
            )
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=MessageEncoding.JSON, schema_id=sid
            )
        self._add(self.channels[topic], topic, json.dumps(value).encode(), ns)

    def _add(self, channel: int, topic: str, data: bytes, ns: int) -> None:
        self.writer.add_message(
            channel_id=channel, log_time=ns, publish_time=ns, data=data, sequence=self.counts[topic]
        )
        self.counts[topic] += 1

    def finish(self) -> dict[str, int]:
        self.writer.finish()
        return dict(self.counts)


def _stamp(log: DriveLog) -> int:
    """Nanoseconds since the epoch of the log's ``created`` stamp (0 where it has none)."""
    text = log.header.created
    if not text:
        return 0
    try:
        when = _dt.datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=_dt.timezone.utc)
    except ValueError:
        return 0
    return int(when.timestamp()) * 1_000_000_000


def _map_and_path(
    log: DriveLog, scenario: str | None
) -> tuple[GridMap | None, GlobalPath | None, str]:
    name = scenario or log.header.meta.get("scenario")
    if name:
        from trax_gym.envs.trax_env import resolve_scenario

        s = resolve_scenario(str(name))
        return s.grid, s.path, f"scenario {s.name}"
    from trax_gym.calibration.rooms import room_by_map_name

    room = room_by_map_name(str(log.header.meta.get("map", "")))
    if room is not None:
        return room.grid, None, f"calibration room {room.grid.name}"
    return None, None, "no map"


def _laser_mount(log: DriveLog) -> tuple[float, float, float]:
    """(x, y, yaw) of the laser on the chassis, from the log's profile where it loads."""
    from trax_gym.vehicle import load_profile

    try:
        g = load_profile(log.header.profile).geometry
    except (FileNotFoundError, ValueError):
        return 0.0, 0.0, 0.0
    return g.laser_x, g.laser_y, g.laser_yaw


def export_mcap(
    log_path: str | Path, out: str | Path, *, scenario: str | None = None
) -> dict[str, int]:
    """Write the drive log at ``log_path`` as MCAP to ``out``; returns messages per topic."""
    require_formats("mcap", "export --to mcap")
    require_formats("mcap_protobuf", "export --to mcap")
    require_formats("foxglove_schemas_protobuf", "export --to mcap")
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.Odometry_pb2 import Odometry
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    log = read_drive_log(log_path)
    log.require(records=1)
    grid, path, _ = _map_and_path(log, scenario)
    t0 = _stamp(log)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)

    def stamp(t: float) -> tuple[int, Any]:
        return stamp_ns(t0 + round(t * 1e9))

    pose = planar_pose
    with out.open("wb") as fh:
        mc = McapOut(fh)
        put = mc.put
        mc.writer.add_metadata(
            "trax-gym drive log",
            {
                "source": log.header.source,
                "profile": log.header.profile,
                "command": log.header.command,
                "meta": json.dumps(log.header.meta),
            },
        )
        ns0, ts0 = stamp(float(log.t[0]))
        for topic, message in static_messages(grid, path, ts0):
            put(topic, message, ns0)
        lx, ly, lyaw = _laser_mount(log)
        put(
            "/tf",
            FrameTransform(
                timestamp=ts0,
                parent_frame_id="base_link",
                child_frame_id="laser",
                translation=Vector3(x=lx, y=ly, z=0.0),
                rotation=quaternion_z(lyaw),
            ),
            ns0,
        )
        laser = log.header.laser
        fov = float(laser.get("fov", math.pi))
        rows_events: dict[int, list[str]] = {}
        for row, text in log.events:
            rows_events.setdefault(row, []).append(text)
        for k in range(len(log)):
            t = float(log.t[k])
            ns, ts = stamp(t)
            x, y, th = (float(v) for v in log.pose[k])
            v, w = (float(a) for a in log.vel[k])
            put(
                "/tf",
                FrameTransform(
                    timestamp=ts,
                    parent_frame_id="map",
                    child_frame_id="base_link",
                    translation=Vector3(x=x, y=y, z=0.0),
                    rotation=quaternion_z(th),
                ),
                ns,
            )
            put(
                "/odom",
                Odometry(
                    timestamp=ts,
                    frame_id="map",
                    body_frame_id="base_link",
                    pose=pose(x, y, th),
                    linear_velocity=Vector3(x=v, y=0.0, z=0.0),
                    angular_velocity=Vector3(x=0.0, y=0.0, z=w),
                ),
                ns,
            )
            if log.truth is not None:
                tx, ty, tth = (float(a) for a in log.truth["pose"][k])
                put(
                    "/truth/pose",
                    PoseInFrame(timestamp=ts, frame_id="map", pose=pose(tx, ty, tth)),
                    ns,
                )
            if log.ranges is not None and np.isfinite(log.ranges[k]).any():
                ns_l, ts_l = stamp(float(log.laser_t[k]))
                put(
                    "/scan",
                    LaserScan(
                        timestamp=ts_l,
                        frame_id="laser",
                        pose=pose(0.0, 0.0, 0.0),
                        start_angle=-0.5 * fov,
                        end_angle=0.5 * fov,
                        ranges=np.nan_to_num(log.ranges[k], nan=0.0).tolist(),
                    ),
                    ns_l,
                )
            if np.isfinite(log.u[k]).all():
                u1, u2 = (float(a) for a in log.u[k])
                mc.put_json("/cmd", COMMAND_SCHEMA, {"u1": u1, "u2": u2}, ns)
            for text in rows_events.get(k, []):
                put(
                    "/events",
                    Log(timestamp=ts, level=Log.Level.INFO, message=text, name="trax-gym"),
                    ns,
                )
        return mc.finish()


def stamp_ns(ns: int) -> tuple[int, Any]:
    """(ns, the protobuf Timestamp of ``ns`` nanoseconds since the epoch)."""
    from google.protobuf.timestamp_pb2 import Timestamp

    ts = Timestamp()
    ts.FromNanoseconds(ns)
    return ns, ts


def default_out(log_path: str | Path) -> Path:
    """``drive.jsonl`` → ``drive.mcap`` beside it."""
    p = Path(log_path)
    return p.with_suffix(".mcap")
