"""The safety layer: limits, arming, non-finite commands, staleness, watchdog, e-stop, stops."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from hardware_doubles import FakeActuator, FakeClock, SimActuator, no_leaked_threads

from trax_gym.chair import SimChair
from trax_gym.chair.base import SensorFrame
from trax_gym.hardware.safety import Heartbeat, SafeChair, SafetyLimits, SafetyStop
from trax_gym.hardware.stop import StopSettings, hold_neutral

pytestmark = [pytest.mark.usefixtures(no_leaked_threads.__name__), pytest.mark.realtime]
NO_SLEW = {"u1_slew_rate": math.inf, "u2_slew_rate": math.inf}


def make(limits=None, **kw):
    clock = FakeClock()
    act = FakeActuator(clock)
    kw.setdefault("sleep", clock.sleep)
    safe = SafeChair(act, limits or SafetyLimits(), clock=clock, heartbeat=False, **kw)
    return clock, act, safe


def finite(cmds):
    return all(c is None or (math.isfinite(c[0]) and math.isfinite(c[1])) for c in cmds)


# -- settings --------------------------------------------------------------------------------------


def test_limits_defaults_match_the_action_space_and_reject_nonsense():
    lim = SafetyLimits()
    assert (lim.u1_min, lim.u1_max, lim.u2_min, lim.u2_max) == (0.0, 0.30, -0.15, 0.15)
    assert lim.watchdog_timeout == 0.5 and lim.neutral == (0.0, 0.0)
    for bad in (
        {"u1_max": math.nan},
        {"u1_min": 0.2, "u1_max": 0.1},
        {"u1_min": -0.1},
        {"neutral_u2": 0.5},
        {"watchdog_timeout": 0.0},
        {"max_laser_age": math.inf},
        {"heartbeat_interval": 1.0},
        {"u2_slew_rate": -1.0},
    ):
        with pytest.raises(ValueError, match="SafetyLimits"):
            SafetyLimits(**bad)


def test_needs_an_actuator(corridor, trax):
    with pytest.raises(TypeError, match="send_command"):
        SafeChair(SimChair(corridor, trax))


# -- arming, clamps and slew ----------------------------------------------------------------------


def test_no_motion_command_is_forwarded_before_arm():
    _, act, safe = make()
    safe.reset(seed=0)
    for _ in range(5):
        safe.step(0.25, 0.1)
    assert set(act.applied) == {(0.0, 0.0)} and set(act.sent()) == {(0.0, 0.0)}
    assert safe.state == "disarmed"
    safe.arm()
    safe.step(0.25, 0.1)
    assert act.applied[-1] != (0.0, 0.0) and safe.state == "armed"
    safe.close()


def test_arm_needs_a_reset_chair():
    _, _, safe = make()
    with pytest.raises(SafetyStop, match="reset"):
        safe.arm()
    safe.close()


def test_clamps_to_the_limits():
    _, act, safe = make(SafetyLimits(**NO_SLEW))
    safe.reset()
    safe.arm()
    for cmd, expect in (
        ((0.9, 0.9), (0.30, 0.15)),
        ((-1.0, -0.9), (0.0, -0.15)),
        ((0.2, 0.05), (0.2, 0.05)),
    ):
        safe.step(*cmd)
        assert act.applied[-1] == pytest.approx(expect)
        assert safe.command == pytest.approx(expect)
    safe.close()


def test_slew_limits_u1_upwards_only_and_u2_both_ways():
    _, act, safe = make()
    safe.reset()
    safe.arm()
    for _ in range(4):
        safe.step(0.15, 0.0)
    # 0.5 /s at 10 Hz: 0.05 per period up to the command
    assert [a[0] for a in act.applied] == pytest.approx([0.05, 0.10, 0.15, 0.15])
    safe.step(0.0, 0.0)  # slowing down is never delayed
    assert act.applied[-1][0] == 0.0
    for _ in range(3):
        safe.step(0.0, -0.15)
    assert [a[1] for a in act.applied[-3:]] == pytest.approx([-0.1, -0.15, -0.15])
    safe.step(0.0, 0.15)
    assert act.applied[-1][1] == pytest.approx(-0.05)
    safe.close()


# -- non-finite commands --------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "fast", None])
def test_nan_action_stops_and_nothing_nonfinite_reaches_the_actuator(bad):
    _, act, safe = make()
    safe.reset()
    safe.arm()
    for _ in range(3):
        safe.step(0.15, 0.02)
    n_neutral = len(act.neutral_times())
    with pytest.raises(SafetyStop, match="non-finite or invalid") as err:
        safe.step(bad, 0.0)
    assert err.value.kind == "command"
    with pytest.raises(SafetyStop):
        safe.step(0.15, bad)
    assert len(act.neutral_times()) > n_neutral
    assert act.sent()[-1] == (0.0, 0.0)
    assert finite(act.applied) and finite(act.sent())
    with pytest.raises(SafetyStop, match="arm"):  # latched until arm()
        safe.step(0.15, 0.0)
    safe.arm()
    safe.step(0.15, 0.0)
    safe.close()


def test_nan_through_the_env_action_path_never_reaches_the_actuator():
    # TraxEnv clips its actions with np.clip, which keeps NaN: SafeChair is what stops it.
    _, act, safe = make()
    safe.reset()
    safe.arm()
    u1 = float(np.clip(np.float32("nan"), 0.0, 0.3))
    with pytest.raises(SafetyStop):
        safe.step(u1, 0.0)
    assert finite(act.applied) and finite(act.sent())
    safe.close()


# -- stale data -----------------------------------------------------------------------------------


def test_stale_laser_by_server_timestamp_stops_lockstep():
    """Lockstep: no wall time passes, but the laser's server time falls behind the odometry's."""
    _, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)
    act.frozen.add("laser")
    steps = 0
    with pytest.raises(SafetyStop) as err:
        for steps in range(1, 10):  # noqa: B007 - counted
            safe.step(0.15, 0.0)
    stop = err.value
    assert stop.kind == "stale" and stop.device == "laser"
    assert stop.age == pytest.approx(0.4) and steps == 4  # the first age over 0.3 s
    assert "stale laser data" in str(stop) and "0.400 s" in str(stop)
    assert act.sent()[-1] == (0.0, 0.0) and safe.state == "fault"
    with pytest.raises(SafetyStop, match="stale laser"):
        safe.step(0.15, 0.0)
    safe.close()


def test_stale_position2d_by_local_age_stops_realtime():
    clock, act, safe = make()
    safe.reset()
    safe.arm()
    act.frozen.add("position2d")
    act.before_send = lambda: clock.advance(0.1)
    with pytest.raises(SafetyStop) as err:
        for _ in range(10):
            safe.step(0.15, 0.0)
    assert err.value.device == "position2d" and err.value.age > 0.3
    assert "last received" in str(err.value)
    assert act.sent()[-1] == (0.0, 0.0)
    safe.close()


def test_a_device_without_data_stops_at_reset():
    _, act, safe = make()
    act.absent.add("laser")
    with pytest.raises(SafetyStop, match="stale laser data: no data received"):
        safe.reset()
    safe.close()


# -- the watchdog ---------------------------------------------------------------------------------


def test_agent_stalls_neutral_within_timeout_plus_one_period():
    clock, act, safe = make()
    lim = safe.limits
    safe.reset()
    safe.arm()
    for _ in range(5):
        safe.step(0.15, 0.02)
        clock.advance(0.1)
    t_cmd = safe._last_command_time
    while not act.neutral_times():
        clock.advance(lim.heartbeat_interval)
        safe.watchdog_check()
        assert clock() - t_cmd < 2.0
    delay = act.neutral_times()[0] - t_cmd
    assert lim.watchdog_timeout < delay <= lim.watchdog_timeout + safe.control_period
    assert act.sent()[-1] == (0.0, 0.0)
    with pytest.raises(SafetyStop, match="watchdog: no command for") as err:
        safe.step(0.15, 0.0)
    assert err.value.kind == "watchdog"
    safe.arm()
    safe.step(0.15, 0.0)
    safe.close()


def test_watchdog_leaves_a_neutral_chair_alone():
    clock, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.0, 0.0)
    for _ in range(40):
        clock.advance(0.05)
        safe.watchdog_check()
    assert act.neutral_times() == [] and safe.state == "armed"
    safe.step(0.15, 0.0)
    safe.close()


def test_watchdog_resends_neutral_after_a_command_raced_its_trip():
    clock, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)

    def late_trip():  # the trip lands after advance's check, before its send
        act.before_send = None
        clock.advance(0.6)
        safe.watchdog_check()

    safe.apply_controls(0.15, 0.0)
    clock.advance(0.6)  # apply, then a stall before advance
    act.before_send = late_trip
    safe.advance()
    assert act.sent()[-1] == pytest.approx((0.10, 0.0))  # the raced motion command
    safe.watchdog_check()
    assert act.sent()[-1] == (0.0, 0.0)
    safe.close()


def test_heartbeat_thread_stops_a_hung_agent_exactly_on_a_fake_clock():
    clock = FakeClock()
    act = FakeActuator(clock)

    hung = threading.Event()

    def wait(dt):  # the heartbeat's time: fake, advanced by the heartbeat itself once the
        if hung.is_set():  # agent hangs (before, a slow main thread on a loaded machine would
            clock.advance(dt)  # find its own reset's data stale)
        time.sleep(0.0005)

    safe = SafeChair(act, clock=clock, wait=wait)
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)  # then the agent hangs
    hung.set()
    t_cmd = safe._last_command_time
    deadline = time.monotonic() + 10
    while not act.neutral_times() and time.monotonic() < deadline:
        time.sleep(0.001)
    delay = act.neutral_times()[0] - t_cmd
    lim = safe.limits
    assert lim.watchdog_timeout - 1e-9 < delay <= lim.watchdog_timeout + safe.control_period
    safe.close()
    assert safe._heartbeat is not None and not safe._heartbeat.alive


def test_heartbeat_thread_on_the_real_clock():
    clock = time.monotonic
    act = FakeActuator(clock)  # type: ignore[arg-type]
    lim = SafetyLimits(watchdog_timeout=0.1, heartbeat_interval=0.01)
    with SafeChair(act, lim) as safe:
        safe.reset()
        safe.arm()
        safe.step(0.15, 0.0)
        t_cmd = safe._last_command_time
        deadline = time.monotonic() + 5
        while not act.neutral_times() and time.monotonic() < deadline:
            time.sleep(0.002)
        delay = act.neutral_times()[0] - t_cmd
    assert 0.1 <= delay < 0.1 + 0.5  # a loaded machine may add scheduling delay
    assert act.closed == 1


def test_heartbeat_survives_an_error_in_a_beat():
    beats = []

    def beat():
        beats.append(1)
        if len(beats) == 1:
            raise OSError("socket hiccup")

    hb = Heartbeat(beat, 0.001)
    hb.start()
    deadline = time.monotonic() + 5
    while len(beats) < 3 and time.monotonic() < deadline:
        time.sleep(0.001)
    hb.stop()
    assert len(beats) >= 3 and isinstance(hb.errors[0], OSError) and not hb.alive


def test_one_forward_command_then_silence_travels_less_than_the_bound(trax, corridor):
    """The worst case: no slew limit, so the very first command is full speed (u1 = 0.30)."""
    lim = SafetyLimits(**NO_SLEW)
    clock = FakeClock()
    sim = SimChair(corridor, trax, start_pose=(1.0, 0.75, 0.0))
    act = SimActuator(sim, clock, beats=round(sim.control_period / lim.heartbeat_interval))
    safe = SafeChair(act, lim, clock=clock, heartbeat=False)
    act.on_beat = safe.watchdog_check
    safe.reset(seed=3)
    safe.arm()
    p0 = sim.truth().pose[:2].copy()
    safe.step(0.30, 0.0)  # then nothing
    trace = [p0, sim.truth().pose[:2].copy()]
    for _ in range(60):
        act.run_period()
        trace.append(sim.truth().pose[:2].copy())
    safe.close()
    distance = float(np.sum(np.hypot(*np.diff(np.array(trace), axis=0).T)))
    # The bound, from the speed model: the command is held at most its own period plus the
    # timeout plus one heartbeat (then neutral takes effect at the next period); the target
    # speed is at most the drive's largest speed factor times V(u1); first-order acceleration
    # and braking with the same τ drive exactly ∫V_target dt, and a margin of τ_max · V covers
    # any braking lag.
    v_max = trax.speed_spread.steady_speed_factor[1] * float(trax.speed.steady_speed(0.30))
    t_hold = lim.watchdog_timeout + lim.heartbeat_interval + sim.control_period
    tight = v_max * t_hold
    bound = v_max * (t_hold + trax.acceleration.time_constant[1])
    assert distance < tight < bound
    assert distance > 0.5  # it did get going: the test drives something
    assert abs(sim.truth().speed) < 1e-3
    assert act.log[-1][1] == (0.0, 0.0)
    neutral_at = next(t for t, c in act.log if c == (0.0, 0.0))
    assert neutral_at - act.log[0][0] <= lim.watchdog_timeout + sim.control_period + 1e-9


def test_cruise_then_silence_with_the_default_limits(trax, corridor):
    lim = SafetyLimits()
    clock = FakeClock()
    sim = SimChair(corridor, trax, start_pose=(1.0, 0.75, 0.0))
    act = SimActuator(sim, clock, beats=round(sim.control_period / lim.heartbeat_interval))
    safe = SafeChair(act, lim, clock=clock, heartbeat=False)
    act.on_beat = safe.watchdog_check
    safe.reset(seed=5)
    safe.arm()
    for _ in range(20):
        safe.step(0.15, 0.0)
    start = sim.truth().pose[:2].copy()
    before = float(np.hypot(*(start - (1.0, 0.75))))
    trace = [start]
    for _ in range(60):
        act.run_period()
        trace.append(sim.truth().pose[:2].copy())
    safe.close()
    after = float(np.sum(np.hypot(*np.diff(np.array(trace), axis=0).T)))
    v_max = trax.speed_spread.steady_speed_factor[1] * float(trax.speed.steady_speed(0.15))
    t_hold = lim.watchdog_timeout + lim.heartbeat_interval  # the last period already ran
    bound = v_max * (t_hold + trax.acceleration.time_constant[1])
    assert before > 0.2 and 0 < after < bound
    assert abs(sim.truth().speed) < 1e-3


# -- e-stop, exceptions, close --------------------------------------------------------------------


def test_estop_latches_until_reset_and_arm():
    _, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)
    safe.estop("operator pressed space")
    assert act.sent()[-1] == (0.0, 0.0) and safe.state == "estopped"
    for _ in range(3):
        with pytest.raises(SafetyStop, match="e-stop latched") as err:
            safe.step(0.15, 0.0)
        assert err.value.kind == "estop"
    with pytest.raises(SafetyStop, match="reset_estop"):
        safe.arm()
    safe.reset()  # a new drive does not clear the latch either
    with pytest.raises(SafetyStop):
        safe.step(0.15, 0.0)
    safe.reset_estop()
    safe.step(0.15, 0.0)
    assert act.applied[-1] == (0.0, 0.0)  # reset_estop alone does not arm
    safe.arm()
    safe.step(0.15, 0.0)
    assert act.applied[-1][0] > 0
    events = safe.drain_events()
    assert "e-stop: operator pressed space" in events and events[-1] == "armed"
    safe.close()


def test_estop_from_another_thread():
    _, act, safe = make()
    safe.reset()
    safe.arm()
    t = threading.Thread(target=safe.estop, args=("remote",))
    t.start()
    t.join()
    assert safe.estopped and act.sent()[-1] == (0.0, 0.0)
    safe.close()


@pytest.mark.parametrize("exc", [ConnectionError("server gone"), KeyboardInterrupt()])
def test_exception_or_ctrl_c_in_advance_sends_neutral(exc):
    _, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)
    act.fail = exc
    with pytest.raises(type(exc)):
        safe.step(0.15, 0.0)
    assert act.sent()[-1] == (0.0, 0.0) and not safe.armed
    safe.close()
    assert act.closed == 1


def test_ctrl_c_in_the_agent_leaves_the_chair_at_neutral():
    _, act, safe = make()
    with pytest.raises(KeyboardInterrupt), safe:
        safe.reset()
        safe.arm()
        safe.step(0.15, 0.0)
        raise KeyboardInterrupt
    assert act.sent()[-1] == (0.0, 0.0) and act.closed == 1


def test_close_is_idempotent_and_stops_the_heartbeat():
    clock = FakeClock()
    act = FakeActuator(clock)
    safe = SafeChair(act, clock=clock, wait=lambda dt: time.sleep(0.001), sleep=clock.sleep)
    safe.reset()
    safe.close()
    safe.close()
    # neutral held until the data prove it: the first round is the reference, then standing
    # states stamped 0.1, 0.2 and 0.3 s after it cover the 0.2 s hold
    assert act.closed == 1 and act.sent() == [(0.0, 0.0)] * 4
    report = safe.stop_report
    assert report is not None and report.confirmed and report.neutral_sent == 4
    assert report.time == pytest.approx(0.4) and report.elapsed == pytest.approx(0.3)
    with pytest.raises(SafetyStop, match="closed"):
        safe.step(0.1, 0.0)


def test_calibrated_neutral_steers_straight():
    clock, act, safe = make(SafetyLimits(neutral_u2=0.02))
    safe.reset()
    safe.step(0.2, 0.1)
    assert act.applied[-1] == (0.0, 0.02)  # disarmed: neutral is the calibrated one
    safe.arm()
    safe.step(0.15, 0.02)
    clock.advance(0.6)
    safe.watchdog_check()
    assert act.sent()[-1] == (0.0, 0.02)
    safe.close()


def test_neutral_falls_back_on_the_actuators_own():
    _, act, safe = make()
    safe.reset()

    def broken(u1, u2):
        raise OSError("encoding failed")

    act.send_command = broken  # type: ignore[method-assign]
    safe.estop()
    assert act.wire[-1][0] == "neutral"
    assert any("neutral command failed" in e for e in safe.drain_events())
    safe.close()


# -- the close's stop: neutral held until the data prove it (trax_gym.hardware.stop) -----------


def _frame(t: float, v: float, w: float = 0.0) -> SensorFrame:
    return SensorFrame(
        time=t,
        odom_pose=np.zeros(3),
        odom_velocity=np.array([v, w]),
        encoder_counts=None,
        laser_ranges=np.full(181, 4.0),
        laser_time=t,
    )


def _scripted(frames):
    """A step() that returns the given frames (an exception instance is raised), one a call."""
    it = iter(frames)

    def step():
        item = next(it)
        if isinstance(item, BaseException):
            raise item
        return item

    return step


def test_hold_neutral_counts_only_states_stamped_after_the_neutral():
    clock = FakeClock()
    frames = [
        _frame(1.0, 0.0),  # the first round: may predate the neutral, only the reference
        _frame(1.0, 0.0),  # the same stamp again: not after it
        _frame(1.1, 0.5),  # moving
        _frame(1.2, 0.0),
        _frame(1.3, 0.01, 0.015),  # under both thresholds (0.02 m/s, 0.02 rad/s)
        _frame(1.4, 0.0),  # standing over the 0.2 s hold: confirmed here
        _frame(1.5, 0.0),
    ]
    report = hold_neutral(_scripted(frames), 0.1, clock=clock, sleep=clock.sleep)
    assert report.confirmed and report.neutral_sent == 6 and report.time == pytest.approx(1.4)
    assert report.elapsed == pytest.approx(0.5) and report.reason == ""


def test_hold_neutral_restarts_the_hold_when_the_chair_moves_again():
    clock = FakeClock()
    frames = [_frame(0.0, 0.3), _frame(0.1, 0.0), _frame(0.2, 0.0), _frame(0.3, 0.0, 0.05)]
    frames += [_frame(0.4 + 0.1 * k, 0.0) for k in range(4)]
    report = hold_neutral(_scripted(frames), 0.1, clock=clock, sleep=clock.sleep)
    assert report.confirmed and report.time == pytest.approx(0.6)  # 0.4 … 0.6 standing


def test_hold_neutral_says_so_when_the_link_is_lost():
    clock = FakeClock()
    lost = ConnectionError("the Player server is gone")
    report = hold_neutral(
        _scripted([_frame(2.0, 0.4), _frame(2.1, 0.3), lost]), 0.1, clock=clock, sleep=clock.sleep
    )
    assert not report.confirmed and report.neutral_sent == 3
    assert report.describe() == (
        "neutral sent 3 times and NOT confirmed (link lost at t=2.100 s: the Player server is gone)"
    )


def test_hold_neutral_times_out_on_its_clock_while_the_chair_keeps_moving():
    clock = FakeClock()
    frames = (_frame(0.1 * k, 0.5) for k in range(1000))
    settings = StopSettings(timeout=1.0)
    report = hold_neutral(lambda: next(frames), 0.1, settings, clock=clock, sleep=clock.sleep)
    assert not report.confirmed and report.neutral_sent == 11  # one per period over 1 s
    assert report.elapsed == pytest.approx(1.0)
    assert "timeout 1.0 s: the last state, t=1.000 s, shows V=+0.500 m/s" in report.reason


@pytest.mark.parametrize("bad", [{"speed": 0.0}, {"hold": -0.1}, {"timeout": math.inf}])
def test_stop_settings_are_checked(bad):
    with pytest.raises(ValueError, match=f"StopSettings.{next(iter(bad))}"):
        StopSettings(**bad)


@pytest.mark.parametrize("u1", [0.15, 0.30])
def test_close_brings_the_simulated_chair_truly_to_rest(trax, corridor, u1):
    """SafeChair over the simulator (no confirm_neutral of its own): the close keeps neutral up
    until the odometry shows the chair standing; the true speed then is at rest too."""
    clock = FakeClock()
    sim = SimChair(corridor, trax, start_pose=(1.0, 0.75, 0.0))
    act = SimActuator(sim, clock)
    safe = SafeChair(act, SafetyLimits(**NO_SLEW), clock=clock, heartbeat=False)
    safe.reset(seed=1)
    safe.arm()
    for _ in range(15):
        safe.step(u1, 0.0)
    assert sim.truth().speed > 0.25
    sent = len(act.log)
    safe.close()
    report = safe.stop_report
    assert report is not None and report.confirmed, report
    assert sim.truth().speed <= safe.limits.stop_speed
    assert all(cmd == (0.0, 0.0) for _, cmd in act.log[sent:])  # nothing but neutral
    # the coast-down of the speed model (τ ≈ 0.78 s) to 0.02 m/s, plus the 0.2 s hold
    assert 1.5 < report.elapsed < safe.limits.stop_timeout


def test_after_a_stop_the_heartbeat_keeps_neutral_up_at_the_control_rate():
    clock, act, safe = make()
    safe.reset()
    safe.arm()
    safe.step(0.15, 0.0)
    safe.estop("test")
    n = len(act.neutral_times())
    for _ in range(20):  # 1 s of heartbeats, 0.05 s apart
        clock.advance(0.05)
        safe.watchdog_check()
    assert len(act.neutral_times()) - n == 10  # one neutral per 0.1 s control period
    safe.reset_estop()
    safe.arm()
    n = len(act.neutral_times())
    for _ in range(4):
        clock.advance(0.05)
        safe.watchdog_check()
    assert len(act.neutral_times()) == n  # armed again: the agent commands
    safe.close()
