"""Our stop law (``law = "stop"``): law 2.16 for the spin-down, then a terminal mode that knows why law 2.16
does not finish at real fidelity.

Law 2.16 (the thesis's zero-velocity law, :mod:`.phase`, unchanged) ends on its slow set V_X ≈ 0,
V_Y ≈ dΩ, Ω = c/(J + d²m), where c = Π + d P_Y is what is left of the start: no force changes c except by
moving along X while turning (ċ = −d P_X Π/J, eq. 2.10), and law 2.16's F_X ≈ m d Ω² that would do it is
inside the allocator's 0.05 N dead zone (§6.1.1) once Ω is small (docs/delay_compensation.md, "Reading it
honestly").  From Table 6.1's state c ≈ 0.03 kg m²/s: the craft keeps turning at ≈ 0.08 rad/s and sliding at
≈ 0.03 m/s.

Modes:

* ``"brake"`` — law 2.16 with ``k1``, ``k2`` (Table 6.1's gains by default) until the low-passed |Ω| is below
  ``omega_terminal`` and |V_X| below ``vx_terminal``;
* ``"terminal"`` — the rate servo of our fast heading law (:class:`~.heading.RateServo`) with
  Ω_ref = sign(c)·omega_scull·min(1, √(|c|/c_full)) (0 once |c| ≤ ``c_tol``): the craft keeps turning in the
  sense of c while c is left and the servo moves it along X at P_X = γ c Ω, so ċ = −d γ Ω² c (eq. 2.10) — c, and
  with it the slide it would leave, is sculled away; as c → 0 the turn reference goes to 0 with it, and the turn
  and the slide stop together, P_X → 0.  The torque and push this asks are outside the dead zone (small torques
  are put on the edge of the rudder's cone, so they leave the dead zone at |F_Y| = 0.05 sin 23° N) and the
  fan's side is kept with a hysteresis (a reversal gives no force for 0.25 s or more);
* ``"rest"`` — entered from "terminal" when the low-passed |Ω| < ``omega_rest``, |V_X|, |V_Y| < ``v_rest`` and
  |c| ≤ ``c_tol``: no force at all (frictionless, the state then stays what it is; at real fidelity the law would
  otherwise answer the INS's noise, σ_Ω ≈ 0.04 rad/s, with torques), back to "terminal" above twice those.

c and Ω are low-passed (``tau_s``) for the mode tests: the INS's σ_Ω ≈ 0.04 rad/s alone is σ_c ≈ 0.004.
"""
from __future__ import annotations

import math

from . import laws
from .heading import FirstOrderLowPass, RateServo
from .spec import LawId
from .phase import PhaseLaw
from .state import ControlOutput, State


class StopLaw(PhaseLaw):
    """``law = "stop"`` (HOVER_LAW_ZERO_VELOCITY on the link: it stabilises the origin, as law 2.16 does)."""

    law_id = LawId.ZERO_VELOCITY
    name = "stop"

    F_MAX = 2.0     # N: the thrust table's largest force (the rate servo's clip)

    def __init__(self, vehicle, k1: float, k2: float, omega_terminal: float, vx_terminal: float,
                 omega_scull: float, c_full: float, c_tol: float, tau_s: float, k_omega: float, k1_servo: float,
                 gamma: float, v_dump_max: float, cone_deg: float, f_rev_lat: float, side_hysteresis_N: float,
                 omega_rest: float, v_rest: float) -> None:
        super().__init__(vehicle)
        self.k1, self.k2 = k1, k2
        self.omega_terminal, self.vx_terminal = omega_terminal, vx_terminal
        self.omega_scull, self.c_full, self.c_tol, self.tau_s = omega_scull, c_full, c_tol, tau_s
        self.servo = RateServo(self.p, k_omega, k1_servo, gamma, v_dump_max, self.F_MAX, cone_deg, f_rev_lat,
                               side_hysteresis_N)
        self.omega_rest, self.v_rest = omega_rest, v_rest
        self.mode = "brake"
        self._lp = tuple(FirstOrderLowPass(tau_s) for _ in range(4))     # Ω, V_X, V_Y, c low-passed

    def _lowpass(self, t: float, s: State):
        p = self.p
        c = p.J * s.omega + p.d * p.m * s.vy
        return tuple(lp.update(t, u) for lp, u in zip(self._lp, (s.omega, s.vx, s.vy, c)))

    def terminal_rate(self, c: float) -> float:
        """Ω_ref of the terminal mode (rad/s) for the low-passed c (kg m²/s)."""
        if abs(c) <= self.c_tol:
            return 0.0
        return math.copysign(self.omega_scull * min(1.0, math.sqrt(abs(c) / self.c_full)), c)

    def step(self, t: float, s: State) -> ControlOutput:
        om, vx, vy, c = self._lowpass(t, s)
        if self.mode == "brake" and abs(om) < self.omega_terminal and abs(vx) < self.vx_terminal:
            self._set_mode("terminal")
        still = max(abs(om) / self.omega_rest, abs(vx) / self.v_rest, abs(vy) / self.v_rest)
        if self.mode == "terminal" and still < 1.0 and abs(c) <= self.c_tol:
            self._set_mode("rest")
        elif self.mode == "rest" and (still > 2.0 or abs(c) > 2.0 * self.c_tol):
            self._set_mode("terminal")
        if self.mode == "rest":
            return self.out(0.0, 0.0)
        if self.mode == "brake":
            fx, fy = laws.zero_velocity_2_16(*s.momenta(self.p), self.p, self.k1, self.k2)
        else:
            fx, fy = self.servo.force(s, self.terminal_rate(c))
        return self.out(fx, fy)
