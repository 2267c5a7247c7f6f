"""Test doubles for the hardware adapter: a fake clock, recording actuators, a thread check."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from trax_gym.chair import SimChair
from trax_gym.chair.base import Chair, SensorFrame, validate_controls


class FakeClock:
    """A monotonic clock that moves only when told (thread-safe)."""

    def __init__(self, start: float = 100.0):
        self._t = start
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self._t

    def advance(self, dt: float) -> None:
        with self._lock:
            self._t += dt

    def sleep(self, dt: float) -> None:
        """A ``time.sleep`` that advances this clock instead."""
        self.advance(dt)


class FakeActuator(Chair):
    """A chair that records everything that would go on the wire.

    ``wire``: (what, clock time, (u1, u2)) for every command sent: 'advance' (the held command,
    sent by advance), 'command' (send_command) and 'neutral' (send_neutral). ``last_update``
    stamps both devices at each reset/advance, with the server's time advancing one period per
    advance; devices in ``frozen`` get no more updates, those in ``absent`` none; ``fail`` is
    raised by the next advance; ``before_send`` runs inside advance before the held command
    goes out (races).
    """

    BEAMS = 181

    def __init__(self, clock: FakeClock, period: float = 0.1):
        self.clock, self._period = clock, period
        self.wire: list[tuple[str, float, tuple[float, float] | None]] = []
        self.applied: list[tuple[float, float]] = []
        self.last_update: dict[str, tuple[float, float]] = {}
        self.frozen: set[str] = set()
        self.absent: set[str] = set()
        self.before_send = None
        self.fail: BaseException | None = None
        self.closed = 0
        self._held = (0.0, 0.0)
        self._server_t = 0.0
        self._lock = threading.Lock()

    @property
    def control_period(self) -> float:
        return self._period

    def _frame(self) -> SensorFrame:
        return SensorFrame(
            time=self._server_t,
            odom_pose=np.zeros(3),
            odom_velocity=np.zeros(2),
            encoder_counts=None,
            laser_ranges=np.full(self.BEAMS, 4.0),
            laser_time=self.last_update.get("laser", (self._server_t, 0))[0],
        )

    def _stamp(self) -> None:
        now = self.clock()
        for device in {"position2d", "laser"} - self.absent:
            if device not in self.frozen or device not in self.last_update:
                self.last_update[device] = (self._server_t, now)

    def reset(self, *, seed=None, pose=None) -> SensorFrame:
        self._server_t = 0.0
        self._held = (0.0, 0.0)
        self._stamp()
        return self._frame()

    def apply_controls(self, u1, u2) -> None:
        self._held = validate_controls(u1, u2)
        self.applied.append(self._held)

    def advance(self) -> SensorFrame:
        if self.before_send is not None:
            self.before_send()
        with self._lock:
            self.wire.append(("advance", self.clock(), self._held))
        if self.fail is not None:
            exc, self.fail = self.fail, None
            raise exc
        self._server_t += self._period
        self._stamp()
        return self._frame()

    def send_command(self, u1, u2) -> None:
        with self._lock:
            self.wire.append(("command", self.clock(), validate_controls(u1, u2)))

    def send_neutral(self) -> None:
        with self._lock:
            self.wire.append(("neutral", self.clock(), None))

    def close(self) -> None:
        self.closed += 1

    # -- queries for the tests --

    def sent(self) -> list[tuple[float, float] | None]:
        """Every command that went out, in order (None for the actuator's own neutral)."""
        with self._lock:
            return [c for _, _, c in self.wire]

    def neutral_times(self, neutral=(0.0, 0.0)) -> list[float]:
        with self._lock:
            return [
                t
                for what, t, c in self.wire
                if what == "neutral" or (what == "command" and c == neutral)
            ]


class SimActuator(Chair):
    """A SimChair behind an actuator interface, in simulated time.

    The chair executes the last command that reached it (``wire_command``): the held one when
    :meth:`advance` sends it, or whatever ``send_command``/``send_neutral`` sent since. Each
    :meth:`run_period` runs one control period of physics on the command on the wire at its
    start, moving the fake clock on in ``beats`` steps and calling ``on_beat`` after each (the
    watchdog's heartbeat, in simulated time).
    """

    def __init__(self, sim: SimChair, clock: FakeClock, *, beats: int = 2, on_beat=None):
        self.sim, self.clock, self.beats, self.on_beat = sim, clock, beats, on_beat
        self.wire_command = (0.0, 0.0)
        self._held = (0.0, 0.0)
        self.log: list[tuple[float, tuple[float, float]]] = []

    @property
    def control_period(self) -> float:
        return self.sim.control_period

    def reset(self, *, seed=None, pose=None) -> SensorFrame:
        self.wire_command = self._held = (0.0, 0.0)
        return self.sim.reset(seed=seed, pose=pose)

    def apply_controls(self, u1, u2) -> None:
        self._held = validate_controls(u1, u2)

    def _send(self, cmd) -> None:
        self.wire_command = cmd
        self.log.append((self.clock(), cmd))

    def advance(self) -> SensorFrame:
        self._send(self._held)
        return self.run_period()

    def run_period(self) -> SensorFrame:
        self.sim.apply_controls(*self.wire_command)
        frame = self.sim.advance()
        for _ in range(self.beats):
            self.clock.advance(self.control_period / self.beats)
            if self.on_beat is not None:
                self.on_beat()
        return frame

    def send_command(self, u1, u2) -> None:
        self._send(validate_controls(u1, u2))

    def send_neutral(self) -> None:
        self._send((0.0, 0.0))


@pytest.fixture
def no_leaked_threads():
    """Fail a test that leaves a thread behind."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra:
            return
        time.sleep(0.01)
    pytest.fail(f"threads left running: {extra}")


class SimStandIn(Chair):
    """The simulator behind an actuator interface, standing in for a PlayerChair in env tests.

    Stamps ``last_update`` (server time = simulated time, receipt time on ``clock``) at each
    reset/advance except for devices in ``frozen``; ``faults[n]`` is raised by the n-th advance;
    ``wire`` records every command that went out, as FakeActuator's.
    """

    def __init__(self, scenario, clock):
        self.sim = SimChair(scenario.grid, scenario.profile, start_pose=scenario.start)
        self.profile, self.clock = scenario.profile, clock
        self.wire: list[tuple[str, tuple[float, float] | None]] = []
        self.last_update: dict[str, tuple[float, float]] = {}
        self.frozen: set[str] = set()
        self.faults: dict[int, BaseException] = {}
        self.advances = 0
        self.closed = 0
        self._held = (0.0, 0.0)

    @property
    def control_period(self) -> float:
        return self.sim.control_period

    def _stamp(self, frame: SensorFrame) -> SensorFrame:
        for device in ("position2d", "laser"):
            if device not in self.frozen or device not in self.last_update:
                self.last_update[device] = (frame.time, self.clock())
        return frame

    def reset(self, *, seed=None, pose=None) -> SensorFrame:
        self._held = (0.0, 0.0)
        return self._stamp(self.sim.reset(seed=seed, pose=pose))

    def apply_controls(self, u1, u2) -> None:
        self._held = validate_controls(u1, u2)

    def advance(self) -> SensorFrame:
        self.advances += 1
        self.wire.append(("advance", self._held))
        if self.advances in self.faults:
            raise self.faults[self.advances]
        self.sim.apply_controls(*self._held)
        return self._stamp(self.sim.advance())

    def send_command(self, u1, u2) -> None:
        self.wire.append(("command", validate_controls(u1, u2)))

    def send_neutral(self) -> None:
        self.wire.append(("neutral", None))

    def close(self) -> None:
        self.closed += 1

    def sent(self):
        return [c for _, c in self.wire]
