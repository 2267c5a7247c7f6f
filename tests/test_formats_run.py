"""A benchmark run exported as MCAP (one file per episode), read back by the MCAP library: every
channel, schema and message count, and the messages carry the records."""

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from trax_gym.benchmark.runner import read_records, run
from trax_gym.cli import main
from trax_gym.envs.trax_env import resolve_scenario
from trax_gym.formats.mcap_run import episode_file_name, export_run_mcap, is_run

STEPS = 12
"""Control periods per episode: the scenario's time limit cuts the episodes short (a timeout)."""


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    """ChairsInCorridor with a time limit of 1.2 s: 2–4 unmapped chairs, 12 steps."""
    from trax_gym.resources import data_dir

    text = (data_dir("envs") / "chairs_in_corridor.yaml").read_text(encoding="utf-8")
    assert "time_limit: 120.0" in text and "map: ../maps/" in text
    text = text.replace("time_limit: 120.0", f"time_limit: {STEPS / 10}")
    text = text.replace("map: ../maps/", f"map: {data_dir('maps')}/")
    path = tmp_path_factory.mktemp("scenario") / "short_chairs.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def bench(scenario_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    run([str(scenario_file)], ["pure-pursuit"], 2, out, workers=1)
    return out


def _read(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        by_id = summary.channels
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in by_id.values()}
        stats = {by_id[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        fh.seek(0)
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        messages: dict[str, list] = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message, decoded))
    return schemas, stats, messages, meta


def test_every_episode_becomes_a_file_with_its_channels_and_counts(bench):
    assert is_run(bench) and is_run(bench / "episodes.jsonl")
    records = read_records(bench / "episodes.jsonl")
    assert len(records) == 2
    written = export_run_mcap(bench, progress=False)
    assert sorted(p.name for p in written) == sorted(episode_file_name(r) for r in records)
    for record in records:
        path = bench / "mcap" / episode_file_name(record)
        n = len(record["trace"])
        assert n == record["steps"] + 1 == STEPS + 1
        assert record["obstacles"]  # the chairs, drawn at reset
        expected = {
            "/map": 1,
            "/path": 1,
            "/checkpoints": 1,
            "/obstacles": 1,
            "/truth/trace": 1,
            "/truth/position": n,
            "/events": 1,
        }
        assert written[path] == expected
        schemas, stats, messages, meta = _read(path)
        assert stats == expected
        assert {t: len(m) for t, m in messages.items()} == expected
        assert schemas == {
            "/map": "foxglove.Grid",
            "/path": "foxglove.PosesInFrame",
            "/checkpoints": "foxglove.SceneUpdate",
            "/obstacles": "foxglove.SceneUpdate",
            "/truth/trace": "foxglove.SceneUpdate",
            "/truth/position": "foxglove.Point3InFrame",
            "/events": "foxglove.Log",
        }
        assert meta["trax-gym episode"]["outcome"] == record["outcome"] == "timeout"
        assert json.loads(meta["trax-gym episode"]["seed"]) == record["seed"]


def test_the_messages_carry_the_record(bench, scenario_file):
    record = read_records(bench / "episodes.jsonl")[0]
    path = bench / "mcap" / episode_file_name(record)
    export_run_mcap(bench, progress=False)
    _, _, messages, _ = _read(path)
    # true positions, one per control period from t = 0
    pts = [(d.point.x, d.point.y) for _, d in messages["/truth/position"]]
    np.testing.assert_allclose(pts, record["trace"])
    times = np.array([m.log_time for m, _ in messages["/truth/position"]])
    np.testing.assert_array_equal(times, np.arange(len(pts)) * 100_000_000)
    line = messages["/truth/trace"][0][1].entities[0].lines[0]
    np.testing.assert_allclose([(p.x, p.y) for p in line.points], record["trace"])
    # the chairs at reset: boxes with their centre, size and heading
    cubes = messages["/obstacles"][0][1].entities[0].cubes
    boxes = [o for o in record["obstacles"] if o["kind"] == "box"]
    assert len(cubes) == len(boxes) >= 2
    for cube, box in zip(cubes, boxes):
        assert (cube.pose.position.x, cube.pose.position.y) == pytest.approx((box["x"], box["y"]))
        assert (cube.size.x, cube.size.y) == pytest.approx((box["length"], box["width"]))
        q = cube.pose.orientation
        assert 2 * math.atan2(q.z, q.w) == pytest.approx(box["yaw"])
    # the map and route of the scenario
    sc = resolve_scenario(str(scenario_file))
    cells = np.frombuffer(messages["/map"][0][1].data, dtype=np.int8).reshape(sc.grid.shape)
    np.testing.assert_array_equal(cells, sc.grid.cells)
    poses = messages["/path"][0][1].poses
    assert [(p.position.x, p.position.y) for p in poses] == [
        (c.x, c.y) for c in sc.path.checkpoints
    ]
    event = messages["/events"][0]
    assert event[1].message.startswith("timeout after 1.2 s, 12 steps")
    assert event[0].log_time == times[-1]


def test_export_cli_on_a_run_and_a_changed_scenario_is_refused(bench, scenario_file, capsys):
    out = bench / "elsewhere"
    assert main(["export", str(bench), "--to", "mcap", "--out", str(out)]) == 0
    assert "wrote 2 episodes" in capsys.readouterr().out
    assert len(list(out.glob("*.mcap"))) == 2
    original = scenario_file.read_text(encoding="utf-8")
    try:
        scenario_file.write_text(original.replace("count: [2, 4]", "count: [1, 4]"), "utf-8")
        assert main(["export", str(bench), "--to", "mcap", "--out", str(out / "x")]) == 2
        err = capsys.readouterr().err
        assert "content changed since the run" in err and len(err.strip().splitlines()) == 1
    finally:
        scenario_file.write_text(original, encoding="utf-8")
