"""The ideal twin's RK4 step (groundstation/control/rigid_body.rk4_step, written out for speed) against the
classical RK4 built on eq. 2.11's :func:`derivatives`: the same bits for any state, force and step."""
from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st

from groundstation.control.rigid_body import derivatives, rk4_step
from groundstation.control.state import VehicleParams


def reference_rk4(state, fx, fy, h, p):
    """Classical RK4 (k1..k4 of the derivative at the start, twice the midpoint, the end)."""
    m, d, J = p.m, p.d, p.J
    k1 = derivatives(*state, fx, fy, m, d, J)
    k2 = derivatives(*(v + 0.5 * h * k for v, k in zip(state, k1)), fx, fy, m, d, J)
    k3 = derivatives(*(v + 0.5 * h * k for v, k in zip(state, k2)), fx, fy, m, d, J)
    k4 = derivatives(*(v + h * k for v, k in zip(state, k3)), fx, fy, m, d, J)
    return tuple(v + h / 6.0 * (a + 2 * b + 2 * c + e) for v, a, b, c, e in zip(state, k1, k2, k3, k4))


finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=400, deadline=None)
@given(x=finite, y=finite, th=st.floats(-10.0, 10.0), vx=st.floats(-3.0, 3.0), vy=st.floats(-3.0, 3.0),
       om=st.floats(-8.0, 8.0), fx=st.floats(-3.0, 3.0), fy=st.floats(-3.0, 3.0),
       h=st.floats(1e-6, 0.05), m=st.floats(0.3, 5.0), d=st.floats(0.05, 0.6), J=st.floats(0.005, 0.5))
def test_rk4_step_is_the_classical_rk4_of_eq_2_11_bit_for_bit(x, y, th, vx, vy, om, fx, fy, h, m, d, J):
    p = VehicleParams(m=m, d=d, J=J)
    got = rk4_step((x, y, th, vx, vy, om), fx, fy, h, p)
    want = reference_rk4((x, y, th, vx, vy, om), fx, fy, h, p)
    assert got == want


def test_rk4_step_conserves_energy_without_force():
    """Eq. 2.14's energy is a constant of eq. 2.11 with no force: RK4 at 1 ms keeps it to 1e-9 over 10 s."""
    p = VehicleParams()      # Table 4.1 (m 2.6 kg, d 0.32 m, J 0.096 kg m²)
    s = (0.0, 0.0, 0.3, 0.4, -0.2, 2.0)
    e0 = 0.5 * p.m * (s[3] ** 2 + s[4] ** 2) + 0.5 * p.J * s[5] ** 2
    for _ in range(10000):
        s = rk4_step(s, 0.0, 0.0, 0.001, p)
    e1 = 0.5 * p.m * (s[3] ** 2 + s[4] ** 2) + 0.5 * p.J * s[5] ** 2
    assert math.isclose(e1, e0, rel_tol=1e-9)
