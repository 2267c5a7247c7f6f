import math

import numpy as np
import pytest

from trax_gym.config import ConfigError
from trax_gym.models import SpeedModel

MODEL = SpeedModel(a1=-3.59, a2=15.9)


def test_values_worked_by_hand():
    # (4.2): exp(-3.59 + 15.9 * 0.15) = exp(-1.205)
    assert MODEL.steady_speed(0.15) == pytest.approx(0.299692, abs=1e-6)
    assert MODEL.steady_speed(0.10) == pytest.approx(math.exp(-2.0))
    assert MODEL.steady_speed(0.20) == pytest.approx(math.exp(-3.59 + 3.18))


def test_below_threshold_the_chair_stands():
    assert MODEL.steady_speed(0.0999) == 0.0
    assert MODEL.steady_speed(-0.5) == 0.0
    assert MODEL.steady_speed(0.10) > 0.13


def test_saturates_above_029():
    v_sat = math.exp(-3.59 + 15.9 * 0.29)
    assert MODEL.steady_speed(0.29) == pytest.approx(v_sat)
    np.testing.assert_allclose(MODEL.steady_speed([0.30, 0.5, 1.0]), v_sat)
    assert MODEL.max_speed == pytest.approx(v_sat)


def test_broadcasts_over_batch_and_is_monotone():
    u1 = np.linspace(0.0, 0.4, 400).reshape(4, 100)
    v = MODEL.steady_speed(u1)
    assert v.shape == (4, 100)
    assert np.all(np.diff(v.ravel()) >= 0)


def test_nan_command_means_standing():
    assert MODEL.steady_speed(np.nan) == 0.0


def test_inverse_round_trip():
    for u1 in (0.10, 0.15, 0.22, 0.29):
        assert MODEL.u1_for_speed(float(MODEL.steady_speed(u1))) == pytest.approx(u1)
    with pytest.raises(ConfigError, match="must lie in"):
        MODEL.u1_for_speed(5.0)


def test_bad_parameters_rejected():
    with pytest.raises(ConfigError, match="u1_sat"):
        SpeedModel(a1=-3.59, a2=15.9, u1_stop=0.3, u1_sat=0.29)
    with pytest.raises(ConfigError, match="a2"):
        SpeedModel(a1=-3.59, a2=-1.0)
