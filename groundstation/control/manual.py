"""Pilot in the loop (thesis ch. 7): MANUAL_CONTROL joystick axes become references for P̄_X and Π̄.

Axes (MAVLink MANUAL_CONTROL, −1000..1000): ``x`` (stick forward) → P̄_X = px_max·x/1000; ``r`` (yaw) →
Ω̄ = omega_max·r/1000 (clockwise positive, like θ).  A ``deadband`` (fraction of full stick) zeroes small
inputs; inputs older than ``timeout_s`` count as released.

* Yaw stick deflected: F_X = −k1 (P_X − P̄_X)/m (eq. 2.24/2.30 first line) and the F_Y of law 2.39 around
  Π̄ = J Ω̄ (eq. 2.39 second line) — mode "turn".
* Yaw stick released: the heading is held.  At rest (P̄_X = 0) the heading at release, by the smooth heading
  law of :mod:`.heading` — mode "hold".  Moving (P̄_X ≠ 0): while moving, c + d P_X θ (c = Π + d P_Y) is
  conserved (eq. 2.10), so the turn is first damped by law 2.24 / 2.30 alone (mode "settle", until
  |Ω| < 0.05 rad/s and |V_Y| < 0.02 m/s) and the heading it settles to is held: law 2.24 (P̄_X > 0) or 2.30 (P̄_X < 0) with Π
  replaced by Π − Π_h, Π_h = −J k θ̂ (k in 1/s) — mode "cruise".
"""
from __future__ import annotations

import math

from .heading import smooth_heading_force
from .spec import LawId
from .phase import PhaseLaw
from .state import ControlOutput, State, wrap_pi


class ManualLaw(PhaseLaw):
    law_id = LawId.MANUAL
    name = "manual"

    # the smooth heading law's gains for the hold at rest (softer than the law's own: k_omega 4 k, P_X servo
    # 2 kg/s, sculling 3 s/m up to 0.3 m/s, no clip)
    HOLD_K1, HOLD_GAMMA, HOLD_V_DUMP_MAX = 2.0, 3.0, 0.3

    def __init__(self, vehicle, px_max: float, omega_max: float, deadband: float, timeout_s: float, k1: float,
                 k2: float, beta: float, k: float) -> None:
        super().__init__(vehicle)
        self.px_max, self.omega_max, self.deadband, self.timeout_s = px_max, omega_max, deadband, timeout_s
        self.k1, self.k2, self.beta, self.k = k1, k2, beta, k
        self.axes = (0.0, 0.0, 0.0, 0.0)
        self.t_input = -math.inf
        self.hold_heading: float | None = None
        self.settle_omega = 0.05     # rad/s and m/s: below both a released turn has settled (its heading is held)
        self.settle_vy = 0.02
        self.mode = "hold"

    def set_pilot_input(self, x: float, y: float = 0.0, z: float = 0.0, r: float = 0.0, t: float = 0.0) -> None:
        """Feed a MANUAL_CONTROL sample (axes −1000..1000) received at GS time ``t``."""
        self.axes = tuple(max(-1000.0, min(1000.0, float(a))) for a in (x, y, z, r))
        self.t_input = t

    def on_manual_control(self, msg, t: float) -> None:
        """Convenience for a pymavlink MANUAL_CONTROL message."""
        self.set_pilot_input(msg.x, msg.y, msg.z, msg.r, t)

    def _axis(self, v: float) -> float:
        u = v / 1000.0
        if abs(u) <= self.deadband:
            return 0.0
        return math.copysign((abs(u) - self.deadband) / (1.0 - self.deadband), u)

    def references(self, t: float) -> tuple[float, float]:
        """(P̄_X, Ω̄) from the latest stick input (zero when stale)."""
        if t - self.t_input > self.timeout_s:
            return 0.0, 0.0
        x, _, _, r = self.axes
        return self.px_max * self._axis(x), self.omega_max * self._axis(r)

    def step(self, t: float, s: State) -> ControlOutput:
        p = self.p
        Px, Py, Pi = s.momenta(p)
        px_bar, om_bar = self.references(t)
        fx = -self.k1 * (Px - px_bar) / p.m
        if om_bar != 0.0:
            self._set_mode("turn")
            self.hold_heading = None
            pi_bar = p.J * om_bar
            fy = -self.k2 * (Py / p.m - p.d * (Pi - pi_bar) / p.J)
            return self.out(fx, fy)
        if self.hold_heading is None:
            if px_bar != 0.0 and (abs(s.omega) > self.settle_omega or abs(s.vy) > self.settle_vy):
                # moving: let law 2.24/2.30 damp the turn first (while moving, c + d P_X θ is conserved, so
                # a heading captured mid-turn could only be held with a sideslip), then hold what it settles to
                self._set_mode("settle")
                if px_bar > 0:
                    fy = -self.k2 * (Py / p.m - p.d * Pi / p.J)
                else:
                    fy = self.k2 * (Py / p.m + self.beta * p.d * Pi / p.J)
                return self.out(fx, fy)
            self.hold_heading = s.theta
        if px_bar == 0.0:
            self._set_mode("hold")
            fx, fy = smooth_heading_force(s, p, self.hold_heading, k=self.k, omega=self.omega_max,
                                          k_omega=4.0 * self.k, k1=self.HOLD_K1, gamma=self.HOLD_GAMMA,
                                          v_dump_max=self.HOLD_V_DUMP_MAX, f_max=0.0)
            return self.out(fx, fy)
        self._set_mode("cruise")
        pi_h = -p.J * self.k * wrap_pi(s.theta - self.hold_heading)
        if px_bar > 0:
            fy = -self.k2 * (Py / p.m - p.d * (Pi - pi_h) / p.J)
        else:
            fy = self.k2 * (Py / p.m + self.beta * p.d * (Pi - pi_h) / p.J)
        return self.out(fx, fy)
