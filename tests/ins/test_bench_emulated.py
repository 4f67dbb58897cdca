"""The INS on the emulated rotating platform, through the embedded vehicle and MAVLink (hover-gs bench ins)."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from groundstation import bench_ins as bench
from groundstation.ins import params

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def run_b115():
    case = next(c for c in bench.bench_cases() if c.case == "b" and c.rate_dps == -115.0)
    case.duration_s = 14.0
    ekf_cfg = dict(bench.CRICKET_EKF, range_sigma_m=0.005)   # the emulated units' range noise
    case.filters = [("thesis", "thesis", dict(bench.CRICKET_THESIS)), ("range_ekf", "range_ekf", ekf_cfg)]
    return bench.run_case(case, seed=3)


def test_range_ekf_nis_is_consistent_on_emulated_ranges(run_b115):
    ekf = run_b115.tracks[1]
    nis = np.array([v for label, v in ekf.est.chain.nis_log if label == "range"])
    assert len(nis) > 500
    assert 0.7 < nis.mean() < 1.4
    assert 0.02 < np.mean(nis > 3.84) < 0.10


def test_range_ekf_at_least_halves_heading_and_position_error(run_b115):
    th = run_b115.score(run_b115.tracks[0])
    ekf = run_b115.score(run_b115.tracks[1])
    assert ekf["rms_heading_deg"] <= 0.5 * th["rms_heading_deg"]
    assert ekf["rms_position_cm"] <= 0.5 * th["rms_position_cm"]
    # the thesis filter itself is in the thesis's range (Table 6.7, Cricket at -115 deg/s)
    ref = params.TABLE_6_7_CRICKET
    for key in ("rms_omega_dps", "rms_velocity_cms", "rms_position_cm"):
        assert 0.5 * ref[key] <= th[key] <= 2.0 * ref[key], key


def test_ins_assisted_cricket_heading_beats_the_raw_one(run_b115):
    pe = run_b115.pair_errors(run_b115.tracks[0])
    assert pe is not None
    assert pe["ins_assisted"] < 0.5 * pe["raw"]
    assert pe["raw"] > 5.0   # the TDMA delay really shows at -115 deg/s (Fig. 6.20)


def test_bench_cli_json_rows():
    out = subprocess.run([sys.executable, "-m", "groundstation.cli", "bench", "ins", "--json", "--cases", "a",
                          "--duration", "8"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert {r["filter"] for r in rows} == {"thesis", "range_ekf"}
    for r in rows:
        assert {"case", "filter", "rate_dps", "rms_omega_dps", "rms_heading_deg", "rms_velocity_cms",
                "rms_position_cm", "thesis"} <= set(r)
        assert r["case"] == "a" and r["rate_dps"] == -166.0
        assert r["thesis"]["rms_heading_deg"] == 0.5
        assert all(math.isfinite(r[k]) for k in ("rms_omega_dps", "rms_heading_deg", "rms_position_cm"))
        assert r["rms_heading_deg"] < 3.0


@pytest.mark.parametrize("argv, what", [(["--cases", "x"], "--cases"), (["--duration", "2"], "--duration"),
                                        (["--link", "nosuchlink"], "--link-profile"),
                                        (["--link-profile", "nosuchlink"], "'nosuchlink'"),
                                        (["--axis-tilt", "20"], "--axis-tilt"), (["--axis-tilt", "-1"], "--axis-tilt"),
                                        (["--axis-tilt", "nan"], "--axis-tilt")])
def test_bench_cli_bad_input_is_one_line(argv, what):
    out = subprocess.run([sys.executable, "-m", "groundstation.cli", "bench", "ins", *argv], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert what in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr
