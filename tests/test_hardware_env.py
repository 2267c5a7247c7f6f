"""The hardware env and ``trax-gym drive`` over a simulator stand-in for the Player client."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hardware_doubles import FakeClock, SimStandIn, no_leaked_threads

import trax_gym  # noqa: F401 - registers the envs
from trax_gym.chair.drive_log import read_drive_log
from trax_gym.cli import main
from trax_gym.envs.trax_env import resolve_scenario
from trax_gym.hardware.cli import drive
from trax_gym.hardware.env import ENV_ID, HardwareEnv, check_encoding, make_hardware_env
from trax_gym.hardware.safety import SafetyLimits, SafetyStop

pytestmark = [pytest.mark.usefixtures(no_leaked_threads.__name__), pytest.mark.realtime]
SCENARIO = "DoorToCorridor"


@pytest.fixture(scope="module")
def scenario():
    return resolve_scenario(SCENARIO)


def stand_in(scenario):
    clock = FakeClock()
    return SimStandIn(scenario, clock), {"clock": clock, "sleep": clock.sleep}


def quiet(_text):
    return None


def finite(cmds):
    return all(c is None or all(map(math.isfinite, c)) for c in cmds)


def test_same_spaces_as_the_simulator_and_registered_nondeterministic(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    env = gym.make(ENV_ID, scenario=SCENARIO, backend="stand-in", chair=chair, **timing)
    sim = gym.make(f"trax_gym/{SCENARIO}-v0")
    assert gym.spec(ENV_ID).nondeterministic
    assert isinstance(env.unwrapped, HardwareEnv)
    assert env.action_space == sim.action_space
    assert env.observation_space == sim.observation_space
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(np.array([0.15, 0.0], dtype=np.float32))
    assert env.observation_space.contains(obs)
    assert set(chair.sent()) == {(0.0, 0.0)}  # disarmed: nothing but neutral
    env.close()
    sim.close()
    assert chair.closed == 1 and chair.sent()[-1] == (0.0, 0.0)


def test_arm_paces_at_the_control_period_and_logs_every_frame(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    log = tmp_path / "drive.jsonl"
    env = make_hardware_env(scenario, "player://test:6665", chair=chair, log=log, **timing)
    clock = timing["clock"]
    env.reset(seed=0)
    env.arm()
    t0 = clock()
    for _ in range(10):
        env.step(np.array([0.15, 0.01], dtype=np.float32))
    assert clock() - t0 == pytest.approx(1.0)
    assert env.timing()["iterations"] == 10 and env.timing()["missed_deadlines"] == 0
    env.close()
    drive_log = read_drive_log(log)
    assert len(drive_log) == 11 and not drive_log.truncated
    assert drive_log.header.source == "player://test:6665"
    assert drive_log.header.meta["limits"]["watchdog_timeout"] == 0.5
    assert drive_log.u[1:, 0] == pytest.approx([0.05, 0.10] + [0.15] * 8)  # slewed, as sent
    texts = [t for _, t in drive_log.events]
    assert texts[0] == "armed" and texts[-1].startswith("closed")


def test_nan_action_through_the_env_stops_and_is_logged(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    log = tmp_path / "nan.jsonl"
    env = make_hardware_env(scenario, "stand-in", chair=chair, log=log, **timing)
    env.reset(seed=0)
    env.unwrapped.arm()
    env.step(np.array([0.15, 0.0], dtype=np.float32))
    with pytest.raises(SafetyStop, match="non-finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    env.close()
    assert finite(chair.sent()) and chair.sent()[-1] == (0.0, 0.0)
    drive_log = read_drive_log(log)
    assert any("non-finite" in t for _, t in drive_log.events)


def test_stale_laser_through_the_env_stops(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    env = make_hardware_env(scenario, "stand-in", chair=chair, log=tmp_path / "l.jsonl", **timing)
    env.reset(seed=0)
    env.arm()
    chair.frozen.add("laser")
    with pytest.raises(SafetyStop, match="stale laser") as err:
        for _ in range(10):
            env.step(np.array([0.15, 0.0], dtype=np.float32))
    assert err.value.device == "laser" and err.value.age > 0.3
    env.close()
    assert chair.sent()[-1] == (0.0, 0.0)
    assert any("stale laser" in t for _, t in read_drive_log(tmp_path / "l.jsonl").events)


def test_one_drive_per_log_and_period_and_encoding_checks(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    env = make_hardware_env(scenario, "stand-in", chair=chair, log=tmp_path / "a.jsonl", **timing)
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="one drive per drive log"):
        env.reset(seed=1)
    env.close()

    class Encoding:
        def __init__(self, offset):
            self.offset = offset

        def fields(self, u1, u2):
            return 1.9 * u1 + self.offset, u2

    check_encoding(Encoding(0.0), SafetyLimits())
    with pytest.raises(ValueError, match="neutral must be zero speed"):
        check_encoding(Encoding(-0.19), SafetyLimits())
    chair, timing = stand_in(scenario)
    chair.sim.profile = chair.sim.profile.__class__(
        **{**vars(chair.sim.profile), "rates": type(chair.sim.profile.rates)(20.0, 60.0, 240.0)}
    )
    with pytest.raises(ValueError, match="control period"):
        make_hardware_env(scenario, "stand-in", chair=chair, **timing)
    assert chair.closed == 1


@pytest.mark.slow
def test_drive_base_trajectory_through_the_safety_layer_to_success(scenario, tmp_path):
    """The planner, the default limits and the paced loop together: DoorToCorridor, to the goal."""
    chair, timing = stand_in(scenario)
    log = tmp_path / "drive.jsonl"
    lines: list[str] = []
    result = drive(
        "stand-in://sim", SCENARIO, log, yes=True, chair=chair, say=lines.append, **timing
    )
    assert result.outcome == "success" and result.exit_code == 0, result
    assert result.timing["missed_deadlines"] == 0
    assert chair.closed == 1 and chair.sent()[-1] == (0.0, 0.0)
    drive_log = read_drive_log(log)
    assert len(drive_log) == result.steps + 1 and not drive_log.truncated
    assert drive_log.header.meta["agent"] == "base-trajectory"
    assert any("missed deadlines" in line for line in lines)


def test_drive_not_armed_moves_nothing(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    prompts: list[str] = []
    result = drive(
        "stand-in",
        SCENARIO,
        tmp_path / "n.jsonl",
        ask=lambda p: prompts.append(p) or "n",
        say=quiet,
        chair=chair,
        **timing,
    )
    assert result.outcome == "not armed" and result.exit_code == 1
    assert "Arm and drive" in prompts[0] and "e-stop" in prompts[0]
    assert set(chair.sent()) == {(0.0, 0.0)}  # only the close's neutral, until it is proven
    assert result.stop.confirmed and result.stop.neutral_sent == chair.advances


@pytest.mark.parametrize(
    ("fault", "outcome", "code"),
    [
        (KeyboardInterrupt(), "interrupted (Ctrl-C)", 130),
        (ConnectionError("Player server gone"), "link error", 4),
    ],
)
def test_drive_ctrl_c_or_lost_link_leaves_neutral_and_a_readable_log(
    scenario, tmp_path, fault, outcome, code
):
    chair, timing = stand_in(scenario)
    chair.faults[15] = fault
    log = tmp_path / "f.jsonl"
    result = drive("stand-in", SCENARIO, log, yes=True, say=quiet, chair=chair, **timing)
    assert (result.outcome, result.exit_code, result.steps) == (outcome, code, 14)
    assert chair.sent()[-1] == (0.0, 0.0) and chair.closed == 1
    drive_log = read_drive_log(log)
    assert len(drive_log) == 15 and not drive_log.truncated
    assert any(type(fault).__name__ in t for _, t in drive_log.events)


def test_drive_stale_laser_is_a_safety_stop(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    original = chair.advance

    def advance():
        if chair.advances == 10:
            chair.frozen.add("laser")  # the scanner stops reporting
        return original()

    chair.advance = advance  # type: ignore[method-assign]
    log = tmp_path / "s.jsonl"
    result = drive("stand-in", SCENARIO, log, yes=True, say=quiet, chair=chair, **timing)
    assert result.exit_code == 3 and "stale laser" in result.error
    assert chair.sent()[-1] == (0.0, 0.0)
    assert any("stale laser" in t for _, t in read_drive_log(log).events)


def test_cli_drive_refuses_to_arm_without_a_terminal_or_yes(tmp_path, capsys):
    code = main(
        [
            "drive",
            "--backend",
            "player://127.0.0.1:1",
            "--scenario",
            SCENARIO,
            "--log",
            str(tmp_path / "x.jsonl"),
        ]
    )
    assert code == 2 and "--yes" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["drive", "--backend", "b", "--scenario", "s", "--log", "l", "--yes", "--arm-prompt"])


def test_drive_that_cannot_prove_its_stop_says_so_and_exits_non_zero(scenario, tmp_path):
    chair, timing = stand_in(scenario)
    lines: list[str] = []
    result = drive(
        "stand-in",
        SCENARIO,
        tmp_path / "u.jsonl",
        ask=lambda p: "n",
        say=lines.append,
        chair=chair,
        limits=SafetyLimits(stop_timeout=0.05),  # shorter than the 0.2 s hold can take
        **timing,
    )
    assert result.outcome == "not armed" and result.exit_code == 5
    assert not result.stop.confirmed and "NOT confirmed (timeout 0.05 s" in lines[-1], lines
    notes = [t for _, t in read_drive_log(tmp_path / "u.jsonl").events]
    assert any("NOT confirmed" in t for t in notes) and notes[-1].startswith("closed")


def test_the_hardware_env_refuses_inf_before_clipping_it_to_full_throttle(scenario):
    chair, timing = stand_in(scenario)
    env = make_hardware_env(SCENARIO, "stand-in", chair=chair, **timing)
    env.reset(seed=0)
    env.arm()
    env.step(np.array([0.1, 0.0], dtype=np.float32))
    with pytest.raises(SafetyStop, match="non-finite"):
        env.step(np.array([np.inf, 0.0], dtype=np.float32))
    assert env.safety.state == "fault" and chair.sent()[-1] == (0.0, 0.0)
    assert finite(chair.sent()) and max(c[0] for c in chair.sent() if c) <= 0.1
    env.close()
