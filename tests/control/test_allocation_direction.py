"""The allocator's thrust-direction rules (docs/control.md, "Allocation: thrust direction").

Independent references: the achievable force set of each direction enumerated by brute force through the RLUT
(every rudder pulse × RPM on a grid), the switching rule's integral written out by hand, and the old fixed
hysteresis rule's sequence."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from groundstation.control.allocation import (DIRECTION_ENV, Allocator, direction_options, scaled_hysteresis_N,
                                              switch_pays)

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_PATH = ROOT / "missions" / "vehicles" / "hoverdemon.toml"


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    monkeypatch.delenv(DIRECTION_ENV, raising=False)


@pytest.fixture(scope="module")
def vehicle_doc():
    return tomllib.loads(VEHICLE_PATH.read_text())


def make(vehicle_doc, **kw) -> Allocator:
    return Allocator.from_vehicle(vehicle_doc, VEHICLE_PATH, **kw)


@pytest.fixture(scope="module")
def achievable(vehicle_doc):
    """Brute force: every (F_X, F_Y) the RLUT gives for pulses 1000..2000 µs × RPM 0..±12000, per direction."""
    a = Allocator.from_vehicle(vehicle_doc, VEHICLE_PATH)
    pulses = np.linspace(1000.0, 2000.0, 201)
    rpms = np.linspace(0.0, 12000.0, 121)
    out = {}
    for sign in (1, -1):
        pts = [a.applied_force(p, sign * r) for p in pulses for r in rpms]
        out[sign] = np.array(pts)
    return out


def closest_error(points: np.ndarray, f) -> float:
    return float(np.min(np.hypot(points[:, 0] - f[0], points[:, 1] - f[1])))


def err(a, f) -> float:
    return math.hypot(f[0] - a.fx_applied, f[1] - a.fy_applied)


# ---- the switching rule ---------------------------------------------------------------------------------------
def test_switch_pays_hand_values():
    # stay 1.0 N off for 0.5 s = 0.5 N s; switch: 1.2 N for 0.1 s + 0.2 N for 0.4 s = 0.20 N s -> pays
    assert switch_pays(1.0, 0.2, 1.2, 0.1, 0.5, 0.05)
    # reverse->forward (0.25 s dead): 2.0*0.25 + 0.5*0.25 = 0.625 N s > 1.0*0.5 -> does not pay
    assert not switch_pays(1.0, 0.5, 2.0, 0.25, 0.5, 0.05)
    # same numbers over a 2 s horizon: 0.5 + 0.5*1.75 = 1.375 < 2.0 -> pays
    assert switch_pays(1.0, 0.5, 2.0, 0.25, 2.0, 0.05)
    # better by less than the margin: never, even when staying is worse than no force (e_stay > |F|)
    assert not switch_pays(1.10, 1.07, 1.0, 0.1, 0.5, 0.05)
    assert switch_pays(1.10, 1.04, 1.0, 0.1, 0.5, 0.05)
    # a horizon no longer than the dead time can never pay
    assert not switch_pays(5.0, 0.0, 5.0, 0.25, 0.25, 0.0)


def test_dead_time_has_the_esc_brake_only_toward_forward(vehicle_doc):
    a = make(vehicle_doc)
    assert a.dead_time_s(-1) == pytest.approx(0.10)
    assert a.dead_time_s(+1) == pytest.approx(0.10 + 0.150)        # [actuators].esc_brake_s
    b = make(vehicle_doc, esc_brake_s=0.3, reversal_s=0.05)
    assert b.dead_time_s(+1) == pytest.approx(0.35)


def test_scaled_hysteresis_hand_values():
    # lateral 2 N, F_X 0: all of it unreachable; 0.05 + 0.1 * 2 = 0.25 N
    assert scaled_hysteresis_N(0.0, 2.0, 0.05, 0.1, 23.0) == pytest.approx(0.25)
    # F_X 1 N covers tan(23°) = 0.4245 N of F_Y: 0.05 + 0.1 * (0.3 - 0.4245 -> 0) = 0.05
    assert scaled_hysteresis_N(1.0, 0.3, 0.05, 0.1, 23.0) == pytest.approx(0.05)
    assert scaled_hysteresis_N(-1.0, -1.0, 0.05, 0.1, 23.0) == pytest.approx(0.05 + 0.1 * (1 - math.tan(math.radians(23))))


# ---- "best": closest achievable ----------------------------------------------------------------------------
REQUESTS = [(0.8, 0.1), (-0.6, 0.1), (0.3, -1.5), (-0.3, -1.5), (-0.2, -6.9), (-3.0, -6.9), (0.0, 1.0),
            (-1.5, 0.2), (0.1, 0.05), (2.5, 2.5), (-0.9, -0.9)]


@pytest.mark.parametrize("f", REQUESTS)
def test_projected_lut_is_the_closest_achievable_force(vehicle_doc, achievable, f):
    """The error "best" judges each direction by is the distance to the direction's achievable set: exact
    (to the grid) where the fan is not at its limit; where it is, the LUT keeps the force's line and so
    misses the slightly stronger thrust of a smaller rudder angle (rudder loss, Fig. 4.5) by < 0.1 N."""
    a = make(vehicle_doc)
    for sign in (1, -1):
        r = a.lut(*f, sign, angle_mode="project")
        got, best = err(r, f), closest_error(achievable[sign], f)
        assert got >= best - 0.01                       # nothing beats the enumerated set
        at_limit = abs(r.rpm) >= a.rpm_max - 1e-6
        assert got <= best + (0.1 if at_limit else 0.02)


@pytest.mark.parametrize("f", REQUESTS)
def test_best_without_switching_cost_picks_the_closer_direction(vehicle_doc, achievable, f):
    for start in (1, -1):
        a = make(vehicle_doc, hysteresis_N=0.0, horizon_s=1e9)
        a._dir = float(start)
        a.allocate(*f)
        ef, er = closest_error(achievable[1], f), closest_error(achievable[-1], f)
        if abs(ef - er) > 0.03:
            assert a.thrust_direction == (1 if ef < er else -1), (start, ef, er)


def test_saturated_lateral_request_keeps_forward(vehicle_doc):
    """Table 6.1's start under law 2.16: F_Y ≈ −6.9 N, F_X = −0.2 N.  Forward gives 1.67 N at the rudder
    limit, reverse only ~0.8 N: forward is closer although F_X < 0 (the old rule reversed)."""
    old, new = make(vehicle_doc, direction="hysteresis"), make(vehicle_doc)
    assert old.allocate(-0.2, -6.9).rpm < 0
    a = new.allocate(-0.2, -6.9)
    assert a.rpm > 0 and a.fy_applied < -0.5
    # and a request pointing well behind lateral does reverse
    assert new.allocate(-4.0, -6.9).rpm < 0


def test_best_reverses_less_on_a_dithering_saturated_request(vehicle_doc):
    """High-gain law 2.16 near its slow orbit: F_X dithers ±0.4 N under a large F_Y."""
    seq = [((0.4 if i % 2 else -0.4), -12.0 + 0.02 * i) for i in range(100)]
    old, new = make(vehicle_doc, direction="hysteresis"), make(vehicle_doc)
    for f in seq:
        old.allocate(*f)
        new.allocate(*f)
    assert old.reversals == 100                   # every step, the first one included
    assert new.reversals == 0


def test_best_switches_at_once_when_the_current_direction_gives_nothing(vehicle_doc):
    a = make(vehicle_doc)
    r = a.allocate(-0.5, 0.0)                 # straight back: forward can give no component of it
    assert r.rpm < 0 and r.fx_applied == pytest.approx(-0.5, abs=2e-3)
    r = a.allocate(0.5, 0.0)                  # straight ahead again: reverse->forward pays despite the brake
    assert r.rpm > 0 and r.fx_applied == pytest.approx(0.5, abs=2e-3)
    assert a.reversals == 2


def test_near_lateral_request_keeps_the_direction(vehicle_doc):
    """Every turn in place asks F_X ≈ 0: both directions are equally close; the margin keeps the fan."""
    a = make(vehicle_doc)
    assert a.allocate(-0.02, 1.0).rpm > 0
    a._dir = -1.0
    assert a.allocate(0.02, 1.0).rpm < 0


def test_rlut_reports_what_is_applied(vehicle_doc):
    """Whatever the rule, the Allocation's force is the RLUT of its own pulse and RPM, and "best" delivers the
    allocator's angle_mode (clip: the thesis's, |F| kept at the rudder limit)."""
    for kw in ({}, {"angle_mode": "project"}, {"direction": "scaled"}):
        a = make(vehicle_doc, **kw)
        for f in REQUESTS:
            r = a.allocate(*f)
            assert (r.fx_applied, r.fy_applied) == pytest.approx(a.applied_force(r.pulse_us, r.rpm), abs=1e-12)
            same = a.lut(*f, a.thrust_direction)
            assert (r.pulse_us, r.rpm) == (same.pulse_us, same.rpm)


def test_dead_zone_keeps_the_direction(vehicle_doc):
    a = make(vehicle_doc)
    a.allocate(-0.5, 0.0)
    r = a.allocate(0.03, 0.0)
    assert r.dead_zone and r.rpm == 0.0 and a.thrust_direction == -1


# ---- the old rule as an option ------------------------------------------------------------------------------
def test_hysteresis_rule_is_the_first_allocator(vehicle_doc):
    a = make(vehicle_doc, direction="hysteresis")
    assert a.allocate(-0.02, 1.0).rpm > 0          # near-lateral: stays forward
    assert a.allocate(-0.3, 0.2).rpm < 0           # clearly backward: reverse
    assert a.allocate(0.02, 1.0).rpm < 0           # and stays reverse until F_X > +0.05 N
    assert a.allocate(0.06, 1.0).rpm > 0
    assert a.reversals == 2
    a.reset()
    assert a.thrust_direction == 1 and a.reversals == 0


# ---- options --------------------------------------------------------------------------------------------------
def test_options_from_vehicle_and_environment(vehicle_doc, monkeypatch):
    doc = dict(vehicle_doc, allocation={"direction": "scaled", "scale": 0.2, "hysteresis_N": 0.1})
    a = Allocator.from_vehicle(doc, VEHICLE_PATH)
    assert (a.direction, a.scale, a.hysteresis_N) == ("scaled", 0.2, 0.1)
    assert a.esc_brake_s == pytest.approx(vehicle_doc["actuators"]["esc_brake_s"])
    monkeypatch.setenv(DIRECTION_ENV, "hysteresis")
    assert Allocator.from_vehicle(doc, VEHICLE_PATH).direction == "hysteresis"
    assert Allocator.from_vehicle(doc, VEHICLE_PATH, direction="best").direction == "best"
    assert make(vehicle_doc).direction == "hysteresis"


@pytest.mark.parametrize("table, where", [({"direction": "sideways"}, "direction"), ({"hysteresis": 1}, "hysteresis"),
                                          ({"horizon_s": True}, "horizon_s"), ({"horizon_s": 0.2}, "horizon_s"),
                                          ({"scale": -1.0}, "scale")])
def test_bad_options_name_the_key(vehicle_doc, table, where):
    with pytest.raises(ValueError, match=where):
        Allocator.from_vehicle(dict(vehicle_doc, allocation=table), VEHICLE_PATH)


def test_bad_environment_value(vehicle_doc, monkeypatch):
    monkeypatch.setenv(DIRECTION_ENV, "nope")
    with pytest.raises(ValueError, match=DIRECTION_ENV):
        direction_options(vehicle_doc)


# ---- at real fidelity -----------------------------------------------------------------------------------------
def _delay_bench():
    import importlib.util

    spec = importlib.util.spec_from_file_location("delay_compensation_bench_alloc",
                                                  ROOT / "benchmarks" / "delay_compensation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_compensated_high_gain_spin_down_is_faster_with_best(monkeypatch):
    """Issue 5's finding, side by side (lockstep, real fidelity, f2m-f2m-22k, seed 2, same mission): law 2.16
    at k1 = 8, k2 = 20 with delay compensation from Table 6.1's start.  The old rule reverses the fan on the sign
    of a tiny F_X under a saturated lateral request; "best" keeps the stronger forward thrust.  Re-measured since
    missions begin at arming (issue 12), seeds 1-3: below 2 % of the start at 2.12 / 1.48 / 4.46 s with the old
    rule against 1.34 / 0.90 / 1.60 s with "best" (0.36-0.63 of it), the largest tail energy over 15-20 s
    1.11 / 0.90 / 1.40 % against 0.22 / 0.31 / 0.18 %.  (Before arming: ~7 s against ~2.5 s.)"""
    bench = _delay_bench()
    got = {}
    for rule in ("hysteresis", "best"):
        monkeypatch.setenv(DIRECTION_ENV, rule)
        # floor 0: this test reads the spin-down figures only, not the study's verdict
        got[rule] = bench.fly(("table6.1", 8.0, 20.0, 2, True, 20.0), 0.0)
    old, new = got["hysteresis"], got["best"]
    assert new["issue_2pct_15s"], new
    assert new["t_below_2pct_s"] < 2.0, new
    assert old["t_below_2pct_s"] is None or new["t_below_2pct_s"] < 0.75 * old["t_below_2pct_s"], (old, new)
    assert new["tail_max_pct"] < 0.5 * old["tail_max_pct"], (old, new)


def test_bad_option_is_one_line_from_the_cli(tmp_path):
    """A user mistake reaches `hover-gs` as one error line, exit 2, no traceback."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, **{DIRECTION_ENV: "sideways"})
    r = subprocess.run([sys.executable, "-m", "groundstation.cli", "sim", "zero_velocity", "--out",
                        str(tmp_path / "run"), "--no-plots", "--quiet"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines == [f"hover-gs: error: {DIRECTION_ENV}='sideways': must be one of best, hysteresis, scaled"]
    assert "Traceback" not in r.stderr
