"""PlayerServer follows the real Player server's rules (PLAYER_PROTOCOL.md), seen from a raw
socket: banner, ACK/NACK, PUSH by default, PULL with each generation's SYNCH, replace rules,
queue limits and overflow, unsubscribe, command decoding, the realtime clock."""

from __future__ import annotations

import math
import socket
import struct
import time

import pytest

from trax_gym.hardware.player.cli import add_player_server_parser
from trax_gym.hardware.player.codec import (
    ACCESS_CLOSE,
    ACCESS_ERROR,
    ACCESS_OPEN,
    DATAMODE_PULL,
    INTERF_LASER,
    INTERF_PLAYER,
    INTERF_POSITION2D,
    MSG_CMD,
    MSG_DATA,
    MSG_REQ,
    MSG_RESP_ACK,
    MSG_RESP_NACK,
    MSG_SYNCH,
    PLAYER_REQ_ADD_REPLACE_RULE,
    PLAYER_REQ_DATA,
    PLAYER_REQ_DATAMODE,
    PLAYER_REQ_DEV,
    POSITION2D_CMD_CAR,
    SYNCH_OK,
    SYNCH_OVERFLOW,
    SYNCH_V2,
    DataMode,
    DeviceAddress,
    DeviceRequest,
    Generation,
    Header,
    LaserScan,
    MessageReader,
    Position2dCmdCar,
    Position2dState,
    ReplaceRule,
    Synch,
    detect_generation,
    pack_message,
)
from trax_gym.hardware.player.server import PlayerServer

GENS = [Generation.V2, Generation.V3]
TIMEOUT = 2.0


class RawClient:
    """A minimal Player client on a raw socket, every read with a timeout."""

    def __init__(self, port: int, gen: Generation):
        self.gen = gen
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT)
        self.reader = MessageReader()
        self.pending: list[tuple[Header, bytes]] = []
        banner = b""
        while len(banner) < 32:
            chunk = self.sock.recv(32 - len(banner))
            assert chunk, "server closed before the banner"
            banner += chunk
        self.banner = banner

    def send(self, interf, type, subtype, payload=b""):
        self.sock.sendall(pack_message(interf, 0, type, subtype, payload))

    def recv(self, timeout: float = TIMEOUT) -> tuple[Header, bytes]:
        deadline = time.monotonic() + timeout
        while not self.pending:
            self.sock.settimeout(max(1e-3, deadline - time.monotonic()))
            data = self.sock.recv(65536)
            assert data, "server closed the connection"
            self.pending += self.reader.feed(data)
        return self.pending.pop(0)

    def nothing_within(self, seconds: float) -> bool:
        try:
            self.recv(seconds)
        except TimeoutError:
            return True
        return False

    def request(self, subtype, payload=b"") -> tuple[Header, bytes]:
        """A player:0 request; data arriving meanwhile is kept in self.data."""
        self.send(INTERF_PLAYER, MSG_REQ, subtype, payload)
        while True:
            head, body = self.recv()
            if head.type in (MSG_RESP_ACK, MSG_RESP_NACK) and head.subtype == subtype:
                return head, body

    def subscribe(self, interf, index=0, access=ACCESS_OPEN) -> tuple[Header, DeviceRequest]:
        req = DeviceRequest(DeviceAddress(0, 0, interf, index), access)
        head, body = self.request(PLAYER_REQ_DEV, req.pack(self.gen))
        return head, DeviceRequest.unpack(body, self.gen)

    def pull(self) -> tuple[list[Header], Synch]:
        """REQ_DATA → ACK, DATA…, SYNCH: the DATA headers and the SYNCH."""
        self.send(INTERF_PLAYER, MSG_REQ, PLAYER_REQ_DATA)
        head, _ = self.recv()
        assert (head.type, head.subtype) == (MSG_RESP_ACK, PLAYER_REQ_DATA)
        data = []
        while True:
            head, body = self.recv()
            if head.type == MSG_SYNCH:
                return data, Synch.unpack(head.subtype, body, self.gen)
            assert head.type == MSG_DATA
            data.append(head)

    def command(self, u1, u2):
        self.send(INTERF_POSITION2D, MSG_CMD, POSITION2D_CMD_CAR, Position2dCmdCar(u1, u2).pack())

    def close(self):
        self.sock.close()


@pytest.fixture
def serve(request):
    """serve(generation, **kwargs) → a started lockstep server on an ephemeral port, stopped at
    the end of the test; connect(server) → a RawClient closed at the end."""
    servers, clients = [], []

    def start(gen=Generation.V3, **kwargs):
        kwargs.setdefault("clock", "lockstep")
        server = PlayerServer("StraightCorridor", port=0, generation=gen, seed=3, **kwargs)
        servers.append(server)
        return server.start()

    def connect(server):
        client = RawClient(server.port, server.generation)
        clients.append(client)
        return client

    def finish():
        for c in clients:
            c.close()
        for s in servers:
            s.stop()
            assert s.error is None, s.error

    request.addfinalizer(finish)
    start.connect = connect  # type: ignore[attr-defined]
    return start


@pytest.mark.parametrize("gen", GENS, ids=["v2", "v3"])
def test_banner_on_connect_names_the_generation(serve, gen):
    server = serve(gen)
    client = serve.connect(server)
    assert len(client.banner) == 32 and client.banner.startswith(b"Player v.")
    assert detect_generation(client.banner) is gen


@pytest.mark.parametrize("gen", GENS, ids=["v2", "v3"])
def test_subscribe_acks_known_devices_and_nacks_unknown_ones(serve, gen):
    server = serve(gen)
    client = serve.connect(server)
    head, reply = client.subscribe(INTERF_POSITION2D)
    assert head.type == MSG_RESP_ACK and reply.access == ACCESS_OPEN
    assert reply.driver_name == "trax-sim"
    head, body = client.request(
        PLAYER_REQ_DEV, DeviceRequest(DeviceAddress(0, 0, INTERF_LASER, 0), ACCESS_OPEN).pack(gen)
    )
    count = struct.unpack_from(">I", body, 20)[0]  # 3.x counts the trailing NUL, 2.0.5 does not
    assert count == (len("trax-sim") + 1 if gen is Generation.V3 else len("trax-sim"))
    for interf, index in ((INTERF_POSITION2D, 1), (5, 0)):  # no position2d:1, no sonar at all
        head, reply = client.subscribe(interf, index)
        assert head.type == MSG_RESP_NACK and reply.access == ACCESS_ERROR
    server.faults.refuse.add("laser:0")
    head, reply = client.subscribe(INTERF_LASER)
    assert head.type == MSG_RESP_NACK and reply.access == ACCESS_ERROR


@pytest.mark.parametrize("gen", GENS, ids=["v2", "v3"])
def test_push_is_the_default_and_lockstep_steps_once_per_command(serve, gen):
    server = serve(gen)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.subscribe(INTERF_LASER)
    client.command(0.2, 0.0)
    heads = [client.recv()[0] for _ in range(2)]  # pushed without any REQ_DATA
    assert sorted(h.interf for h in heads) == [INTERF_POSITION2D, INTERF_LASER]
    assert all(h.type == MSG_DATA and h.timestamp == pytest.approx(0.1) for h in heads)
    assert server.truth().time == pytest.approx(0.1)
    assert server.controls == (0.2, 0.0)
    assert client.nothing_within(0.2)  # lockstep: no command, no time


@pytest.mark.parametrize("gen", GENS, ids=["v2", "v3"])
def test_pull_gives_ack_then_queued_data_then_the_generations_synch(serve, gen):
    server = serve(gen)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.subscribe(INTERF_LASER)
    head, _ = client.request(PLAYER_REQ_DATAMODE, DataMode(DATAMODE_PULL).pack())
    assert head.type == MSG_RESP_ACK
    for _ in range(3):
        client.command(0.2, 0.0)
    assert client.nothing_within(0.2)  # PULL: held until asked
    data, synch = client.pull()
    assert [h.interf for h in data] == [INTERF_POSITION2D, INTERF_LASER] * 3
    assert [h.timestamp for h in data][::2] == pytest.approx([0.1, 0.2, 0.3])
    assert synch == Synch(SYNCH_V2 if gen is Generation.V2 else SYNCH_OK)


def test_v2_synchs_at_once_without_data_v3_only_after_data(serve):
    for gen in GENS:
        server = serve(gen)
        client = serve.connect(server)
        client.subscribe(INTERF_POSITION2D)
        client.request(PLAYER_REQ_DATAMODE, DataMode(DATAMODE_PULL).pack())
        server.faults.publish_position2d = False
        client.send(INTERF_PLAYER, MSG_REQ, PLAYER_REQ_DATA)
        head, _ = client.recv()
        assert (head.type, head.subtype) == (MSG_RESP_ACK, PLAYER_REQ_DATA)
        if gen is Generation.V2:
            head, _ = client.recv()
            assert (head.type, head.subtype) == (MSG_SYNCH, SYNCH_V2)  # with no data
            continue
        assert client.nothing_within(0.3)  # 3.x: a SYNCH without data would be an error
        server.faults.publish_position2d = True
        client.command(0.0, 0.0)
        head, body = client.recv()
        assert head.type == MSG_DATA and head.interf == INTERF_POSITION2D
        assert Position2dState.unpack(body, gen).pose == (0.0, 0.0, 0.0)  # driver frame
        head, _ = client.recv()
        assert (head.type, head.subtype) == (MSG_SYNCH, SYNCH_OK)


@pytest.mark.parametrize("gen", GENS, ids=["v2", "v3"])
def test_replace_rule_keeps_only_the_newest_message_of_each_kind(serve, gen):
    server = serve(gen)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.subscribe(INTERF_LASER)
    client.request(PLAYER_REQ_DATAMODE, DataMode(DATAMODE_PULL).pack())
    head, _ = client.request(
        PLAYER_REQ_ADD_REPLACE_RULE, ReplaceRule(-1, -1, MSG_DATA, -1, 1).pack()
    )
    assert head.type == MSG_RESP_ACK
    for _ in range(5):
        client.command(0.2, 0.0)
    data, _ = client.pull()
    assert sorted(h.interf for h in data) == [INTERF_POSITION2D, INTERF_LASER]
    assert all(h.timestamp == pytest.approx(0.5) for h in data)


@pytest.mark.parametrize(("gen", "commands"), [(Generation.V2, 20), (Generation.V3, 520)])
def test_full_queue_drops_new_messages_and_v3_reports_the_overflow(serve, gen, commands):
    server = serve(gen)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.subscribe(INTERF_LASER)
    client.request(PLAYER_REQ_DATAMODE, DataMode(DATAMODE_PULL).pack())
    for _ in range(commands):
        client.command(0.0, 0.0)
    limit = gen.queue_limit
    data, synch = client.pull()
    assert len(data) == limit
    assert data[0].timestamp == pytest.approx(0.1)  # the oldest kept, the newest dropped
    if gen is Generation.V3:
        assert synch == Synch(SYNCH_OVERFLOW, 2 * commands - limit)
        _, synch = client.pull()  # the count is reported once
        assert synch == Synch(SYNCH_OK)
    else:
        assert synch == Synch(SYNCH_V2)


def test_unsubscribe_acks_stops_the_chair_and_ignores_further_commands(serve):
    server = serve(Generation.V3)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.command(0.2, 0.05)
    client.recv()
    assert server.controls == (0.2, 0.05)
    head, reply = client.subscribe(INTERF_POSITION2D, access=ACCESS_CLOSE)
    assert head.type == MSG_RESP_ACK and reply.access == ACCESS_CLOSE
    assert server.controls == (0.0, 0.0)  # trusted drivers stop on unsubscribe
    before = server.commands_received
    client.command(0.2, 0.0)
    client.subscribe(INTERF_LASER)  # its reply comes after the command was handled
    assert server.commands_received == before and server.truth().time == pytest.approx(0.1)


def test_a_nan_command_holds_neutral_and_a_disconnect_stops_the_chair(serve):
    server = serve(Generation.V3)
    client = serve.connect(server)
    client.subscribe(INTERF_POSITION2D)
    client.command(0.2, 0.0)
    client.recv()
    client.send(INTERF_POSITION2D, MSG_CMD, POSITION2D_CMD_CAR, struct.pack(">dd", math.nan, 0.0))
    client.recv()
    assert server.controls == (0.0, 0.0)
    client.command(0.2, 0.0)
    client.recv()
    client.close()
    deadline = time.monotonic() + TIMEOUT
    while server.controls != (0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert server.controls == (0.0, 0.0)


def test_a_malformed_client_is_dropped_and_others_are_still_served(serve):
    server = serve(Generation.V3)
    bad, good = serve.connect(server), serve.connect(server)
    bad.sock.sendall(Header(0, 0, 1, 0, 77, 0, 0.0, 0, 0).pack())  # unknown message type
    bad.sock.settimeout(TIMEOUT)
    assert bad.sock.recv(100) == b""  # closed by the server
    head, _ = good.subscribe(INTERF_LASER)
    assert head.type == MSG_RESP_ACK


def test_laser_scan_carries_the_profiles_beams_and_field_of_view(serve):
    server = serve(Generation.V2)
    client = serve.connect(server)
    client.subscribe(INTERF_LASER)
    client.request(PLAYER_REQ_DATAMODE, DataMode(DATAMODE_PULL).pack())
    client.send(INTERF_PLAYER, MSG_REQ, PLAYER_REQ_DATA)
    client.recv()
    _, body = client.recv()
    scan = LaserScan.unpack(body)
    spec = server.scenario.profile.laser
    assert len(scan.ranges) == spec.beams and scan.max_range == spec.max_range
    assert scan.min_angle == pytest.approx(-math.pi / 2) and scan.max_angle == pytest.approx(
        math.pi / 2
    )
    assert scan.ranges == pytest.approx(server.frame().laser_ranges.tolist(), abs=1e-6)


def test_realtime_clock_advances_with_wall_time(serve):
    server = serve(Generation.V3, clock="realtime", speed=20.0)
    t0 = time.monotonic()
    time.sleep(0.3)
    sim_time = server.truth().time
    wall = time.monotonic() - t0
    assert 0.3 * 20 * 0.3 < sim_time <= wall * 20 + 0.1  # generous: a shared machine


def test_player_server_cli_wiring():
    import argparse

    parser = argparse.ArgumentParser()
    add_player_server_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "player-server",
            "--scenario",
            "DoorToCorridor",
            "--generation",
            "2",
            "--clock",
            "lockstep",
        ]
    )
    assert (args.scenario, args.generation, args.clock, args.port) == (
        "DoorToCorridor",
        "2",
        "lockstep",
        6665,
    )
    from trax_gym.cli import main

    assert (
        main(
            [
                "player-server",
                "--scenario",
                "StraightCorridor",
                "--port",
                "0",
                "--clock",
                "lockstep",
                "--seconds",
                "0.1",
            ]
        )
        == 0
    )
