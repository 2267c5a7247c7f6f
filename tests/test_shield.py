"""The shield: an action whose stopping manoeuvre would touch something never reaches the chair;
a safe agent is left alone; the predicted coasting matches first-order braking."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from trax_gym.agents import Agent, Prior, Status
from trax_gym.agents.registry import make_agent
from trax_gym.agents.shield import Shield, ShieldParams
from trax_gym.vehicle import load_profile


class StraightAhead(Agent):
    """Full speed, wheels straight, whatever it sees: it hits the outer wall of any turn."""

    name = "straight-ahead"

    def act(self, observation):
        return np.array([0.2, 0.0], dtype=np.float32)


def drive(scenario: str, make, seed: int):
    env = gym.make(f"trax_gym/{scenario}-v0")
    obs, info = env.reset(seed=seed)
    agent = make(Prior.from_scenario(env.unwrapped.scenario))
    agent.reset()
    actions, collided = [], False
    while True:
        action = agent.act(obs)
        if agent.status is not Status.DRIVING:
            break
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        collided |= bool(info["collision"])
        if terminated or truncated or info["is_success"]:
            break
    env.close()
    return agent, np.array(actions), collided, bool(info["is_success"])


@pytest.mark.parametrize("seed", [0, 1])
def test_a_blind_agent_shielded_never_touches_the_wall(seed):
    _, _, collided, _ = drive("LTurn", StraightAhead, seed)
    assert collided  # the test drive is a real hazard
    shield, actions, collided, _ = drive("LTurn", lambda p: Shield(StraightAhead(p), p), seed)
    assert not collided
    stats = shield.stats()
    assert stats["replaced"] + stats["stopped"] > 50 and stats["passed"] > 50
    assert (actions[:, 0] < 0.2).any()  # it slowed the chair down rather than only steering


def test_a_safe_agent_drives_exactly_as_without_the_shield():
    make = lambda p: make_agent("pure-pursuit", p)  # noqa: E731
    _, plain, _, ok_plain = drive("LTurn", make, 0)
    shield, shielded, _, ok_shielded = drive("LTurn", lambda p: Shield(make(p), p), 0)
    assert ok_plain and ok_shielded
    assert shield.stats()["replaced"] == shield.stats()["stopped"] == 0
    np.testing.assert_array_equal(plain, shielded)


def test_the_predicted_coast_is_first_order_braking_at_the_longest_time_constant():
    """Neutral at speed V coasts V·τ (the integral of V e^(−t/τ)); the check must refuse a wall
    nearer than that and accept one farther, with the footprint's growth as the only margin."""
    env = gym.make("trax_gym/StraightCorridor-v0")
    scenario = env.unwrapped.scenario
    prior = Prior.from_scenario(scenario)
    params = ShieldParams(footprint_scale=1.0, max_seconds=10.0, substeps=4)
    shield = Shield(StraightAhead(prior), prior, params)
    profile = prior.profile
    tau = profile.acceleration.time_constant[1]
    v = 0.9
    coast = v * tau
    grid = prior.grid
    # the end wall: the first occupied cell ahead along the corridor's centre line
    y = float(scenario.start[1])
    xs = np.arange(grid.origin[0], grid.origin[0] + grid.size[0], grid.resolution / 4)
    occupied = grid.is_occupied(np.column_stack((xs, np.full_like(xs, y))))
    wall = float(xs[np.nonzero(occupied & (xs > 5.0))[0][0]])
    front = profile.geometry.front
    neutral = np.array([[0.0, 0.0]])

    def clear_at(gap: float) -> bool:
        pose = np.array([wall - front - gap, y, 0.0])
        return bool(shield.clear(pose, v, 0.0, neutral, shield._occ)[0])

    assert not clear_at(0.9 * coast)
    assert clear_at(1.1 * coast)
    # and a turn cannot start at the wheels before the steering delay: the pipeline holds
    assert math.isclose(len(shield._sent) * 0.1, profile.steering.delay, abs_tol=0.051)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="footprint_scale"):
        ShieldParams(footprint_scale=0.9)
    with pytest.raises(ValueError, match="progress_distance"):
        ShieldParams(progress_distance=0.0)
    with pytest.raises(ValueError, match="progress_timeout"):
        ShieldParams(progress_timeout=-1.0)


def test_the_benchmark_runs_any_agent_shielded_and_records_the_interventions():
    from trax_gym.benchmark.episodes import run_episode

    record = run_episode("LTurn", "ppo+shield", 0)
    assert record.agent == "ppo+shield" and record.outcome != "collision"
    assert set(record.agent_stats) == {"passed", "replaced", "stopped"}
    assert sum(record.agent_stats.values()) == record.steps


def test_the_steering_pipeline_is_per_side_where_the_profile_says():
    """Commands still in the delay act for their side's delay: after 0.5 s of full right lock
    sent, a right side with a 0.5 s delay keeps the wheels turning right five periods longer
    than one with 0.1 s, and the chair swings further right while it coasts to a stop."""
    env = gym.make("trax_gym/StraightCorridor-v0")
    prior = Prior.from_scenario(env.unwrapped.scenario)
    env.close()
    grid, geometry = prior.grid, prior.profile.geometry
    start = np.array([5.0, 0.9, 0.0])  # in the corridor's middle, heading along it

    def swing(right_delay: float) -> float:
        """The least gap [m] beside the chair's right side that the coast to a stop clears."""
        sides = {
            "left": {"delay": 0.1, "slew_rate": 0.8},
            "right": {"delay": right_delay, "slew_rate": 0.8},
        }
        profile = prior.profile.with_overrides({"steering": {"sides": sides}})
        p = Prior(grid, prior.path, profile)
        shield = Shield(StraightAhead(p), p, ShieldParams(footprint_scale=1.0))
        assert len(shield._sent) == round(right_delay / 0.1)  # the longer side's delay
        right = float(profile.steering.u2_right_sat)  # full right lock sent all along
        shield._history = [(0.15, right)] * len(shield._history)
        for gap in np.arange(-0.1, 0.5, 0.01):
            occ = np.zeros_like(shield._occ)
            row = math.floor((start[1] - 0.5 * geometry.width - gap) / grid.resolution)
            occ[: max(row, 0), :] = True  # a wall along the corridor, ``gap`` to the right
            if shield.clear(start, 0.5, 0.0, np.array([[0.0, 0.0]]), occ)[0]:
                return float(gap)
        return math.inf

    # (the gaps are quantised by the 0.05 m cells: the short delay's is about 0)
    short, long = swing(0.1), swing(0.5)
    assert abs(short) < 0.05 and long > short + 0.08


def _corridor_shield(**params):
    env = gym.make("trax_gym/StraightCorridor-v0")
    prior = Prior.from_scenario(env.unwrapped.scenario)
    env.close()
    return prior, Shield(StraightAhead(prior), prior, ShieldParams(**params))


def test_a_wall_end_between_the_footprints_front_corners_is_seen():
    """The dominant cause of the shielded collisions on the buildings split: the end of a
    one-cell wall, pointing at the chair's front between its middle and a corner, entered the
    footprint unseen (the planner's points are three across the front, 0.33 m apart). A coast
    that reaches it must be refused; the same wall beside the chair must not stop it."""
    prior, shield = _corridor_shield(footprint_scale=1.0)
    grid, geometry = prior.grid, prior.profile.geometry
    res = grid.resolution
    pose = np.array([5.0, 0.9, 0.0])
    v = 0.5  # coasts about 0.45 m at the longest braking time constant
    col = math.floor((pose[0] + geometry.front + 0.2) / res)  # the wall's end 0.2 m ahead

    def clear_with_wall_at(offset: float) -> bool:
        """Clear with a one-cell wall along the heading, ``offset`` [m] left of the centre."""
        occ = np.zeros_like(shield._occ)
        occ[math.floor((pose[1] + offset) / res), col : col + 40] = True
        return bool(shield.clear(pose, v, 0.0, np.array([[0.0, 0.0]]), occ)[0])

    for offset in (-0.2, -0.15, -0.1, 0.08, 0.12, 0.17, 0.22, 0.27):  # inside the front's width
        assert not clear_with_wall_at(offset), offset
    assert clear_with_wall_at(0.5 * geometry.width + 0.06)  # beside the chair: it passes


def test_a_wall_corner_inside_the_side_between_points_is_seen():
    """A cell the footprint's side overlaps anywhere along it is a collision, even standing."""
    prior, shield = _corridor_shield(footprint_scale=1.0)
    grid, geometry = prior.grid, prior.profile.geometry
    res = grid.resolution
    pose = np.array([5.0, 0.9, 0.0])
    row = math.floor((pose[1] + 0.5 * geometry.width - 0.02) / res)  # the left side's cells
    xs = np.arange(-geometry.rear_overhang + 0.03, geometry.front - 0.03, 0.01)
    for x in xs:
        occ = np.zeros_like(shield._occ)
        occ[row, math.floor((pose[0] + x) / res)] = True
        assert not shield.clear(pose, 0.0, 0.0, np.array([[0.0, 0.0]]), occ)[0], x


def test_the_buildings_episode_that_hit_a_wall_end_no_longer_does():
    """Building297, sac+shield, index 0 of the test split: the old shield's prediction said
    clear until the front met a wall's end between its checked points (at 3.9 s)."""
    from trax_gym.benchmark.episodes import run_episode

    record = run_episode("Building297", "sac+shield", 0)
    assert record.outcome != "collision"
    assert record.agent_stats["passed"] > 0  # it still lets the policy drive


def test_the_map_is_checked_from_the_localised_pose_not_the_drifted_odometry():
    """Odometry drifts about 1 % of the distance, and a wall checked in the odometry's frame is
    checked in the wrong place (Building255: 0.17 m after 21 m, then a door's jamb beside the
    chair, out of the laser's view). With the odometry 0.12 m to the side of the truth, the
    shield's pose follows the laser onto the map; told not to localise, it keeps the offset."""
    offset = np.array([0.0, 0.12, 0.0], dtype=np.float32)
    for localize in (True, False):
        env = gym.make("trax_gym/LTurn-v0")
        obs, info = env.reset(seed=0)
        prior = Prior.from_scenario(env.unwrapped.scenario)
        shield = Shield(make_agent("pure-pursuit", prior), prior, ShieldParams(localize=localize))
        errors = []
        for _ in range(30):
            truth = info["true_pose"]
            obs, _, _, _, info = env.step(shield.act({**obs, "pose": obs["pose"] + offset}))
            errors.append(np.hypot(*(shield.pose[:2] - truth[:2])))
        env.close()
        if localize:
            assert max(errors[10:]) < 0.03
        else:
            assert min(errors) > 0.11


def test_an_obstacle_out_of_the_lasers_view_is_remembered_until_seen_through():
    """The 180° laser sits at the front: an unmapped obstacle seen ahead is invisible once it is
    beside the chair, where a turn sweeps the side into it (Building123, 063, 237). The shield
    keeps the returns the map does not explain while they are near the chair; it forgets them
    when the laser reaches past where they were."""
    prior, shield = _corridor_shield(localize=False)
    geometry, laser = prior.profile.geometry, prior.profile.laser
    far = np.full(laser.beams, laser.max_range)
    angles = laser.angles

    def observe(pose, ranges):
        obs = {
            "pose": np.asarray(pose, dtype=np.float32),
            "velocity": np.zeros(2, dtype=np.float32),
            "laser": ranges.astype(np.float32),
        }
        return shield.act(obs)

    def returns_at(pose, point):
        """Ranges from ``pose`` seeing a 5-beam face through ``point`` (x, y)."""
        lx, ly = pose[0] + geometry.laser_x, pose[1]
        bearing = math.atan2(point[1] - ly, point[0] - lx)
        ranges = far.copy()
        beam = int(np.argmin(np.abs(angles - bearing)))
        ranges[beam - 2 : beam + 3] = math.hypot(point[0] - lx, point[1] - ly)
        return ranges

    box = np.array([6.6, 0.9 + 0.36])  # ahead, 0.36 m left of the centre line
    a = np.array([5.0, 0.9, 0.0])
    beside = np.array([box[0] - 0.3, 0.9, 0.0])  # the box 0.3 m ahead of the axle, at the side
    assert observe(a, returns_at(a, box))[0] > 0  # seen ahead, beside the path: it may drive
    memory = shield.params.scan_memory  # the last scans' returns are kept anyway
    for _ in range(memory + 2):  # out of view, inside the grown footprint: stop
        assert observe(beside, far)[0] == 0
    back = np.array([box[0] - 1.2, 0.9, 0.0])  # the laser looks past where it was: forgotten
    for _ in range(memory):
        observe(back, far)
    assert observe(beside, far)[0] > 0

    _, shield = _corridor_shield(localize=False, obstacle_memory=0.0)
    observe(a, returns_at(a, box))
    for _ in range(memory):
        observe(beside, far)
    assert observe(beside, far)[0] > 0  # without the memory it drives on into it


def test_an_agent_that_models_its_commands_is_told_what_was_sent_instead():
    """The planner predicts from its own wheels (the commands in the steering pipeline): after a
    replacement it must be told the command the chair really got, and only then."""

    class Listening(StraightAhead):
        def reset(self):
            super().reset()
            self.told = []

        def overridden(self, command):
            self.told.append(np.array(command))

    env = gym.make("trax_gym/LTurn-v0")
    obs, _ = env.reset(seed=0)
    prior = Prior.from_scenario(env.unwrapped.scenario)
    inner = Listening(prior)
    shield = Shield(inner, prior)
    sent = []
    for _ in range(200):
        action = shield.act(obs)
        sent.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    changed = [a for a in sent if not np.allclose(a, [0.2, 0.0])]
    assert changed and len(inner.told) == len(changed)
    np.testing.assert_allclose(np.array(inner.told), np.array(changed), atol=1e-6)


def test_standing_the_check_starts_from_the_wheels_the_commands_turned():
    """At rest the encoders' curvature is noise (±3.6 1/m on DoubleSharpRight, a full lock of
    the wrong sign): the shield must take the angle its sent commands brought the wheels to.
    After full right lock held past the delay and the slew, that is the right lock; moving, the
    measured curvature is trusted again."""
    prior, shield = _corridor_shield(localize=False)
    steering = prior.profile.steering
    right = float(steering.u2_right_sat)
    lock = float(steering.angle(right, 0.15))
    for _ in range(30):
        phi = shield._steering_angle(0.0, 3.571)
        shield._send(np.array([0.15, right]))
    assert math.isclose(phi, lock, abs_tol=1e-6) and lock < -0.5
    moving = shield._steering_angle(0.3, 0.5)
    assert math.isclose(moving, math.atan(0.5 * prior.profile.geometry.wheelbase))


def test_the_check_starts_from_a_speed_the_chair_cannot_exceed_after_a_kick_from_rest():
    """The encoders' speed is the mean over the last period: a period after u1 = 0.15 from rest
    the chair is faster than it reads. The check's speed bounds the chair's true speed from
    above (here on the fastest ramp the profile allows), and at a steady speed it stays close
    to the measured one."""
    from trax_gym.chair import SimChair

    env = gym.make("trax_gym/StraightCorridor-v0")
    prior = Prior.from_scenario(env.unwrapped.scenario)
    sc = env.unwrapped.scenario
    env.close()
    profile = dataclasses.replace(
        prior.profile,
        acceleration=dataclasses.replace(prior.profile.acceleration, ramp_rate=(1.0, 1.0)),
    )
    chair = SimChair(sc.grid, profile, start_pose=(1.0, 1.0, 0.0))
    chair.reset(seed=0)
    shield = Shield(StraightAhead(prior), prior, ShieldParams(localize=False))
    shield._send(np.array([0.15, 0.0]))
    frame = chair.step(0.15, 0.0)
    measured, true = float(frame.odom_velocity[0]), float(chair.truth().speed)
    assert measured < 0.7 * true  # the mean over the period lags
    assert shield._speed_bound(measured) >= true
    for _ in range(60):  # steady at u1 = 0.15
        shield._send(np.array([0.15, 0.0]))
        frame = chair.step(0.15, 0.0)
    steady = float(frame.odom_velocity[0])
    assert steady <= shield._speed_bound(steady) <= 1.08 * steady
    shield._send(np.array([0.0, 0.0]))  # braking: the bound is the measured speed itself
    assert shield._speed_bound(steady) == steady
    # the ideal profile reaches its speed at once (τ = 0): the bound is that speed
    ideal = dataclasses.replace(prior, profile=load_profile("ideal"))
    instant = Shield(StraightAhead(ideal), ideal, ShieldParams(localize=False))
    instant._send(np.array([0.25, 0.0]))
    assert instant._speed_bound(0.0) == pytest.approx(ideal.profile.speed.steady_speed(0.25))


def test_the_thesis_episode_that_turned_into_the_wall_from_rest_no_longer_does():
    """DoubleSharpRight, dagger+shield, index 0: standing at a wall with the wheels at full
    right lock, the shield read a left turn from the encoders' curvature, passed a start, and
    the chair's right side swung into the wall (10 of 20 runs)."""
    from trax_gym.benchmark.episodes import run_episode

    record = run_episode("DoubleSharpRight", "dagger+shield", 0)
    assert record.outcome != "collision"
    assert record.agent_stats["passed"] > 100


def test_the_shield_takes_the_place_of_a_learned_policys_brake():
    """Behind the shield a policy's brake is dropped (it fired on the shield's replaced
    commands, which its training rollouts never had); ``inner_brake`` keeps it."""
    from trax_gym.rl.agent import PolicyAgent

    env = gym.make("trax_gym/StraightCorridor-v0")
    prior = Prior.from_scenario(env.unwrapped.scenario)
    env.close()
    plain = make_agent("dagger", prior)
    if not isinstance(plain, PolicyAgent) or plain.brake is None:
        pytest.skip("no shipped dagger policy with a brake")

    def policy(agent):
        while not isinstance(agent, PolicyAgent):
            agent = agent.inner
        return agent

    for name in ("dagger+shield", "dagger+loc+shield", "dagger+shield+loc"):
        agent = make_agent(name, prior)
        assert policy(agent).brake is None, name
        assert agent.parameters()["brake"] is None
    kept = Shield(make_agent("dagger", prior), prior, ShieldParams(inner_brake=True))
    assert kept.inner.brake is not None

    class Skittish(PolicyAgent):
        """The shipped dagger with a brake that always fires: it never leaves the start."""

        def __init__(self, prior):
            super().__init__(prior, plain.folder, "skittish")
            self.brake.threshold = 1e-9

    alone, actions, _, arrived = drive("StraightCorridor", Skittish, seed=0)
    assert alone.status is Status.STOPPED and not arrived and actions[-1][0] == 0.0  # braked
    shield, _, collided, arrived = drive(
        "StraightCorridor", lambda prior: Shield(Skittish(prior), prior), seed=0
    )
    assert arrived and not collided and shield.status is Status.DRIVING


class Idle(Agent):
    """Stands still with everything clear: the shield passes every one of its stops."""

    name = "idle"

    def act(self, observation):
        return np.array([0.0, 0.0], dtype=np.float32)


def test_a_chair_that_gets_nowhere_calls_for_help_after_the_progress_timeout():
    """Standing with nothing in the way is not what ``call_for_help_after`` catches (nothing is
    unclear), and without the progress rule the episode would run to its time limit."""
    params = ShieldParams(progress_timeout=5.0)
    shield, actions, collided, arrived = drive(
        "StraightCorridor", lambda p: Shield(Idle(p), p, params), seed=0
    )
    assert shield.status is Status.STOPPED and not arrived and not collided
    hz = load_profile("trax").rates.control_hz
    assert len(actions) == round(5.0 * hz)  # the periods it waited, then the call
    assert shield.stats()["replaced"] == shield.stats()["stopped"] == 0  # all its stops passed


def test_progress_along_the_path_keeps_the_shield_from_calling_for_help():
    """A slow drive that gains the progress distance within each timeout arrives: the rule
    counts metres along the path, not speed."""
    params = ShieldParams(progress_timeout=4.0, progress_distance=0.5)
    shield, _, collided, arrived = drive(
        "StraightCorridor", lambda p: Shield(make_agent("pure-pursuit", p), p, params), seed=0
    )
    assert arrived and not collided and shield.status is Status.DRIVING
