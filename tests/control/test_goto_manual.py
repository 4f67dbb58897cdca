import math

import pytest

from groundstation.control.goto import turn_displacement
from groundstation.control.ideal import simulate_ideal
from groundstation.control.registry import make_law
from groundstation.control.state import State

WPS = [[1.0, 0.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [0.0, 0.0, 0.0]]    # missions/waypoints.toml


def test_direct_goto_visits_every_waypoint(vehicle):
    law = make_law("goto", {"waypoints": WPS}, vehicle)
    r = simulate_ideal(law, State(), vehicle, 80.0)
    assert [i for _, i in law.reached] == [0, 1, 2, 3, 4]
    assert math.hypot(r["x"][-1], r["y"][-1]) <= 0.1
    assert abs(math.remainder(r["theta"][-1], 2 * math.pi)) <= math.radians(3)
    assert r["mode"][-1] == "hold" and r["law"][-1] == 6


def test_direct_beats_six_step(vehicle):
    wps = [[1.0, 0.0], [1.0, 1.0, math.pi / 2]]
    res = {}
    for var in ("six_step", "direct"):
        law = make_law("goto", {"waypoints": wps, "variant": var, "tolerance_m": 0.15}, vehicle)
        simulate_ideal(law, State(), vehicle, 120.0)
        res[var] = law.reached[-1][0] if len(law.reached) == 2 else math.inf
    assert res["direct"] < res["six_step"]


def test_turn_displacement_matches_the_smooth_turn(vehicle, params):
    law = make_law("heading", {"heading": 2.0, "variant": "smooth"}, vehicle)
    r = simulate_ideal(law, State(theta=0.3), vehicle, 25.0)
    dx, dy = turn_displacement(0.3, 2.0, params)
    assert (r["x"][-1], r["y"][-1]) == pytest.approx((dx, dy), abs=5e-3)


def test_manual_references_and_heading_hold(vehicle, params):
    law = make_law("manual", {"vx_max": 0.5, "omega_max": 1.0}, vehicle)
    law.set_pilot_input(1000, 0, 0, 0, t=0.0)
    assert law.references(0.1) == pytest.approx((params.m * 0.5, 0.0))
    assert law.references(1.0) == (0.0, 0.0)                       # stale input = released
    law.set_pilot_input(20, 0, 0, 30, t=0.0)                        # inside the 5 % deadband
    assert law.references(0.0) == (0.0, 0.0)
    # fly: yaw right for 3 s, then release; the heading at release is held
    s = State()
    from groundstation.control.rigid_body import propagate
    t = 0.0
    while t < 12.0:
        law.set_pilot_input(600, 0, 0, 800 if t < 3.0 else 0, t=t)
        out = law.step(t, s)
        s = propagate(s, out.fx, out.fy, 0.02, params)
        t += 0.02
        if 3.05 < t < 3.15:
            assert law.mode == "settle"
    held = law.hold_heading
    assert law.mode == "cruise" and held is not None
    assert abs(math.remainder(s.theta - held, 2 * math.pi)) < math.radians(2)
    assert abs(s.vy) < 0.02
    assert s.vx == pytest.approx(0.5 * (600 / 1000 - 0.05) / 0.95, abs=0.03)
    assert law.law_id == 7
