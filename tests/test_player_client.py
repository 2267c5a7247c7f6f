"""PlayerChair end to end on loopback against the simulator's PlayerServer (lockstep clock,
ephemeral ports, every server stopped by a finalizer): the same frames as the simulator, both
protocol generations, and the faults the hardware layer must turn into clear errors."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest

from trax_gym.chair import ControlError, SimChair
from trax_gym.envs import TraxEnv
from trax_gym.envs.trax_env import resolve_scenario
from trax_gym.hardware.player.client import (
    BackendURL,
    PlayerChair,
    PlayerError,
    parse_backend_url,
)
from trax_gym.hardware.player.codec import (
    INTERF_POSITION2D,
    MSG_DATA,
    POSITION2D_DATA_STATE,
    Generation,
    Header,
    pack_message,
)
from trax_gym.hardware.player.encoding import CommandEncoding
from trax_gym.hardware.player.server import PlayerServer

GENS = [Generation.V2, Generation.V3]
IDS = ["v2", "v3"]
SEED = 5


@pytest.fixture(scope="module")
def corridor():
    return resolve_scenario("StraightCorridor")


@pytest.fixture
def serve(request, corridor):
    """serve(gen, **kw) → a started lockstep PlayerServer; chair(server, **kw) → a connected
    PlayerChair. All are closed and stopped when the test ends."""
    servers, chairs = [], []

    def start(gen=Generation.V3, scenario=corridor, **kwargs):
        kwargs.setdefault("clock", "lockstep")
        server = PlayerServer(scenario, port=0, generation=gen, seed=SEED, **kwargs)
        servers.append(server)
        return server.start()

    def chair(server, scenario=corridor, connect=True, **kwargs):
        kwargs.setdefault("timeout", 1.0)
        kwargs.setdefault("sleep", lambda dt: None)  # lockstep: the close's neutral unpaced
        c = PlayerChair(
            "127.0.0.1", server.port, profile=scenario.profile, start_pose=scenario.start, **kwargs
        )
        chairs.append(c)
        return c.connect() if connect else c

    def finish():
        for c in chairs:
            c.close()
        for s in servers:
            s.stop()
        for s in servers:
            assert s.error is None, s.error

    request.addfinalizer(finish)
    start.chair = chair  # type: ignore[attr-defined]
    return start


def reference_chair(scenario) -> SimChair:
    """The simulation the server runs, stepped here in the same way."""
    sim = SimChair(scenario.grid, scenario.profile, start_pose=scenario.start)
    sim.reset(seed=SEED, obstacles=scenario.draw_obstacles(np.random.default_rng(SEED)))
    return sim


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_driving_straight_gives_the_simulators_own_frames(serve, corridor, gen):
    server = serve(gen)
    chair = serve.chair(server)
    assert chair.generation is gen
    assert repr(chair).startswith(f"PlayerChair(player://127.0.0.1:{server.port}")
    ref = reference_chair(corridor)
    frame = chair.reset(seed=123)
    np.testing.assert_allclose(frame.odom_pose, corridor.start, atol=1e-12)
    assert frame.time == 0.0 and frame.encoder_counts is None
    # 2.0.x carries the pose in floats (relative to the driver's start); 3.x in doubles
    tol = 2e-6 if gen is Generation.V2 else 1e-9
    for _ in range(40):
        frame = chair.step(0.2, 0.01)
        want = ref.step(0.2, 0.01)
        assert frame.time == pytest.approx(want.time, abs=1e-12)
        assert frame.laser_time == frame.time
        np.testing.assert_allclose(frame.odom_pose, want.odom_pose, atol=tol)
        np.testing.assert_allclose(frame.odom_velocity, want.odom_velocity, atol=tol)
        np.testing.assert_array_equal(  # ranges go as float32 in both generations
            frame.laser_ranges.astype(np.float32), want.laser_ranges.astype(np.float32)
        )
    assert frame.odom_pose[0] - corridor.start[0] > 1.0  # it went somewhere
    np.testing.assert_allclose(server.truth().pose, ref.truth().pose, atol=1e-12)
    assert set(chair.last_update) == {"position2d", "laser"} and chair.stall is False
    assert chair.last_update["position2d"][0] == pytest.approx(4.0)


def test_reset_maps_the_driver_odometry_onto_the_given_pose(serve, corridor):
    server = serve(Generation.V3, odometry_frame="map")  # the driver reports map coordinates
    chair = serve.chair(server)
    chair.reset()
    ref = reference_chair(corridor)
    for _ in range(10):
        frame, want = chair.step(0.2, 0.0), ref.step(0.2, 0.0)
    np.testing.assert_allclose(frame.odom_pose, want.odom_pose, atol=1e-12)
    # a new reset maps the present odometry onto a pose of our choosing
    x0, y0, th0 = frame.odom_pose
    frame = chair.reset(pose=(1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(frame.odom_pose, (1.0, 2.0, math.pi / 2), atol=1e-12)
    assert frame.time == 0.0
    frame, want = chair.step(0.2, 0.0), ref.step(0.2, 0.0)
    dx, dy = want.odom_pose[0] - x0, want.odom_pose[1] - y0
    ahead = math.cos(th0) * dx + math.sin(th0) * dy  # the same motion, turned by +90° - θ0
    left = -math.sin(th0) * dx + math.cos(th0) * dy
    np.testing.assert_allclose(frame.odom_pose[:2], (1.0 - left, 2.0 + ahead), atol=1e-9)
    assert frame.time == pytest.approx(0.1)


def test_generation_override_and_backend_urls(serve, corridor):
    server = serve(Generation.V2)
    chair = serve.chair(server, generation=2)
    assert chair.generation is Generation.V2 and chair.banner == "Player v.2.0.5"
    assert parse_backend_url("player://chair.local:6666?generation=3") == BackendURL(
        "chair.local", 6666, Generation.V3
    )
    assert parse_backend_url("player://10.0.0.2") == BackendURL("10.0.0.2", 6665, None)
    for bad, match in [
        ("tcp://host:6665", "expected player://HOST:PORT"),
        ("player://:6665", "no host"),
        ("player://host:99999", "port"),
        ("player://host?gen=3", "unknown option"),
        ("player://host?generation=4", "use 2 or 3"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_backend_url(bad)
    c = PlayerChair.from_url(f"player://127.0.0.1:{server.port}?generation=2", "StraightCorridor")
    assert (c.port, c.forced_generation, c.start_pose) == (
        server.port,
        Generation.V2,
        corridor.start,
    )
    assert not c.connected  # construction does no I/O


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_a_nack_on_subscribe_is_an_error_naming_the_device(serve, gen):
    server = serve(gen)
    server.faults.refuse.add("laser:0")
    chair = serve.chair(server, connect=False)
    with pytest.raises(PlayerError, match=r"server refused laser:0 \(NACK\)"):
        chair.connect()
    assert not chair.connected
    chair.close()  # still safe


def test_no_server_is_a_clear_error(serve):
    server = serve(Generation.V3)
    port = server.port
    server.stop()
    chair = serve.chair(server, connect=False)
    with pytest.raises(
        PlayerError, match=rf"cannot connect to the Player server at 127.0.0.1:{port}"
    ):
        chair.connect()


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_server_vanishing_mid_drive_is_a_player_error_and_close_stays_safe(serve, gen):
    server = serve(gen)
    chair = serve.chair(server)
    chair.reset()
    for _ in range(3):
        chair.step(0.2, 0.0)
    server.stop()
    with pytest.raises(PlayerError, match="Player server"):
        for _ in range(3):  # the first send may still land in the kernel's buffer
            chair.step(0.2, 0.0)
    with pytest.raises(PlayerError, match="link is down"):
        chair.advance()
    assert isinstance(PlayerError("x"), ConnectionError)
    chair.close()
    chair.close()


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (  # a DATA_STATE 8 bytes short
            pack_message(INTERF_POSITION2D, 0, MSG_DATA, POSITION2D_DATA_STATE, bytes(20)),
            r"malformed position2d:0 DATA subtype 1 \(20 B\).*truncated",
        ),
        (  # a header announcing 52 B, then only 20 B: no hang, the timeout names what came
            Header(0, 0, INTERF_POSITION2D, 0, MSG_DATA, 1, 0.0, 0, 52).pack() + bytes(20),
            r"no SYNCH after REQ_DATA .* within 0.5 s \(received 20 of 52 B of position2d:0 DATA",
        ),
        (  # garbage: an unknown message type
            Header(0, 0, 1, 0, 42, 0, 0.0, 0, 0).pack(),
            "malformed message from the Player server: message header with unknown type",
        ),
        (  # a 3.x SYNCH subtype in a 2.0.x stream is caught by the generation's rules
            pack_message(1, 0, 5, 7),
            "malformed player:0 SYNCH subtype 7",
        ),
    ],
    ids=["short-payload", "truncated", "unknown-type", "bad-synch"],
)
def test_malformed_or_truncated_messages_are_clear_player_errors(serve, raw, match):
    server = serve(Generation.V2)
    chair = serve.chair(server, timeout=0.5)
    chair.reset()
    server.faults.publish_position2d = server.faults.publish_laser = False
    server.inject(raw)
    server.faults.mute = True  # and then silence: the client must not wait forever
    with pytest.raises(PlayerError, match=match):
        chair.step(0.1, 0.0)
    chair.close()


def test_non_finite_controls_raise_and_nothing_goes_on_the_wire(serve):
    server = serve(Generation.V3)
    chair = serve.chair(server)
    chair.reset()
    chair.step(0.2, 0.0)
    sent = server.commands_received
    for bad in (math.nan, math.inf, "fast"):
        with pytest.raises(ControlError):
            chair.apply_controls(bad, 0.0)
        with pytest.raises(ControlError):
            chair.send_command(0.1, bad)
    scaled = PlayerChair(profile=chair.profile, encoding=CommandEncoding(u1_scale=1e308))
    with pytest.raises(ControlError, match="non-finite"):
        scaled.apply_controls(1e10, 0.0)
    chair.advance()  # the held command is still the last good one
    assert server.commands_received == sent + 1 and server.controls == (0.2, 0.0)


def test_stale_laser_keeps_the_old_scan_and_its_time(serve):
    server = serve(Generation.V3)
    chair = serve.chair(server)
    chair.reset()
    first = chair.step(0.2, 0.0)
    server.faults.publish_laser = False
    for _ in range(3):
        frame = chair.step(0.2, 0.0)
    assert frame.time == pytest.approx(0.4) and frame.laser_time == pytest.approx(first.time)
    np.testing.assert_array_equal(frame.laser_ranges, first.laser_ranges)
    assert chair.last_update["laser"][0] == pytest.approx(0.1)
    assert chair.last_update["position2d"][0] == pytest.approx(0.4)


def test_send_command_is_safe_from_another_thread_while_driving(serve):
    server = serve(Generation.V3)
    chair = serve.chair(server)
    chair.reset()
    stop, errors, sent = threading.Event(), [], []

    def watchdog():
        while not stop.is_set():
            try:
                chair.send_neutral()
            except Exception as exc:  # reported below
                errors.append(exc)
                return
            sent.append(1)
            stop.wait(0.002)

    t = threading.Thread(target=watchdog, daemon=True)
    t.start()
    try:
        for _ in range(30):
            chair.step(0.2, 0.0)
    finally:
        stop.set()
        t.join(2.0)
    assert errors == [] and chair.connected and sent
    chair.step(0.2, 0.0)  # after everything the watchdog sent
    assert server.commands_received == 31 + len(sent)  # every command arrived whole


def test_close_sends_neutral_and_unsubscribes(serve):
    server = serve(Generation.V3)
    chair = serve.chair(server)
    chair.reset()
    chair.step(0.2, 0.05)
    assert server.controls == (0.2, 0.05)
    chair.close()
    deadline = time.monotonic() + 2.0
    while server.controls != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert server.controls == (0.0, 0.0)
    with pytest.raises(PlayerError, match="connect"):
        chair.send_neutral()


def test_vel_encoding_drives_the_server_the_same(serve):
    enc = CommandEncoding("vel", u1_scale=2.0, u2_scale=0.5, u1_offset=0.1)
    server = serve(Generation.V2, encoding=enc)
    chair = serve.chair(server, encoding=enc)
    chair.reset()
    chair.step(0.2, 0.04)
    u1, u2 = server.controls
    assert u1 == pytest.approx(0.2, abs=1e-6) and u2 == pytest.approx(0.04, abs=1e-6)


def test_a_mismatched_encoding_holds_neutral_on_the_server(serve):
    server = serve(Generation.V3)  # expects CMD_CAR
    chair = serve.chair(server, encoding=CommandEncoding("vel"))
    chair.reset()
    frame = chair.step(0.25, 0.0)
    assert server.controls == (0.0, 0.0) and frame.time == pytest.approx(0.1)


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_base_trajectory_planner_drives_door_to_corridor_through_player(serve, gen):
    """The issue's headline: the planner through PlayerChair against the Player server reaches
    the goal, judged by the server-side simulator's ground truth."""
    from trax_gym.agents import Prior, Status
    from trax_gym.agents.registry import make_agent

    scenario = resolve_scenario("DoorToCorridor")
    server = serve(gen, scenario=scenario)
    chair = serve.chair(server, scenario=scenario)
    env = TraxEnv(scenario, chair=chair)
    obs, _ = env.reset(seed=0)
    agent = make_agent("base-trajectory", Prior.from_scenario(scenario))
    agent.reset()
    path = scenario.path
    segment, success, contacts = 0, False, 0
    for _ in range(scenario.max_episode_steps):
        action, _ = agent.predict(obs)
        if agent.status is Status.STOPPED:
            break
        obs, _, _, truncated, _ = env.step(action)
        truth = server.truth()
        contacts += len(truth.contacts)
        segment = path.switch_segment(segment, truth.pose[:2])
        if path.reached_goal(truth.pose[:2], segment):
            success = True
            break
        if truncated or agent.status is Status.FINISHED:
            break
    env.close()
    assert success and contacts == 0, (truth.pose, segment, agent.status)


def test_scan_with_another_beam_count_is_refused(serve, corridor):
    server = serve(Generation.V3)
    import dataclasses

    wide = dataclasses.replace(
        corridor.profile, laser=dataclasses.replace(corridor.profile.laser, beams=361)
    )
    chair = PlayerChair("127.0.0.1", server.port, profile=wide, timeout=1.0)
    try:
        with pytest.raises(PlayerError, match=r"configured for 181 beams.*expects 361 beams"):
            chair.connect()  # the laser's GET_CONFIG already tells
        assert not chair.connected
    finally:
        chair.close()


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_realtime_server_frames_follow_the_servers_clock(serve, gen):
    server = serve(gen, clock="realtime", speed=10.0)
    chair = serve.chair(server)
    frame = chair.reset()
    times = [frame.time]
    for _ in range(10):
        times.append(chair.step(0.2, 0.0).time)  # 2.0.x may SYNCH without new data
        threading.Event().wait(0.01)
    assert times == sorted(times) and times[-1] > 0.0
    assert server.controls == (0.2, 0.0)


def test_package_docstring_example_runs():
    import doctest

    import trax_gym.hardware.player as package

    result = doctest.testmod(package, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


# -- the close: a neutral that provably lands (real Player's driver model) ----------------------


def _drive(chair, steps=20, u=(0.2, 0.0)):
    chair.reset()
    for _ in range(steps):
        frame = chair.step(*u)
    return frame


def legacy_close(chair: PlayerChair) -> None:
    """The close before issue 12: neutral and both unsubscribes in one send, then the socket
    shut at once without reading any reply."""
    import socket as _socket

    from trax_gym.hardware.player.codec import (
        ACCESS_CLOSE,
        INTERF_LASER,
        INTERF_PLAYER,
        MSG_CMD,
        MSG_REQ,
        PLAYER_REQ_DEV,
        DeviceAddress,
        DeviceRequest,
    )

    gen = chair.generation
    sub, payload = chair.encoding.neutral(gen)
    out = pack_message(INTERF_POSITION2D, 0, MSG_CMD, sub, payload)
    for interf in (INTERF_POSITION2D, INTERF_LASER):
        req = DeviceRequest(DeviceAddress(0, 0, interf, 0), ACCESS_CLOSE)
        out += pack_message(INTERF_PLAYER, 0, MSG_REQ, PLAYER_REQ_DEV, req.pack(gen))
    sock = chair._sock
    sock.sendall(out)
    sock.shutdown(_socket.SHUT_RDWR)
    sock.close()
    chair._sock = None


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_the_old_close_leaves_the_chair_moving_under_real_players_driver_model(serve, gen):
    server = serve(gen, driver="player")
    chair = serve.chair(server)
    _drive(chair)
    legacy_close(chair)
    deadline = time.monotonic() + 2.0
    while server.call(lambda: len(server._clients)) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    # dropped with the close, or queued behind a driver shut down before it read its queue
    assert server.controls == (0.2, 0.0) and not server.driver_running
    assert server.truth().speed > 0.3  # the true speed: still driving


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_close_holds_neutral_until_a_later_state_shows_the_chair_standing(serve, gen):
    server = serve(gen, driver="player")
    chair = serve.chair(server)
    last = _drive(chair)
    assert server.truth().speed > 0.3
    chair.close()
    report = chair.stop_report
    assert report is not None and report.confirmed, report
    assert report.time > last.time and abs(report.speed) <= chair.stop_settings.speed
    truth = server.truth()
    assert truth.speed <= chair.stop_settings.speed  # the TRUE speed, not the odometry's
    assert server.controls == (0.0, 0.0) and server.queued_commands() == []
    assert not server.driver_running and server.call(lambda: len(server._clients)) == 0
    assert report.describe().startswith(f"neutral confirmed at t={report.time:.3f} s")
    # the same stop a second time: idempotent, nothing more sent
    before = server.commands_received
    chair.close()
    assert server.commands_received == before


def test_confirm_neutral_times_out_honestly_when_the_chair_keeps_moving(serve, corridor):
    from trax_gym.hardware.stop import StopSettings

    server = serve(Generation.V3, driver="player")
    chair = serve.chair(server, stop=StopSettings(timeout=0.3))
    _drive(chair)
    # the driver executes nothing: every neutral is dropped on the floor
    server.call(lambda: setattr(server, "_driver_up", False))
    report = chair.confirm_neutral()
    assert not report.confirmed and report.neutral_sent >= 2
    assert report.describe().startswith(f"neutral sent {report.neutral_sent} times and NOT")
    assert "timeout 0.3 s" in report.reason
    assert server.truth().speed > 0.3


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"laser": {"max_range": 30.0}}, "max range of 8 m; profile 'trax' expects 30 m"),
        ({"geometry": {"laser_x": 0.2}}, r"mounted at x=0\.[0-9]+ m.*expects x=0\.200 m"),
        ({"laser": {"fov": 3.0}}, r"181 beams over -1\.5708…1\.5708 rad.*-1\.5000…1\.5000"),
    ],
)
def test_a_laser_that_does_not_match_the_profile_is_refused_on_connect(
    serve, corridor, change, match
):
    import dataclasses

    profile = corridor.profile
    for part, fields in change.items():
        profile = dataclasses.replace(
            profile, **{part: dataclasses.replace(getattr(profile, part), **fields)}
        )
    server = serve(Generation.V3)
    chair = PlayerChair("127.0.0.1", server.port, profile=profile, timeout=1.0)
    with pytest.raises(PlayerError, match=match):
        chair.connect()
    assert not chair.connected


@pytest.mark.parametrize("gen", GENS, ids=IDS)
def test_heading_is_continuous_across_the_seam_and_equals_the_simulators(serve, corridor, gen):
    server = serve(gen, odometry_frame="map")
    x, y, _ = corridor.start
    start = (x + 2.5, y, math.pi - 0.05)  # facing back down the corridor, just short of +π
    server.reset_sim(pose=start)
    chair = serve.chair(server)
    frame = chair.reset(pose=start)
    headings = [float(frame.odom_pose[2])]
    for _ in range(25):  # turning left across +π: Stage (and the server) wrap it there
        frame = chair.step(0.15, 0.09)
        headings.append(float(frame.odom_pose[2]))
    tol = 1e-5 if gen is Generation.V2 else 1e-9
    assert headings[-1] > math.pi + 0.05  # crossed, and not wrapped back
    assert max(abs(b - a) for a, b in itertools.pairwise(headings)) < 0.1
    assert headings[-1] == pytest.approx(float(server.frame().odom_pose[2]), abs=tol)
