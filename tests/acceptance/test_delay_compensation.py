"""Issue 5, delay compensation at real fidelity: lockstep ``hover-gs sim`` runs of law 2.16 behind the slowest
Table 5.1 pairing (f2m-f2m-22k), compensation off and on, same seed.  The runs and the verdict are those of
``benchmarks/delay_compensation.py`` (imported, so the benchmark is checked too; docs/delay_compensation.md)."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DURATION = 40.0


def _bench():
    spec = importlib.util.spec_from_file_location("delay_compensation_bench",
                                                  ROOT / "benchmarks" / "delay_compensation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return _bench()


@pytest.fixture(scope="module")
def floor_J(bench):
    """The study's noise floor: law 2.16 at Table 6.1's gains from rest, compensation off, seeds 1-3."""
    return bench.measure_floor(DURATION)


def test_full_thrust_reversals_hand_values(bench):
    # runs: +12000, -11000 (full), +3000 (not full), -9000, +8000 (full) -> only (+12000,-11000), (-9000,+8000)
    rpm = [12000, 12000, 0, -11000, -5000, 3000, 2000, -9000, 8000, 0]
    assert bench.full_thrust_reversals(rpm) == 2
    assert bench.full_thrust_reversals([4000, -4000] * 50) == 0         # dithering near the dead zone
    assert bench.full_thrust_reversals([12000, -12000] * 5) == 9


def test_verdict_is_about_the_origin_not_the_start(bench):
    """A 0.02 J limit cycle with full-thrust reversals after a 2.64 J start: under 2 % of the start (the old
    verdict called it converged), but above the floor and reversing — a limit cycle.  The same decay to the
    floor is stable; growth diverges; from rest the floor and the reversals alone decide."""
    floor = 0.003
    t = [0.02 * k for k in range(2001)]
    calm = [0.0] * len(t)
    decay = [2.64 * 0.5 ** ti + 0.0005 for ti in t]
    assert bench.judge(t, decay, calm, floor)["verdict"] == "stable"
    cyc_rpm = [12000.0 if (k // 35) % 2 else -12000.0 for k in range(len(t))]       # 1.4 s period
    cyc = [2.64 * 0.5 ** ti if ti < 3 else 0.02 for ti in t]
    r = bench.judge(t, cyc, cyc_rpm, floor)
    assert r["issue_2pct_15s"] and r["verdict"] == "limit cycle" and not r["at_floor"], r
    assert r["tail_full_reversals_per_s"] == pytest.approx(1 / 0.7, rel=0.1), r
    # at the floor but a periodic full-thrust reversal: still a limit cycle
    assert bench.judge(t, decay, cyc_rpm, floor)["verdict"] == "limit cycle"
    # at the floor, dithering at a few thousand RPM: stable
    dither = [4000.0 if k % 3 else -4000.0 for k in range(len(t))]
    assert bench.judge(t, decay, dither, floor)["verdict"] == "stable"
    assert bench.judge(t, [2.64 * (1 + ti) for ti in t], calm, floor)["verdict"] == "diverges"
    rest = [0.0005] * len(t)
    assert bench.judge(t, rest, calm, floor)["verdict"] == "stable"
    assert bench.judge(t, [0.0005 if ti < 10 else 0.02 for ti in t], cyc_rpm, floor)["verdict"] == "limit cycle"


def test_compensation_keeps_the_origin_stable_at_a_gain_that_limit_cycles_without(bench, floor_J):
    """From rest (seed 1), where only the INS's errors excite the loop: at k1 = 4, k2 = 10 the uncompensated
    link delay drives the origin into a full-thrust limit cycle; with compensation the energy stays at a few
    per cent of the floor.  At k1 = 8, k2 = 20 the uncompensated cycle holds over five times the floor while the
    compensated energy stays under it (the verdict still calls that a limit cycle: the fan reverses on the INS's
    noise; docs/delay_compensation.md).  Re-measured since missions begin at arming (issue 12), seeds 1-3:
    4/10 off 2.02 / 1.77 / 2.47 x the floor at 0.8 / 0.6 / 0.9 full-thrust reversals a second, on 0.05 / 0.06 /
    0.05 x (stable on seeds 2-3; on seed 1 0.4 reversals a second on the noise); 8/20 off 6.9 / 5.5 / 2.1 x,
    on 0.10 / 0.13 / 0.10 x.  (Before arming the 4/10 cycle held over 3x the floor.)"""
    off = bench.fly(("rest", 4.0, 10.0, 1, False, DURATION), floor_J)
    on = bench.fly(("rest", 4.0, 10.0, 1, True, DURATION), floor_J)
    assert off["verdict"] == "limit cycle", off
    assert off["tail_mean_J"] > 1.5 * floor_J and off["tail_full_reversals_per_s"] > 0.5, off
    assert on["tail_mean_J"] < 0.1 * floor_J, on
    assert on["tail_full_reversals_per_s"] < off["tail_full_reversals_per_s"], (off, on)
    off8 = bench.fly(("rest", 8.0, 20.0, 1, False, DURATION), floor_J)
    on8 = bench.fly(("rest", 8.0, 20.0, 1, True, DURATION), floor_J)
    assert off8["tail_mean_J"] > 5 * floor_J, off8
    assert on8["tail_mean_J"] < floor_J, on8


def test_no_worse_at_the_thesis_gains(bench, floor_J):
    """Table 6.1's start and gains (k1 = 1, k2 = 2.5), seed 1: both stable; the compensated loop falls (for
    good) below 10 % of the start no later than the uncompensated one (give or take a quarter second), and
    below 2 % no later than the same loop with no link delay at all (profile ``none``), which is what
    compensation can at best recover.  (Uncompensated, the delayed loop reaches 2 % sooner still: its delay
    oscillation kicks the craft off law 2.16's slow drift manifold; docs/delay_compensation.md.)"""
    off = bench.fly(("table6.1", 1.0, 2.5, 1, False, DURATION), floor_J)
    on = bench.fly(("table6.1", 1.0, 2.5, 1, True, DURATION), floor_J)
    assert off["verdict"] == on["verdict"] == "stable", (off, on)
    assert on["t_below_10pct_s"] <= off["t_below_10pct_s"] + 0.25, (off, on)
    profile = bench.PROFILE
    try:
        bench.PROFILE = "none"
        undelayed = bench.fly(("table6.1", 1.0, 2.5, 1, False, DURATION), floor_J)
    finally:
        bench.PROFILE = profile
    assert on["t_below_2pct_s"] <= undelayed["t_below_2pct_s"] + 0.25, (on, undelayed)
    assert on["tail_mean_J"] <= floor_J and off["tail_mean_J"] <= floor_J, (off, on)


def test_issue_criterion_from_table_6_1_start_fails_uncompensated_at_high_gain(bench, floor_J):
    """The issue's own test from Table 6.1's start (energy of eq. 2.14 below 2 % of its start within 15 s and
    staying below), seed 1, k1 = 32, k2 = 80: the uncompensated loop's saturated delay cycle keeps climbing back
    over the 2 % line (last time ~30 s into the 40 s run); with compensation the same gains are below it for good
    within 15 s (docs/delay_compensation.md, "By the issue's criterion")."""
    off = bench.fly(("table6.1", 32.0, 80.0, 1, False, DURATION), floor_J)
    on = bench.fly(("table6.1", 32.0, 80.0, 1, True, DURATION), floor_J)
    assert not off["issue_2pct_15s"], off
    assert off["t_below_2pct_s"] is None or off["t_below_2pct_s"] > 15.0, off
    assert on["issue_2pct_15s"] and on["t_below_2pct_s"] < 15.0, on


def test_no_worse_at_the_thesis_gains_with_the_scaled_direction_rule(bench, floor_J, monkeypatch):
    """The same A/B with the allocator's "scaled" direction rule on both sides (``HOVER_GS_ALLOC_DIRECTION``):
    a reversal is taken only when the force it would win beats a margin that grows with the unreachable lateral
    force, so the predictor's earlier flips no longer each cost an ESC brake.  Then compensation is no worse on
    every transient at the thesis's gains (seed 1): t10% and t2% both no later than uncompensated
    (docs/delay_compensation.md, "The direction rule and the thesis's gains": seeds 1-3)."""
    monkeypatch.setenv("HOVER_GS_ALLOC_DIRECTION", "scaled")
    off = bench.fly(("table6.1", 1.0, 2.5, 1, False, DURATION), floor_J)
    on = bench.fly(("table6.1", 1.0, 2.5, 1, True, DURATION), floor_J)
    assert off["issue_2pct_15s"] and on["issue_2pct_15s"], (off, on)
    assert on["t_below_10pct_s"] <= off["t_below_10pct_s"], (off, on)
    assert on["t_below_2pct_s"] <= off["t_below_2pct_s"], (off, on)
