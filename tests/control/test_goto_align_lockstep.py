"""waypoints_fast's alignment turn at real fidelity (issue 18, third round; docs/control.md, "Third round"):
lockstep runs of a two-leg route from rest (a 90° alignment to the first waypoint, another to the second) with
the mission's ``align_omega`` 0.3 rad/s and with the turn primitive's own 0.05 rad/s side by side.  Figures of
the benchmark's ``control_goals`` set (on the true state): the closest approach to the first waypoint and the
time the second is first within 0.1 m.  Lockstep runs repeat exactly for a seed, so the pins are the measured
figures with a small margin."""
import pytest

from groundstation.sweep.engine import study_figures
from groundstation.sweep.figures import WAYPOINT_GOAL

ROUTE = [[0.0, 1.0], [1.0, 1.0]]
# seed: (closest to [0, 1] (m), time [1, 1] first within 0.1 m (s)) with align_omega 0.3, as measured by these
# runs; with 0.05 the same seeds give 0.0915 m / not within 30 s and 0.0080 m / 18.62 s
PINS = {1: (0.0755, 16.56), 2: (0.0121, 17.28)}


def _settings(align_omega=None):
    st = {"fidelity": "real", "link_profile": "thesis-sim", "duration": 30.0, "phase[0].waypoints": ROUTE,
          "phase[0].until": 30.0}
    if align_omega is not None:
        st["align_omega"] = align_omega
    return st


@pytest.fixture(scope="module")
def figures():
    jobs = [((setting, seed), "waypoints_fast", _settings(ao), seed)
            for setting, ao in (("after", None), ("before", 0.05)) for seed in PINS]
    return study_figures(jobs, "control_goals", 1)


@pytest.mark.parametrize("seed", sorted(PINS))
def test_alignment_ends_when_the_move_can_take_over(figures, seed):
    corner, home = PINS[seed]
    after, before = figures[("after", seed)], figures[("before", seed)]
    assert after["corner_m"] <= corner + 0.001 and after["home_s"] <= home + 0.05
    assert after["corner_m"] <= WAYPOINT_GOAL["corner_m"]
    assert after["home_s"] < before["home_s"]            # the turn primitive's own threshold is slower
