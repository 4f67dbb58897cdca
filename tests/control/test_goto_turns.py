"""The goto law's fifth-round options for its turns in place (issue 18 goal 2; docs/control.md, "Fifth round"):
``turn_reverse_below_N`` (small reverse F_X requests served forward on the rudder cone's edge) and
``turn_side_hysteresis_N`` (requests outside the cone on its edge, on the fan's current side), on single steps of
the turn primitive from constructed states, against the cone's geometry computed here."""
import math

import pytest

from groundstation.control.goto import _SmoothTurn
from groundstation.control.heading import smooth_heading_force
from groundstation.control.registry import law_spec, make_law, validate_law_params
from groundstation.control.state import State

COT = 1.0 / math.tan(math.radians(23.0))     # the rudder's cone, 23° (eq. 4.3's reach)
SMOOTH = {p.name: p.default for p in law_spec("heading").variant("smooth").params}


def turn(params, **kw):
    return _SmoothTurn(params, 0.0, math.radians(3.0), dict(SMOOTH, omega=1.5), **kw)


# 0.5 rad off the target, at rest but for 0.02 m/s forward: the smooth law's P_X servo asks F_X = −k1 V_X = −0.12 N
# (c = 0, so no sculling), and F_Y = k_ω J 1.5 tanh(0.5/1.5)/d for the turn — far outside the cone
SLIDING = State(theta=0.5, vx=0.02)


def test_smooth_request_is_as_computed(params):
    fx, fy = smooth_heading_force(SLIDING, params, 0.0, **dict(SMOOTH, omega=1.5))
    assert fx == pytest.approx(-6.0 * 0.02)
    assert fy == pytest.approx(4.0 * params.J * 1.5 * math.tanh(0.5 / 1.5) / params.d)
    assert abs(fy) > abs(fx) * math.tan(math.radians(23.0))


def test_default_is_the_smooth_laws_force(params):
    out = turn(params).step(0.0, SLIDING)
    assert (out.fx, out.fy) == smooth_heading_force(SLIDING, params, 0.0, **dict(SMOOTH, omega=1.5))


def test_reverse_below_serves_a_small_reverse_request_forward_on_the_cone_edge(params):
    _, fy0 = smooth_heading_force(SLIDING, params, 0.0, **dict(SMOOTH, omega=1.5))
    out = turn(params, reverse_below_N=0.5).step(0.0, SLIDING)       # −0.12 N ≥ −0.5 N: forward
    assert out.fy == fy0 and out.fx == pytest.approx(abs(fy0) * COT)
    assert math.hypot(out.fx, out.fy) < SMOOTH["f_max"]               # not clipped
    out = turn(params, reverse_below_N=0.1).step(0.0, SLIDING)       # −0.12 N < −0.1 N: as asked
    assert out.fx == pytest.approx(-0.12)


def test_side_hysteresis_keeps_the_fans_side_on_the_cone_edge(params):
    _, fy0 = smooth_heading_force(SLIDING, params, 0.0, **dict(SMOOTH, omega=1.5))
    law = turn(params, side_hysteresis_N=0.2)
    law.side = 1.0                                                    # forward: −0.12 N is within 0.2 N
    out = law.step(0.0, SLIDING)
    assert out.fy == fy0 and out.fx == pytest.approx(abs(fy0) * COT) and law.side == 1.0
    law = turn(params, side_hysteresis_N=0.1)                         # beyond 0.1 N: the reverse edge
    law.side = 1.0
    out = law.step(0.0, SLIDING)
    assert out.fy == fy0 and out.fx == pytest.approx(-abs(fy0) * COT) and law.side == -1.0
    back = State(theta=0.5, vx=-0.01)                                 # +0.06 N within 0.1 N: stays reverse
    out = law.step(0.02, back)
    assert out.fx < 0.0 and law.side == -1.0


def test_goto_options_default_off_and_side_hysteresis_only_before_a_long_move(vehicle):
    q = validate_law_params("goto", {"waypoints": [[1.0, 0.0]]}, vehicle)
    assert q["turn_reverse_below_N"] == 0.0 and q["turn_side_hysteresis_N"] == 0.0
    law = make_law("goto", {"waypoints": [[0.0, 2.0]], "turn_side_hysteresis_N": 0.2}, vehicle)
    law.step(0.0, State())                                            # an alignment before a 2 m move
    assert law.mode == "align" and law.sub.side_h == 0.2
    law = make_law("goto", {"waypoints": [[0.0, 0.2]], "turn_side_hysteresis_N": 0.2}, vehicle)
    law.step(0.0, State())                                            # 0.2 m: shorter than SIDE_MIN_M
    assert law.mode == "align" and law.sub.side_h == 0.0
