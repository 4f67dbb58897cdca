"""Issue 18, goal 1, fourth round: the fast heading law's `reverse_below_N` (no fan reversal for small reverse
requests) and `k_hold` (the braking curve's slope in the hold), the turn's figures counted from the turn
phase's start after a still phase, and missions/turn_fast.toml (1.5 s still, then the turn) meeting the turn
goal on tuning seeds where the third round's mission missed it (docs/control.md, "Fourth round")."""
import csv
import math
import os
import subprocess
import sys

import pytest

from groundstation.control.heading import RateServo, braking_rate_reference
from groundstation.control.registry import make_law, validate_law_params
from groundstation.control.state import State

CONE = 23.0


def servo(params, reverse_below_N=0.0):
    return RateServo(params, 8.0, 6.0, 10.0, 0.5, 2.0, CONE, 0.3, 0.1, reverse_below_N=reverse_below_N)


def test_reverse_below_serves_small_reverse_requests_forward_on_the_cone_edge(params):
    """Sliding forward at 0.2 m/s with the rate nearly on its reference, the P_X servo asks about −1.2 N of F_X
    and a small F_Y: by default that is served in reverse; with reverse_below_N beyond it, forward on the
    cone's edge, F_X = |F_Y| cot 23°, F_Y as asked; with reverse_below_N below it, in reverse again."""
    s = State(vx=0.2, omega=0.01)
    fx0, fy0 = servo(params).force(s, 0.0)
    assert fx0 < -1.0 and 0.0 < fy0 < 0.1
    fx, fy = servo(params, 10.0).force(s, 0.0)
    assert fy == fy0 and fx == pytest.approx(fy0 / math.tan(math.radians(CONE)))
    fx, _ = servo(params, 0.5).force(s, 0.0)
    assert fx == fx0


def test_reverse_below_and_k_hold_default_off(vehicle):
    q = validate_law_params("heading", {"heading": 1.0, "variant": "fast"}, vehicle)
    assert q["reverse_below_N"] == 0.0 and q.get("k_hold") is None
    a = make_law("heading", {"heading": 1.0, "variant": "fast", "hold_deg": 3.0}, vehicle)
    b = make_law("heading", {"heading": 1.0, "variant": "fast", "hold_deg": 3.0, "reverse_below_N": 0.0,
                             "k_hold": 3.0}, vehicle)       # 3 = the default k
    for i, s in enumerate((State(theta=1.02, omega=0.05, vx=0.2), State(theta=0.2, omega=1.5, vy=0.02))):
        oa, ob = a.step(0.02 * i, s), b.step(0.02 * i, s)
        assert (oa.fx, oa.fy) == (ob.fx, ob.fy)


@pytest.mark.parametrize("err_deg, omega, in_hold", [(0.5, 0.0, True), (8.0, -0.4, False)])
def test_k_hold_is_the_reference_slope_in_the_hold_and_k_outside(vehicle, params, err_deg, omega, in_hold):
    """F_Y = J k_ω (Ω − Ω_ref)/d: within hold_deg Ω_ref is the braking curve with slope k_hold (and the servo's
    gain k_omega_hold), beyond twice hold_deg the curve with k (and k_omega)."""
    q = {"heading": 0.0, "variant": "fast", "k": 6.0, "k_hold": 3.0, "alpha": 2.0, "omega": 3.0,
         "k_omega": 8.0, "k_omega_hold": 4.0, "hold_deg": 3.0}
    law = make_law("heading", q, vehicle)
    err = math.radians(err_deg)
    out = law.step(0.0, State(theta=err, omega=omega))
    k, k_omega = (3.0, 4.0) if in_hold else (6.0, 8.0)
    want = braking_rate_reference(err, k, 2.0, 3.0)
    got = omega - out.fy * params.d / (params.J * k_omega)
    assert math.hypot(out.fx, out.fy) < 2.0                   # not clipped
    assert got == pytest.approx(want, rel=1e-9)
    assert abs(want - braking_rate_reference(err, 9.0 - k, 2.0, 3.0)) > 1e-3     # the two slopes differ here


def test_turn_figures_count_from_the_turn_phase_start():
    from groundstation.mission import find_mission, load_mission
    from groundstation.sweep.figures import turn_figures, turn_phase

    mission = load_mission(find_mission("turn_fast"))
    assert [ph.law for ph in mission.phases] == ["idle", "heading"]
    assert turn_phase(mission) == (1, 1.5)
    # a synthetic trace: within 1 deg before the phase starts (not counted), then from 2.5 s mission time
    rows = [{"t": 0.02 * i, "theta": (math.pi if i < 10 or i >= 125 else 0.0), "est_theta": 0.0, "mode": "track"}
            for i in range(1, 900)]
    f = turn_figures(rows, math.pi, 3.2, 1.5)
    assert f["time_s"] == pytest.approx(1.0)
    assert f["worst_deg"] == pytest.approx(0.0)        # the window 3.2..13.2 s after the start: on target
    assert turn_figures(rows, math.pi, 3.2)["time_s"] == pytest.approx(0.02)


# Tuning seeds (never 1-10) where the third round's turn_fast (rest_s 0.4, no still phase, k 3, reversals
# allowed) missed the goal (measured: thesis-sim 14 worst 2.14 deg; f2m-f2m-22k 20 worst 1.80 deg, 16 rms
# 0.90 deg) and the shipped one meets it.  (Thesis-sim 18 met it with the branch's still phase of law 2.16 at
# gains 0.05 and misses with the `idle` law's centred rudder: rms 0.56 deg, worst 1.01 deg.)
MET = (("thesis-sim", 14), ("f2m-f2m-22k", 16), ("f2m-f2m-22k", 20))


def test_turn_fast_meets_the_turn_goal_where_the_third_round_missed(fly_turn_fast):
    """Lockstep through the sweep engine (the runs of benchmarks/bench_control.py), the turn's figures from
    the turn phase's start; the same runs with the fan allowed to reverse (reverse_below_N 0) miss it on at
    least one of them."""
    figs = fly_turn_fast(MET, {"shipped": {}, "reverse": {"reverse_below_N": 0.0}})
    for prof, seed in MET:
        assert fly_turn_fast.meets(figs[(prof, seed, "shipped")], prof), (prof, seed, figs[(prof, seed, "shipped")])
    assert not all(fly_turn_fast.meets(figs[(prof, seed, "reverse")], prof) for prof, seed in MET)


def test_the_craft_is_still_and_the_fan_off_during_the_still_phase(tmp_path):
    """The INS fuses zero rate and velocity for the whole still phase (rest_s = its length): the truth must be
    at rest and no thrust asked then (seed 14, thesis-sim)."""
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.getcwd()] + sys.path)}
    subprocess.run([sys.executable, "-m", "groundstation.cli", "sim", "turn_fast", "--seed", "14", "--no-plots",
                    "--quiet", "--out", str(out)], check=True, env=env, stdout=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(out / "trace.csv")))
    still = [r for r in rows if float(r["t"]) < 1.5]
    assert len(still) >= 70
    assert all(float(r["thrust_rpm"]) == 0.0 for r in still)
    assert all(float(r[c]) == 0.0 for r in still for c in ("omega", "vx", "vy"))
    assert any(float(r["thrust_rpm"]) != 0.0 for r in rows if 1.5 <= float(r["t"]) < 1.6)
