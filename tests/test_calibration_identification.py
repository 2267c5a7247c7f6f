"""Identification (thesis §4) of a simulated chair whose true constants differ from `trax`.

The true chair: A1 = −3.80, A2 = 16.3 (nominal −3.59, 15.9: 14 % slower at u1 = 0.15); left lock
0.46 rad reached at u2 = 0.08, right lock −0.48 rad at u2 = −0.12 (nominal 0.60 / −0.55 at
0.09 / −0.11); cross-coupling k = 3 (nominal 2). Everything else — per-drive speed factor ±7 %,
acceleration phase, turn slow-down, steering delay, slew and drift — as in `trax`.
"""

import numpy as np
import pytest

from trax_gym.calibration import drives, rooms
from trax_gym.calibration import identification as idf
from trax_gym.chair import SimChair
from trax_gym.chair.drive_log import read_drive_log
from trax_gym.models.steering import TansigSide
from trax_gym.vehicle import load_profile


def _side(s):
    return {"c1": s.c1, "c2": s.c2, "c3": s.c3, "c4": s.c4}


@pytest.fixture(scope="module")
def nominal():
    return load_profile("trax")


@pytest.fixture(scope="module")
def true_chair(nominal):
    left = TansigSide.through(u2_zero=0.01, u2_sat=0.08, phi_sat=0.46, steepness=22.0, centre=0.045)
    right = TansigSide.through(
        u2_zero=-0.01, u2_sat=-0.12, phi_sat=-0.48, steepness=18.0, centre=-0.065
    )
    return nominal.with_overrides(
        {
            "speed": {"a1": -3.80, "a2": 16.3},
            "steering": {
                "left": _side(left),
                "right": _side(right),
                "u2_left_sat": 0.08,
                "u2_right_sat": -0.12,
                "u1_coupling": 3.0,
            },
        }
    )


@pytest.fixture(scope="module")
def logs(true_chair, tmp_path_factory):
    folder = tmp_path_factory.mktemp("identification")
    paths = drives.run_calibration_drives(
        true_chair, folder, 5, progress=False, which=("identification", "validation")
    )
    return [read_drive_log(p) for p in paths]


@pytest.fixture(scope="module")
def result(logs, nominal):
    # The chair's odometry is the nominal one (truth scales ~1e-4 off): no calibration needed.
    return idf.identify(logs, nominal)


def _true_factors(result, true_chair):
    """Each speed drive's true factor f_d: the true steady speed over the model's, from truth."""
    out = []
    sigs = sorted({p.drive for p in result.speed.points})
    for d in sigs:
        pts = [p for p in result.speed.points if p.drive == d and p.speed > 0.02]
        out.append(np.median([p.speed / float(true_chair.speed.steady_speed(p.u1)) for p in pts]))
    return np.array(out)


def test_speed_model_constants_are_recovered(result, true_chair):
    """Tolerances from the noise. The drives' steady speeds differ by the per-drive factor
    f ~ U[0.93, 1.07]; the fit removes it per drive (Σ ln f_d = 0), so A1 keeps the sample mean of
    ln f over the n = 9 drives: std(ln f) = 0.14/√12 ≈ 0.040, /√9 → 0.013; 3σ = 0.040. A2 comes
    from within-drive variation: the odometry speed noise is ~1e-4 relative and the residual
    acceleration lag in the 1.5 s windows is < 0.5 % of a step's jump at the top levels, a slope
    bias < 0.5 % / 0.2 in u1 → ±0.1 (0.6 %). u1_stop is exact to the sweep's step (0.01) and
    u1_sat is fitted from the plateau's level: ±0.005."""
    m, t = result.speed.model, true_chair.speed
    n = len(result.speed.factors)
    assert n == 9
    assert m.a1 == pytest.approx(t.a1, abs=3 * 0.14 / np.sqrt(12) / np.sqrt(n))
    assert m.a2 == pytest.approx(t.a2, abs=0.1)
    assert m.u1_stop == pytest.approx(t.u1_stop, abs=1e-9)
    assert m.u1_sat == pytest.approx(t.u1_sat, abs=0.005)
    assert result.speed.saturated


def test_drive_to_drive_spread_is_recovered(result, true_chair):
    """The fitted per-drive factors match the true ones up to their common (geometric) mean,
    within 0.5 % (the steady-speed windows' residual lag); the profile's interval covers them."""
    fitted = np.array(result.speed.factors)
    true = _true_factors(result, true_chair)
    true = true / np.exp(np.mean(np.log(true)))
    np.testing.assert_allclose(fitted, true, rtol=0.005)
    lo, hi = result.speed.spread
    assert lo <= fitted.min() and fitted.max() <= hi
    assert 0.10 < hi - lo < 0.25  # true interval width 0.14


def test_acceleration_phase_is_classified_and_its_constants_recovered(nominal, tmp_path):
    """Steps from rest; each drive's draw is read from the simulated chair. τ within 10 % (the
    frame averages of V and the chassis' one-step lag); ramp rate within 10 % where the ramp
    lasts ≥ 5 frames (u1 ≥ 0.14)."""
    field = rooms.open_field()
    for u1, seed in ((0.14, 1), (0.18, 2), (0.22, 3), (0.30, 4)):
        chair = SimChair(field.grid, nominal, start_pose=field.start_pose)
        path = tmp_path / f"acc_{u1}.jsonl"
        drives.acceleration_drive(chair, path, nominal, u1=u1, seed=seed)
        fit = idf.fit_acceleration(idf.signals(read_drive_log(path), None))
        if u1 < nominal.acceleration.linear_below_u1:
            assert fit.kind == "linear"
            assert fit.ramp_rate == pytest.approx(chair.drive.ramp_rate, rel=0.10)
        else:
            assert fit.kind == "first order"
            assert fit.time_constant == pytest.approx(chair.drive.time_constant, rel=0.10)


def test_identified_acceleration_section(result, nominal):
    acc = result.profile.acceleration
    assert acc.linear_below_u1 == pytest.approx(0.20)
    lo, hi = nominal.acceleration.time_constant
    assert acc.time_constant[0] < hi and acc.time_constant[1] > lo


def test_steering_model_is_recovered(result, true_chair):
    """Tolerances from the noise. Outside the dead band there is no drift; φ = arctan(ωL/V) from
    the counts is exact to ~1e-4 rad; the delay (0.2 s) and slew (0.8 rad/s) are over within
    0.5 s of a 2 s hold, and what lag is left cancels between the out and back passes. So the
    curve should match to a few mrad: the test allows 0.01 rad (the drift std) over the whole
    u2 range at u1 = 0.15 and 0.10. The saturation points are exact to the sweep's 0.01 step; the
    dead band (where the fitted pieces reach φ = 0) within 0.002; the coupling k within 10 %."""
    m, t = result.steering.model, true_chair.steering
    u2 = np.linspace(-0.16, 0.14, 301)
    for u1 in (0.15, 0.10):
        assert np.abs(m.angle(u2, u1) - t.angle(u2, u1)).max() < 0.01
    assert m.u2_left_sat == pytest.approx(0.08, abs=1e-9)
    assert m.u2_right_sat == pytest.approx(-0.12, abs=1e-9)
    assert m.dead_band == pytest.approx(t.dead_band, abs=0.002)
    assert m.phi_left_max == pytest.approx(t.phi_left_max, abs=0.01)
    assert m.phi_right_max == pytest.approx(t.phi_right_max, abs=0.01)
    assert m.u1_coupling == pytest.approx(t.u1_coupling, rel=0.10)
    assert m.drift_std == pytest.approx(t.drift_std, rel=0.6)  # from ~10 straight holds


def test_identified_profile_predicts_held_out_drives_better_than_the_nominal(
    result, logs, nominal, true_chair, tmp_path
):
    """Planner-style open-loop predictions 3 s ahead on the random drives (not fitted): RMS
    position error. Measured, seed 5 (75 starts): nominal trax 0.292 m, identified 0.160 m, the
    true constants themselves 0.158 m (the rest is what no constant fixes: per-drive speed factor,
    turn slow-down, steering delay and slew, drift)."""
    held = [log for log in logs if log.header.meta["drive"] == "random"]
    e_nominal = idf.rms(idf.prediction_errors(held, nominal))
    e_identified = idf.rms(idf.prediction_errors(held, result.profile))
    e_true = idf.rms(idf.prediction_errors(held, true_chair))
    assert e_identified < 0.75 * e_nominal
    assert e_identified < 1.15 * e_true
    # the written profile loads back and simulates
    path = tmp_path / "identified.yaml"
    result.profile.to_yaml(path)
    back = load_profile(path)
    assert back == result.profile
    field = rooms.open_field()
    SimChair(field.grid, back, start_pose=field.start_pose).reset(seed=0)
