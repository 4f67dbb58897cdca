"""The laws against the thesis's algebra, each computed independently of the code under test."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from groundstation.control import laws
from groundstation.control.registry import LAWS
from groundstation.control.spec import HOVER_LAW, LawId
from groundstation.control.state import wrap_pi
from links.mavlink_dialect import XML_PATH


def reduced_field(x, F, p):
    """Eq. 2.10 written out here, independently of rigid_body.py."""
    Px, Py, Pi = x
    fx, fy = F
    return np.array([Py * Pi / p.J + fx, -Px * Pi / p.J + fy, -p.d * fy])


def fd_derivative(fun, x, f, h=1e-6):
    """d/dt fun(x(t)) along ẋ = f, by a central difference along the flow direction."""
    return (fun(x + h * f) - fun(x - h * f)) / (2 * h)


@pytest.mark.parametrize("seed", range(5))
def test_vdot_2_17_matches_finite_differences(params, seed):
    p = params
    rng = np.random.default_rng(seed)
    k1, k2 = 1.0, 2.5
    for _ in range(20):
        x = rng.normal(0, [2.0, 2.0, 0.5])
        F = laws.zero_velocity_2_16(*x, p, k1, k2)
        V = lambda z: (z[0] ** 2 + z[1] ** 2) / (2 * p.m) + z[2] ** 2 / (2 * p.J)   # eq. 2.14
        vdot = fd_derivative(V, x, reduced_field(x, F, p))
        assert vdot == pytest.approx(laws.vdot_2_17(*x, p, k1, k2), rel=1e-6, abs=1e-9)
        assert vdot <= 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_wdot_2_23_matches_finite_differences(params, seed):
    p = params
    rng = np.random.default_rng(100 + seed)
    px_bar, k1, k2 = 2.8, 1.0, 10.0          # k2 > P̄x/d = 8.75: the proof's case
    dh = p.d - px_bar / k2
    alpha = dh / p.d
    for _ in range(20):
        x = rng.normal([px_bar, 0, 0], [2.0, 2.0, 0.5])
        F = laws.constant_px_2_24(*x, p, px_bar, k1, k2)
        W = lambda z: ((z[0] - px_bar) ** 2 + z[1] ** 2) / (2 * p.m) + alpha * z[2] ** 2 / (2 * p.J)   # eq. 2.19
        wdot = fd_derivative(W, x, reduced_field(x, F, p))
        assert wdot == pytest.approx(laws.wdot_2_23(*x, p, px_bar, k1, k2), rel=1e-6, abs=1e-9)
        assert wdot < 0


def test_jacobian_2_31_and_eigenvalues_2_33(params):
    p = params
    for px_bar, k1, k2, beta in ((-1.98, 1.5, 1.0, 1.44), (-0.5, 0.7, 3.0, 0.5), (-3.0, 2.0, 0.3, 5.0)):
        J = laws.jacobian_2_31(p, px_bar, k1, k2, beta)
        # finite-difference Jacobian of the closed loop 2.30 at (P̄x, 0, 0)
        x0 = np.array([px_bar, 0.0, 0.0])
        f = lambda x: reduced_field(x, laws.reverse_px_2_30(*x, p, px_bar, k1, k2, beta), p)
        Jfd = np.column_stack([(f(x0 + 1e-6 * e) - f(x0 - 1e-6 * e)) / 2e-6 for e in np.eye(3)])
        np.testing.assert_allclose(J, Jfd, atol=1e-6)
        ev = np.sort_complex(np.linalg.eigvals(Jfd))
        mine = np.sort_complex(np.array(laws.eigenvalues_2_33(p, px_bar, k1, k2, beta)))
        np.testing.assert_allclose(mine, ev, atol=1e-8)
        assert beta > laws.reverse_beta_min(p)
        assert max(e.real for e in mine) < 0


def test_beta_bound_is_the_stability_boundary(params):
    p = params
    bmin = laws.reverse_beta_min(p)
    assert bmin == pytest.approx(0.096 / (0.32 ** 2 * 2.6))
    below = laws.eigenvalues_2_33(p, -1.98, 1.5, 1.0, 0.9 * bmin)
    assert max(e.real for e in below) > 0


def test_epsilon_2_48_hand_value(params):
    # (d²m)² Π̄² / (8 J² (J + d²m)) with d²m = 0.26624, Π̄ = 0.288 (Table 6.4), J = 0.096
    hand = 0.26624 ** 2 * 0.288 ** 2 / (8 * 0.096 ** 2 * (0.096 + 0.26624))
    assert hand == pytest.approx(0.22013, rel=1e-4)
    assert laws.epsilon_2_48(0.288, params) == pytest.approx(hand, rel=1e-12)
    assert laws.epsilon_2_48(-0.288, params) == pytest.approx(hand, rel=1e-12)


def test_epsilon_2_48_guarantees_the_good_limit_point(params):
    """From V < ε(Π̄), W_Π̄ < W_bad (eq. 2.41-2.44): checked on the worst case Π = ±sqrt(2εJ)."""
    p = params
    for pi_bar in (0.05, 0.288, -0.144):
        eps = laws.epsilon_2_48(pi_bar, p)
        w_bad = (p.d * p.m * pi_bar) ** 2 / (2 * p.m * p.J ** 2) + pi_bar ** 2 / (2 * p.J)
        for Pi in (math.sqrt(2 * eps * p.J) * 0.999, -math.sqrt(2 * eps * p.J) * 0.999):
            assert laws.lyapunov_2_36(0.0, 0.0, Pi, pi_bar, p) < w_bad


def test_provisioning_bound_2_69_hand_value(params):
    # ε = 0.01, Π̄ = 0.2: √J (√(2εJ) + |Π̄|)(√(J + d²m) − √J)/(d²m), numbers written out
    sqrtJ = 0.3098386676965933
    hand = sqrtJ * (math.sqrt(2 * 0.01 * 0.096) + 0.2) * (math.sqrt(0.36224) - sqrtJ) / 0.26624
    assert hand == pytest.approx(0.08286, rel=1e-3)
    assert laws.provisioning_bound_2_69(0.01, 0.2, params) == pytest.approx(hand, rel=1e-12)
    assert laws.provisioning_bound_2_69(0.01, -0.2, params) == pytest.approx(hand, rel=1e-12)


def test_provisioning_2_70_keeps_the_good_limit_point(params):
    """Any Π̄* with |v| < |Π̄*| ≤ |Π̄| and W_Π̄ < ε gives W_Π̄* < W_bad(Π̄*) (eq. 2.65)."""
    p = params
    rng = np.random.default_rng(7)
    for _ in range(200):
        pi_bar = rng.uniform(0.02, 0.3) * rng.choice([-1, 1])
        eps = rng.uniform(1e-5, 1e-2)
        v = laws.provisioning_bound_2_69(eps, pi_bar, p)
        if v >= abs(pi_bar):
            continue
        new = math.copysign(rng.uniform(v, abs(pi_bar)), pi_bar)
        # a state with W_Π̄ < ε: worst case on the Π axis, and a random one
        for Pi, Py in ((pi_bar - math.copysign(math.sqrt(2 * eps * p.J) * 0.999, pi_bar), 0.0),
                       (pi_bar + rng.uniform(-1, 1) * math.sqrt(eps * p.J), rng.uniform(-1, 1) * math.sqrt(eps * p.m))):
            if laws.lyapunov_2_36(0.0, Py, Pi, pi_bar, p) >= eps:
                continue
            w_bad = (p.m * p.d * new) ** 2 / (2 * p.m * p.J ** 2) + new ** 2 / (2 * p.J)
            assert laws.lyapunov_2_36(0.0, Py, Pi, new, p) < w_bad


def test_law_2_29_is_2_24_with_k2_px_over_2d(params):
    x = (1.0, 0.3, -0.05)
    assert laws.constant_px_2_29(*x, params, 2.8, 1.0) == laws.constant_px_2_24(*x, params, 2.8, 1.0, 2.8 / 0.64)


def test_table_6_2_gains_are_locally_stable(params):
    ev = laws.forward_linear_eigenvalues(params, 2.8, 1.0, 4.0)
    assert 4.0 < laws.k2_bound_2_24(2.8, params)
    assert max(ev.real) < 0


def test_wrap_pi():
    assert wrap_pi(math.pi) == pytest.approx(math.pi)
    assert wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert wrap_pi(0.0 - 5.0) == pytest.approx(2 * math.pi - 5.0)
    assert wrap_pi(7.0) == pytest.approx(7.0 - 2 * math.pi)


def test_law_ids_match_the_dialect():
    root = ET.parse(XML_PATH).getroot()
    enum = next(e for e in root.iter("enum") if e.get("name") == "HOVER_LAW")
    xml = [(int(en.get("value")), en.get("name").removeprefix("HOVER_LAW_"), en.find("description").text)
           for en in enum.iter("entry")]
    assert xml == list(HOVER_LAW)                    # the XML's enum is the spec's, descriptions included
    assert [(int(m), m.name) for m in LawId] == [(v, n) for v, n, _ in HOVER_LAW]
    used = {i for s in LAWS for i in s.link_ids}     # every law id is some law's (NONE: law "idle", no force)
    assert used == set(LawId)
    assert next(s for s in LAWS if LawId.NONE in s.link_ids).name == "idle"
