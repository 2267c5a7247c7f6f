"""End to end on loopback: the hardware env and ``trax-gym drive`` against the simulator's Player
server (started and stopped here on an ephemeral port), with faults."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from conftest import default_sigint, stop_with_ctrl_c
from hardware_doubles import no_leaked_threads

from trax_gym.chair.drive_log import read_drive_log
from trax_gym.cli import main
from trax_gym.hardware.cli import drive
from trax_gym.hardware.env import make_hardware_env
from trax_gym.hardware.safety import SafetyStop

player_client = pytest.importorskip("trax_gym.hardware.player.client")
player_server = pytest.importorskip("trax_gym.hardware.player.server")
PlayerError = player_client.PlayerError
PlayerServer = player_server.PlayerServer

pytestmark = [pytest.mark.usefixtures(no_leaked_threads.__name__), pytest.mark.realtime]
SCENARIO = "DoorToCorridor"
FAST = {"sleep": lambda dt: None, "timeout": 10.0}
"""Lockstep as fast as the agent goes: the real clock (PlayerChair stamps its data with
time.monotonic), no sleeping between deadlines; a generous link timeout for a loaded machine."""


@pytest.fixture
def server(request):
    generation = getattr(request, "param", 3)
    srv = PlayerServer(
        SCENARIO, port=0, generation=generation, clock="lockstep", seed=0, driver="player"
    )
    srv.start()
    yield srv
    srv.stop()


def quiet(_text):
    return None


@pytest.mark.slow
@pytest.mark.parametrize("server", [2, 3], indirect=True)
def test_drive_door_to_corridor_over_player_to_success(server, tmp_path):
    """Real Player's driver model, both generations: the goal, then a neutral proven by the
    data, with the simulated chair's true speed at rest."""
    log = tmp_path / "door.jsonl"
    lines: list[str] = []
    result = drive(
        f"player://127.0.0.1:{server.port}", SCENARIO, log, yes=True, say=lines.append, **FAST
    )
    assert result.outcome == "success" and result.exit_code == 0, result
    path = server.scenario.path
    assert path.reached_goal(server.truth().pose[:2], path.n_segments - 1)  # truly there
    drive_log = read_drive_log(log)
    assert len(drive_log) == result.steps + 1 and not drive_log.truncated
    assert result.stop.confirmed and "neutral confirmed at t=" in lines[-1], lines
    assert any("neutral confirmed at t=" in t for _, t in drive_log.events)
    assert server.controls == (0.0, 0.0) and server.queued_commands() == []
    assert server.truth().speed <= 0.02  # true speed: at rest (the model coasts down, τ 0.78 s)


@pytest.mark.parametrize("server", [2, 3], indirect=True)
def test_server_disappears_mid_drive(server, tmp_path):
    log = tmp_path / "gone.jsonl"

    def pull_the_plug():
        deadline = time.monotonic() + 60
        while server.commands_received < 20 and time.monotonic() < deadline:
            time.sleep(0.001)
        server.stop()

    plug = threading.Thread(target=pull_the_plug)
    plug.start()
    lines: list[str] = []
    try:
        result = drive(
            f"player://127.0.0.1:{server.port}", SCENARIO, log, yes=True, say=lines.append, **FAST
        )
    finally:
        plug.join()
    assert result.outcome == "link error" and result.exit_code == 4
    assert "Player" in result.error or "server" in result.error
    assert result.stop is not None and not result.stop.confirmed
    drive_log = read_drive_log(log)  # intact: every record written before the link died
    assert 15 <= len(drive_log) <= result.steps + 1
    texts = [t for _, t in drive_log.events]
    assert any("stopped on PlayerError" in t for t in texts), texts
    assert texts[-1].startswith("closed")
    # the truth at the end: a neutral was attempted, but nothing proved it
    assert any("NOT confirmed (link lost at t=" in t for t in texts), texts
    assert "neutral sent" in lines[-1] and "NOT confirmed (link lost at t=" in lines[-1], lines


def test_neutral_is_attempted_when_the_link_dies(server, tmp_path):
    env = make_hardware_env(
        SCENARIO, f"player://127.0.0.1:{server.port}", log=tmp_path / "l", **FAST
    )
    env.reset(seed=0)
    env.arm()
    for _ in range(5):
        env.step(np.array([0.15, 0.0], dtype=np.float32))
    server.stop()
    attempts = env.safety.neutral_attempts
    with pytest.raises(PlayerError):
        for _ in range(5):
            env.step(np.array([0.15, 0.0], dtype=np.float32))
    assert env.safety.neutral_attempts > attempts and not env.safety.armed
    env.close()
    assert read_drive_log(tmp_path / "l").events[-1][1].startswith("closed")


@pytest.mark.parametrize("action", [[np.inf, 0.0], [0.1, -np.inf], [np.nan, 0.0]])
def test_a_non_finite_action_stops_the_chair_and_raises(server, action, tmp_path):
    """Issue 13: through the hardware env, [inf, 0] must not be clipped to full throttle."""
    env = make_hardware_env(
        SCENARIO, f"player://127.0.0.1:{server.port}", log=tmp_path / "inf.jsonl", **FAST
    )
    env.reset(seed=0)
    env.arm()
    for _ in range(15):
        env.step(np.array([0.15, 0.0], dtype=np.float32))
    moving = server.truth().speed
    sent = env.safety.neutral_sent
    with pytest.raises(SafetyStop, match="non-finite") as err:
        env.step(np.array(action, dtype=np.float32))
    assert err.value.kind == "command" and env.safety.state == "fault" and not env.safety.armed
    assert env.safety.neutral_sent > sent and env.safety.command == (0.0, 0.0)
    with pytest.raises(SafetyStop):  # latched: no motion until arm()
        env.step(np.array([0.15, 0.0], dtype=np.float32))
    env.close()
    assert env.stop_report.confirmed and server.truth().speed <= 0.02 < moving
    assert server.controls == (0.0, 0.0)
    events = [t for _, t in read_drive_log(tmp_path / "inf.jsonl").events]
    assert any("non-finite" in t for t in events), events


def test_stale_laser_from_the_server_stops(server, tmp_path):
    env = make_hardware_env(SCENARIO, f"player://127.0.0.1:{server.port}", **FAST)
    env.reset(seed=0)
    env.arm()
    for _ in range(5):
        env.step(np.array([0.15, 0.0], dtype=np.float32))
    server.faults.publish_laser = False
    with pytest.raises(SafetyStop, match="stale laser") as err:
        for _ in range(10):
            env.step(np.array([0.15, 0.0], dtype=np.float32))
    assert err.value.device == "laser" and err.value.age > 0.3
    deadline = time.monotonic() + 5
    while server.controls != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.005)  # the server reads commands in its own thread
    assert server.controls == (0.0, 0.0) and env.safety.neutral_sent  # stopped before close
    env.close()


def test_cli_drive_without_a_server_is_a_clear_error(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["drive", "--backend", f"player://127.0.0.1:{port}", "--scenario", SCENARIO]
    code = main([*args, "--log", str(tmp_path / "x.jsonl"), "--yes", "--timeout", "0.5"])
    err = capsys.readouterr().err
    assert code == 4 and "cannot connect to the Player server" in err


@pytest.mark.slow
def test_the_drive_command_against_the_player_server_command(tmp_path):
    """The two commands as a user runs them, each its own process: real-time pacing (~30 s)."""
    import subprocess
    import sys

    cli = [sys.executable, "-m", "trax_gym.cli"]
    server = subprocess.Popen(
        [*cli, "player-server", "--scenario", SCENARIO, "--port", "0", "--clock", "lockstep"],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    try:
        assert server.stdout is not None
        banner = server.stdout.readline()  # "... DoorToCorridor on 127.0.0.1:PORT, ..."
        port = int(banner.split("127.0.0.1:")[1].split(",")[0])
        log = tmp_path / "drive.jsonl"
        backend = f"player://127.0.0.1:{port}"
        args = ["--backend", backend, "--scenario", SCENARIO, "--log", str(log), "--yes"]
        done = subprocess.run(
            [*cli, "drive", *args, "--timeout", "10"],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert done.returncode == 0, done.stdout + done.stderr
        assert "neutral confirmed at t=" in done.stdout.splitlines()[-1], done.stdout
        drive_log = read_drive_log(log)
        assert not drive_log.truncated and len(drive_log) > 100
        assert any(t.startswith("closed") for _, t in drive_log.events)
    finally:
        stop_with_ctrl_c(server)
    assert server.returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("generation", ["2", "3"])
def test_drive_command_with_the_server_killed_mid_drive_says_not_confirmed(tmp_path, generation):
    """Two processes as a user runs them; the server SIGKILLed mid-drive: the drive ends with a
    non-zero exit, 'NOT confirmed', and its log readable up to the loss."""
    import signal
    import subprocess
    import sys

    cli = [sys.executable, "-m", "trax_gym.cli"]
    serve = ["player-server", "--scenario", SCENARIO, "--port", "0", "--clock", "lockstep"]
    server = subprocess.Popen(
        [*cli, *serve, "--generation", generation],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    try:
        assert server.stdout is not None
        port = int(server.stdout.readline().split("127.0.0.1:")[1].split(",")[0])
        log = tmp_path / "killed.jsonl"
        args = ["--backend", f"player://127.0.0.1:{port}", "--scenario", SCENARIO]
        drive_cmd = subprocess.Popen(
            [*cli, "drive", *args, "--log", str(log), "--yes", "--timeout", "2"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and drive_cmd.poll() is None:
            if log.exists() and log.read_text().count("\n") > 30:
                break
            time.sleep(0.05)
        server.send_signal(signal.SIGKILL)
        out, err = drive_cmd.communicate(timeout=60)
    finally:
        if server.poll() is None:
            server.kill()
        server.wait()
        if server.stdout is not None:
            server.stdout.close()
    assert drive_cmd.returncode == 4, out + err
    last = out.strip().splitlines()[-1]
    assert "NOT confirmed (link lost at t=" in last, out
    drive_log = read_drive_log(log)
    assert len(drive_log) >= 30 and not drive_log.truncated
    assert any("NOT confirmed" in t for _, t in drive_log.events)


@pytest.mark.slow
def test_sigterm_to_the_drive_command_ends_with_a_confirmed_neutral(tmp_path):
    """SIGTERM mid-drive (a kill from a supervisor): the drive stops like Ctrl-C, and its last
    line proves the stop with the server's own data."""
    import signal
    import subprocess
    import sys

    cli = [sys.executable, "-m", "trax_gym.cli"]
    serve = ["player-server", "--scenario", SCENARIO, "--port", "0", "--clock", "lockstep"]
    server = subprocess.Popen(
        [*cli, *serve],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=default_sigint,
    )
    try:
        assert server.stdout is not None
        port = int(server.stdout.readline().split("127.0.0.1:")[1].split(",")[0])
        log = tmp_path / "term.jsonl"
        args = ["--backend", f"player://127.0.0.1:{port}", "--scenario", SCENARIO]
        drive_cmd = subprocess.Popen(
            [*cli, "drive", *args, "--log", str(log), "--yes", "--timeout", "5"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and drive_cmd.poll() is None:
            if log.exists() and log.read_text().count("\n") > 40:
                break
            time.sleep(0.05)
        drive_cmd.send_signal(signal.SIGTERM)
        out, err = drive_cmd.communicate(timeout=60)
    finally:
        stop_with_ctrl_c(server)
    assert drive_cmd.returncode == 130, out + err
    assert "interrupted" in out and "neutral confirmed at t=" in out.strip().splitlines()[-1], out
    assert not read_drive_log(log).truncated
