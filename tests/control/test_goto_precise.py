"""The goto law's fourth-round parameter (issue 18 goal 2; docs/control.md, "Fourth round"): the straight hop
for a small miss after a stop (``straight_m``), on single steps of the law from constructed states."""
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
