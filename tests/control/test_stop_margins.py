"""The stop's c filter after the brake (issue 18 goal 3, docs/control.md "Sixth round (branch stop9): the stop's
margins"): on noise-free states of eq. 2.11 a filter started with an error ends that error times
(1 − a)^n = e^(−t/τ) off the same filter started on the true c (its model term, eq. 2.10, does not depend on ĉ),
so the terminal mode keeps turning for a c that is gone for about c_tau_s · ln(error / c_tol); ``c_tau_brake_s``
is the time constant of the brake alone."""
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
    return _c_hat_after(keys, p, e0, span, mode) - _c_hat_after(keys, p, 0.0, span, mode)


@pytest.mark.parametrize("tau", [1.0, 2.0, 3.0])
def test_c_filter_error_decays_with_its_time_constant(params, tau):
    e = _error_left({"c_tau_s": tau}, params, 0.05, 3.0)
    assert e == pytest.approx(0.05 * math.exp(-3.0 / tau), rel=0.01)


def test_ghost_c_lasts_tau_ln_error_over_c_tol(params):
    """From an error of 0.05 kg m²/s the filter is within c_tol 0.004 of the truth after c_tau_s ln(0.05/0.004):
    5.1 s at c_tau_s 2, 7.6 s at 3."""
    for tau in (2.0, 3.0):
        t_ghost = tau * math.log(0.05 / 0.004)
        assert _error_left({"c_tau_s": tau}, params, 0.05, t_ghost - 0.3) > 0.004
        assert _error_left({"c_tau_s": tau}, params, 0.05, t_ghost + 0.3) < 0.004


def test_c_tau_brake_s_is_the_brakes_time_constant(params):
    p = params
    assert make_law("stop", {"c_tau_s": 3.0}, p).c_tau_brake_s == 3.0          # unset: c_tau_s
    both = {"c_tau_s": 3.0, "c_tau_brake_s": 0.5}
    assert _error_left(both, p, 0.05, 1.0, "brake") == pytest.approx(0.05 * math.exp(-1.0 / 0.5), rel=0.01)
    assert _error_left({"c_tau_s": 3.0}, p, 0.05, 1.0, "brake") == pytest.approx(0.05 * math.exp(-1.0 / 3.0),
                                                                                rel=0.01)
    assert _error_left(both, p, 0.05, 1.0) == pytest.approx(0.05 * math.exp(-1.0 / 3.0), rel=0.01)
