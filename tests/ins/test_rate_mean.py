"""The raw-range EKF's rate output as the mean of its last gyro samples (``rate_mean_samples``, issue 18's turn,
docs/control.md "Fifth round (branch turn8)"): the compensated rate (inverse of eq. 6.2) carries one sample's
noise, whose variance its FIR multiplies by the sum of its squared taps, most of it near the Nyquist frequency;
a 50 Hz law that reads one sample of every ~3 aliases all of it.  Checked against the thesis's eq. 6.2
coefficients typed here and the variance of an FIR on white noise, computed independently."""
import numpy as np
import pytest

from groundstation.ins import make_estimator
from synthetic import ROOM, VEHICLE

TICK = 0.0065536
# eq. 6.2's coefficients, typed here from the thesis: y(n) = 0.3236 u(n) + 0.9805 y(n-1) - 0.2898 y(n-2)
B0, A1, A2 = 0.3236, -0.9805, 0.2898
SIGMA = 0.0087
CFG = {"gyro_noise_density": (SIGMA ** 2) * TICK, "gyro_heading_noise_gain": "dc", "cricket_ranges": False,
       "reference_position": False, "gyro_bias_walk": 0.0}


def _run(n_mean, n=6000, seed=5):
    """A still IMU (gyro = 0.01 rad/s + white noise): the estimate's rate after each sample, and the
    compensated rates computed here (the inverse FIR of eq. 6.2 on the raw samples)."""
    est = make_estimator("range_ekf", VEHICLE, ROOM, {**CFG, "rate_mean_samples": n_mean}, initial={"theta": 0.0})
    raw = 0.01 + SIGMA * np.random.default_rng(seed).standard_normal(n)
    comp = raw.copy()
    for i in range(2, n):
        comp[i] = (raw[i] + A1 * raw[i - 1] + A2 * raw[i - 2]) / B0
    out = np.empty(n)
    for i in range(n):
        est.on_imu(i * TICK, (0.0, 0.0, -9.81), (0.0, 0.0, float(raw[i])))
        out[i] = est.estimate().omega
    assert est.estimate().gyro_bias == 0.0          # no rest, no aid: the bias stays at its prior
    return out, comp


def _fir_variance_gain(taps) -> float:
    return float(np.sum(np.square(taps)))


def test_the_rate_is_the_last_sample_by_default_and_the_mean_of_the_last_n_with_rate_mean_samples():
    out1, comp = _run(1, n=400)
    out3, _ = _run(3, n=400)
    assert out1[-1] == pytest.approx(comp[-1], abs=1e-12)
    assert out3[-1] == pytest.approx(np.mean(comp[-3:]), abs=1e-12)
    assert out3[100] == pytest.approx(np.mean(comp[98:101]), abs=1e-12)


def test_the_mean_of_three_samples_removes_most_of_the_compensated_rates_noise():
    """Variance of the output over the white gyro noise's: one compensated sample carries the sum of the
    inverse FIR's squared taps (19.5); the mean of three consecutive ones is the FIR convolved with a 3-sample
    boxcar, taps (1, 1 + A1, 1 + A1 + A2, A1 + A2, A2)/(3 B0), whose squares sum to 1.76 — 11 times less."""
    h = np.array([1.0, A1, A2]) / B0
    g = np.convolve(h, np.ones(3) / 3.0)
    assert _fir_variance_gain(h) == pytest.approx(19.5, abs=0.05)
    assert _fir_variance_gain(g) == pytest.approx(1.76, abs=0.01)
    out1, _ = _run(1)
    out3, _ = _run(3)
    assert np.var(out1[50:]) / SIGMA ** 2 == pytest.approx(_fir_variance_gain(h), rel=0.15)
    assert np.var(out3[50:]) / SIGMA ** 2 == pytest.approx(_fir_variance_gain(g), rel=0.15)
    assert np.mean(out3[50:]) == pytest.approx(0.01 * (1 + A1 + A2) / B0, abs=3 * SIGMA * 1.4 / np.sqrt(1000))


def test_rate_mean_samples_is_checked_and_off_by_default():
    from groundstation.ins.config import DEFAULTS, InsConfigError, merged_config
    assert DEFAULTS["rate_mean_samples"] == 1
    for bad in (0, 2.5, "3", True):
        with pytest.raises(InsConfigError):
            merged_config({"rate_mean_samples": bad}, "range_ekf")
