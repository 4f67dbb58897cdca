"""The goto law's fourth-round parameters (issue 18 goal 2; docs/control.md, "Fourth round"): the straight hop
for a small miss after a stop (``straight_m``) and the alignment heading re-solved near the end of the turn
(``align_track_deg``).  Single steps of the law on constructed states; the slide is checked against a numerical
integration of the turn's kinematics, not against :func:`~groundstation.control.goto.turn_displacement`."""
import math

import numpy as np
import pytest

from groundstation.control.goto import GotoLaw
from groundstation.control.registry import make_law
from groundstation.control.state import State


def _at_point(vehicle, target, state, **extra):
    """A goto law whose stop has just ended at ``state`` (mode "point", the step-6 test), one step on."""
    law = make_law("goto", {"waypoints": [target], **extra}, vehicle)
    law.step(0.0, state)                             # the first step decides its own first leg ...
    law._go("point", 0.02)                           # ... then, as after a stop, back to step 6
    out = law.step(0.04, state)
    return law, out


def test_a_target_behind_is_reached_in_reverse_without_a_turn(vehicle, params):
    # 0.2 m behind the tail, 0.02 m across: the fan reversed (law 2.30, P̄_X < 0), no turn in place
    here = State(x=1.0, y=0.0, theta=0.0)
    law, out = _at_point(vehicle, [0.8, 0.02], here, straight_m=0.05)
    assert law.mode == "move" and law.dir == -1.0
    # law 2.30 from rest: F_X = −k1 (0 − P̄_X)/m with P̄_X = −m · approach_k · 0.2 (below the cruise speed)
    assert out.fx == pytest.approx(-GotoLaw.K1_MOVE * 0.4 * 0.2, rel=1e-6)
    law, _ = _at_point(vehicle, [0.8, 0.02], here)   # without straight_m: a turn in place first
    assert law.mode == "align"


def test_a_miss_too_far_across_still_turns(vehicle):
    here = State(x=1.0, y=0.0, theta=0.0)
    law, _ = _at_point(vehicle, [0.8, 0.08], here, straight_m=0.05)   # 0.08 m across > 0.05 m
    assert law.mode == "align"
    law, _ = _at_point(vehicle, [1.01, 0.12], here, straight_m=0.15)  # 0.01 m along: nothing to hop
    assert law.mode == "align"


def _slide(theta0: float, theta1: float, p, n: int = 20001) -> np.ndarray:
    """Displacement of a turn in place θ0 → θ1 with P_X = 0 and c = Π + d P_Y = 0 (eq. 2.10): the body
    velocity is (0, −Π/(m d)), so dr/dθ = B(θ)(0, −J/(m d)); integrated numerically (trapezoid)."""
    th = np.linspace(theta0, theta1, n)
    g = p.J / (p.m * p.d)
    dr = np.stack([g * np.sin(th), -g * np.cos(th)])          # B(θ)(0, −g) = (g sin θ, −g cos θ)
    return np.trapezoid(dr, th, axis=1)


@pytest.mark.parametrize("track", [None, 30.0])
def test_alignment_heading_is_resolved_from_where_the_craft_is(vehicle, params, track):
    extra = {} if track is None else {"align_track_deg": track}
    law = make_law("goto", {"waypoints": [[1.0, 1.0]], **extra}, vehicle)
    law.step(0.0, State())                          # from rest at the origin: the alignment turn's heading
    assert law.mode == "align"
    h0 = law.sub.heading
    # the turn went elsewhere than predicted: 8.5 cm across the route, 11° short of its heading, turning
    x, y, th = 0.06, -0.06, h0 - math.radians(11.0)
    law.step(0.02, State(x=x, y=y, theta=th, omega=0.3))
    h = law.sub.heading
    if track is None:
        assert h == h0                               # solved once, at the turn's start
        return
    def off_deg(heading):                            # the nose's miss of the target after the rest of the slide
        end = np.array([x, y]) + _slide(th, heading, params)
        return math.degrees(abs(math.remainder(heading - math.atan2(1.0 - end[1], 1.0 - end[0]), 2 * math.pi)))
    assert off_deg(h0) > 0.5                         # the heading solved at the start misses ...
    assert off_deg(h) < 0.01                         # ... the re-solved one points at the target
    assert law.aim == pytest.approx((1.0, 1.0))
