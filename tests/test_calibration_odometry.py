"""Odometry calibration (thesis §3): radii (3.1)–(3.2), wheel base (3.3), twist (§3.2.4), loop.

The chairs are simulated with true wheel radii and track off their nominal values (the profile's
``truth`` scales); the drives are the scripted ones of trax_gym.calibration.drives, and the fits
read only counts, laser and the known circle radius. Ground truth is used here only to check.
"""

import math

import numpy as np
import pytest

from trax_gym.calibration import drives, rooms
from trax_gym.calibration import odometry as od
from trax_gym.calibration.laser_geometry import match_scans, scan_points, wall_line
from trax_gym.chair import Chair, SimChair
from trax_gym.chair.drive_log import read_drive_log
from trax_gym.vehicle import load_profile


def off_nominal(profile, right, left, track):
    return profile.with_overrides(
        {"truth": {"radius_right_scale": right, "radius_left_scale": left, "track_scale": track}}
    )


def true_values(p):
    w, g, t = p.wheels, p.geometry, p.truth
    return (
        w.radius_right * t.radius_right_scale,
        w.radius_left * t.radius_left_scale,
        g.track * t.track_scale,
    )


def drive_calibration(profile, folder, seed):
    paths = drives.run_calibration_drives(
        profile, folder, seed, progress=False, which=("calibration",)
    )
    return [read_drive_log(p) for p in paths]


@pytest.fixture(scope="module")
def trax():
    return load_profile("trax")


@pytest.mark.parametrize(
    ("right", "left", "track", "seed"),
    [(1.01, 1.02, 1.03, 3), (0.985, 1.012, 0.97, 4)],
)
def test_calibration_recovers_radii_within_0_2_and_track_within_0_5_percent(
    trax, tmp_path, right, left, track, seed
):
    chair = off_nominal(trax, right, left, track)
    cal = od.calibrate(drive_calibration(chair, tmp_path, seed), chair)
    r_true, l_true, b_true = true_values(chair)
    assert cal.after.radius_right == pytest.approx(r_true, rel=0.002)
    assert cal.after.radius_left == pytest.approx(l_true, rel=0.002)
    assert cal.after.track == pytest.approx(b_true, rel=0.005)
    # (3.2) alone, before the twist's refinement, already meets the 0.2 %.
    assert cal.radii.radius_right == pytest.approx(r_true, rel=0.002)
    assert cal.radii.radius_left == pytest.approx(l_true, rel=0.002)
    assert cal.diagnosis_before.culprit == "both"
    assert cal.diagnosis_after.culprit == "neither"
    assert cal.independent  # the twists after were measured on the separate validation laps


@pytest.mark.parametrize(
    ("right", "left", "track", "culprit"),
    [
        (1.015, 0.985, 1.0, "wheel radii"),  # radii 1.5 % off, opposite ways: the same twist
        (1.0, 1.0, 1.03, "wheel base"),  # track 3 % off: opposite twists
        (1.0, 1.0, 1.0, "neither"),
    ],
)
def test_twist_diagnosis_names_the_culprit(trax, tmp_path, right, left, track, culprit):
    """The validation laps of a chair driven with its nominal odometry (§3.2.4)."""
    chair = off_nominal(trax, right, left, track)
    circles = [
        log
        for log in drive_calibration(chair, tmp_path, 7)
        if log.header.meta.get("drive") == "circle"
    ]
    params = od.OdometryParameters.of(chair)
    twists = [od.measure_twist(c, params, chair) for c in circles]
    diag = od.diagnose(twists, 2.0, params.track)
    assert diag.culprit == culprit
    ccw, cw = diag.twist_ccw, diag.twist_cw
    if culprit == "wheel radii":
        assert ccw * cw > 0 and abs(ccw - cw) < 0.2 * abs(ccw + cw)
        # the common twist implies the radii's relative mismatch (ε_r − ε_l = −3 %)
        assert diag.radii_ratio_error == pytest.approx(1 / 1.015 - 1 / 0.985, rel=0.05)
    if culprit == "wheel base":
        assert ccw * cw < 0 and abs(ccw + cw) < 0.05 * abs(ccw - cw)
        assert diag.track_error == pytest.approx(0.03, rel=0.05)


def test_twist_is_measured_against_the_true_heading_change(trax, tmp_path):
    """Odometry heading error over the laps = the twist the laser measured, per lap."""
    chair = off_nominal(trax, 1.01, 1.02, 1.03)
    circles = [
        log
        for log in drive_calibration(chair, tmp_path, 11)
        if log.header.meta.get("drive") == "circle"
    ]
    params = od.OdometryParameters.of(chair)
    for log in circles:
        tw = od.measure_twist(log, params, chair)
        i, j = od.laps_rows(log)
        true_turn = log.truth["pose"][j, 2] - log.truth["pose"][i, 2]
        odo_turn = log.pose[j, 2] - log.pose[i, 2]
        assert tw.per_lap * tw.laps == pytest.approx(odo_turn - true_turn, abs=2e-3)


@pytest.mark.parametrize("name", ["trax_uncalibrated", "off_nominal"])
def test_64_m_loop_end_point_error_after_calibration_is_at_most_0_15_m(trax, tmp_path, name):
    """§3.2.5: the 64 m loop before (the chair's nominal odometry) and after (the calibrated
    profile: same true chair, calibrated odometry). Measured, seed 5: trax_uncalibrated
    0.063 m → 0.008 m; radii +1/+2 %, track +3 %: 5.38 m → 0.008 m."""
    chair = load_profile(name) if name != "off_nominal" else off_nominal(trax, 1.01, 1.02, 1.03)
    cal = od.calibrate(drive_calibration(chair, tmp_path / "cal", 5), chair)
    hall = rooms.loop_hall()
    ends = {}
    for label, profile in (("before", chair), ("after", cal.profile)):
        sim = SimChair(hall.grid, profile, start_pose=hall.start_pose)
        path = tmp_path / f"loop_{label}.jsonl"
        drives.loop_drive(sim, path, profile, drives.truth_guide(sim), rooms.loop_route(), seed=5)
        log = read_drive_log(path)
        ends[label] = (od.end_point_error(log), log.truth["pose"])
    travelled = np.sum(np.hypot(*np.diff(ends["after"][1][:, :2], axis=0).T))
    assert 62.0 < travelled < 68.0
    # the calibrated profile simulates the same physical chair: the same true drive
    np.testing.assert_allclose(ends["after"][1], ends["before"][1], atol=1e-9)
    assert ends["after"][0] <= 0.15
    assert ends["after"][0] < ends["before"][0]


def test_calibrated_profile_keeps_the_true_chair_and_round_trips(trax, tmp_path):
    chair = off_nominal(trax, 1.01, 1.02, 1.03)
    cal = od.calibrated_profile(chair, 0.1718, 0.1735, 0.577)
    assert (cal.wheels.radius_right, cal.wheels.radius_left, cal.geometry.track) == (
        0.1718,
        0.1735,
        0.577,
    )
    np.testing.assert_allclose(true_values(cal), true_values(chair), rtol=1e-12)
    cal.to_yaml(tmp_path / "c.yaml")
    assert load_profile(tmp_path / "c.yaml") == cal


def test_wall_line_ignores_a_phantom_and_finds_distance_and_bearing():
    angles = np.radians(np.arange(-90, 91))
    psi, d = 0.05, 4.0  # the wall's foot 0.05 rad left of the axis, 4 m away
    ranges = np.full(181, 8.0)
    near = np.abs(angles - psi) < math.radians(30)
    ranges[near] = d / np.cos(angles[near] - psi)
    ranges[92] = 1.3  # a phantom return
    line = wall_line(ranges, angles, 8.0)
    assert line.distance == pytest.approx(d, abs=1e-9)
    assert line.angle == pytest.approx(psi, abs=1e-9)


def test_scan_match_recovers_a_small_rotation_in_a_room(trax):
    room = rooms.circle_room()
    sim = SimChair(room.grid, load_profile("ideal"))
    angles = trax.laser.angles
    scans = []
    for pose in ((5.5, 3.5, 1.5708), (5.49, 3.52, 1.5708 + 0.02)):
        sim.reset(seed=0, pose=pose)
        scans.append(scan_points(sim.frame.laser_ranges, angles, 8.0))
    rot, _ = match_scans(scans[0], scans[1])
    assert rot == pytest.approx(0.02, abs=1e-3)


class PlainChair(Chair):
    """A chair that is not a SimChair (as the hardware backend will be): frames only."""

    def __init__(self, inner):
        self.inner = inner

    @property
    def control_period(self):
        return self.inner.control_period

    def reset(self, *, seed=None, pose=None):
        return self.inner.reset(seed=seed, pose=pose)

    def apply_controls(self, u1, u2):
        self.inner.apply_controls(u1, u2)

    def advance(self):
        return self.inner.advance()


def test_wall_drive_runs_on_any_chair_and_its_log_has_no_truth(trax, tmp_path):
    chair = off_nominal(trax, 1.01, 1.02, 1.03)
    room = rooms.wall_room()
    plain = PlainChair(SimChair(room.grid, chair, start_pose=room.start_pose))
    drives.wall_drive(plain, tmp_path / "wall.jsonl", chair, seed=2)
    log = read_drive_log(tmp_path / "wall.jsonl")
    assert log.truth is None and log.header.source == "PlainChair"
    fit = od.fit_wheel_radii([log], chair)
    r_true, l_true, _ = true_values(chair)
    assert fit.radius_right == pytest.approx(r_true, rel=0.002)
    assert fit.radius_left == pytest.approx(l_true, rel=0.002)
    assert fit.distance > 6.0
