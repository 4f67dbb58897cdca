"""Issue 18, goal 1, sixth round (docs/control.md, "Sixth round (branch turn9)"): with the Cricket units at
+-0.30 m instead of the thesis's +-0.1016 m (missions/turn_fast_wide.toml: the [vehicle.belief.cricket]
belief and the [vehicle.cricket] truth), turn_fast's hold meets the turn goal on runs where the thesis's baseline misses it by
the estimate — measured on thesis-sim seeds 53 (hold rms 0.69 deg, estimate 0.65 deg) and 55 (0.65, 0.62 deg),
seeds outside both the tuning set 11-20 and the goal's 1-10 — with the estimate's own error at least 40 % smaller
(measured 0.34 and 0.23 deg; the filter's sigma over the hold halves, 0.37 -> 0.18 deg)."""
from groundstation.sweep.engine import study_figures
from groundstation.sweep.figures import TURN_GOAL

RUNS = (53, 55)


def test_the_wide_baseline_meets_the_goal_where_the_thesis_baseline_misses_by_the_estimate():
    base = {"fidelity": "real", "delay_compensation": True, "duration": 16.3, "link_profile": "thesis-sim"}
    jobs = [((m, s), m, dict(base), s) for m in ("turn_fast", "turn_fast_wide") for s in RUNS]
    figs = study_figures(jobs, "control_goals", 1)
    for s in RUNS:
        narrow, wide = figs[("turn_fast", s)], figs[("turn_fast_wide", s)]
        assert narrow["rms_deg"] > TURN_GOAL["rms_deg"] and narrow["est_rms_deg"] > TURN_GOAL["rms_deg"], (s, narrow)
        assert all(wide[k] <= v for k, v in TURN_GOAL.items()), (s, wide)
        assert wide["est_rms_deg"] < 0.6 * narrow["est_rms_deg"], (s, wide, narrow)
