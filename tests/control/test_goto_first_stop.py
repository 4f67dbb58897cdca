"""The goto law's seventh-round parameter (issue 18 goal 2; docs/control.md, "Seventh round (branch wp10)"): a
correction's alignment turn done at its first stop inside its tolerance (``correct_omega``), on single steps of
the law from constructed states."""
import math

from groundstation.control.registry import make_law
from groundstation.control.state import State

TARGET = [1.0, 0.3]                      # 0.3 m to the left of where the stop ended: a turn in place first
HERE = State(x=1.0, y=0.0, theta=0.0)


def _correcting(vehicle, **extra):
    """A goto law whose stop has just ended at HERE, 0.3 m from its waypoint: step 6 sends it back to step 1."""
    law = make_law("goto", {"waypoints": [TARGET], "align_miss": 0.5, **extra}, vehicle)
    law.step(0.0, HERE)
    law._go("point", 0.02)
    law.step(0.04, HERE)
    assert law.mode == "align" and law.correcting
    return law


def _inside(law, omega):
    """A state inside the alignment's tolerance (half of it off the heading), turning at ``omega``."""
    return State(x=1.0, y=0.0, theta=law.sub.heading + 0.5 * law.sub.delta, omega=omega)


def test_a_correction_turn_ends_at_its_first_stop_inside_the_band(vehicle):
    law = _correcting(vehicle, correct_omega=0.15)
    assert math.radians(3.0) < law.sub.delta <= math.radians(30.0)     # the coarse band of align_miss
    law.step(0.06, _inside(law, 0.3))                                   # inside, still swinging: not a stop
    assert law.mode == "align"
    law.step(0.08, _inside(law, 0.1))                                   # inside and (nearly) stopped: the hop
    assert law.mode == "move"


def test_without_it_the_turn_waits_for_stillness_and_settling(vehicle):
    law = _correcting(vehicle)
    for i in range(20):                                                 # 0.4 s at 0.1 rad/s, inside the band
        law.step(0.06 + 0.02 * i, _inside(law, 0.1))
    assert law.mode == "align"                                          # not still (0.05 rad/s, low-passed)


def test_a_leg_s_alignment_is_not_a_correction(vehicle):
    law = make_law("goto", {"waypoints": [TARGET], "align_miss": 0.5, "correct_omega": 0.15}, vehicle)
    law.step(0.0, HERE)
    assert law.mode == "align" and not law.correcting
    law.step(0.02, _inside(law, 0.1))
    assert law.mode == "align"                                          # the leg's turn keeps its settling


# thesis-sim, seed 32 (a seed of the seventh round's check, 21-60): waypoints_fast's worst corner (m) and time home
# (s) with correct_omega 0.3, as measured by `hover-gs sweep waypoints_seeds --set correct_omega=0.3` on this
# branch.  As shipped (correct_omega off) this seed never gets home within the goto's 80 s: its third correction
# at (-1, 1) is a turn of 17.04 s with 30 fan reversals, swinging between 2 and 89 deg (docs/control.md).
THESIS_SIM_SEED_32 = (0.0656, 49.38)


def test_a_first_stop_correction_gets_seed_32_home():
    from groundstation.sweep.engine import study_figures
    from groundstation.sweep.figures import WAYPOINT_GOAL

    settings = {"fidelity": "real", "link_profile": "thesis-sim", "correct_omega": 0.3}
    fig = study_figures([("s32", "waypoints_fast", settings, 32)], "control_goals", 1)["s32"]
    corner, home = THESIS_SIM_SEED_32
    assert fig["corner_m"] <= corner + 0.001 and fig["home_s"] <= home + 0.05
    assert fig["corner_m"] <= WAYPOINT_GOAL["corner_m"] and fig["home_s"] <= WAYPOINT_GOAL["home_s"]
