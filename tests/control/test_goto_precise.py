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


# f2m-f2m-22k with delay compensation, seed 4: waypoints_fast's worst corner (m) and time home (s), as measured by
# `python benchmarks/bench_control.py --goals waypoints --seeds 1-10 --settings after --per-seed` (0.0738 m and
# 51.80 s in the fourth round; with the seventh round's correct_omega 0.0871 m and 50.30 s).
# Without straight_m and align_miss (the third round's mission) this seed never gets home within the 80 s of the
# goto phase: the stop at (-1, -1) ends 0.225 m from it and three corrections by turns in place follow.
F2M_SEED_4 = (0.0871, 50.30)


def test_waypoints_fast_gets_home_on_the_slow_link():
    from groundstation.sweep.engine import study_figures
    from groundstation.sweep.figures import WAYPOINT_GOAL

    settings = {"fidelity": "real", "link_profile": "f2m-f2m-22k", "delay_compensation": True}
    fig = study_figures([("s4", "waypoints_fast", settings, 4)], "control_goals", 1)["s4"]
    corner, home = F2M_SEED_4
    assert fig["corner_m"] <= corner + 0.001 and fig["home_s"] <= home + 0.05
    assert fig["corner_m"] <= WAYPOINT_GOAL["corner_m"] and fig["home_s"] <= WAYPOINT_GOAL["home_s"]
