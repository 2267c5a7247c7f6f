"""The drive log: a lossless round trip of a drive, crash safety, and errors that say where."""

import json

import numpy as np
import pytest
from conftest import room

from trax_gym.chair import SensorFrame, SimChair
from trax_gym.chair.drive_log import (
    DriveLogError,
    DriveLogHeader,
    DriveLogWriter,
    LoggingChair,
    header_for,
    read_drive_log,
)


def logged_drive(path, profile, steps=30, truth=True):
    chair = SimChair(room(120, 60, 0.05), profile, start_pose=(1.0, 1.5, 0.0))
    writer = DriveLogWriter(path, header_for(chair, "sim:room", profile.name, script="test"))
    logged = LoggingChair(chair, writer, truth=truth)
    frames = [logged.reset(seed=3)]
    commands = [(0.1 + 0.001 * k, 0.02) for k in range(steps)]
    for u1, u2 in commands:
        frames.append(logged.step(u1, u2))
    logged.close()
    return frames, commands


def test_a_logged_drive_reads_back_frame_for_frame(tmp_path, trax):
    path = tmp_path / "drive.jsonl"
    frames, commands = logged_drive(path, trax)
    log = read_drive_log(path)
    assert len(log) == len(frames) and not log.truncated
    assert log.header.profile == "trax" and log.header.meta == {"script": "test"}
    assert log.header.control_period == pytest.approx(0.1)
    np.testing.assert_array_equal(log.t, [f.time for f in frames])
    np.testing.assert_array_equal(log.pose, [f.odom_pose for f in frames])
    np.testing.assert_array_equal(log.vel, [f.odom_velocity for f in frames])
    np.testing.assert_array_equal(log.counts, [f.encoder_counts for f in frames])
    np.testing.assert_allclose(log.ranges, [f.laser_ranges for f in frames], atol=5e-5)
    assert np.isnan(log.u[0]).all()  # no command before the first frame
    np.testing.assert_array_equal(log.u[1:], commands)
    assert log.truth is not None and log.truth["pose"].shape == (len(frames), 3)
    assert log.laser_angles.shape == (181,)


def test_a_crash_mid_write_loses_only_the_last_record(tmp_path, trax):
    path = tmp_path / "drive.jsonl"
    frames, _ = logged_drive(path, trax, steps=10)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 200])  # the writer died inside the last record
    log = read_drive_log(path)
    assert log.truncated and len(log) == len(frames) - 1
    np.testing.assert_array_equal(log.pose, [f.odom_pose for f in frames[:-1]])


def write_lines(path, lines):
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))


def header():
    return DriveLogHeader("sim:x", "trax", 0.1, {"beams": 3, "fov": 3.14, "max_range": 8}).to_json()


def record(t=0.0, **over):
    rec = {"t": t, "u": [0.1, 0.0], "pose": [0, 0, 0], "vel": [0, 0], "counts": None}
    rec |= {"laser_t": t, "ranges": [1, 2, 3]}
    return rec | over


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        ([], "empty file"),
        ([{"format": "something else"}], "not a 'trax-gym drive log'"),
        ([header() | {"version": 99}], "version 99"),
        ([header(), record(), {"t": 0.1, "u": [0, 0]}], "line 3, 'pose': missing"),
        ([header(), record(pose=[0, 0])], "line 2, 'pose': must be a list of 3 numbers"),
        ([header(), record(ranges=[1, 2])], "line 2, 'ranges': must be a list of 3 ranges"),
        ([header(), record(t=1.0), record(t=0.5)], "line 3, 't': time goes backwards"),
    ],
)
def test_bad_logs_are_refused_with_the_place_of_the_fault(tmp_path, lines, message):
    path = tmp_path / "bad.jsonl"
    write_lines(path, lines)
    with pytest.raises(DriveLogError, match=message.replace("(", r"\(")):
        read_drive_log(path)


def test_a_corrupt_line_inside_the_log_is_an_error_not_a_dropped_record(tmp_path):
    path = tmp_path / "bad.jsonl"
    text = json.dumps(header()) + "\n" + json.dumps(record())[:-9] + "\n"
    path.write_text(text + json.dumps(record(t=0.1)) + "\n")
    with pytest.raises(DriveLogError, match="line 2: not a JSON object"):
        read_drive_log(path)


def test_require_names_what_a_fit_is_missing(tmp_path):
    path = tmp_path / "short.jsonl"
    write_lines(path, [header(), record(), record(t=0.1)])
    log = read_drive_log(path)
    log.require(records=2, ranges=True)
    with pytest.raises(DriveLogError, match="has 2 records; this needs at least 50"):
        log.require(records=50)
    with pytest.raises(DriveLogError, match="'counts': has no encoder counts"):
        log.require(counts=True)


def test_the_writer_refuses_to_overwrite_and_non_finite_values(tmp_path, trax):
    path = tmp_path / "drive.jsonl"
    logged_drive(path, trax, steps=2, truth=False)
    with pytest.raises(FileExistsError):
        DriveLogWriter(path, DriveLogHeader("sim:x", "trax", 0.1))
    assert read_drive_log(path).truth is None
    frame = read_drive_log(path)

    bad = SensorFrame(0.0, np.array([np.nan, 0, 0]), np.zeros(2), None, np.ones(3), 0.0)
    writer = DriveLogWriter(tmp_path / "nan.jsonl", DriveLogHeader("sim:x", "trax", 0.1))
    with writer, pytest.raises(ValueError, match="non-finite sensor value"):
        writer.write(bad, (0.0, 0.0))
    assert frame.header.source == "sim:room"
