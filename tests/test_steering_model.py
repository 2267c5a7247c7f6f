import dataclasses
import math

import numpy as np
import pytest

from trax_gym.models import TansigSide


@pytest.fixture
def model(trax):
    return trax.steering


def tansig(h):  # (4.4)
    return 2.0 / (1.0 + math.exp(-2.0 * h)) - 1.0


def test_piece_is_a_scaled_shifted_tansig():
    # (4.5) = C1 tansig(C2 (u2 - C3)) + C1 + C4
    side = TansigSide(c1=0.4, c2=25.0, c3=0.05, c4=-0.1)
    for u in (0.0, 0.03, 0.05, 0.08):
        assert side.angle(u) == pytest.approx(0.4 * tansig(25.0 * (u - 0.05)) + 0.4 - 0.1)
    # at the centre: 2 C1 / 2 + C4
    assert side.angle(0.05) == pytest.approx(0.3)


def test_dead_band_gives_zero(model):
    np.testing.assert_array_equal(model.angle(np.array([-0.0099, -0.005, 0.0, 0.005, 0.0099])), 0.0)


def test_saturation(model):
    assert model.angle(0.09) == pytest.approx(model.phi_left_max)
    np.testing.assert_allclose(model.angle([0.1, 0.5, 1.0]), model.phi_left_max)
    np.testing.assert_allclose(model.angle([-0.11, -0.2, -1.0]), model.phi_right_max)
    assert model.phi_left_max == pytest.approx(0.60, abs=1e-9)
    assert model.phi_right_max == pytest.approx(-0.55, abs=1e-9)


def test_negative_u2_turns_right(model):
    assert model.angle(-0.05) < 0 < model.angle(0.05)


@pytest.mark.parametrize("join", [-0.11, -0.01, 0.01, 0.09])
def test_continuous_at_the_joins(model, join):
    eps = 1e-7
    below, above = model.angle(join - eps), model.angle(join + eps)
    assert abs(float(above) - float(below)) < 1e-4


def test_monotone_between_saturations(model):
    u = np.linspace(-0.2, 0.2, 4001)
    assert np.all(np.diff(model.angle(u)) >= -1e-12)


def test_inverse_round_trips(model):
    # (φ = 0 is the whole dead band, so its inverse is u2 = 0: stay just inside the pieces)
    u2 = np.concatenate((np.linspace(-0.11, -0.0101, 50), np.linspace(0.0101, 0.09, 50)))
    np.testing.assert_allclose(model.u2_for_angle(model.angle(u2)), u2, atol=1e-9)
    phi = np.linspace(model.phi_right_max, model.phi_left_max, 101)
    np.testing.assert_allclose(model.angle(model.u2_for_angle(phi)), phi, atol=1e-9)
    assert model.u2_for_angle(0.0) == 0.0
    # beyond full lock: the saturation threshold
    assert model.u2_for_angle(1.0) == pytest.approx(0.09)
    assert model.u2_for_angle(-1.0) == pytest.approx(-0.11)


def test_cross_coupling_needs_more_u2_at_higher_speed(model):
    assert model.u1_coupling > 0
    at_ref = float(model.angle(0.04, 0.15))
    faster = float(model.angle(0.04, 0.25))
    slower = float(model.angle(0.04, 0.10))
    assert slower > at_ref > faster > 0
    # inverse at the same u1 undoes it
    for u1 in (0.10, 0.15, 0.25):
        assert model.angle(model.u2_for_angle(0.3, u1), u1) == pytest.approx(0.3)
    off = dataclasses.replace(model, u1_coupling=0.0)
    assert off.angle(0.04, 0.25) == pytest.approx(at_ref)


def test_nan_command_keeps_wheels_straight(model):
    assert model.angle(np.nan) == 0.0


def test_through_builds_a_continuous_piece():
    side = TansigSide.through(u2_zero=0.01, u2_sat=0.09, phi_sat=0.6, steepness=25, centre=0.05)
    assert side.angle(0.01) == pytest.approx(0.0, abs=1e-12)
    assert side.angle(0.09) == pytest.approx(0.6)


def test_inverse_at_the_dead_band_edge_survives_float32(model):
    for phi in (1e-4, -1e-4):
        u2 = np.float32(model.u2_for_angle(phi))
        assert abs(float(u2)) >= model.dead_band  # still outside the dead band
        assert np.sign(float(u2)) == np.sign(phi)
