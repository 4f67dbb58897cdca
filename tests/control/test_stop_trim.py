"""The stop law's fourth-round options (issue 18, goal 3): the c filter on its own model (eq. 2.10), the trim
impulse against the rigid-body model (eq. 2.11), the rest's trim cycle, and stop_terminal at real fidelity on a
tuning seed that the third round's settings miss."""
import math
import random

import pytest

from groundstation.control.registry import make_law
from groundstation.control.rigid_body import rk4_step
from groundstation.control.state import State


def _run(st, fx, fy, span, p, h=0.002):
    n = max(1, round(span / h))
    for _ in range(n):
        st = rk4_step(st, fx, fy, span / n, p)
    return st


def test_c_filter_follows_c_through_forces_and_sculling(params):
    """Noise-free states of eq. 2.11 under a torque and a push along X while turning: c changes only by
    ċ = −d m V_X Ω, and the filter (driven by that model, pulled toward J Ω + d m V_Y) stays on the true c."""
    p = params
    law = make_law("stop", {"c_tau_s": 2.0}, p)
    st = (0.0, 0.0, 0.0, 0.0, 0.05, 0.4)
    c0 = p.J * st[5] + p.d * p.m * st[4]
    t, dt = 0.0, 0.02
    worst = 0.0
    for k in range(300):                      # 6 s: a lateral force (torque) for 2 s, then a push along X
        fx, fy = (0.0, 0.15) if k < 100 else (0.3, 0.0)
        st = _run(st, fx, fy, dt, p)
        t += dt
        s = State(*st)
        c_true = p.J * s.omega + p.d * p.m * s.vy
        c_hat = law.c_filter(t, s, c_true)
        worst = max(worst, abs(c_hat - c_true))
    assert abs(c_true - c0) > 0.01           # the push while turning did change c (eq. 2.10)
    assert worst < 2e-4                      # the filter's model carries it (a 2 s low-pass lags by ~ċ·τ)


def test_c_filter_noise_is_the_first_order_filters(params):
    """At rest with white noise σ_Ω on the estimate's Ω: the filter's σ is J σ_Ω √(a/(2 − a)), a = 1 − e^(−Δt/τ)
    (the stationary variance of y ← y + a (u − y)); 1/10 of J σ_Ω for τ = 2 s at 50 Hz."""
    p = params
    tau, dt, sig = 2.0, 0.02, 0.04
    law = make_law("stop", {"c_tau_s": tau}, p)
    rng = random.Random(3)
    out = []
    for k in range(20000):
        om = rng.gauss(0.0, sig)
        s = State(omega=om)
        out.append(law.c_filter(k * dt, s, p.J * om))
    tail = out[1000:]
    mean = sum(tail) / len(tail)
    sd = math.sqrt(sum((x - mean) ** 2 for x in tail) / len(tail))
    a = 1.0 - math.exp(-dt / tau)
    want = p.J * sig * math.sqrt(a / (2.0 - a))
    assert sd == pytest.approx(want, rel=0.1)
    assert sd < 0.11 * p.J * sig


@pytest.mark.parametrize("omega, vx", [(0.025, 0.0), (-0.02, 0.012), (0.0, -0.01), (0.015, -0.008)])
def test_trim_impulse_cancels_omega_and_vx(params, omega, vx):
    """The impulse of :meth:`trim_impulse`, given as a short constant force to eq. 2.11, stops the turn, and
    the drift along X too when the torque fits in the cone of the F_X that needs."""
    p = params
    law = make_law("stop", {}, p)
    ix, iy = law.trim_impulse(omega, vx)
    assert abs(iy) <= abs(ix) * math.tan(math.radians(23.0)) + 1e-12     # on or inside the rudder's cone
    span = 0.3
    st = _run((0.0, 0.0, 0.0, vx, 0.0, omega), ix / span, iy / span, span, p)
    assert abs(st[5]) < 0.02 * abs(omega) + 1e-6
    # V_X: what the cone asks beyond −m V_X (a torque needs F_X) is left for the next trim
    assert st[3] == pytest.approx(vx + ix / p.m, abs=0.0005)
    if abs(iy) < abs(p.m * vx) * math.tan(math.radians(23.0)):
        assert ix == pytest.approx(-p.m * vx) and abs(st[3]) < 0.0005


def test_rest_trims_a_constant_residual_then_rests_again(params):
    """In rest with a constant estimate (the force-free craft keeps its state), the law waits
    ``trim_settle_s`` + ``trim_window_s``, then gives one pulse against the mean Ω and V_X, then rests."""
    p = params
    law = make_law("stop", {"trim_window_s": 1.0, "trim_settle_s": 0.5, "trim_force_N": 0.1,
                            "trim_lag_s": 0.05}, p)
    law.mode = "rest"
    law._rest_from(0.0)
    s = State(vx=0.006, omega=0.015)
    t, outs = 0.0, []
    for _ in range(150):
        t += 0.02
        outs.append((t, law.step(t, s)))
    trims = [(t, o) for t, o in outs if o.mode == "trim"]
    assert trims and 1.5 - 0.03 <= trims[0][0] <= 1.5 + 0.03
    ix, iy = law.trim_impulse(0.015, 0.006)
    span = math.hypot(ix, iy) / 0.1
    f = trims[0][1]
    assert (f.fx, f.fy) == pytest.approx((ix / span, iy / span))
    assert f.fx < 0.0 and f.fy > 0.0          # against V_X; F_Y > 0 gives Ω̇ = −d F_Y / J < 0
    assert len(trims) == pytest.approx((span + 0.05) / 0.02, abs=1.01)
    assert outs[-1][1].mode == "rest" and (outs[-1][1].fx, outs[-1][1].fy) == (0.0, 0.0)


def test_trims_off_by_default(params):
    law = make_law("stop", {}, params)
    law.mode = "rest"
    s = State(vx=0.006, omega=0.015)
    modes = {law.step(0.02 * k, s).mode for k in range(1, 400)}
    assert modes == {"rest"}


def test_c_resume_keeps_c_counted_as_gone(params):
    law = make_law("stop", {"c_tol": 0.004, "c_resume": 0.006}, params)
    assert law.terminal_rate(0.005) > 0.0     # not yet within c_tol: sculled
    assert law.terminal_rate(0.0035) == 0.0
    assert law.terminal_rate(0.0055) == 0.0   # once within c_tol, up to c_resume counts as gone
    assert law.terminal_rate(0.0065) > 0.0
    assert law.terminal_rate(0.0055) > 0.0


def test_stop_terminal_tuning_seed_meets_the_goal_and_the_third_round_did_not(bench_fly):
    """stop_terminal at real fidelity, thesis-sim, tuning seed 14: the third round's settings (the new keys
    off) reach 0.1 % of the energy only at 12.58 s (a terminal restart on the estimate's c, σ_c ≈ 0.004);
    the shipped mission meets every part of the goal."""
    now = bench_fly(14, "thesis-sim", {})
    old = bench_fly(14, "thesis-sim", {"trim_window_s": 0.0, "c_tau_s": 0.0, "c_resume": 0.0, "rest_exit": 2.0})
    from groundstation.sweep.figures import STOP_GOAL as goal     # 12 s, 0.02 rad/s, 0.01 m/s (the issue's)

    assert goal == {"t_0p1pct_s": 12.0, "omega_end": 0.02, "v_end": 0.01}
    assert old["t_0p1pct_s"] > goal["t_0p1pct_s"]
    assert all(now[k] <= v for k, v in goal.items()), now


@pytest.fixture(scope="module")
def bench_fly():
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("bench_control", root / "benchmarks" / "bench_control.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    from groundstation.sweep.engine import study_figures

    def fly(seed, link, extra):
        dc = dict(bench.LINKS)[link]
        name, settings = bench.setting_of("stop", "after", link, dc)
        settings.update(extra)
        figs = study_figures([("run", name, settings, seed)], "control_goals", 1)
        return figs["run"]

    return fly
