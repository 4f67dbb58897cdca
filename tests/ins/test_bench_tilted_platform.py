"""Case (a) of the bench on the tilted platform: the gravity leak's error and the magnetometer calibration."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from groundstation import bench_ins as bench

REPO = Path(__file__).resolve().parents[2]


def case_a(tilt, seconds=14.0, azimuth=60.0):
    case = next(c for c in bench.bench_cases(axis_tilt_deg=tilt) if c.case == "a")
    case.scenario["axis_tilt_azimuth_deg"] = azimuth
    case.filters = [f for f in case.filters if f[0] == "thesis"]
    case.duration_s = seconds
    return case


def end_of_second_errors(run, track, tau=0.9):
    """INS minus truth position (m) at ``tau`` s after each whole-second encoder fix, after the warm-up."""
    out = []
    for (t, x, y, *_rest) in run.truth:
        if t >= bench.WARMUP_S and abs((t % 1.0) - tau) < 0.011:
            i = int(np.searchsorted(track.t, t, side="right")) - 1
            r = track.rows[i]
            out.append((r[4] - x, r[5] - y))
    return np.array(out)


@pytest.fixture(scope="module")
def runs():
    return {tilt: bench.run_case(case_a(tilt), seed=1, link_profile=None) for tilt in (0.0, 0.5)}


def test_tilt_error_points_uphill_every_second_and_is_reset_by_each_fix(runs):
    e = end_of_second_errors(runs[0.5], runs[0.5].tracks[0])
    assert len(e) >= 8
    mean = e.mean(axis=0)
    # systematic: the same room direction every second (uphill: the INS takes the accelerometers'
    # g sin(tilt) toward uphill for motion), not a random walk
    assert np.linalg.norm(mean) > 0.8 * math.sqrt(np.mean(np.sum(e ** 2, axis=1)))
    ang = math.degrees(math.atan2(mean[1], mean[0]))
    assert abs(math.remainder(ang - 60.0, 360.0)) < 35.0
    # and reset by the fix: just after each second it is a fraction of just before
    late = np.sqrt(np.mean(np.sum(e ** 2, axis=1)))
    early = end_of_second_errors(runs[0.5], runs[0.5].tracks[0], tau=0.1)
    assert np.sqrt(np.mean(np.sum(early ** 2, axis=1))) < 0.35 * late
    # without the tilt the end-of-second error is noise: no preferred direction
    e0 = end_of_second_errors(runs[0.0], runs[0.0].tracks[0])
    assert np.linalg.norm(e0.mean(axis=0)) < 0.6 * math.sqrt(np.mean(np.sum(e0 ** 2, axis=1)))


def test_tilt_raises_velocity_and_position_error_heading_and_rate_untouched(runs):
    s0 = runs[0.0].score(runs[0.0].tracks[0])
    s5 = runs[0.5].score(runs[0.5].tracks[0])
    # a room-fixed acceleration error f = g sin(tilt) that each 1 s fix restarts gives rms f / sqrt(3) in
    # velocity and f / (2 sqrt(5)) in position; the filter's body-frame bias corrections at each fix
    # (turned away by the spin within the second) add to it, up to about twice
    f = 9.80665 * math.sin(math.radians(0.5))
    v_pred, r_pred = 100 * f / math.sqrt(3.0), 100 * f / (2.0 * math.sqrt(5.0))
    assert 0.9 * v_pred < s5["rms_velocity_cms"] < 3.0 * v_pred
    assert 0.9 * r_pred < s5["rms_position_cm"] < 3.0 * r_pred
    assert s5["rms_velocity_cms"] > 2.5 * s0["rms_velocity_cms"]
    assert s5["rms_position_cm"] > 2.5 * s0["rms_position_cm"]
    assert s5["rms_heading_deg"] == pytest.approx(s0["rms_heading_deg"], rel=0.05)
    assert s5["rms_omega_dps"] == pytest.approx(s0["rms_omega_dps"], rel=0.02)


def test_magnetometer_calibration_recovers_the_emulated_field():
    with open(REPO / "missions" / "vehicles" / "hoverdemon.toml", "rb") as fh:
        imu = tomllib.load(fh)["imu"]
    h, north = imu["mag_horizontal_gauss"], math.radians(imu["mag_north_deg"])
    bx, by = bench.calibrate_mag_reference(case_a(0.5), seed=2, duration_s=4.0)
    # ~600 samples of mag_white_gauss noise per axis: the mean is good to a few 1e-4 G, 0.1 deg
    assert (bx, by) == pytest.approx((h * math.cos(north), h * math.sin(north)), abs=5 * imu["mag_white_gauss"] / 20)
    assert abs(math.degrees(math.atan2(by, bx) - north)) < 0.1


def test_calibrated_alignment_removes_the_first_sample_heading_offset():
    case = case_a(0.5, seconds=10.0)
    runs = {}
    for cal in (False, True):
        c = case_a(0.5, seconds=10.0)
        c.mag_calibration = cal
        runs[cal] = bench.bench_rows(seed=2, link_profile=None, cases=[c])[0]["rms_heading_deg"]
    # seed 2's first magnetometer sample is ~1 deg off (0.0025 G noise on 0.20 G); the calibration removes it
    assert runs[True] < 0.7 * runs[False]
    assert runs[True] < 2.0 * bench.params.TABLE_6_7_MAG["rms_heading_deg"]
    assert case.mag_calibration
