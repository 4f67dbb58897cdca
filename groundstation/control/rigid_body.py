"""The ground station's *belief* model of the craft: the full dynamics of eq. 2.11 integrated with RK4.

It is the ideal twin of a run (§6.1.1: the "ideal" autopilot is the law closed around the dynamics with no
sensors, link or actuators) and the predictor of :mod:`groundstation.control.prediction`.  Plain float
arithmetic (no small numpy arrays): it runs at 1 kHz inside the lockstep runs.

State vector (x, y, θ, vx, vy, ω): room-frame position (m), heading (rad, clockwise), body velocities (m/s)
and angular velocity (rad/s); the momenta of eq. 2.10 are P_X = m vx, P_Y = m vy, Π = J ω.
"""
from __future__ import annotations

import math

from .state import State, VehicleParams


def derivatives(x, y, th, vx, vy, om, fx, fy, m, d, J):
    """Eq. 2.11 written in velocities: Ṗ_X = P_Y Π/J + F_X, Ṗ_Y = −P_X Π/J + F_Y, Π̇ = −d F_Y,
    ṙ = B(θ) P/m (eq. 2.5, B of eq. 2.2), θ̇ = Π/J.  Returns (ẋ, ẏ, θ̇, v̇x, v̇y, ω̇)."""
    c, s = math.cos(th), math.sin(th)
    return (c * vx - s * vy,
            s * vx + c * vy,
            om,
            vy * om + fx / m,
            -vx * om + fy / m,
            -d * fy / J)


def rk4_step(st: tuple, fx: float, fy: float, h: float, p: VehicleParams) -> tuple:
    """One classical RK4 step of eq. 2.11 with the force (fx, fy) held constant over the step h (s).

    The four stages of :func:`derivatives` written out (it runs at 1 kHz in every ideal twin and in the
    delay predictor): the same float operations in the same order, so the same bits as calling it four times
    (``tests/control/test_rigid_body_rk4.py``).  Position does not enter the derivatives, and the force terms
    F_X/m, F_Y/m and −d F_Y/J are the same at every stage."""
    m, d, J = p.m, p.d, p.J
    x, y, th, vx, vy, om = st
    cos, sin = math.cos, math.sin
    ax = fx / m
    ay = fy / m
    al = -d * fy / J
    h2 = 0.5 * h
    c, s = cos(th), sin(th)
    x1 = c * vx - s * vy; y1 = s * vx + c * vy; t1 = om; u1 = vy * om + ax; v1 = -vx * om + ay
    th_ = th + h2 * t1; vx_ = vx + h2 * u1; vy_ = vy + h2 * v1; om_ = om + h2 * al
    c, s = cos(th_), sin(th_)
    x2 = c * vx_ - s * vy_; y2 = s * vx_ + c * vy_; t2 = om_; u2 = vy_ * om_ + ax; v2 = -vx_ * om_ + ay
    th_ = th + h2 * t2; vx_ = vx + h2 * u2; vy_ = vy + h2 * v2; om_ = om + h2 * al
    c, s = cos(th_), sin(th_)
    x3 = c * vx_ - s * vy_; y3 = s * vx_ + c * vy_; t3 = om_; u3 = vy_ * om_ + ax; v3 = -vx_ * om_ + ay
    th_ = th + h * t3; vx_ = vx + h * u3; vy_ = vy + h * v3; om_ = om + h * al
    c, s = cos(th_), sin(th_)
    x4 = c * vx_ - s * vy_; y4 = s * vx_ + c * vy_; t4 = om_; u4 = vy_ * om_ + ax; v4 = -vx_ * om_ + ay
    h6 = h / 6.0
    return (x + h6 * (x1 + 2 * x2 + 2 * x3 + x4),
            y + h6 * (y1 + 2 * y2 + 2 * y3 + y4),
            th + h6 * (t1 + 2 * t2 + 2 * t3 + t4),
            vx + h6 * (u1 + 2 * u2 + 2 * u3 + u4),
            vy + h6 * (v1 + 2 * v2 + 2 * v3 + v4),
            om + h6 * (al + 2 * al + 2 * al + al))


def propagate(s: State, fx: float, fy: float, duration: float, p: VehicleParams, dt: float = 0.001) -> State:
    """Integrate eq. 2.11 for ``duration`` s under a constant force, in RK4 steps of at most ``dt``."""
    if duration <= 0.0:
        return s
    n = max(1, int(math.ceil(duration / dt - 1e-9)))
    h = duration / n
    st = (s.x, s.y, s.theta, s.vx, s.vy, s.omega)
    for _ in range(n):
        st = rk4_step(st, fx, fy, h, p)
    return State(*st)


class RigidBody:
    """A stateful integrator of eq. 2.11 (the ideal plant): ``step(fx, fy, h)`` advances by h seconds."""

    def __init__(self, initial: State, vehicle) -> None:
        self.p = VehicleParams.from_vehicle(vehicle)
        self.st = (initial.x, initial.y, initial.theta, initial.vx, initial.vy, initial.omega)
        self.t = 0.0

    @property
    def state(self) -> State:
        return State(*self.st)

    def step(self, fx: float, fy: float, h: float) -> None:
        self.st = rk4_step(self.st, fx, fy, h, self.p)
        self.t += h
