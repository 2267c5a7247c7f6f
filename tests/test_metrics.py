"""Each benchmark metric on hand-made data, against its formula."""

import math

import numpy as np
import pytest

from trax_gym.benchmark import metrics


def test_path_length_of_a_hand_made_trace():
    assert metrics.path_length([[0, 0], [3, 4], [3, 10]]) == pytest.approx(11.0)
    assert metrics.path_length([[1, 1]]) == 0.0


def test_cross_track_rms_and_max():
    dl = [0.1, -0.3, 0.2, 0.0]
    assert metrics.rms(dl) == pytest.approx(math.sqrt((0.01 + 0.09 + 0.04) / 4))
    assert metrics.max_abs(dl) == pytest.approx(0.3)
    assert metrics.rms([]) == 0.0 and metrics.max_abs([]) == 0.0


def test_u2_smoothness_is_the_rms_rate():
    # steps of 0.02 every 0.1 s → rate 0.2 /s
    assert metrics.u2_smoothness([0.0, 0.02, 0.04, 0.06], 0.1) == pytest.approx(0.2)
    assert metrics.u2_smoothness([0.05] * 10, 0.1) == 0.0
    assert metrics.u2_smoothness([0.0, 0.1, 0.0, 0.1], 0.1) > metrics.u2_smoothness(
        [0.0, 0.0, 0.1, 0.1], 0.1
    )


def test_barn_score_clips_the_actual_time():
    ot = metrics.optimal_time(12.0)  # 40 s at 0.30 m/s
    assert ot == pytest.approx(40.0)
    assert metrics.barn_score(True, 50.0, ot) == pytest.approx(0.5)  # faster than 2 OT
    assert metrics.barn_score(True, 120.0, ot) == pytest.approx(40.0 / 120.0)
    assert metrics.barn_score(True, 1000.0, ot) == pytest.approx(1 / 8)
    assert metrics.barn_score(False, 50.0, ot) == 0.0


def test_iqm_drops_the_outer_quarters():
    assert metrics.iqm([1, 2, 3, 4, 100, -50, 3, 2]) == pytest.approx(np.mean([2, 2, 3, 3]))
    assert metrics.iqm([5.0]) == 5.0
    assert math.isnan(metrics.iqm([]))


def test_bootstrap_ci_brackets_the_statistic_and_is_seeded():
    rng = np.random.default_rng(1)
    values = rng.normal(10.0, 1.0, 200)
    lo, hi = metrics.bootstrap_ci(values)
    assert lo < metrics.iqm(values) < hi and hi - lo < 0.6
    assert metrics.bootstrap_ci(values) == (lo, hi)
    assert metrics.bootstrap_ci([1.0, 1.0, 1.0]) == (1.0, 1.0)
