"""The pymunk world and SimChair: contacts, closed forms, odometry, seeding, bad input."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import box_ranges, room

from trax_gym.chair import ControlError, SimChair
from trax_gym.config import ConfigError
from trax_gym.maps import GridMap
from trax_gym.sim import Obstacle, merge_rectangles
from trax_gym.vehicle import load_profile


def drive(chair, u1, u2, seconds):
    frames = [chair.step(u1, u2) for _ in range(round(seconds / chair.control_period))]
    return frames


def test_straight_drive_down_a_corridor_touches_nothing(corridor, ideal):
    chair = SimChair(corridor, ideal, start_pose=(1.0, 0.8, 0.0))
    chair.reset(seed=0)
    contacts = []
    for _ in range(400):  # 40 s at 0.30 m/s
        chair.step(0.15, 0.0)
        contacts += chair.truth().contacts
    assert contacts == []
    x, y, th = chair.truth().pose
    dt = 1.0 / ideal.rates.physics_hz  # the chassis follows one physics step late
    assert x == pytest.approx(1.0 + (40.0 - dt) * float(ideal.speed.steady_speed(0.15)), rel=1e-9)
    assert (y, th) == pytest.approx((0.8, 0.0), abs=1e-9)


def test_drive_into_a_wall_reports_the_contact_where_and_when(ideal):
    g = room(120, 60, 0.05)  # inner face of the right wall at x = 5.95
    chair = SimChair(g, ideal, start_pose=(3.0, 1.5, 0.0))
    chair.reset(seed=0)
    front = ideal.geometry.front
    v = float(ideal.speed.steady_speed(0.15))
    contacts = []
    for _ in range(200):
        chair.step(0.15, 0.0)
        contacts += chair.truth().contacts
    assert contacts, "the chair should have hit the wall"
    first = contacts[0]
    assert first.other == "wall"
    assert first.x == pytest.approx(5.95, abs=0.01)
    assert abs(first.y - 1.5) <= ideal.geometry.width / 2 + 1e-6
    dt = 1.0 / ideal.rates.physics_hz  # one step of lag, then detected within a step
    assert first.time == pytest.approx((5.95 - front - 3.0) / v + 1.5 * dt, abs=0.5 * dt + 1e-9)
    # and the wall holds the chair: the front never passes the wall's face
    assert chair.truth().pose[0] + front <= 5.95 + 0.01


@pytest.mark.parametrize("u2", [0.05, -0.06, 0.09])
def test_constant_steering_drives_a_circle_of_radius_L_over_tan_phi(ideal, u2):
    g = room(300, 300, 0.05)
    chair = SimChair(g, ideal, start_pose=(7.5, 7.5, 0.0))
    chair.reset(seed=0)
    phi = float(ideal.steering.angle(u2))
    radius = ideal.geometry.wheelbase / math.tan(phi)
    poses = []
    for _ in range(150):
        chair.step(0.15, u2)
        poses.append(chair.truth().pose)
    poses = np.array(poses)
    centre = np.array([7.5, 7.5 + radius])
    np.testing.assert_allclose(np.hypot(*(poses[:, :2] - centre).T), abs(radius), rtol=1e-7)


def test_odometry_is_exact_with_the_ideal_profile(ideal):
    g = room(300, 300, 0.05)
    chair = SimChair(g, ideal, start_pose=(7.5, 5.0, 0.3))
    chair.reset(seed=0)
    for u2 in (0.0, 0.05, -0.08, 0.03, 0.0):
        for _ in range(40):
            frame = chair.step(0.15, u2)
            np.testing.assert_allclose(frame.odom_pose, chair.truth().pose, atol=1e-8)


def test_odometry_drifts_when_true_radii_differ_from_nominal():
    trax = load_profile("trax_uncalibrated")
    assert trax.truth.radius_right_scale != trax.truth.radius_left_scale
    g = room(400, 100, 0.05)
    chair = SimChair(g, trax, start_pose=(1.5, 2.5, 0.0))
    chair.reset(seed=3)
    frames = drive(chair, 0.15, 0.0, 30.0)
    err = np.hypot(*(frames[-1].odom_pose[:2] - chair.truth().pose[:2]))
    assert err > 0.05
    # and the error comes from the radii: with them true (trax otherwise) it vanishes
    exact = trax.with_overrides(
        {"truth": {"radius_right_scale": 1.0, "radius_left_scale": 1.0, "track_scale": 1.0}}
    )
    chair = SimChair(g, exact, start_pose=(1.5, 2.5, 0.0))
    chair.reset(seed=3)
    frames = drive(chair, 0.15, 0.0, 30.0)
    assert np.hypot(*(frames[-1].odom_pose[:2] - chair.truth().pose[:2])) < 1e-3


def test_measured_velocity_and_encoder_counts(ideal):
    g = room(300, 300, 0.05)
    chair = SimChair(g, ideal, start_pose=(7.5, 5.0, 0.0))
    chair.reset(seed=0)
    frame = drive(chair, 0.15, 0.05, 3.0)[-1]
    v = float(ideal.speed.steady_speed(0.15))
    phi = float(ideal.steering.angle(0.05))
    assert frame.odom_velocity[0] == pytest.approx(v, rel=1e-6)
    assert frame.curvature == pytest.approx(math.tan(phi) / ideal.geometry.wheelbase, rel=1e-6)
    # counts: the right wheel rolls (R + B/2)·Δθ, in counts of n·r
    w, B = ideal.wheels, ideal.geometry.track
    radius = ideal.geometry.wheelbase / math.tan(phi)
    dth = chair.truth().pose[2]
    expected = np.array([(radius + B / 2) * dth, (radius - B / 2) * dth]) / (
        w.radius_right * w.rad_per_count
    )
    np.testing.assert_allclose(frame.encoder_counts, expected, rtol=1e-8)


def test_laser_ranges_in_a_room_and_the_chair_never_sees_itself(ideal):
    # Laser mounted at the middle of the footprint: any self-return would read < 0.6 m.
    centre = ideal.with_overrides({"geometry": {"laser_x": 0.3}})
    g = room(100, 80, 0.05)  # free [0.05, 4.95] x [0.05, 3.95]
    chair = SimChair(g, centre, start_pose=(2.0, 2.0, 0.0))
    frame = chair.reset(seed=0)
    lx, ly, lth = chair.laser_pose()
    expected = box_ranges(lx, ly, lth + centre.laser.angles, (0.05, 4.95, 0.05, 3.95))
    np.testing.assert_allclose(frame.laser_ranges, expected, atol=1e-7)
    assert frame.laser_ranges.min() > 1.9


def test_same_seed_identical_frames_different_seed_different_drive(trax, corridor):
    def run(seed):
        chair = SimChair(corridor, trax, start_pose=(1.0, 0.8, 0.0))
        frames = [chair.reset(seed=seed)]
        for k in range(60):
            frames.append(chair.step(0.15 + 0.05 * (k > 30), 0.02 * math.sin(k / 5)))
        return frames, chair.truth()

    a, ta = run(5)
    b, tb = run(5)
    assert all(fa == fb for fa, fb in zip(a, b))
    np.testing.assert_array_equal(ta.pose, tb.pose)
    c, tc = run(6)
    assert tc.drive.speed_factor != ta.drive.speed_factor
    assert not np.array_equal(a[-1].laser_ranges, c[-1].laser_ranges)


def test_non_finite_controls_are_never_applied(ideal, corridor):
    twin = [SimChair(corridor, ideal, start_pose=(1.0, 0.8, 0.0)) for _ in range(2)]
    for chair in twin:
        chair.reset(seed=1)
        chair.step(0.15, 0.02)
    for bad in (math.nan, math.inf, -math.inf, "fast", None):
        with pytest.raises(ControlError, match=r"u1"):
            twin[0].apply_controls(bad, 0.0)
        with pytest.raises(ControlError, match=r"u2"):
            twin[0].apply_controls(0.1, bad)
    a, b = twin[0].advance(), twin[1].advance()  # both still under (0.15, 0.02)
    assert a == b


def test_start_pose_in_a_wall_is_rejected(ideal, corridor):
    chair = SimChair(corridor, ideal, start_pose=(1.0, 0.1, 0.0))
    with pytest.raises(ConfigError, match=r"start_pose.*overlaps"):
        chair.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"before reset"):
        chair.advance()


def test_walls_are_few_merged_shapes_covering_exactly_the_occupied_cells(corridor):
    rects = merge_rectangles(corridor.occupied)
    cover = np.zeros(corridor.shape, dtype=int)
    for r0, r1, c0, c1 in rects:
        cover[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(cover, corridor.occupied.astype(int))
    assert len(rects) <= 4 < corridor.occupied.sum()


def test_obstacles_seen_touched_and_pushed(ideal):
    g = room(200, 80, 0.05)
    box = Obstacle(kind="box", x=5.0, y=2.0, length=0.4, width=0.6, movable=True, mass=10.0)
    post = Obstacle(kind="circle", x=8.0, y=3.2, radius=0.2)
    chair = SimChair(g, ideal, start_pose=(2.0, 2.0, 0.0), obstacles=(box, post))
    frame = chair.reset(seed=0)
    mid = ideal.laser.beams // 2
    assert frame.laser_ranges[mid] == pytest.approx(
        5.0 - 0.2 - (2.0 + ideal.geometry.laser_x), abs=1e-7
    )
    touched = []
    for _ in range(150):
        chair.step(0.15, 0.0)
        touched += [c.other for c in chair.truth().contacts]
    assert "obstacle:0" in touched
    moved = chair.world.obstacle_poses()
    assert moved[0, 0] > 5.5  # pushed ahead
    np.testing.assert_array_equal(moved[1], [8.0, 3.2, 0.0])  # the post stays


def test_map_with_rotated_origin_world_is_consistent(ideal):
    g = GridMap.from_occupancy(room(100, 60, 0.05).occupied, 0.05, origin=(3.0, -2.0, math.pi / 2))
    start = (*g.to_world(np.array([1.5, 1.5])), math.pi / 2)
    chair = SimChair(g, ideal, start_pose=start)
    frame = chair.reset(seed=0)
    # facing along the map's x axis: the far wall is 4.95 − 1.5 − laser_x ahead
    mid = ideal.laser.beams // 2
    assert frame.laser_ranges[mid] == pytest.approx(4.95 - 1.5 - ideal.geometry.laser_x, abs=1e-6)
    for _ in range(200):
        chair.step(0.15, 0.0)
    assert chair.truth().contacts, "drove into the rotated map's wall"
    assert dataclasses.is_dataclass(chair.truth())
