import math

import numpy as np
import pytest

from trax_gym.models import arc_step, odometry_step, tricycle_step, wheel_travel


def test_quarter_circle_worked_by_hand():
    # L = 1, tan φ = 1 → R = 1; V = 1, Ts = π/2 → a quarter turn, chord √2 at 45°.
    pose = tricycle_step([0.0, 0.0, 0.0], 1.0, math.pi / 4, 1.0, math.pi / 2)
    np.testing.assert_allclose(pose, [1.0, 1.0, math.pi / 2], atol=1e-12)


def test_straight_line_when_phi_is_zero():
    pose = tricycle_step([1.0, 2.0, 0.3], 0.5, 0.0, 0.75, 2.0)
    np.testing.assert_allclose(pose, [1.0 + math.cos(0.3), 2.0 + math.sin(0.3), 0.3], atol=1e-12)


@pytest.mark.parametrize("phi", [0.6, 0.2, -0.3, -0.55])
def test_constant_steering_drives_circle_of_radius_L_over_tan_phi(phi):
    L, v, dt = 0.75, 0.3, 0.1
    R = L / math.tan(phi)
    pose = np.zeros(3)
    centre = np.array([0.0, R])
    poses = []
    for _ in range(400):
        pose = tricycle_step(pose, v, phi, L, dt)
        poses.append(pose)
    poses = np.array(poses)
    np.testing.assert_allclose(np.hypot(*(poses[:, :2] - centre).T), abs(R), rtol=1e-10)
    # heading grows by V tan φ / L per second
    assert poses[-1, 2] == pytest.approx(400 * dt * v * math.tan(phi) / L)


def test_tricycle_broadcasts_over_a_batch():
    poses = np.zeros((7, 5, 3))
    phi = np.linspace(-0.5, 0.5, 5)
    out = tricycle_step(poses, 0.3, phi, 0.75, 0.1)
    assert out.shape == (7, 5, 3)
    for j, p in enumerate(phi):
        np.testing.assert_array_equal(out[3, j], tricycle_step(np.zeros(3), 0.3, p, 0.75, 0.1))


def test_wheel_travel_from_counts():
    # (2.1)-(2.2): Δd = n r Δe
    d_r, d_l = wheel_travel(np.array([[1000, 500]]), 1e-3, 0.2, 0.1)
    assert d_r[0] == pytest.approx(0.2) and d_l[0] == pytest.approx(0.05)


@pytest.mark.parametrize("radius", [1.5, -2.0, 40.0])
def test_odometry_is_exact_on_circle_arcs(radius):
    # A sample that turns by Δθ on a circle of radius R: wheels roll (R ± B/2) Δθ.
    B, dth = 0.56, 0.3
    d_r, d_l = (radius + B / 2) * dth, (radius - B / 2) * dth
    if radius < 0:
        dth = -dth
        d_r, d_l = (radius + B / 2) * dth, (radius - B / 2) * dth
    pose = odometry_step([0.0, 0.0, 0.0], d_r, d_l, B)
    expected = [radius * math.sin(dth), radius * (1 - math.cos(dth)), dth]
    np.testing.assert_allclose(pose, expected, atol=1e-12)


def test_odometry_and_tricycle_agree_on_the_same_arc():
    L, B, v, phi, dt = 0.75, 0.56, 0.4, 0.35, 0.2
    omega = v * math.tan(phi) / L  # (2.14)
    d_r, d_l = (v + omega * B / 2) * dt, (v - omega * B / 2) * dt  # from (2.4)-(2.5)
    start = np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(
        odometry_step(start, d_r, d_l, B), tricycle_step(start, v, phi, L, dt), atol=1e-12
    )


def test_arc_step_tiny_turn_matches_straight_limit():
    a = arc_step(np.zeros(3), 1.0, 1e-12)
    np.testing.assert_allclose(a, [1.0, 5e-13, 1e-12], atol=1e-15)
