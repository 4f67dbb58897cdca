"""Issue 18 at real fidelity: the worst case of a few seeds of ``benchmarks/bench_control.py`` (imported, so the
benchmark is checked too), pinned.  Lockstep runs are exactly repeatable for a seed, so each bound is the
measured figure with a small margin (docs/control.md, "Control at real fidelity: issue 18"); each also flies the
'before' setting of the same seed and link side by side, and the new law must beat it (the turn on its hold, the
stop on its end state).
"""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_control", ROOT / "benchmarks" / "bench_control.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def fly(bench, goal, setting, seed, link):
    dc = dict(bench.LINKS)[link]
    task, fig = bench.fly((goal, setting, seed, link, dc))
    return fig


# (seed, link): time to 1 deg (s), hold rms (deg), hold worst (deg) of turn_fast, as measured by
# `python benchmarks/bench_control.py --seeds 1-3 --goals turn --settings after --per-seed` (the goal: 3.2 s,
# 0.5 deg, 1 deg; 1.5x that on f2m-f2m-22k): thesis-sim seed 1 meets it, seed 3 is the one run of 1-10 that
# misses it (by its estimate: docs/control.md, "Sixth round (branch turn9)"), f2m-f2m-22k seed 1 is that link's
# worst hold
TURN_PINS = {(1, "thesis-sim"): (2.62, 0.18, 0.53), (3, "thesis-sim"): (2.70, 0.66, 1.14),
             (1, "f2m-f2m-22k"): (2.60, 0.70, 1.32)}
# (seed, link): t below 0.1 % of the start (s), |Omega| and |v| over the last 0.5 s of 20 s of stop_terminal
# (the goal: 12 s, 0.02 rad/s, 0.01 m/s: met by all ten seeds on both links; these are the worst seed of each
# figure on thesis-sim and the slowest on f2m-f2m-22k), as measured by
# `python benchmarks/bench_control.py --seeds 1-10 --goals stop --settings after --per-seed` (the fourth round's
# trims and c filter, the sixth round's vx_terminal, issue 18).
STOP_PINS = {(5, "thesis-sim"): (11.08, 0.00464, 0.00751), (7, "thesis-sim"): (10.68, 0.00775, 0.00907),
             (2, "thesis-sim"): (10.42, 0.0124, 0.00555), (10, "f2m-f2m-22k"): (10.62, 0.0024, 0.00379)}

# (seed, link): the worst corner's closest approach (m) and the time home is first within 0.1 m (s) of
# waypoints_fast (align_omega 0.3, the third round; straight_m 0.05 and align_miss 0.5, the fourth; correct_omega
# 0.3, the seventh), as measured by `python benchmarks/bench_control.py --seeds 1-10 --goals waypoints --settings
# after --per-seed` (the goal: 0.1 m, 60 s: met by 10/10 seeds on both links; these are the seeds with the slowest
# home on each link; thesis-sim seed 2 was home at 64.00 s without correct_omega).  The 'before'
# mission (waypoints.toml) is not flown beside them: it reaches home within 60 s on no seed of 1-10 on either
# link, and a 90 s run is the suite's longest.
WAYPOINT_PINS = {(2, "thesis-sim"): (0.0661, 59.84), (6, "f2m-f2m-22k"): (0.0639, 56.78)}


@pytest.mark.parametrize("seed, link", sorted(WAYPOINT_PINS))
def test_waypoints_fast_worst_seeds(bench, seed, link):
    corner, home = WAYPOINT_PINS[(seed, link)]
    after = fly(bench, "waypoints", "after", seed, link)
    assert after["corner_m"] <= corner + 0.001 and after["home_s"] <= home + 0.05
    assert after["corner_m"] <= bench.WAYPOINT_GOAL["corner_m"] and after["home_s"] <= bench.WAYPOINT_GOAL["home_s"]


@pytest.mark.parametrize("seed, link", sorted(TURN_PINS))
def test_fast_turn_worst_seeds(bench, seed, link):
    t1, rms, worst = TURN_PINS[(seed, link)]
    after = fly(bench, "turn", "after", seed, link)
    before = fly(bench, "turn", "before", seed, link)
    assert after["time_s"] <= t1 + 0.05
    assert after["rms_deg"] <= rms + 0.05
    assert after["worst_deg"] <= worst + 0.1
    assert after["switches"] == 0                          # one law, no modes: no chatter
    # the hold beats the smooth law's on every seed (the time to 1 deg too on these seeds; on the branch's
    # earlier start seed 1 on thesis-sim missed 1 deg on its first pass: 5.52 s against 5.12 s)
    assert after["rms_deg"] < 0.3 * before["rms_deg"] and after["worst_deg"] < 0.3 * before["worst_deg"]


@pytest.mark.parametrize("seed, link", sorted(STOP_PINS))
def test_stop_worst_seeds(bench, seed, link):
    t01, om, v = STOP_PINS[(seed, link)]
    after = fly(bench, "stop", "after", seed, link)
    before = fly(bench, "stop", "before", seed, link)
    assert after["t_0p1pct_s"] <= t01 + 0.05
    assert after["omega_end"] <= om + 0.002
    assert after["v_end"] <= v + 0.001
    assert after["omega_end"] < before["omega_end"] and after["v_end"] < before["v_end"]
