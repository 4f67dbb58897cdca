"""The stop's c filter after the brake (issue 18 goal 3, docs/control.md "Sixth round (branch stop9): the stop's
margins"): on noise-free states of eq. 2.11 a filter started with an error ends that error times
(1 − a)^n = e^(−t/τ) off the same filter started on the true c (its model term, eq. 2.10, does not depend on ĉ),
so the terminal mode keeps turning for a c that is gone for about c_tau_s · ln(error / c_tol); and
stop_terminal's brake exit (``vx_terminal`` 0.15) on a seed outside 1-10."""
import math

import pytest

from groundstation.control.registry import make_law
from groundstation.control.rigid_body import rk4_step
from groundstation.control.state import State

DT = 0.02


def _c_hat_after(keys, p, e0, span, mode):
    """ĉ after ``span`` s of a torque and a push along X while turning (c changes by eq. 2.10), the filter started
    ``e0`` (kg m²/s) off the true c, then fed by the law's own steps in ``mode`` (brake: from Ω 2 rad/s, which
    keeps it there; terminal: from 0.5 rad/s)."""
    law = make_law("stop", keys, p)
    law.mode = mode
    st = (0.0, 0.0, 0.0, 0.05, 0.1, 2.0 if mode == "brake" else 0.5)
    law.c_filter(0.0, State(*st), p.J * st[5] + p.d * p.m * st[4] + e0)
    for k in range(1, round(span / DT) + 1):
        for _ in range(10):
            st = rk4_step(st, 0.3, 0.1, DT / 10, p)
        law.step(k * DT, State(*st))
    assert law.mode == mode
    return law._c_hat


def _error_left(keys, p, e0, span, mode="terminal"):
    """The part of ĉ's error due to its start error ``e0``: ĉ less that of the same filter started on c."""
    return _c_hat_after(keys, p, e0, span, mode) - _c_hat_after(keys, p, 0.0, span, mode)


@pytest.mark.parametrize("tau", [1.0, 2.0, 3.0])
@pytest.mark.parametrize("mode", ["brake", "terminal"])
def test_c_filter_error_decays_with_its_time_constant(params, tau, mode):
    """In the brake too (which does not use c): what the spin-down leaves in ĉ is what the terminal mode
    starts from."""
    e = _error_left({"c_tau_s": tau}, params, 0.05, 3.0 if mode == "terminal" else 1.0, mode)
    if mode == "brake":
        assert e == pytest.approx(0.05 * math.exp(-1.0 / tau), rel=0.01)
        return
    assert e == pytest.approx(0.05 * math.exp(-3.0 / tau), rel=0.01)


def test_ghost_c_lasts_tau_ln_error_over_c_tol(params):
    """From an error of 0.05 kg m²/s the filter is within c_tol 0.004 of the truth after c_tau_s ln(0.05/0.004):
    5.1 s at c_tau_s 2, 7.6 s at 3."""
    for tau in (2.0, 3.0):
        t_ghost = tau * math.log(0.05 / 0.004)
        assert _error_left({"c_tau_s": tau}, params, 0.05, t_ghost - 0.3) > 0.004
        assert _error_left({"c_tau_s": tau}, params, 0.05, t_ghost + 0.3) < 0.004


def _fly(seed, link, extra=None):
    """stop_terminal in lockstep at real fidelity through the sweep engine (the runs of
    benchmarks/bench_control.py and of ``hover-gs sweep stop_margins``, delay compensation on): its goal figures."""
    from groundstation.sweep.engine import study_figures

    settings = {"fidelity": "real", "link_profile": link, "delay_compensation": True, **(extra or {})}
    return study_figures([("run", "stop_terminal", settings, seed)], "control_goals", 1)["run"]


def test_stop_terminal_enters_terminal_on_the_brakes_slow_set_and_meets_the_goal():
    """thesis-sim seed 56 (neither the goal's seeds nor a tuning seed of the fourth round): with the brake's exit
    at |V_X| < 0.1 m/s (the fourth round's) law 2.16 holds V_X ≈ m Ω V_Y / k1 above it until 8.6 s and the energy
    is below 0.1 % only at 13.3 s; with stop_terminal's `vx_terminal` 0.15 every part of the goal is met."""
    from groundstation.sweep.figures import STOP_GOAL as goal      # 12 s, 0.02 rad/s, 0.01 m/s (the issue's)

    now = _fly(56, "thesis-sim")
    old = _fly(56, "thesis-sim", {"vx_terminal": 0.1})
    assert old["t_0p1pct_s"] > goal["t_0p1pct_s"]
    assert all(now[k] <= v for k, v in goal.items()), now
