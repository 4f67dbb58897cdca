"""The raw-range EKF's rest alignment (``rest_s``: zero-rate and zero-velocity measurements while the craft is
known to sit still) and the heading's gyro-noise gain (``gyro_heading_noise_gain``), issue 18's turn."""
import math

import numpy as np
import pytest

from groundstation.errors import UserError
from groundstation.ins import make_estimator
from groundstation.ins.equations import gyro_model_inverse_dc_gain, gyro_model_inverse_step
from synthetic import ROOM, VEHICLE

TICK = 0.0065536
# eq. 6.2's coefficients, typed here from the thesis: y(n) = 0.3236 u(n) + 0.9805 y(n-1) - 0.2898 y(n-2)
B0, A1, A2 = 0.3236, -0.9805, 0.2898


def test_the_inverse_of_eq_6_2_has_the_reciprocal_dc_gain_of_eq_6_2():
    """A constant through the inverse FIR settles at the DC gain times it, and eq. 6.2's own DC gain
    B0/(1 + A1 + A2) = 1.046 is its reciprocal."""
    y = 1.0
    assert gyro_model_inverse_step(y, y, y) == pytest.approx(gyro_model_inverse_dc_gain(), rel=1e-12)
    assert gyro_model_inverse_dc_gain() * B0 / (1.0 + A1 + A2) == pytest.approx(1.0, rel=1e-12)
    assert gyro_model_inverse_dc_gain() == pytest.approx(0.956, abs=5e-4)


def _still_imu(est, n, bias, sigma, seed):
    """n samples of a still IMU (gyro = bias + white noise, accelerometers zero): the compensated rates the
    estimator's inverse of eq. 6.2 makes of them, computed here independently."""
    rng = np.random.default_rng(seed)
    raw = bias + sigma * rng.standard_normal(n)
    comp = raw.copy()
    for i in range(2, n):
        comp[i] = (raw[i] + A1 * raw[i - 1] + A2 * raw[i - 2]) / B0
    for i in range(n):
        est.on_imu(i * TICK, (0.0, 0.0, -9.81), (0.0, 0.0, float(raw[i])))
    return comp


CFG = {"gyro_noise_density": (0.0087 ** 2) * TICK, "gyro_heading_noise_gain": "dc", "cricket_ranges": False,
       "reference_position": False, "gyro_bias_walk": 0.0}


def test_rest_alignment_averages_the_gyro_bias_over_the_window():
    """While still, each sample's rate is a measurement of the bias: after the window the EKF's bias is the
    window's mean compensated rate (with the bias held constant, gyro_bias_walk 0, the Kalman mean of N equal
    measurements and the prior (0.05 rad/s)^2 at 0), its variance what N samples of the per-sample variance
    give, and nothing is fused after the window."""
    rest_s = 0.4
    est = make_estimator("range_ekf", VEHICLE, ROOM, {**CFG, "rest_s": rest_s}, initial={"theta": 0.0})
    est.chain.nis_log = []
    comp = _still_imu(est, 200, 0.02, 0.0087, seed=3)
    labels = [lab for lab, _ in est.chain.nis_log]
    n_rest = labels.count("rest_rate")
    assert n_rest == labels.count("rest_velocity") // 2
    # chain samples with t < t0 + rest_s (the first sample is the chain's t0)
    assert n_rest == math.ceil(rest_s / TICK)
    # the rates the chain saw in the window: the gyro is paired two ticks late (gyro_delay_samples = 2)
    window = comp[2:2 + n_rest]
    r_w = CFG["gyro_noise_density"] / TICK * gyro_model_inverse_dc_gain() ** 2
    P0 = 0.05 ** 2
    # the Kalman mean of n equal-variance measurements of a constant with prior mean 0 and variance P0
    expect = np.sum(window) / (n_rest + r_w / P0)
    bg = est.estimate().gyro_bias
    assert bg == pytest.approx(expect, abs=1e-6)
    assert bg == pytest.approx(0.02, abs=4 * math.sqrt(r_w / n_rest))
    var = est.chain.kf.P[5, 5]
    assert var == pytest.approx(1.0 / (n_rest / r_w + 1.0 / P0), rel=0.05)
    # and the velocity is held at zero while still
    assert abs(est.estimate().vx) < 1e-3 and abs(est.estimate().vy) < 1e-3


def test_without_rest_s_nothing_is_fused_and_the_bias_stays_at_its_prior():
    est = make_estimator("range_ekf", VEHICLE, ROOM, CFG, initial={"theta": 0.0})
    est.chain.nis_log = []
    _still_imu(est, 100, 0.02, 0.0087, seed=3)
    assert est.chain.nis_log == []
    assert est.estimate().gyro_bias == 0.0


def test_heading_noise_gain_dc_and_taps():
    """One propagation step adds the gyro noise density times dt times the inverse's variance gain to the
    heading's variance: its DC gain squared ("dc"), or the sum of its squared taps ("taps", the default)."""
    taps = (1.0 + A1 ** 2 + A2 ** 2) / B0 ** 2
    for mode, gain in (("dc", gyro_model_inverse_dc_gain() ** 2), ("taps", taps)):
        cfg = {**CFG, "gyro_heading_noise_gain": mode, "gyro_bias_walk": 0.0,
               "P0_ekf": (0.0, 1e-4, 1e-4, 1e-4, 1e-4, 0.0, 1e-4, 1e-4)}
        est = make_estimator("range_ekf", VEHICLE, ROOM, cfg, initial={"theta": 0.0})
        for i in range(4):   # the chain's first step comes after the two-tick gyro delay
            est.on_imu(i * TICK, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
        assert est.chain.kf.P[0, 0] == pytest.approx(CFG["gyro_noise_density"] * TICK * gain, rel=1e-9)


def test_bad_gain_mode_is_one_clear_error():
    with pytest.raises(UserError, match="gyro_heading_noise_gain"):
        make_estimator("range_ekf", VEHICLE, ROOM, {"gyro_heading_noise_gain": "both"})
