"""The Permobil controller model: per-drive randomness, acceleration phase, delays, slow-down."""

import dataclasses
import math

import numpy as np
import pytest

from trax_gym.models.controller import PermobilController

TICK = 0.02


def make(profile, **steering):
    st = dataclasses.replace(profile.steering, **steering) if steering else profile.steering
    return PermobilController(
        profile.speed, st, profile.acceleration, profile.speed_spread, profile.turn_slowdown, TICK
    )


def drive(ctrl, u1, u2, seconds, drift_normal=0.0):
    n = round(seconds / TICK)
    v, phi = np.empty(n), np.empty(n)
    ctrl.advance(u1, u2, n, drift_normal, v, phi)
    return v, phi


def test_ideal_reaches_the_speed_model_at_once(ideal):
    ctrl = make(ideal)
    ctrl.reset(np.random.default_rng(0))
    v, phi = drive(ctrl, 0.15, 0.05, 1.0)
    np.testing.assert_allclose(v, ideal.speed.steady_speed(0.15))
    np.testing.assert_allclose(phi, ideal.steering.angle(0.05))


def test_first_order_acceleration_for_large_u1(trax):
    ctrl = make(trax)
    drive_draw = ctrl.reset(np.random.default_rng(3))
    v, _ = drive(ctrl, 0.25, 0.0, 3.0)
    target = drive_draw.speed_factor * float(trax.speed.steady_speed(0.25))
    t = TICK * np.arange(1, v.size + 1)
    np.testing.assert_allclose(v, target * (1 - np.exp(-t / drive_draw.time_constant)), rtol=1e-9)


def test_linear_ramp_for_small_u1(trax):
    ctrl = make(trax)
    d = ctrl.reset(np.random.default_rng(4))
    v, _ = drive(ctrl, 0.14, 0.0, 2.0)
    target = d.speed_factor * float(trax.speed.steady_speed(0.14))
    t = TICK * np.arange(1, v.size + 1)
    np.testing.assert_allclose(v, np.minimum(d.ramp_rate * t, target), rtol=1e-9)


def test_steady_speed_spread_between_drives_is_at_least_012(trax):
    finals = []
    for seed in range(60):
        ctrl = make(trax)
        ctrl.reset(np.random.default_rng(seed))
        finals.append(drive(ctrl, 0.24, 0.0, 8.0)[0][-1])
    assert max(finals) - min(finals) >= 0.12


def test_steering_waits_for_its_delay_then_slews(trax):
    ctrl = make(trax, drift_std=0.0)
    ctrl.reset(np.random.default_rng(0))
    _, phi = drive(ctrl, 0.15, 0.09, 2.0)
    delay_ticks = round(trax.steering.delay / TICK)
    assert np.all(phi[:delay_ticks] == 0.0)
    # then the slew rate limits the wheels until full lock
    rate = np.diff(phi[delay_ticks - 1 :]) / TICK
    moving = rate > 0
    np.testing.assert_allclose(rate[moving][:-1], trax.steering.slew_rate, rtol=1e-9)
    assert phi[-1] == pytest.approx(trax.steering.phi_left_max)


def test_chair_slows_in_turns_after_the_drives_delay(trax):
    ctrl = make(trax, drift_std=0.0)
    d = ctrl.reset(np.random.default_rng(1))
    v_straight, _ = drive(ctrl, 0.15, 0.0, 6.0)
    v_turn, _ = drive(ctrl, 0.15, 0.09, 8.0)
    expected = v_straight[-1] * (1 - trax.turn_slowdown.max_drop)  # full lock
    assert v_turn[-1] == pytest.approx(expected, rel=1e-3)
    first_change = np.flatnonzero(np.abs(v_turn - v_straight[-1]) > 1e-9)[0]
    assert first_change == round(d.turn_delay / TICK)  # the command of tick 0, D ticks later


def test_drift_inside_dead_band(trax):
    ctrl = make(trax, delay=0.0)
    ctrl.reset(np.random.default_rng(0))
    drive(ctrl, 0.15, 0.05, 1.0)  # leave the dead band
    _, phi = drive(ctrl, 0.15, 0.0, 5.0, drift_normal=1.5)  # re-enter it
    assert phi[-1] == pytest.approx(1.5 * trax.steering.drift_std)


def test_per_drive_draws_are_seeded(trax):
    a = make(trax).reset(np.random.default_rng(7))
    b = make(trax).reset(np.random.default_rng(7))
    c = make(trax).reset(np.random.default_rng(8))
    assert a == b
    assert a.speed_factor != c.speed_factor


def test_ideal_has_no_per_drive_randomness(ideal):
    draws = {make(ideal).reset(np.random.default_rng(s)) for s in range(5)}
    assert len(draws) == 1
    assert math.isclose(next(iter(draws)).speed_factor, 1.0)


def _sides(left, right):
    from trax_gym.models.steering import SideDynamics, SteeringSides

    return SteeringSides(left=SideDynamics(*left), right=SideDynamics(*right))


def _step_response(ctrl, u2, seconds=2.0):
    """Straight for 1 s, then u2 for ``seconds``, then straight for ``seconds``."""
    drive(ctrl, 0.15, 0.0, 1.0)
    _, into = drive(ctrl, 0.15, u2, seconds)
    _, back = drive(ctrl, 0.15, 0.0, seconds)
    return into, back


@pytest.mark.parametrize("side, u2", [("left", 0.09), ("right", -0.11)])
def test_per_side_delay_and_slew_act_on_their_side_only(trax, side, u2):
    # left: 0.10 s at 1.5 rad/s; right: 0.36 s at 0.5 rad/s
    ctrl = make(trax, drift_std=0.0, sides=_sides((0.10, 1.5), (0.36, 0.5)))
    ctrl.reset(np.random.default_rng(0))
    into, back = _step_response(ctrl, u2)
    delay, slew = {"left": (0.10, 1.5), "right": (0.36, 0.5)}[side]
    lock = trax.steering.phi_left_max if side == "left" else trax.steering.phi_right_max
    n = round(delay / TICK)
    for phi, start, end in ((into, 0.0, lock), (back, lock, 0.0)):
        # the wheels hold for the side's delay, then move at its slew rate to the target
        assert np.all(phi[:n] == start)
        rate = np.abs(np.diff(np.concatenate(([start], phi)))) / TICK
        moving = rate[n:][np.abs(phi[n:] - end) > slew * TICK]
        np.testing.assert_allclose(moving, slew, rtol=1e-9)
        assert phi[-1] == pytest.approx(end)


def test_equal_sides_are_the_symmetric_model_bit_for_bit(trax):
    same = make(trax, sides=_sides((0.2, 0.8), (0.2, 0.8)))
    plain = make(trax)
    assert trax.steering.delay == 0.2 and trax.steering.slew_rate == 0.8
    out = []
    for ctrl in (same, plain):
        ctrl.reset(np.random.default_rng(5))
        rows = [drive(ctrl, 0.2, u2, 0.7, drift_normal=0.3) for u2 in (0.0, 0.07, -0.1, 0.0, 0.2)]
        out.append(np.concatenate([np.concatenate(r) for r in rows]))
    np.testing.assert_array_equal(out[0], out[1])
