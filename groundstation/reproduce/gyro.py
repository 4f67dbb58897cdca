"""Table 6.5: the gyro's gain and phase, uncompensated and compensated, from a sinusoidal spin of the emulated
rotating platform (thesis §6.2.1.3), by FFT as the thesis did.

For each frequency the emulated platform (``rotating_platform`` scenario, profile ``sine``, IMU on the axis)
spins sinusoidally; the emulated IMU's HIGHRES_IMU stream reaches the ground station over MAVLink.  The
"tachometer" is the platform's commanded rate (the scenario's profile, known exactly) at each gyro sample's
time stamp.  Over a whole number of cycles after a settling second, :func:`fft_gain_phase` takes the FFT
bin at the test frequency of the gyro and of the tachometer; their ratio is the gain and phase.  The
compensated gyro is the raw series through the ground station's inverse of eq. 6.2
(:func:`groundstation.ins.equations.gyro_model_inverse_step`, the filter the INS runs), and
Δt = (φ_uncomp − φ_comp)/(2π f) is the time delay compensation removes (Table 6.5's fifth column, ms).

Circular in part: the emulated gyro *is* eq. 6.2 plus two samples of delay (vehicle file ``[imu]``), so the
uncompensated column reproduces eq. 6.2's own response (checked against it independently in the tests) and
the compensated one is two samples of pure delay; the thesis's real gyro departed from its model above
20 Hz (its compensated gains 1.2–1.9).  What it still tests: the whole path (platform, IMU tick, MAVLink
stamps, the GS's inverse filter) and the FFT reading of gain, phase and Δt.
"""
from __future__ import annotations

import math

import numpy as np

from ..ins import params
from ..ins.equations import gyro_model_inverse_step

FREQS_HZ = (5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0)
AMPLITUDE_DPS = 100.0             # well inside the +-300 deg/s range at the model's 1.05 peak gain
TEST_S = 3.0                      # "applied for 3 seconds each"
SETTLE_S = 1.0
# Table 6.5 (thesis): freq Hz -> (uncomp gain, uncomp phase rad, comp gain, comp phase rad, dt ms)
TABLE_6_5 = {5.0: (1.05, -0.65, 1.03, -0.38, -8.59), 10.0: (0.98, -1.05, 1.06, -0.51, -8.59),
             15.0: (0.93, -1.95, 1.20, -1.17, -8.28), 20.0: (0.90, -2.39, 1.48, -1.45, -7.48),
             30.0: (0.67, -3.55, 1.80, -2.52, -5.46), 40.0: (0.47, -4.61, 1.87, -3.70, -3.62),
             50.0: (0.33, -5.29, 1.74, -4.58, -2.26)}


def fft_gain_phase(t, u, y, freq_hz: float) -> tuple[float, float]:
    """Gain |Y/U| and phase arg(Y/U) (rad, in (−2π, 0] for a lagging system) at ``freq_hz`` from the FFT of
    input ``u`` and output ``y`` sampled at the same times ``t`` (uniform): the window is the longest whole
    number of cycles, means removed, the bin at the test frequency."""
    t = np.asarray(t, float)
    dt = float(np.median(np.diff(t)))
    cycles = math.floor(freq_hz * (t[-1] - t[0] + dt))
    n = int(round(cycles / (freq_hz * dt)))
    n = min(n, len(t))
    k = int(round(freq_hz * n * dt))
    U = np.fft.rfft(np.asarray(u[:n], float) - np.mean(u[:n]))[k]
    Y = np.fft.rfft(np.asarray(y[:n], float) - np.mean(y[:n]))[k]
    h = Y / U
    ph = math.atan2(h.imag, h.real)
    if ph > 0.0:
        ph -= 2.0 * math.pi
    return abs(h), ph


def compensate(raw) -> np.ndarray:
    """The raw gyro series through the inverse of eq. 6.2, started at steady state (as the INS does)."""
    out = np.empty(len(raw))
    y1 = y2 = float(raw[0])
    for i, y in enumerate(raw):
        out[i] = gyro_model_inverse_step(float(y), y1, y2)
        y2, y1 = y1, float(y)
    return out


def sine_scenario(freq_hz: float, amplitude_dps: float = AMPLITUDE_DPS) -> dict:
    return {"kind": "rotating_platform", "rate_dps": 0.0, "profile": "sine", "sine_freq_hz": freq_hz,
            "sine_amplitude_dps": amplitude_dps, "radius_m": 0.0}


def record_gyro(freq_hz: float, *, seed: int = 0, amplitude_dps: float = AMPLITUDE_DPS,
                duration_s: float = SETTLE_S + TEST_S) -> tuple[np.ndarray, np.ndarray]:
    """(t, gyro z) of the emulated IMU on the platform spinning at ``freq_hz`` (lockstep, no link delay)."""
    from ..bench_ins import Case, run_case

    case = Case("gyro", 0.0, sine_scenario(freq_hz, amplitude_dps), [], None, duration_s=duration_s)
    run = run_case(case, seed=seed, link_profile=None)
    t = np.array([a[0] for k, a in run.events if k == 0])
    g = np.array([a[2][2] for k, a in run.events if k == 0])
    return t, g


def gyro_row(freq_hz: float, *, seed: int = 0, amplitude_dps: float = AMPLITUDE_DPS) -> dict:
    """One row of Table 6.5 from the emulated platform."""
    t, g = record_gyro(freq_hz, seed=seed, amplitude_dps=amplitude_dps)
    tach = math.radians(amplitude_dps) * np.sin(2.0 * math.pi * freq_hz * t)
    comp = compensate(g)
    sel = t >= t[0] + SETTLE_S
    gu, pu = fft_gain_phase(t[sel], tach[sel], g[sel], freq_hz)
    gc, pc = fft_gain_phase(t[sel], tach[sel], comp[sel], freq_hz)
    return {"freq_hz": freq_hz, "uncomp_gain": gu, "uncomp_phase_rad": pu, "comp_gain": gc,
            "comp_phase_rad": pc, "dt_ms": 1e3 * (pu - pc) / (2.0 * math.pi * freq_hz),
            "samples": int(sel.sum()), "thesis": TABLE_6_5.get(freq_hz)}


def table_6_5(freqs=FREQS_HZ, *, seed: int = 0) -> list[dict]:
    return [gyro_row(f, seed=seed) for f in freqs]


def eq62_response(freq_hz: float, delay_samples: int = 2, period_s: float = params.IMU_TICK_S) -> complex:
    """Eq. 6.2 with its pure delay at ``freq_hz``, written out here independently of the emulator (the
    reference the reproduction is checked against): 0.3236 z² / (z² − 0.9805 z + 0.2898) · z^−d."""
    z = complex(math.cos(2 * math.pi * freq_hz * period_s), math.sin(2 * math.pi * freq_hz * period_s))
    return params.GYRO_MODEL_B0 * z * z / (z * z + params.GYRO_MODEL_A1 * z + params.GYRO_MODEL_A2) * z ** -delay_samples
