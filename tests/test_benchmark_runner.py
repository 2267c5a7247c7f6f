"""The benchmark runner against bad input, bad files and bad output paths: every refusal one line
naming the option or the file, the line and the field, raised before anything is written."""

import importlib.util
import json
import re
import shutil

import pytest
import yaml

from trax_gym.benchmark.identity import scenario_id
from trax_gym.benchmark.runner import (
    DEFAULT_WRAPPED,
    KIND,
    SCHEMA,
    RunError,
    agent_list,
    first_error,
    markdown,
    read_run,
    run,
    scenario_list,
    summarise,
)
from trax_gym.cli import main as cli
from trax_gym.envs import resolve_scenario
from trax_gym.resources import data_dir

SC_ID = scenario_id(resolve_scenario("StraightCorridor"))
RUN = {"scenarios": [SC_ID], "agents": ["stanley"], "seeds": 2, "reference_speed": None}


def header(**run):
    return {"schema": SCHEMA, "kind": KIND, "run": {**RUN, **run}}


def record(index, outcome="success", **extra):
    return {"scenario": "StraightCorridor", "scenario_id": SC_ID, "agent": "stanley",
            "index": index, "outcome": outcome, **extra}  # fmt: skip


def write_lines(path, items, tail=""):
    path.write_text("".join(json.dumps(i) + "\n" for i in items) + tail, encoding="utf-8")


def one_line_error(capsys, argv):
    assert cli(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("trax-gym: error: ") and "\n" not in err and "Traceback" not in err
    return err


# -- the records file -----------------------------------------------------------------------------


def test_a_torn_last_line_is_found_and_the_whole_records_kept(tmp_path):
    path = tmp_path / "episodes.jsonl"
    write_lines(path, [header(), record(0)], tail='{"scenario": "Straigh')
    head, records, torn = read_run(path)
    assert head["run"] == RUN and [r["index"] for r in records] == [0]
    assert torn == len(path.read_bytes()) - len('{"scenario": "Straigh')
    # a whole record that only lost its newline is kept, not cut
    write_lines(path, [header()], tail=json.dumps(record(1)))
    assert read_run(path)[1] == [record(1)] and read_run(path)[2] is None


def test_an_empty_file_has_no_header_and_a_headerless_one_is_refused(tmp_path):
    path = tmp_path / "episodes.jsonl"
    path.write_text("")
    assert read_run(path) == (None, [], None)
    write_lines(path, [record(0), record(1)])
    with pytest.raises(RunError, match=r"episodes.jsonl: line 1: not a benchmark header"):
        read_run(path)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("[1, 2]", "line 2: not a record (a JSON object), got list"),
        ('{"scenario": "S", "scenario_id": "S-1", "agent": "stanley", "outcome": "success"}',
         "line 2: field 'index' is missing"),
        ('{"scenario": "S", "scenario_id": "S-1", "agent": "a", "index": "0", "outcome": "x"}',
         "line 2: field 'index' must be a int (got '0')"),
        ('{"scenario": "S", "agent": "a", "index": 0, "outcome": "x"}',
         "line 2: field 'scenario_id' is missing"),
        ("{not json", "line 2: not a JSON line"),
    ],
)  # fmt: skip
def test_a_wrong_shaped_line_in_the_middle_is_named(tmp_path, line, message):
    path = tmp_path / "episodes.jsonl"
    path.write_text(json.dumps(header()) + "\n" + line + "\n" + json.dumps(record(1)) + "\n")
    with pytest.raises(RunError, match=re.escape(f"episodes.jsonl: {message}")):
        read_run(path)


def test_a_retried_episode_replaces_its_error_record(tmp_path):
    path = tmp_path / "episodes.jsonl"
    write_lines(path, [header(), record(0, "error", error="boom"), record(1), record(0, seed=7)])
    records = read_run(path)[1]
    assert sorted((r["index"], r["outcome"]) for r in records) == [(0, "success"), (1, "success")]


@pytest.mark.parametrize(
    ("change", "word"),
    [({"agents": ["dwa"]}, "agents"), ({"scenarios": ["LTurn-0123456789ab"]}, "scenarios"),
     ({"seeds": 3}, "seeds"), ({"reference_speed": 0.3}, "reference_speed")],
)  # fmt: skip
def test_a_resume_of_a_different_run_is_refused_and_changes_nothing(tmp_path, change, word):
    path = tmp_path / "episodes.jsonl"
    write_lines(path, [header(**change), record(0)])
    before = path.read_bytes()
    with pytest.raises(RunError, match=rf"--resume of a different run: {word}"):
        run(["StraightCorridor"], ["stanley"], 2, tmp_path, workers=1, resume=True)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [
        "episodes.jsonl"
    ]


def test_a_file_of_another_schema_is_refused_on_resume(tmp_path):
    write_lines(tmp_path / "episodes.jsonl", [{**header(), "schema": SCHEMA - 1}])
    with pytest.raises(RunError, match=rf"written by schema {SCHEMA - 1}"):
        run(["StraightCorridor"], ["stanley"], 2, tmp_path, workers=1, resume=True)


# -- arguments ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seeds", "0"], r"--seeds must be a whole number >= 1 \(got 0\)"),
        (["--seeds", "-1"], r"--seeds must be a whole number >= 1 \(got -1\)"),
        (["--workers", "0"], r"--workers must be a whole number >= 1 \(got 0\)"),
        (["--agents", ""], "--agents '': names no agent"),
        (["--agents", "stanley,,dwa"], "an empty name between commas"),
        (["--agents", "stanly"], "unknown agent 'stanly'"),
        (["--agents", "policy:/no/such/folder"], "/no/such/folder: not a policy folder"),
        (["--scenario", "LTrun"], "--scenario LTrun: unknown scenario 'LTrun'.*mean 'LTurn'"),
        (["--suite", "nope"], "invalid choice"),
        (["--address", "h:6379"], "--address h:6379: needs --executor ray"),
        (["--executor", "ray", "--address", "h"], "--address h: expected HOST:PORT"
         if importlib.util.find_spec("ray") else r"pip install 'trax-gym\[cluster\]'"),
        (["--executor", "ray", "--address", "127.0.0.1:1"], "no Ray head answers there"
         if importlib.util.find_spec("ray") else r"pip install 'trax-gym\[cluster\]'"),
    ],
)  # fmt: skip
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    argv = ["benchmark", "--agents", "stanley", "--scenario", "LTurn", *argv, "--out", str(out)]
    if "--suite" in argv:
        with pytest.raises(SystemExit) as exc:  # argparse's own refusal
            cli(argv)
        assert exc.value.code == 2
        assert "invalid choice: 'nope'" in capsys.readouterr().err
    else:
        err = one_line_error(capsys, argv)
        assert re.search(message, err), err
    assert not out.exists()


def test_repeated_agents_and_scenarios_count_once():
    assert agent_list("stanley,dwa,stanley, dwa") == ["stanley", "dwa"]
    file = data_dir("envs") / "l_turn.yaml"  # LTurn's own file: the same scenario identity
    same = str(file.parent / ".." / file.parent.name / file.name)
    items = scenario_list(["Ladder03", "LTurn", "Ladder03", str(file), same, "DoorToCorridor"])
    assert items == ["Ladder03", "LTurn", "DoorToCorridor"]


def test_the_default_agents_are_the_registered_ones_and_the_localised_planner():
    from trax_gym.benchmark.episodes import AGENTS

    agents = agent_list(None)  # registered first, so checked; the wrapped ones checked here
    assert agents == [*sorted(AGENTS), "base-trajectory+loc"]
    assert agent_list(",".join(DEFAULT_WRAPPED)) == list(DEFAULT_WRAPPED)


def test_a_policy_folder_is_an_agent_checked_like_make_agent_does(tmp_path):
    shipped = data_dir("baselines") / "policies" / "ppo"
    if not (shipped / "model.zip").is_file():
        pytest.skip("no shipped ppo policy")
    assert agent_list(f"policy:{shipped},stanley") == [f"policy:{shipped}", "stanley"]
    (tmp_path / "policy.yaml").write_text("algo: ppo\n")  # a card without its model
    with pytest.raises(RunError, match="not a policy folder"):
        agent_list(f"policy:{tmp_path}")


def test_a_folder_of_scenario_files_is_its_scenario_files(tmp_path):
    for f in sorted(data_dir("envs").glob("*.yaml"))[:2]:
        text = yaml.safe_load(f.read_text())
        text["map"] = str((f.parent / text["map"]).resolve())
        for key in ("checkpoints", "profile"):
            if isinstance(text.get(key), str) and text[key].endswith((".yaml", ".yml")):
                text[key] = str((f.parent / text[key]).resolve())
        (tmp_path / f.name).write_text(yaml.safe_dump(text))
    # a map YAML beside them is not a scenario
    shutil.copy(data_dir("maps") / "straight_corridor.yaml", tmp_path / "floor.yaml")
    items = scenario_list([str(tmp_path)])
    assert [p.rsplit("/", 1)[1] for p in items] == [
        f.name for f in sorted(data_dir("envs").glob("*.yaml"))[:2]
    ]
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunError, match="the folder holds no scenario files"):
        scenario_list([str(tmp_path / "empty")])


def test_benchmark_help_names_the_agents_and_the_defaults(capsys):
    with pytest.raises(SystemExit) as exc:
        cli(["benchmark", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for name in ("base-trajectory", "stanley", "dwa", "pure-pursuit", "policy:DIR"):
        assert name in text
    for default in ("(default: 3)", "(default: 2)", "(default: default)", "results/<date-time>"):
        assert default in text


# -- output paths ---------------------------------------------------------------------------------


def test_output_path_errors_are_one_line(tmp_path, capsys):
    base = ["benchmark", "--agents", "stanley", "--scenario", "LTurn", "--seeds", "1"]
    file = tmp_path / "a_file"
    file.write_text("x")
    err = one_line_error(capsys, [*base, "--out", str(file)])
    assert f"--out {file}: exists and is not a folder" in err
    err = one_line_error(capsys, [*base, "--out", str(file / "below")])
    assert f"--out {file / 'below'}: cannot create the folder (Not a directory)" in err
    err = one_line_error(capsys, [*base, "--out", "/proc/trax-gym-benchmark"])
    assert "--out /proc/trax-gym-benchmark: cannot create the folder" in err
    assert file.read_text() == "x"


# -- the summary ----------------------------------------------------------------------------------


def test_the_table_has_an_error_column_and_the_first_error_is_named():
    records = [
        record(
            0, "error", error="Traceback (most recent call last):\n  ...\nValueError: bad map\n"
        ),
        record(1, "error", error="Traceback ...\nKeyError: 'x'\n"),
    ]
    table = markdown(summarise(records))
    head, _, row = table.splitlines()
    cells = [c.strip() for c in head.split("|")]
    assert "error" in cells and row.split("|")[cells.index("error")].strip() == "100%"
    line = first_error(records)
    assert line.startswith("2 of 2 episodes errored; the first, StraightCorridor / stanley / ")
    assert "episode 0: ValueError: bad map" in line and "\n" not in line
    assert first_error([record(0)]) is None
