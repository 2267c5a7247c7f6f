"""The fixed-rate loop: absolute deadlines, jitter statistics, missed deadlines, PacedChair."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hardware_doubles import FakeActuator, FakeClock, no_leaked_threads

from trax_gym.hardware.loop import PacedChair, RateLoop

pytestmark = [pytest.mark.usefixtures(no_leaked_threads.__name__), pytest.mark.realtime]


def test_deadlines_are_absolute_no_drift_whatever_the_work():
    clock = FakeClock(0.0)
    loop = RateLoop(0.1, clock, clock.sleep)
    loop.start()
    rng = np.random.default_rng(0)
    deadlines = []
    for _ in range(1000):
        deadlines.append(loop.wait())
        assert clock() == deadlines[-1]  # woke exactly at it
        clock.advance(float(rng.uniform(0.0, 0.09)))  # work, within the period
    assert deadlines == pytest.approx([0.1 * (k + 1) for k in range(1000)], abs=1e-9)
    assert clock() < 100.1
    s = loop.summary()
    assert s["iterations"] == 1000 and s["missed_deadlines"] == 0
    assert s["lateness_max_ms"] == pytest.approx(0.0, abs=1e-6)


def test_sleep_overshoot_is_reported_as_jitter_and_does_not_accumulate():
    clock = FakeClock(0.0)
    overshoot = [0.001, 0.002, 0.004, 0.003] * 25

    def sleep(dt):
        clock.advance(dt + overshoot[loop.iterations])

    loop = RateLoop(0.1, clock, sleep)
    loop.start()
    for _ in range(100):
        deadline = loop.wait()
    assert deadline == pytest.approx(10.0)  # still on the grid after 100 late wake-ups
    s = loop.summary()
    assert s["lateness_median_ms"] == pytest.approx(2.5)
    assert s["lateness_p95_ms"] == pytest.approx(4.0)
    assert s["lateness_max_ms"] == pytest.approx(4.0)
    assert s["missed_deadlines"] == 0


def test_a_missed_deadline_skips_to_the_next_one_without_a_burst():
    clock = FakeClock(0.0)
    loop = RateLoop(0.1, clock, clock.sleep)
    loop.start()
    assert loop.wait() == pytest.approx(0.1)
    clock.advance(0.27)  # overrun: deadlines 0.2 and 0.3 pass
    assert loop.wait() == pytest.approx(0.4)  # not at once, at the next deadline ahead
    assert clock() == pytest.approx(0.4)
    assert loop.missed == 2
    assert loop.wait() == pytest.approx(0.5)  # and on the grid again
    assert loop.summary()["missed_deadlines"] == 2


def test_slightly_late_runs_at_once():
    clock = FakeClock(0.0)
    loop = RateLoop(0.1, clock, clock.sleep)  # tolerance 25 ms
    loop.start()
    loop.wait()
    clock.advance(0.115)
    assert loop.wait() == pytest.approx(0.2) and clock() == pytest.approx(0.215)
    assert loop.missed == 0 and loop.lateness[-1] == pytest.approx(0.015)


def test_start_rebases_after_a_pause_and_summary_and_report():
    clock = FakeClock(0.0)
    loop = RateLoop(0.1, clock, clock.sleep)
    loop.wait()  # starts itself
    clock.advance(5.0)  # an operator's prompt
    loop.start()
    assert loop.wait() == pytest.approx(5.2) and loop.missed == 0
    text = loop.report()
    assert "10 Hz" in text and "2 iterations" in text and "0 missed" in text
    assert set(loop.summary()) == {
        "period_s",
        "iterations",
        "missed_deadlines",
        "lateness_median_ms",
        "lateness_p95_ms",
        "lateness_max_ms",
    }
    loop.reset_stats()
    assert loop.summary()["iterations"] == 0


def test_rejects_a_bad_period():
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="period"):
            RateLoop(bad)


def test_real_clock_jitter_is_small():
    loop = RateLoop(0.01)
    loop.start()
    for _ in range(30):
        loop.wait()
    s = loop.summary()
    assert s["iterations"] == 30
    assert s["lateness_median_ms"] < 20.0  # loose: a shared machine


def test_paced_chair_waits_for_the_deadline_then_applies_and_advances():
    clock = FakeClock(0.0)
    act = FakeActuator(clock)
    paced = PacedChair(act, RateLoop(act.control_period, clock, clock.sleep))
    paced.reset()
    for k in range(5):
        paced.step(0.15, 0.0)
        assert act.wire[-1][1] == pytest.approx(0.1 * (k + 1))  # sent at the deadline
    paced.apply_controls(0.12, 0.0)
    paced.advance()
    assert act.wire[-1] == ("advance", pytest.approx(0.6), (0.12, 0.0))
    paced.close()
    assert act.closed == 1
    assert paced.loop.summary()["iterations"] == 6


def test_paced_chair_timing_on_the_real_clock():
    clock = time.monotonic
    act = FakeActuator(clock)  # type: ignore[arg-type]
    paced = PacedChair(act, RateLoop(0.02))
    paced.reset()
    t0 = time.monotonic()
    for _ in range(10):
        paced.step(0.15, 0.0)
    assert time.monotonic() - t0 >= 0.2 - 1e-3
    paced.close()
