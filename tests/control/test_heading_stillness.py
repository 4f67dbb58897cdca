"""The proportional heading law's stillness test (step (5) of §2.3.3 on a low-passed estimate) and the
re-entry bound that eq. 2.48 puts on a craft whose c = Π + d P_Y the stop law cannot remove."""
import math

import numpy as np
import pytest

from groundstation.control import laws
from groundstation.control.heading import HybridHeadingLaw, reentry_error_min
from groundstation.control.ideal import simulate_ideal
from groundstation.control.registry import make_law
from groundstation.control.state import State

DT = 0.02   # s, the controller step


def _law(vehicle, tau, **kw):
    return HybridHeadingLaw(vehicle, heading=1.0, tolerance_deg=3.0, variant="proportional", k1=1.0, k2=2.5, k=1.0,
                            stillness_tau_s=tau, **kw)


def test_off_by_default_and_the_class_default_switches_it(vehicle):
    """Off in the missions (the raw test of §2.3.3); the benchmark switches it through ``STILLNESS_TAU_S``."""
    for v in ("proportional", "bang_bang"):
        assert make_law("heading", {"variant": v, "heading": 1.0}, vehicle).stillness_tau_s == 0.0
    old = dict(HybridHeadingLaw.STILLNESS_TAU_S)
    try:
        HybridHeadingLaw.STILLNESS_TAU_S["proportional"] = 0.25
        assert make_law("heading", {"variant": "proportional", "heading": 1.0}, vehicle).stillness_tau_s == 0.25
        assert make_law("heading", {"variant": "bang_bang", "heading": 1.0}, vehicle).stillness_tau_s == 0.0
    finally:
        HybridHeadingLaw.STILLNESS_TAU_S.update(old)


@pytest.mark.parametrize("tau", [0.0, 0.25])
def test_stillness_energy_of_noise_matches_its_variance(vehicle, params, tau):
    """Zero-mean seeded noise on (V_X, V_Y, Ω) at rest: the raw V averages ½mσ_v² + ½mσ_v² + ½Jσ_Ω² (eq. 2.14
    of the variances); the low-passed one keeps a/(2 − a) of it (the stationary variance of
    y ← y + a (x − y)), a = 1 − exp(−dt/τ) — and min(V, V_lp) is below both."""
    rng = np.random.default_rng(5)
    sx, sy, so = 0.003, 0.0023, 0.037          # the INS's noise at rest (real-fidelity traces)
    law = _law(vehicle, tau)
    n = 20000
    vals = np.empty(n)
    v_raw = np.empty(n)
    for i in range(n):
        s = State(0.0, 0.0, 0.0, rng.normal(0, sx), rng.normal(0, sy), rng.normal(0, so))
        vals[i] = law.stillness_energy(i * DT, s)
        v_raw[i] = laws.lyapunov_2_14(params.m * s.vx, params.m * s.vy, params.J * s.omega, params)
    noise_v = 0.5 * params.m * (sx ** 2 + sy ** 2) + 0.5 * params.J * so ** 2
    assert np.mean(v_raw) == pytest.approx(noise_v, rel=0.03)
    if tau == 0.0:
        assert np.array_equal(vals, v_raw)
    else:
        a = 1.0 - math.exp(-DT / tau)
        lp_v = noise_v * a / (2.0 - a)
        assert np.all(vals <= v_raw)
        assert np.mean(vals[100:]) < 1.05 * lp_v       # the min of the two is below the low-passed mean
        assert np.mean(vals[100:]) > 0.7 * lp_v
        # what it is for: eq. 2.48 for a 2.5 deg error at k = 1 is met by the low-passed V almost always,
        # by the raw V less than half the time
        eps = laws.epsilon_2_48(-params.J * 1.0 * math.radians(2.5), params)
        assert np.mean(vals[100:] < eps) > 0.95
        assert np.mean(v_raw < eps) < 0.6


@pytest.mark.parametrize("hd,init", [(5.0, {"vx": 0.3, "vy": -0.2, "omega": 1.0}), (1.0, {})])
def test_noise_free_state_decides_as_before(vehicle, hd, init):
    """Ideal twin, the §6.1.6 scenarios: the low-passed test changes nothing (same trace as the raw test)."""
    runs = []
    for tau in (0.0, 0.25):
        law = HybridHeadingLaw(vehicle, heading=hd, tolerance_deg=1.0, variant="proportional", k1=1.0, k2=2.5, k=1.0,
                               stillness_tau_s=tau)
        runs.append(simulate_ideal(law, State(**init), vehicle, 40.0))
    for col in ("theta", "vy", "switches"):
        np.testing.assert_allclose(runs[0][col], runs[1][col], rtol=0, atol=1e-9)


def test_reentry_error_min_against_a_direct_minimisation(params):
    """|θ̂| > 2|c|/(d²m k) is exactly where some state with Π + d P_Y = c, P_X = 0 meets V < ε(−J k θ̂)."""
    p = params
    for c, k in ((0.0146, 1.0), (0.0085, 2.0), (-0.03, 3.0)):
        th_min = reentry_error_min(c, k, p)
        omegas = np.linspace(-1.0, 1.0, 400001)
        vy = (c - p.J * omegas) / (p.d * p.m)
        v_min = np.min(0.5 * p.m * vy ** 2 + 0.5 * p.J * omegas ** 2)
        assert v_min == pytest.approx(c * c / (2.0 * (p.J + p.d ** 2 * p.m)), rel=1e-6)
        assert laws.epsilon_2_48(-p.J * k * th_min * 1.01, p) > v_min
        assert laws.epsilon_2_48(-p.J * k * th_min * 0.99, p) < v_min


def test_stop_law_keeps_c_and_the_bound_holds_in_the_ideal_loop(vehicle, params):
    """Ideal twin, proportional law from a sliding spin with c = Π + d P_Y = 0.015 on law 2.16's orbit
    (V_Y = dΩ, Ω = c/(J + d²m)): the stop law drifts the heading while c stays (ċ = −d P_X Π/J), and the
    law leaves stop only once |θ̂| exceeds 2|c|/(d²m k) of the c at that moment."""
    p = params
    c0, k = 0.015, 2.0
    om = c0 / (p.J + p.d ** 2 * p.m)
    law = HybridHeadingLaw(vehicle, heading=0.0, tolerance_deg=1.0, variant="proportional", k1=1.0, k2=2.5, k=k)
    r = simulate_ideal(law, State(vy=p.d * om, omega=om), vehicle, 10.0)
    c = p.J * r["omega"] + p.d * p.m * r["vy"]
    turn = np.nonzero(r["mode"] == "turn")[0]
    assert len(turn) > 0
    i = turn[0]
    assert abs(c[i] - c0) < 0.1 * c0                          # the stop law kept c
    err = abs(math.remainder(r["theta"][i], 2 * math.pi))
    assert err > reentry_error_min(c[i], k, p)                 # the bound: no earlier re-turn was possible
    assert err < 1.5 * reentry_error_min(c0, k, p)             # and it is what held it (turns soon after)


def test_at_the_bad_limit_point_eq_2_69_gives_exactly_the_reference(params):
    """At (0, −m d Π̄/J, 0), W_Π̄ of eq. 2.36 is W_bad of eq. 2.63 and |v| of eq. 2.69 with ε = W_bad is |Π̄|
    exactly (√(2 W_bad J) + |Π̄| = |Π̄|(√(J + d²m) + √J)/√J), so eq. 2.70 admits no smaller Π̄*."""
    p = params
    for pi_bar in (-0.2, -0.0055, 0.003, 0.15):
        py_bad = -p.m * p.d * pi_bar / p.J
        w = laws.lyapunov_2_36(0.0, py_bad, 0.0, pi_bar, p)
        w_bad_2_63 = (p.m * p.d * pi_bar) ** 2 / (2 * p.m * p.J ** 2) + pi_bar ** 2 / (2 * p.J)
        assert w == pytest.approx(w_bad_2_63, rel=1e-12)
        assert laws.provisioning_bound_2_69(w, pi_bar, p) == pytest.approx(abs(pi_bar), rel=1e-12)


@pytest.mark.parametrize("hd,init", [(5.0, {"vx": 0.3, "vy": -0.2, "omega": 1.0}), (1.0, {})])
def test_ideal_steady_state_error_is_law_2_39s_bad_limit_point(vehicle, params, hd, init):
    """§6.1.6's steady-state error in the ideal twin: the law ends in "turn" at (0, −m d Π̄/J, 0) of its last
    provisioned Π̄ — sliding sideways at V_Y = −d Π̄/J with Ω = 0, the heading frozen outside δ."""
    p = params
    law = HybridHeadingLaw(vehicle, heading=hd, tolerance_deg=1.0, variant="proportional", k1=1.0, k2=2.5, k=1.0)
    r = simulate_ideal(law, State(**init), vehicle, 40.0)
    err = math.degrees(math.remainder(r["theta"][-1] - hd, 2 * math.pi))
    assert r["mode"][-1] == "turn" and abs(err) > 1.0
    assert abs(r["omega"][-1]) < 1e-4 and abs(r["vx"][-1]) < 1e-3
    assert r["vy"][-1] == pytest.approx(-p.d * law.pi_bar / p.J, rel=0.01)
