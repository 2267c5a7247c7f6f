"""Identification of the controller's dynamics from simulated drives of two off-nominal chairs.

The true values are the chairs' profiles (steering delay and slew rate per side, slow-down at full
lock) and, for what the controller draws per drive (turn delay, time constant τ), each drive's own
draw, re-made from the seed its log's header keeps.

Tolerances, from how the simulator realises the model: delays are whole physics ticks (0.02 s) —
the steering delay exactly, each drive's turn delay rounded — and the chassis follows its command
one tick late (trax_gym.sim.world) while a tick's steering angle holds over the whole tick, half a
tick early: the fitted delays sit 0.01 s above the rounded ones, so ±0.02 s. The slew, τ and the
drop act unquantised on the odometry (exact to ~1e-4): ±2 %.
"""

import math

import numpy as np
import pytest

from trax_gym.calibration import drives, dynamics, rooms
from trax_gym.calibration import identification as idf
from trax_gym.chair import SimChair
from trax_gym.chair.drive_log import read_drive_log
from trax_gym.models.controller import K_DELAY_L, K_DELAY_R, K_PER_SIDE
from trax_gym.vehicle import load_profile

TICK = 0.02

CHAIRS = {
    # slower to the right: the right delay longer, the right slew slower
    "slow_steering": {
        "steering": {
            "delay": 0.30,
            "slew_rate": 0.6,
            "sides": {
                "left": {"delay": 0.24, "slew_rate": 0.7},
                "right": {"delay": 0.36, "slew_rate": 0.5},
            },
        },
        "turn_slowdown": {"max_drop": 0.25, "delay": [0.3, 0.5]},
        "acceleration": {"time_constant": [0.5, 0.7]},
    },
    # slower to the left, and the left delay the longer one
    "quick_steering": {
        "steering": {
            "delay": 0.10,
            "slew_rate": 1.3,
            "sides": {
                "left": {"delay": 0.14, "slew_rate": 1.1},
                "right": {"delay": 0.06, "slew_rate": 1.5},
            },
        },
        "turn_slowdown": {"max_drop": 0.45, "delay": [0.1, 0.3]},
        "acceleration": {"time_constant": [0.3, 0.5]},
    },
}
"""Two off-nominal chairs, each with its own delay and slew rate per side (``steering.sides``;
``delay`` and ``slew_rate`` are then unused by the simulator)."""


@pytest.fixture(scope="module")
def nominal():
    return load_profile("trax")


def _drive_and_draw(chair, path, seed):
    field = rooms.open_field()
    drives._sim(field, chair, path, seed, drives.steering_step_drive)
    log = read_drive_log(path)
    twin = SimChair(field.grid, chair, start_pose=field.start_pose)
    twin.reset(seed=log.header.meta["seed"])  # the same draws as the logged drive
    return log, twin.drive


@pytest.fixture(scope="module", params=sorted(CHAIRS))
def case(request, nominal, tmp_path_factory):
    chair = nominal.with_overrides(CHAIRS[request.param])
    folder = tmp_path_factory.mktemp(request.param)
    runs = [_drive_and_draw(chair, folder / f"step_{i}.jsonl", 40 + i) for i in range(3)]
    sigs = [idf.signals(log, None) for log, _ in runs]
    fit = dynamics.fit_dynamics(sigs, sigs, nominal.geometry.wheelbase)
    return chair, [draw for _, draw in runs], fit


@pytest.mark.slow
def test_steering_delay_and_slew_per_side(case):
    chair, _, fit = case
    assert set(fit.delay) == set(fit.slew) == {"left", "right"}
    for side in ("left", "right"):
        # 3 drives × 2 repeats × (into lock, back): 12 steps per side
        assert fit.delay[side].samples == 12
        assert fit.delay[side].value == pytest.approx(chair.steering.side_delay(side), abs=0.02)
        assert fit.slew[side].value == pytest.approx(chair.steering.side_slew(side), rel=0.02)
        assert fit.delay[side].low <= fit.delay[side].value <= fit.delay[side].high
    # the sides differ by far more than the tolerances: the fit tells them apart
    d, s = chair.steering.sides.left, chair.steering.sides.right
    assert (fit.delay["left"].value - fit.delay["right"].value) * (d.delay - s.delay) > 0
    assert (fit.slew["left"].value - fit.slew["right"].value) * (d.slew_rate - s.slew_rate) > 0


@pytest.mark.slow
def test_slow_down_in_turns(case):
    chair, draws, fit = case
    assert fit.max_drop is not None
    assert fit.max_drop.value == pytest.approx(chair.turn_slowdown.max_drop, rel=0.02)
    # one turn delay and one τ per drive, against each drive's own draw
    per_drive = [fit.slowdowns[i : i + 4] for i in range(0, len(fit.slowdowns), 4)]
    assert len(per_drive) == len(draws) == 3
    for steps, draw in zip(per_drive, draws):
        rounded = round(draw.turn_delay / TICK) * TICK
        for s in steps:
            assert s.delay == pytest.approx(rounded, abs=0.02)
            assert s.time_constant == pytest.approx(draw.time_constant, rel=0.02)
    assert fit.turn_delay is not None
    lo, hi = chair.turn_slowdown.delay
    assert fit.turn_delay.low < lo + 0.05 and fit.turn_delay.high > hi - 0.1


@pytest.mark.slow
def test_braking_time_constant(case):
    _, draws, fit = case
    assert len(fit.brakes) == 3
    for brake, draw in zip(fit.brakes, draws):
        assert brake.time_constant == pytest.approx(draw.time_constant, rel=0.02)
    assert fit.braking is not None
    taus = [d.time_constant for d in draws]
    assert fit.braking.low <= min(taus) and fit.braking.high >= max(taus)


@pytest.mark.slow
def test_identify_writes_the_dynamics_into_the_profile(nominal, tmp_path):
    chair = nominal.with_overrides(CHAIRS["quick_steering"])
    paths = drives.run_calibration_drives(
        chair,
        tmp_path,
        3,
        progress=False,
        which=("identification",),
        speed_sweeps=1,
        steering_repeats=1,
        steering_steps=2,
    )
    logs = [read_drive_log(p) for p in paths]
    res = idf.identify(logs, nominal)
    p = res.profile
    assert nominal.steering.sides is None
    sides = p.steering.sides
    assert sides is not None
    for side, (delay, slew) in {"left": (0.14, 1.1), "right": (0.06, 1.5)}.items():
        got = getattr(sides, side)
        assert got.delay == pytest.approx(delay, abs=0.02)
        assert got.slew_rate == pytest.approx(slew, rel=0.02)
        assert got.delay_interval[0] <= got.delay <= got.delay_interval[1]
        assert got.slew_interval[0] <= got.slew_rate <= got.slew_interval[1]
    # the one-value fields are the means over the steps (as many per side)
    assert p.steering.delay == pytest.approx(0.5 * (sides.left.delay + sides.right.delay))
    assert p.steering.slew_rate == pytest.approx(
        0.5 * (sides.left.slew_rate + sides.right.slew_rate)
    )
    # written and read back, the profile keeps them, and the simulator models them per side
    p.to_yaml(tmp_path / "identified.yaml")
    back = load_profile(tmp_path / "identified.yaml")
    assert back == p and not back.steering.symmetric
    ctrl = SimChair(rooms.open_field().grid, back).controller
    assert ctrl._k[K_PER_SIDE] == 1.0
    assert (ctrl._k[K_DELAY_L], ctrl._k[K_DELAY_R]) == (
        round(sides.left.delay / TICK),
        round(sides.right.delay / TICK),
    )
    assert p.turn_slowdown.max_drop == pytest.approx(0.45, rel=0.02)
    assert nominal.steering.delay == 0.2 and nominal.turn_slowdown.max_drop == 0.35
    # τ over every drive's stop: inside the true [0.3, 0.5], widened by the sample's range
    lo, hi = p.acceleration.time_constant
    assert 0.25 < lo < 0.35 and 0.45 < hi < 0.55
    assert res.dynamics is not None and len(res.dynamics.brakes) == len(logs)


def test_a_step_drive_without_steps_is_refused(nominal, tmp_path):
    field = rooms.open_field()
    path = tmp_path / "flat.jsonl"
    # u2 "steps" of 0: never into lock
    drives._sim(
        field, nominal, path, 1, drives.steering_step_drive, u2_left=0.0, u2_right=0.0, repeats=1
    )
    sig = idf.signals(read_drive_log(path), None)
    with pytest.raises(idf.CalibrationError, match=r"flat\.jsonl.*no step of u2"):
        dynamics.fit_dynamics([sig], [], nominal.geometry.wheelbase)


def test_frame_means_of_a_ramp_are_its_midpoints():
    t = np.array([0.1, 0.2, 0.3])
    got = dynamics._frame_means(lambda tt: 2.0 * tt, t, 0.1)
    assert got == pytest.approx(2.0 * (t - 0.05))
    assert math.isclose(
        float(dynamics._frame_means(np.exp, np.array([1.0]), 1.0)[0]), math.e - 1, rel_tol=1e-3
    )
