"""The goto law's sixth-round options (issue 18 goal 2; docs/control.md, "Sixth round (branch wp9)"): the alignment
turn's slide with the drift of the c = Π + d P_Y it starts with (``turn_drift_s``) and a forward move's stop
counted longer (``stop_lead_s``), on single steps of the law from constructed states."""
import math

import pytest

from groundstation.control.goto import GotoLaw, turn_displacement
from groundstation.control.registry import make_law
from groundstation.control.state import State

# a stop's end: 0.08 m/s along X left (below stop_vx), sideways 0.04 m/s and a slow turn (the c the stop left)
AFTER_STOP = State(x=-1.0, y=1.0, theta=0.3, vx=-0.05, vy=0.04, omega=0.1)
TARGET = [1.0, 1.0]           # 2 m along room x: the start body Y axis is nearly across the leg


def _aligning(vehicle, state, **extra):
    """A goto law one step into its first alignment turn from ``state``: the law and the heading it turns to."""
    law = make_law("goto", {"waypoints": [TARGET], **extra}, vehicle)
    law.step(0.0, state)
    assert law.mode == "align"
    return law, law.sub.heading


def test_the_drift_is_the_c_left_over_along_the_start_body_y(vehicle, params):
    law = make_law("goto", {"waypoints": [TARGET], "turn_drift_s": 2.0}, vehicle)
    s = AFTER_STOP
    c = params.J * s.omega + params.d * params.m * s.vy          # eq. 2.10's c, from the state's momenta
    side = 2.0 * c / (params.m * params.d)
    dx, dy = law._turn_drift(s)
    assert (dx, dy) == pytest.approx((-math.sin(s.theta) * side, math.cos(s.theta) * side), rel=1e-12)
    assert make_law("goto", {"waypoints": [TARGET]}, vehicle)._turn_drift(s) == (0.0, 0.0)


def test_the_alignment_heading_points_from_where_the_turn_and_its_drift_end(vehicle, params):
    s = AFTER_STOP
    law, heading = _aligning(vehicle, s, turn_drift_s=2.0)
    side = 2.0 * (params.J * s.omega + params.d * params.m * s.vy) / (params.m * params.d)
    ox, oy = turn_displacement(s.theta, heading, params)
    ex, ey = -math.sin(s.theta) * side + ox, math.cos(s.theta) * side + oy
    bearing = math.atan2(TARGET[1] - s.y - ey, TARGET[0] - s.x - ex)
    # nose or tail first, whichever turns less; the fixed point of five iterations to well within 0.1°
    err = math.remainder(heading - bearing, math.pi)
    assert abs(err) < math.radians(0.1)
    _, plain = _aligning(vehicle, s)
    # c/(m d) = 0.0515 m/s over 2 s: 0.1 m nearly across a 2 m leg, about 3° apart
    assert abs(math.remainder(plain - heading, 2 * math.pi)) > math.radians(2.0)
    # from rest there is no c, and the option changes nothing
    rest = State(x=-1.0, y=1.0, theta=0.3)
    assert _aligning(vehicle, rest, turn_drift_s=2.0)[1] == _aligning(vehicle, rest)[1]


def _moving(vehicle, vx, dist, heading=0.5, **extra):
    """A goto law in its move (after the alignment), ``dist`` short of its aim along the heading at ``vx``; the
    waypoint at (1, 0) with ``heading`` (None: without one)."""
    aim = (1.0, 0.0)
    wp = [*aim] if heading is None else [*aim, heading]
    law = make_law("goto", {"waypoints": [wp], "speed": 0.6, "approach_k": 1.2, **extra}, vehicle)
    x = aim[0] - dist if vx > 0 else aim[0] + dist
    s = State(x=x, y=0.0, theta=0.0, vx=vx)
    law.aim, law.dir = aim, (1.0 if vx > 0 else -1.0)
    law._go("move", 0.0)
    law.step(0.02, s)
    return law.mode


def test_a_forward_stop_before_a_heading_starts_earlier_by_the_lead(vehicle, params):
    coast = 0.6 * params.m / GotoLaw.K1_MOVE                    # law 2.16's distance from 0.6 m/s, k1 3 kg/s
    trigger = coast + 0.25 * 0.1                                # ... plus a quarter of tolerance_m
    lead = 0.6 * 0.2                                            # |V_X| × stop_lead_s
    d = trigger + 0.5 * lead                                    # between the two triggers
    assert _moving(vehicle, 0.6, d) == "move"
    assert _moving(vehicle, 0.6, d, stop_lead_s=0.2) == "stop"
    assert _moving(vehicle, 0.6, trigger + 1.5 * lead, stop_lead_s=0.2) == "move"
    # a reverse move's brake is forward thrust, no reversal: no lead
    assert _moving(vehicle, -0.6, d, stop_lead_s=0.2) == "move"
    # a waypoint without a heading is reached by passing it: no lead
    assert _moving(vehicle, 0.6, d, heading=None, stop_lead_s=0.2) == "move"


def _at_point(vehicle, target, state, **extra):
    """A goto law whose stop has just ended at ``state`` (step 6), one step on (as test_goto_precise's)."""
    law = make_law("goto", {"waypoints": [target], "pass_m": 0.07, **extra}, vehicle)
    law.step(0.0, state)
    law._go("point", 0.02)
    law.step(0.04, state)
    return law


def test_a_miss_beside_the_corner_is_corrected_by_the_turn_slide_alone(vehicle, params):
    # seed 2's stop at (-1, 1) (thesis-sim, main): 0.105 m from the corner, mostly across the heading
    here = State(x=-1.043, y=1.096, theta=math.radians(4.0))
    law = _at_point(vehicle, [-1.0, 1.0], here, slide_m=0.05)
    assert law.mode == "slide"
    heading = law.sub.heading
    # the turn from rest ends where eq. 2.10 with c = 0 puts it (turn_displacement): on the corner, within the
    # distance of the corner from the circle of radius J/(m d) about the point that far ahead of the craft
    g = params.J / (params.m * params.d)
    dx, dy = turn_displacement(here.theta, heading, params)
    end = (here.x + dx, here.y + dy)
    cx, cy = here.x + g * math.cos(here.theta), here.y + g * math.sin(here.theta)
    miss = abs(math.hypot(cx + 1.0, cy - 1.0) - g)
    assert math.hypot(end[0] + 1.0, end[1] - 1.0) == pytest.approx(miss, abs=1e-9)
    assert miss < 0.02 and 30.0 < math.degrees(heading - here.theta) < 70.0
    # the option off: the turn and hop of before
    assert _at_point(vehicle, [-1.0, 1.0], here).mode == "align"
    # a corner behind the craft is not on the circle: no slide turn
    assert _at_point(vehicle, [-1.2, 1.0], here, slide_m=0.05).mode == "align"
    # a waypoint with a heading ends with its own turn, whose slide is already aimed for: no slide turn
    assert _at_point(vehicle, [-1.0, 1.0, 0.0], here, slide_m=0.05).mode != "slide"


def test_the_slide_turn_ends_once_the_corner_is_passed(vehicle):
    here = State(x=-1.043, y=1.096, theta=math.radians(4.0))
    law = _at_point(vehicle, [-1.0, 1.0], here, slide_m=0.05)
    assert law.mode == "slide" and law.idx == 0
    law.step(0.06, State(x=-1.01, y=1.03, theta=0.5))   # within pass_m of the corner
    assert law.idx == 1 and law.reached[0][1] == 0
