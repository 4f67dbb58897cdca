"""Issue 18, goal 1, fifth round (docs/control.md, "Fifth round (branch turn8): the hold"): turn_fast's hold
with the EKF's rate the mean of its last 3 gyro samples (`rate_mean_samples`) and the law's Ω low-pass at
0.04 s meets the turn goal on the tuning seeds where the fourth round's settings (the last sample, 0.06 s)
missed it — measured: thesis-sim 18 (rms 0.56°, worst 1.01°), f2m-f2m-22k 19 (rms 0.76°, goal 0.75°) — and
those settings miss it again on the same runs."""
from groundstation.sweep.engine import study_figures
from groundstation.sweep.figures import SLOW_LINK_FACTOR, TURN_GOAL

RUNS = (("thesis-sim", 18), ("f2m-f2m-22k", 19))


def test_turn_fast_meets_the_goal_where_the_last_gyro_sample_missed():
    base = {"fidelity": "real", "delay_compensation": True, "duration": 16.3}
    jobs = []
    for prof, seed in RUNS:
        jobs.append(((prof, seed, "shipped"), "turn_fast", {**base, "link_profile": prof}, seed))
        jobs.append(((prof, seed, "last"), "turn_fast", {**base, "link_profile": prof,
                                                          "control.ins.rate_mean_samples": 1,
                                                          "omega_tau_s": 0.06}, seed))
    figs = study_figures(jobs, "control_goals", 2)

    def meets(prof, seed, what):
        f = 1.0 if prof == "thesis-sim" else SLOW_LINK_FACTOR
        return all(figs[(prof, seed, what)][k] <= v * f for k, v in TURN_GOAL.items())

    for prof, seed in RUNS:
        assert meets(prof, seed, "shipped"), (prof, seed, figs[(prof, seed, "shipped")])
        assert not meets(prof, seed, "last"), (prof, seed, figs[(prof, seed, "last")])
