"""Issue 18, goal 1, fifth round (docs/control.md, "Fifth round (branch turn8): the hold"): turn_fast's hold
with the EKF's rate the mean of its last 3 gyro samples (`rate_mean_samples`) and the law's Ω low-pass at
0.04 s meets the turn goal on the tuning seeds where the fourth round's settings (the last sample, 0.06 s)
missed it — measured: thesis-sim 18 (rms 0.56°, worst 1.01°), f2m-f2m-22k 19 (rms 0.76°, goal 0.75°) — and
those settings miss it again on the same runs."""
RUNS = (("thesis-sim", 18), ("f2m-f2m-22k", 19))


def test_turn_fast_meets_the_goal_where_the_last_gyro_sample_missed(fly_turn_fast):
    figs = fly_turn_fast(RUNS, {"shipped": {}, "last": {"control.ins.rate_mean_samples": 1, "omega_tau_s": 0.06}})
    for prof, seed in RUNS:
        assert fly_turn_fast.meets(figs[(prof, seed, "shipped")], prof), (prof, seed, figs[(prof, seed, "shipped")])
        assert not fly_turn_fast.meets(figs[(prof, seed, "last")], prof), (prof, seed, figs[(prof, seed, "last")])
