"""Case (c) of the bench (Table 6.6): two heading filters side by side on the square-wave spin, one fed the
compensated gyro, one the raw gyro, magnetometer corrections at every tick."""
import pytest

from groundstation import bench_ins as bench


@pytest.fixture(scope="module")
def scores():
    case = next(c for c in bench.bench_cases() if c.case == "c")
    filters = []
    for kind, label, cfg in case.filters:
        if kind == "thesis":
            filters.append((kind, label, cfg))
            filters.append((kind, label + "/per-step", dict(cfg, heading_noise_model="thesis")))
    case.filters = filters
    case.duration_s = 13.0
    run = bench.run_case(case, seed=1, link_profile=None)
    return {tr.label: run.score(tr) for tr in run.tracks}


def test_compensation_cuts_the_heading_error_as_in_table_6_6(scores):
    comp, raw = scores["thesis/comp"], scores["thesis/uncomp"]
    # Table 6.6: 0.044 / 0.019 rad = 2.3x; each 400 deg/s step leaves the uncompensated gyro's extra lag
    # (3.3 against 2 ticks, eq. 6.2's 1.3-tick group delay) in the heading until the magnetometer removes it
    assert raw["rms_heading_deg"] > 1.6 * comp["rms_heading_deg"]
    assert 0.5 < comp["rms_heading_deg"] / 1.09 < 2.0 and 0.5 < raw["rms_heading_deg"] / 2.52 < 2.0
    # and the rate: the lag during the 50 ms edges (Table 6.6: 17.2 / 11.5 = 1.5x)
    assert 1.25 < raw["rms_omega_dps"] / comp["rms_omega_dps"] < 1.8


def test_per_step_q1_makes_the_heading_the_magnetometers(scores):
    # eq. 5.4's Q1 added per 6.5536 ms step: the heading gain is 0.80 per tick, so the gyro (compensated
    # or not) cannot change the heading: the two filters agree to a few per cent, unlike Table 6.6
    a, b = scores["thesis/comp/per-step"], scores["thesis/uncomp/per-step"]
    assert abs(a["rms_heading_deg"] - b["rms_heading_deg"]) < 0.1 * a["rms_heading_deg"]
