"""Our stop law (law = "stop"): its modes on given states, the terminal mode's sculling of c = Π + d P_Y in the
ideal model (eq. 2.10: ċ = −d P_X Π/J), the registry entry."""
import math

import pytest

from groundstation.control import laws
from groundstation.control.ideal import simulate_ideal
from groundstation.control.registry import LawParamError, make_law, validate_law_params
from groundstation.control.state import State


def test_brake_mode_is_law_2_16(params):
    law = make_law("stop", {"k1": 1.0, "k2": 2.5}, params)
    s = State(vx=0.2, vy=-0.7, omega=6.4)                 # Table 6.1
    out = law.step(0.0, s)
    assert out.mode == "brake"
    assert (out.fx, out.fy) == laws.zero_velocity_2_16(*s.momenta(params), params, 1.0, 2.5)


def test_terminal_rate_follows_c(params):
    law = make_law("stop", {"omega_scull": 0.5, "c_full": 0.05, "c_tol": 0.002}, params)
    assert law.terminal_rate(0.1) == 0.5
    assert law.terminal_rate(-0.1) == -0.5
    assert law.terminal_rate(0.0125) == pytest.approx(0.25)
    assert law.terminal_rate(0.0015) == 0.0


def test_modes_terminal_then_rest(params):
    law = make_law("stop", {}, params)
    # on law 2.16's slow set: V_X = 0, V_Y = d Ω, Ω = c/(J + d²m) with c = 0.03 (Table 6.1's)
    om = 0.03 / (params.J + params.d ** 2 * params.m)
    slow = State(vy=params.d * om, omega=om)
    out = law.step(0.0, slow)
    assert out.mode == "terminal"                       # slow enough to leave the brake at once
    assert out.fy != 0.0
    # c = J Ω + d m V_Y > 0: the reference turns in the sense of c, and P_X is pushed forward (ċ < 0)
    assert law.terminal_rate(0.03) > 0
    t = 0.0
    for _ in range(200):                                  # at rest for 4 s: the low-passed state decays
        t += 0.02
        out = law.step(t, State())
    assert out.mode == "rest" and (out.fx, out.fy) == (0.0, 0.0)
    assert law.switches == 2


def test_ideal_twin_stops_from_table_6_1_with_less_left_than_law_2_16(vehicle):
    """Ideal model: law 2.16 ends on its slow set with c ≠ 0 (Ω = c/(J + d²m)); the stop law sculls c away
    and ends at rest.  Energies of eq. 2.14 at 20 s against the start."""
    start = State(vx=0.2, vy=-0.7, omega=6.4)
    z = simulate_ideal(make_law("zero_velocity", {"k1": 1.0, "k2": 2.5}, vehicle), start, vehicle, 20.0)
    s = simulate_ideal(make_law("stop", {}, vehicle), start, vehicle, 20.0)
    assert s["energy"][-1] < 1e-4 * s["energy"][0]
    assert s["energy"][-1] < 0.2 * z["energy"][-1]
    assert abs(s["omega"][-1]) < 0.02 and math.hypot(s["vx"][-1], s["vy"][-1]) < 0.01


def test_registry_stop(vehicle):
    q = validate_law_params("stop", {}, vehicle)
    assert q["k1"] == 1.0 and q["k2"] == 2.5 and q["omega_rest"] == 0.02
    with pytest.raises(LawParamError) as e:
        validate_law_params("stop", {"heading": 1.0}, vehicle)
    assert e.value.field == "heading"
    with pytest.raises(LawParamError) as e:
        validate_law_params("stop", {"cone_deg": 90.0}, vehicle)
    assert e.value.field == "cone_deg"
    with pytest.raises(LawParamError) as e:
        validate_law_params("stop", {"k1": True}, vehicle)
    assert e.value.field == "k1"
