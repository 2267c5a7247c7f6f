import math

import pytest
import yaml

from trax_gym.config import ConfigError
from trax_gym.vehicle import VehicleProfile, available_profiles, load_profile


def test_shipped_profiles():
    assert {"trax", "trax_uncalibrated", "ideal"} <= set(available_profiles())
    # the uncalibrated chair differs from trax only in its systematic odometry errors
    raw = load_profile("trax_uncalibrated").to_mapping()
    cal = load_profile("trax").to_mapping()
    assert {k for k in raw if raw[k] != cal[k]} == {"name", "description", "truth"}


def test_trax_carries_the_thesis_values(trax):
    assert trax.speed.u1_stop == 0.10 and trax.speed.u1_sat == 0.29
    assert trax.speed.steady_speed(0.15) == pytest.approx(0.30, abs=0.01)  # §4.2.1
    assert trax.steering.dead_band == 0.01
    assert (trax.steering.u2_right_sat, trax.steering.u2_left_sat) == (-0.11, 0.09)
    assert trax.laser.beams == 181 and trax.laser.fov == pytest.approx(math.pi)
    assert trax.rates.encoder_hz == 250
    r_min = trax.geometry.wheelbase / math.tan(trax.steering.phi_left_max)
    assert 0.9 < r_min < 1.3  # a turning radius around 1 m


def test_ideal_switches_every_error_source_off(ideal):
    t = ideal.truth
    assert (t.radius_right_scale, t.radius_left_scale, t.track_scale, t.slip_std) == (1, 1, 1, 0)
    assert ideal.speed_spread.steady_speed_factor == (1.0, 1.0)
    assert ideal.turn_slowdown.max_drop == 0
    assert ideal.steering.delay == 0 and ideal.steering.drift_std == 0
    assert ideal.steering.u1_coupling == 0 and math.isinf(ideal.steering.slew_rate)
    assert ideal.laser.range_noise_std == 0 and ideal.laser.phantom_probability == 0


def test_yaml_round_trip(tmp_path, trax, ideal):
    for profile in (trax, ideal):
        path = tmp_path / f"{profile.name}.yaml"
        profile.to_yaml(path)
        assert VehicleProfile.from_yaml(path) == profile


def test_unknown_key_is_rejected_with_file_field_and_hint(tmp_path, trax):
    data = trax.to_mapping()
    data["steering"]["slew_rat"] = 1.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        VehicleProfile.from_yaml(path)
    msg = str(err.value)
    assert "bad.yaml" in msg and "steering.slew_rat" in msg and "did you mean 'slew_rate'" in msg


def test_bad_value_names_field_and_value(tmp_path, trax):
    data = trax.to_mapping()
    data["laser"]["max_range"] = -3.0
    path = tmp_path / "neg.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(
        ConfigError, match=r"neg.yaml: field 'laser.max_range': must be > 0 \(got -3.0\)"
    ):
        VehicleProfile.from_yaml(path)


def test_missing_key_and_wrong_type(trax):
    data = trax.to_mapping()
    del data["wheels"]["gear_ratio"]
    with pytest.raises(ConfigError, match=r"wheels.gear_ratio.*missing"):
        VehicleProfile.from_mapping(data)
    data = trax.to_mapping()
    data["rates"]["physics_hz"] = "fast"
    with pytest.raises(ConfigError, match=r"rates.physics_hz.*must be a number"):
        VehicleProfile.from_mapping(data)


def test_rates_must_divide(trax):
    with pytest.raises(ConfigError, match=r"rates.physics_hz.*whole multiple"):
        trax.with_overrides({"rates": {"physics_hz": 55.0}})


def test_overrides(trax):
    p = trax.with_overrides({"truth": {"slip_std": 0.02}})
    assert p.truth.slip_std == 0.02 and p.speed == trax.speed
    with pytest.raises(ConfigError, match=r"truth.slipstd.*did you mean"):
        trax.with_overrides({"truth": {"slipstd": 0.02}})


def test_unknown_profile_name_lists_shipped():
    with pytest.raises(ConfigError, match=r"shipped profiles are"):
        load_profile("nope")
