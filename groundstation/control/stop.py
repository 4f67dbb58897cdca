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

Options of the fourth round (issue 18; each off by default, ``missions/stop_terminal.toml`` sets them):

* ``c_tau_s`` — c from :meth:`StopLaw.c_filter` (its own model ċ = −d m V_X Ω, eq. 2.10, pulled toward the
  measured J Ω + d m V_Y) instead of the low-pass;
* ``c_resume`` — once c has been within ``c_tol``, up to ``c_resume`` still counts as gone (no new scull
  for a c that the estimate's noise brought back over ``c_tol``);
* ``rest_exit`` — rest → terminal above this many times the rest thresholds (2 by default);
* ``"trim"`` (``trim_window_s`` > 0) — in rest the force-free state is constant, so running means of the
  estimate beat its noise: after ``trim_settle_s`` + ``trim_window_s`` a mean |Ω| > ``trim_omega`` or
  |V_X| > ``trim_v`` gets one pulse of ``trim_force_N`` whose impulse cancels it (:meth:`StopLaw.trim_impulse`),
  then rest again — fine corrections of a known momentum instead of requests inside the dead zone.
"""
from __future__ import annotations

import math

from . import laws
from .heading import FirstOrderLowPass, RateServo, cone_force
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
                 omega_rest: float, v_rest: float, trim_window_s: float = 0.0, trim_omega: float = 0.01,
                 trim_v: float = 0.005, trim_force_N: float = 0.1, trim_lag_s: float = 0.0,
                 trim_settle_s: float = 0.4, c_tau_s: float = 0.0, c_resume: float = 0.0,
                 rest_exit: float = 2.0) -> None:
        super().__init__(vehicle)
        self.k1, self.k2 = k1, k2
        self.omega_terminal, self.vx_terminal = omega_terminal, vx_terminal
        self.omega_scull, self.c_full, self.c_tol, self.tau_s = omega_scull, c_full, c_tol, tau_s
        self.servo = RateServo(self.p, k_omega, k1_servo, gamma, v_dump_max, self.F_MAX, cone_deg, f_rev_lat,
                               side_hysteresis_N)
        self.omega_rest, self.v_rest = omega_rest, v_rest
        self.trim_window_s, self.trim_omega, self.trim_v = trim_window_s, trim_omega, trim_v
        self.trim_force_N, self.trim_lag_s, self.trim_settle_s = trim_force_N, trim_lag_s, trim_settle_s
        self.cone, self.f_rev_lat = math.radians(cone_deg), f_rev_lat
        self._avg_t0 = 0.0                  # rest: the time its averages start (after the forces in flight)
        self._sums = [0, 0.0, 0.0, 0.0]     # rest: n, ΣΩ, ΣV_X, ΣV_Y since _avg_t0
        self._trim_end, self._trim_f = 0.0, (0.0, 0.0)
        self.c_tau_s, self.c_resume, self.rest_exit = c_tau_s, c_resume, rest_exit
        self._c_t, self._c_hat = None, 0.0  # the c filter (c_tau_s > 0): last time, estimate
        self._c_gone = False                # the terminal rate went to 0 (c within c_tol) and |c| ≤ c_resume since
        self.mode = "brake"
        self._lp = tuple(FirstOrderLowPass(tau_s) for _ in range(4))     # Ω, V_X, V_Y, c low-passed

    def _lowpass(self, t: float, s: State):
        p = self.p
        c = p.J * s.omega + p.d * p.m * s.vy
        return tuple(lp.update(t, u) for lp, u in zip(self._lp, (s.omega, s.vx, s.vy, c)))

    def c_filter(self, t: float, s: State, c_meas: float) -> float:
        """c (kg m²/s) filtered with its own model (``c_tau_s`` > 0): no force changes c = Π + d P_Y but
        ċ = −d P_X Π/J = −d m V_X Ω (eq. 2.10), so the estimate is carried by that (the only process) and pulled
        toward the measured J Ω + d m V_Y with the time constant ``c_tau_s`` — the steady-state Kalman filter of
        a random walk seen through white noise, which averages the INS's Ω noise (σ_c = J σ_Ω ≈ 0.004) over
        ``c_tau_s`` without the lag a low-pass has while c is being sculled away."""
        if self._c_t is None:
            self._c_hat = c_meas
        else:
            dt = t - self._c_t
            self._c_hat -= self.p.d * self.p.m * s.vx * s.omega * dt
            self._c_hat += (1.0 - math.exp(-dt / self.c_tau_s)) * (c_meas - self._c_hat)
        self._c_t = t
        return self._c_hat

    def c_gone_tol(self) -> float:
        """|c| counted as gone: ``c_tol``, or ``c_resume`` (if larger) once c has been within ``c_tol``."""
        return max(self.c_tol, self.c_resume) if self._c_gone else self.c_tol

    def terminal_rate(self, c: float) -> float:
        """Ω_ref of the terminal mode (rad/s) for the low-passed c (kg m²/s)."""
        if abs(c) <= self.c_gone_tol():
            self._c_gone = True
            return 0.0
        self._c_gone = False
        return math.copysign(self.omega_scull * min(1.0, math.sqrt(abs(c) / self.c_full)), c)

    def _rest_from(self, t: float) -> None:
        """(Re)start the rest averages at ``t`` + ``trim_settle_s`` (the forces in flight and the fan's run-down
        are over by then)."""
        self._avg_t0 = t + self.trim_settle_s
        self._sums = [0, 0.0, 0.0, 0.0]

    def trim_impulse(self, omega: float, vx: float) -> tuple[float, float]:
        """The body impulse (I_X, I_Y) in N s that cancels a rest's mean Ω (rad/s) and V_X (m/s): ΔΠ = −d I_Y
        (eq. 2.11's torque of the fan at d) = −J Ω, ΔP_X = I_X = −m V_X; put on the rudder's cone like the
        servo's requests (:func:`~.heading.cone_force`: a torque needs F_X ≥ |F_Y| cot cone, on the side of
        the V_X correction).  V_Y is not trimmed: c = Π + d P_Y is kept by any force (eq. 2.10), so V_Y ends at
        c/(d m) once Ω is gone."""
        p = self.p
        return cone_force(-p.m * vx, p.J * omega / p.d, self.cone, self.f_rev_lat)

    def _trim_step(self, t: float, s: State) -> None:
        """Rest with trims (``trim_window_s`` > 0): with no force the state is constant (Ω exactly, V turning by
        Ω t), so the rest's running means of the estimate beat its noise (σ_Ω ≈ 0.04 rad/s white: 0.005 rad/s
        over 1.5 s); after ``trim_window_s`` of them, a mean |Ω| > ``trim_omega`` or |V_X| > ``trim_v`` gets one
        pulse of ``trim_force_N`` that cancels it (:meth:`trim_impulse`; ``trim_lag_s`` longer for the fan's
        spin-up and down), then the averages start again."""
        if t < self._avg_t0:
            return
        n, so, sx, sy = self._sums
        self._sums = [n + 1, so + s.omega, sx + s.vx, sy + s.vy]
        if t - self._avg_t0 < self.trim_window_s:
            return
        n = self._sums[0]
        mo, mx = self._sums[1] / n, self._sums[2] / n
        if abs(mo) <= self.trim_omega and abs(mx) <= self.trim_v:
            return
        ix, iy = self.trim_impulse(mo, mx)
        imp = math.hypot(ix, iy)
        span = imp / self.trim_force_N
        self._trim_f = (ix / span, iy / span)
        self._trim_end = t + span + self.trim_lag_s
        self._set_mode("trim")

    def step(self, t: float, s: State) -> ControlOutput:
        om, vx, vy, c = self._lowpass(t, s)
        if self.c_tau_s > 0.0:
            c = self.c_filter(t, s, self.p.J * s.omega + self.p.d * self.p.m * s.vy)
        if self.mode == "trim":
            if t < self._trim_end:
                return self.out(*self._trim_f)
            self._set_mode("rest")
            self._rest_from(t)
        if self.mode == "brake" and abs(om) < self.omega_terminal and abs(vx) < self.vx_terminal:
            self._set_mode("terminal")
        still = max(abs(om) / self.omega_rest, abs(vx) / self.v_rest, abs(vy) / self.v_rest)
        if self.mode == "terminal" and still < 1.0 and abs(c) <= self.c_gone_tol():
            self._set_mode("rest")
            self._rest_from(t)
        elif (self.mode == "rest" and (still > self.rest_exit or abs(c) > self.rest_exit * self.c_tol)
              and (self.trim_window_s <= 0.0 or t >= self._avg_t0)):
            self._set_mode("terminal")
        if self.mode == "rest":
            if self.trim_window_s > 0.0:
                self._trim_step(t, s)
                if self.mode == "trim":
                    return self.out(*self._trim_f)
            return self.out(0.0, 0.0)
        if self.mode == "brake":
            fx, fy = laws.zero_velocity_2_16(*s.momenta(self.p), self.p, self.k1, self.k2)
        else:
            fx, fy = self.servo.force(s, self.terminal_rate(c))
        return self.out(fx, fy)
