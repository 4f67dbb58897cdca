"""Heading stabilisation (thesis §2.3.3) — the two hybrid algorithms — and a smooth law of our own.

Units of the proportional gain (THESIS_MAP): the thesis writes Π̄ = −k θ̂ but calls k = 1.0 comparable to the
bang-bang law's 1.5 rad/s, which holds only if k multiplies angular *velocity*.  We use **Ω̄ = −k θ̂, i.e.
Π̄ = −J k θ̂, with k in 1/s** everywhere (missions, registry, docs).

The heading error is θ̂ = wrap(θ − θ̄) in (−π, π]; the pointing tolerance δ is ``tolerance_deg``.
"""
from __future__ import annotations

import math
from dataclasses import replace

from . import laws
from .spec import LawId
from .phase import PhaseLaw
from .state import ControlOutput, State, wrap_pi


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def reentry_error_min(c: float, k: float, p) -> float:
    """The smallest |θ̂| (rad) at which step (5) of the proportional algorithm can ever be satisfied while
    c = Π + d P_Y stays at ``c`` and P_X = 0 (law 2.16 changes c only through ċ = −d P_X Π/J, eq. 2.10).

    Under that constraint V of eq. 2.14 is at least c²/(2(J + d²m)) (its minimum on the line J Ω + d m V_Y = c),
    and ε(Π̄) of eq. 2.48 with Π̄ = −J k θ̂ (k in 1/s) is (d²m)² k² θ̂²/(8(J + d²m)); so V < ε needs
    |θ̂| > 2|c|/(d²m k), whatever the noise.  Ours (derived from eq. 2.10, 2.14, 2.48), for the study of
    docs/control.md "Heading at real fidelity"."""
    return 2.0 * abs(c) / (p.d * p.d * p.m * k)


class HybridHeadingLaw(PhaseLaw):
    """The hybrid pointing algorithms of §2.3.3, modes "stop" (law 2.16) and "turn" (law 2.39).

    ``variant="bang_bang"`` — the six-step algorithm: turn with the fixed Π̄ = ∓J·omega (omega in rad/s, sign
    against the error), switched to only when V < ε(Π̄) (eq. 2.48), back to stop once |θ̂| ≤ δ.

    ``variant="proportional"`` — the nine-step algorithm: Π̄ = −J k θ̂ (k in 1/s) when leaving stop (steps 4-6),
    and while turning the reference is re-provisioned every controller step by eq. 2.62-2.70 (steps 7-9):
    with ε taken as the current W_Π̄ (eq. 2.36, so W_Π̄ < ε holds), |v| from eq. 2.69, then
    Π̄* = sign(Π̄)·max(|v|, J k |θ̂|), kept within (|v|, |Π̄|] as eq. 2.70 requires (it never grows).

    One addition to both: a turn that overshoots (θ̂ changes sign without ever entering the tolerance, possible
    at 50 Hz when ω·dt > 2δ) goes to stop too, instead of turning a whole extra revolution.
    ``switches`` counts stop↔turn switches; ``provisions`` counts reference changes of step 9.

    ``stillness_tau_s`` (s; 0 = off): the stillness test of step (4)/(5), V < ε(Π̄) of eq. 2.48, is made on
    min(V, V_lp), V of eq. 2.14 of the state and V_lp of eq. 2.14 of its first-order low-passed (V_X, V_Y, Ω),
    time constant τ.  A noisy estimate adds its variance to V (σ_Ω ≈ 0.04 rad/s of the INS alone is ≈ ε(Π̄)
    for a 3° error at k = 1), so noise reads as motion; the low-passed V keeps ≈ a/(2 − a) of that variance
    (a = 1 − e^(−dt/τ), 0.077 at 50 Hz and τ = 0.25 s).  On a noise-free state (the ideal twin) V itself still
    decides, so the §6.1.6 figures are unchanged.  The same step of §2.3.3, tested on a stillness estimate
    honest about noise (the waypoint law's settle test low-passes Ω with the same τ).  Default per variant,
    ``STILLNESS_TAU_S``: off for both.  Measured (docs/control.md, "Heading at real fidelity"): it is not what
    keeps the proportional law from converging at real fidelity — c = Π + d P_Y left by the turns is
    (:func:`reentry_error_min`) — and in the sweep it
    turned 4 into 8 passing runs of 9 on one setting, 5 into 6 on another, and cost one run on four.
    """

    STILLNESS_TAU_S = {"bang_bang": 0.0, "proportional": 0.0}

    law_id = LawId.HEADING
    name = "heading"

    def __init__(self, vehicle, heading: float, tolerance_deg: float, variant: str, k1: float, k2: float,
                 omega: float | None = None, k: float | None = None, stillness_tau_s: float | None = None) -> None:
        """``omega`` is the bang-bang variant's, ``k`` the proportional one's (the other is not used);
        ``stillness_tau_s`` None: the variant's :attr:`STILLNESS_TAU_S`."""
        super().__init__(vehicle)
        self.heading = heading
        self.delta = math.radians(tolerance_deg)
        self.variant = variant
        self.omega, self.k, self.k1, self.k2 = omega, k, k1, k2
        self.mode = "stop"
        self.pi_bar = 0.0
        self.provisions = 0
        self.stillness_tau_s = (self.STILLNESS_TAU_S[variant] if stillness_tau_s is None
                                else float(stillness_tau_s))
        # V_X, V_Y, Ω low-passed, when stillness_tau_s > 0
        self._still = tuple(FirstOrderLowPass(self.stillness_tau_s) for _ in range(3))

    def stillness_energy(self, t: float, s: State) -> float:
        """V of eq. 2.14 for the stillness test of step (4)/(5): of the state itself, or (``stillness_tau_s`` > 0)
        of its first-order low-passed body velocities (updated here, once per controller step)."""
        tau = self.stillness_tau_s
        if tau <= 0.0:
            Px, Py, Pi = s.momenta(self.p)
            return laws.lyapunov_2_14(Px, Py, Pi, self.p)
        lp_vx, lp_vy, lp_om = self._still
        vx, vy, om = lp_vx.update(t, s.vx), lp_vy.update(t, s.vy), lp_om.update(t, s.omega)
        p = self.p
        Px, Py, Pi = s.momenta(p)
        return min(laws.lyapunov_2_14(p.m * vx, p.m * vy, p.J * om, p), laws.lyapunov_2_14(Px, Py, Pi, p))

    def error(self, s: State) -> float:
        return wrap_pi(s.theta - self.heading)

    def _requested_pi(self, err: float) -> float:
        if self.variant == "bang_bang":
            return -_sign(err) * self.p.J * self.omega
        return -self.p.J * self.k * err

    def step(self, t: float, s: State) -> ControlOutput:
        p = self.p
        Px, Py, Pi = s.momenta(p)
        err = self.error(s)
        V = self.stillness_energy(t, s)
        if self.mode == "turn":
            if abs(err) <= self.delta or err * self.pi_bar > 0:      # step (6)/(7), or an overshoot
                self._set_mode("stop")
            elif self.variant == "proportional":                      # steps (8)-(9)
                w = laws.lyapunov_2_36(Px, Py, Pi, self.pi_bar, p)
                v = laws.provisioning_bound_2_69(w * (1.0 + 1e-9) + 1e-15, self.pi_bar, p)
                want = max(v * (1.0 + 1e-6), p.J * self.k * abs(err))
                new = _sign(self.pi_bar) * min(abs(self.pi_bar), want)
                if new != self.pi_bar:
                    self.pi_bar = new
                    self.provisions += 1
        if self.mode == "stop" and abs(err) > self.delta:              # steps (3)-(5)
            cand = self._requested_pi(err)
            if cand != 0.0 and V < laws.epsilon_2_48(cand, p):
                self.pi_bar = cand
                self._set_mode("turn")
        if self.mode == "turn":
            fx, fy = laws.constant_pi_2_39(Px, Py, Pi, p, self.pi_bar, self.k1, self.k2)
        else:
            fx, fy = laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1, self.k2)
        return self.out(fx, fy)


def smooth_heading_force(s: State, p, heading: float, *, k: float, omega: float, k_omega: float | None = None,
                         k1: float, gamma: float, v_dump_max: float, f_max: float):
    """The force of the smooth heading law (see :class:`SmoothHeadingLaw`): returns (F_X, F_Y).  Its parameters
    are the law's (``k_omega`` None: 4 k, critically damped; ``f_max`` 0: no clip)."""
    omega_max = omega
    if k_omega is None:
        k_omega = 4.0 * k
    Px, Py, Pi = s.momenta(p)
    err = wrap_pi(s.theta - heading)
    # Angular-momentum reference: −J k θ̂ near the target, saturated smoothly at ±J omega_max.
    pi_ref = -p.J * omega_max * math.tanh(k * err / omega_max) if omega_max > 0 else 0.0
    # Torque servo: Π̇ = −d F_Y = −k_omega (Π − Π_ref).
    fy = k_omega * (Pi - pi_ref) / p.d
    # c = Π + d P_Y is changed only by ċ = −d P_X Π/J (eq. 2.10): move along X while turning to dump it.
    c = Pi + p.d * Py
    px_ref = gamma * c * Pi / p.J
    lim = p.m * v_dump_max
    px_ref = max(-lim, min(lim, px_ref))
    # P_X servo with the gyroscopic coupling P_Y Π/J cancelled: Ṗ_X = −k1 (P_X − P_ref)/m.
    fx = -k1 * (Px - px_ref) / p.m - Py * Pi / p.J
    if f_max > 0:                                   # the actuators' range (thrust table, 2 N)
        f = math.hypot(fx, fy)
        if f > f_max:
            fx, fy = fx * f_max / f, fy * f_max / f
    return fx, fy


class SmoothHeadingLaw(PhaseLaw):
    """Our own heading law (``variant="smooth"``): no stop/turn switching at all, so no chatter.

    * Π_ref = −J·omega·tanh(k θ̂/omega): the proportional law's reference Ω̄ = −k θ̂ (k in 1/s) near the target,
      saturated smoothly at the bang-bang law's |Ω| = omega far from it.
    * F_Y = k_omega (Π − Π_ref)/d, so that Π̇ = −k_omega (Π − Π_ref) (eq. 2.10 third line) exactly: the heading
      obeys θ̈ = −k_omega (θ̇ + k θ̂) near the target, critically damped for the default k_omega = 4k.
    * Why the thesis's stop law leaves a drift: with F from the rudder, c = Π + d P_Y obeys ċ = −d P_X Π/J
      whatever the force (eq. 2.10).  A craft cannot stop turning *and* stop sliding unless c = 0 at the end,
      and c only changes while it moves along X and turns at once.  So F_X servos P_X (gyroscopic term
      P_Y Π/J cancelled) to P_ref = gamma·c·Ω, which makes ċ = −d·gamma·Ω²·c ≤ 0 while turning: the craft
      "sculls" the lateral momentum away during the turn.  From rest c = 0 stays 0 and P_X stays 0.
    At θ̂ = 0, Π → 0 and P_Y → c/d: the heading ends inside any tolerance (exponentially), the residual lateral
    drift is what c could not be dumped during the turn (none from rest).
    ``mode`` is always "track" (one law, no switches; ``inside`` tells whether |θ̂| ≤ δ).
    """

    law_id = LawId.HEADING
    name = "heading"

    def __init__(self, vehicle, heading: float, tolerance_deg: float, **gains) -> None:
        """``gains``: the parameters of :func:`smooth_heading_force` (k, omega, k_omega, k1, gamma, v_dump_max,
        f_max)."""
        super().__init__(vehicle)
        self.heading = heading
        self.delta = math.radians(tolerance_deg)
        self.gains = gains
        self.mode = "track"
        self.inside = False

    def step(self, t: float, s: State) -> ControlOutput:
        err = wrap_pi(s.theta - self.heading)
        self.inside = abs(err) <= self.delta
        fx, fy = smooth_heading_force(s, self.p, self.heading, **self.gains)
        return self.out(fx, fy)



def braking_rate_reference(err: float, k: float, alpha: float, omega_max: float) -> float:
    """The angular-velocity reference (rad/s) of the fast heading law: the braking curve of a constant angular
    deceleration ``alpha`` (rad/s²) far from the target, Ω = −sign(θ̂)·√(2 α |θ̂|), blended into the linear
    Ω = −k θ̂ (k in 1/s) near it, as −sign(θ̂)·(√(2 α |θ̂| + (α/k)²) − α/k), capped at ``omega_max``.

    Ours (kinematics of θ̇ = Ω under |Ω̇| ≤ α: the largest rate from which the craft can still stop at the target
    is √(2 α |θ̂|)).  The blend is C¹ and has slope −k at θ̂ = 0, so near the target the law is the
    proportional law's Ω̄ = −k θ̂."""
    a = abs(err)
    r = math.sqrt(2.0 * alpha * a + (alpha / k) ** 2) - alpha / k
    return -math.copysign(min(omega_max, r), err) if a > 0 else 0.0


def cone_force(fx: float, fy: float, cone_rad: float, f_rev_lat: float, side: float = 0.0,
               side_hysteresis_N: float = 0.0) -> tuple[float, float]:
    """Torque first: a lateral request |F_Y| beyond what reverse thrust can give sideways (``f_rev_lat``, N) is
    served forward, with F_X raised to at least |F_Y| cot cone (the edge of the cone the rudder reaches);
    a smaller one outside the cone (|F_Y| > |F_X| tan cone) is moved onto its edge along X on the side of the
    requested F_X, keeping F_Y; with a current ``side`` (+1 forward, −1 reverse, 0 none) that side is kept
    unless the requested F_X is beyond ``side_hysteresis_N`` on the other one (each fan reversal costs the fan's
    spin-down and up and, toward forward, the ESC's 150 ms brake, §4.2.1).  The allocator's LUT clips the
    angle keeping |F| (§6.1.1), which for a near-lateral request keeps only |F| sin cone of the F_Y asked, and
    the closest-force rule may serve it in reverse, where the lateral reach is less than half; with the request
    on the edge of the forward cone the torque asked is the torque given.  Ours."""
    t = math.tan(cone_rad)
    if abs(fy) > f_rev_lat:
        return max(fx, abs(fy) / t), fy
    if abs(fy) <= abs(fx) * t:
        return fx, fy
    want = 1.0 if fx >= 0.0 else -1.0
    if side != 0.0 and want != side and abs(fx) <= side_hysteresis_N:
        want = side
    return want * abs(fy) / t, fy


def band_excess(x: float, band: float) -> float:
    """How far ``x`` lies outside [−band, band] (signed; 0 inside).  Ours: the rate servo's P_X error through
    it (``vx_band``) leaves the fan on its side while the craft creeps slower than the band along X, so that
    the small torques of a hold come from the rudder on the cone's edge, not from a fan reversal each."""
    return x - band if x > band else (x + band if x < -band else 0.0)


class FirstOrderLowPass:
    """y ← y + (1 − e^(−Δt/τ)) (u − y), the exact discretisation of τ ẏ = u − y for a held input, Δt from the
    calls' times (the first call returns its input; τ = 0: no filtering).  Ours: the fast heading law's
    ``omega_tau_s`` smooths the estimate's Ω, whose white gyro noise the inverse of eq. 6.2 amplifies 4.4× in
    σ per sample (its variance gain :func:`groundstation.ins.equations.gyro_model_inverse_noise_gain`, 19.5) to
    undo a lag of about 10 ms; the range EKF's ``rate_mean_samples`` (the mean of its last samples) removes
    most of that before the law sees it."""

    __slots__ = ("tau", "t", "y")

    def __init__(self, tau: float) -> None:
        self.tau = float(tau)
        self.t = None
        self.y = 0.0

    def update(self, t: float, u: float) -> float:
        if self.tau <= 0.0 or self.t is None:
            self.t, self.y = t, u
            return u
        a = 1.0 - math.exp(-max(t - self.t, 0.0) / self.tau)
        self.t, self.y = t, self.y + a * (u - self.y)
        return self.y


class RateServo:
    """The force of our fast heading law (and of the stop law's terminal modes) for an angular-velocity reference Ω_ref (rad/s), and the
    fan side it keeps (+1 forward, −1 reverse) between calls:

    * F_Y = J k_ω (Ω − Ω_ref)/d, so that Π̇ = −J k_ω (Ω − Ω_ref) (eq. 2.10, third line);
    * F_X servos P_X to γ c Ω (c = Π + d P_Y, clipped at m·``v_dump_max``) with the gyroscopic P_Y Π/J
      cancelled: ċ = −d P_X Π/J (eq. 2.10) then makes ċ = −d γ Ω² c, the smooth law's sculling of the lateral
      momentum while turning; with ``vx_band`` > 0 (m/s) only the part of P_X − γ c Ω beyond m·vx_band is
      servoed (:func:`band_excess`);
    * the request goes through :func:`cone_force` (torque first, the fan's side kept with a hysteresis), then
      |F| is clipped at ``f_max`` (the thrust table's 2 N);
    * with ``reverse_below_N`` > 0 (N) an F_X request between −reverse_below_N and 0 is served forward on the
      cone's edge (F_X = |F_Y| cot cone) instead of in reverse: a reversal costs the reversing ESC's 150 ms brake
      on the way back and the shaft's spin-up from zero (§4.2.1), 0.3–0.5 s without force, which a turn's
      braking or a hold's next torque then lacks."""

    DEAD_ZONE_N = 0.05      # the allocator's dead zone (§6.1.1): below it the fan side is not changed

    def __init__(self, p, k_omega: float, k1: float, gamma: float, v_dump_max: float, f_max: float,
                 cone_deg: float, f_rev_lat: float, side_hysteresis_N: float, vx_band: float = 0.0,
                 reverse_below_N: float = 0.0) -> None:
        self.p = p
        self.k_omega, self.k1, self.gamma, self.v_dump_max, self.f_max = k_omega, k1, gamma, v_dump_max, f_max
        self.cone, self.f_rev_lat, self.side_h = math.radians(cone_deg), f_rev_lat, side_hysteresis_N
        self.vx_band = vx_band
        self.reverse_below_N = reverse_below_N
        self.side = 0.0

    def force(self, s: State, om_ref: float) -> tuple[float, float]:
        p = self.p
        fy = p.J * self.k_omega * (s.omega - om_ref) / p.d
        Px, Py, Pi = s.momenta(p)
        c = Pi + p.d * Py
        lim = p.m * self.v_dump_max
        px_ref = max(-lim, min(lim, self.gamma * c * Pi / p.J))
        fx = -self.k1 * band_excess(Px - px_ref, p.m * self.vx_band) / p.m - Py * Pi / p.J
        if -self.reverse_below_N <= fx < 0.0:     # reverse_below_N: served forward, on the cone's edge
            fx = abs(fy) / math.tan(self.cone)
        else:
            fx, fy = cone_force(fx, fy, self.cone, self.f_rev_lat, self.side, self.side_h)
        f = math.hypot(fx, fy)
        if self.f_max > 0 and f > self.f_max:
            fx, fy = fx * self.f_max / f, fy * self.f_max / f
        if math.hypot(fx, fy) > self.DEAD_ZONE_N:
            self.side = 1.0 if fx >= 0.0 else -1.0
        return fx, fy


class FastHeadingLaw(PhaseLaw):
    """Our fast, precise heading law (``variant="fast"``): like the smooth law one law with no modes, but

    * the rate reference is the braking curve of :func:`braking_rate_reference` (deceleration ``alpha``), not
      the smooth law's tanh of a linear error, so a large turn runs at the rate it can still stop from and the
      last degrees are flown at the gain ``k`` instead of creeping in at 1/s;
    * the error is *latched* across ±180°: the error is kept continuous from step to step and re-wrapped only
      when it passes 180° + ``latch_deg``, so a turn of (nearly) 180° does not flip direction on the INS's noise;
    * the rate servo F_Y = J k_ω (Ω − Ω_ref)/d (Π̇ = −J k_ω (Ω − Ω_ref), eq. 2.10) has a stiffer default gain;
    * F_X servos P_X to γ c Ω (the smooth law's sculling of c = Π + d P_Y, eq. 2.10) with the gyroscopic term
      cancelled, and the request is then put on the edge of the forward cone when the torque needs it
      (:func:`cone_force`, ``cone_deg`` ≈ 23°, the rudder's reach through eq. 4.3): the torque asked is given;
    * ``omega_tau_s`` > 0: the Ω the law acts on is the estimate's low-passed with that time constant
      (:class:`FirstOrderLowPass`; 0, the default, is the estimate itself);
    * the hold's settings, ``omega_tau_s`` and ``k_omega_hold`` (the rate servo's gain, default ``k_omega``),
      weigh in by :meth:`hold_weight`: fully within ``hold_deg`` of the target (and below the rate k·hold_deg),
      not beyond twice that, linearly between (everywhere with ``hold_deg`` 0) — the turn and its braking keep
      the stiff, unfiltered rate servo, the hold answers the estimate's noise less.  No mode: the weight is
      continuous in the state;
    * ``k_hold`` (default ``k``): the braking curve's slope at the target weighs in by the same hold weight, so
      the turn's curve can end steeply (k large: its lag α/k small, the last degrees fast) while the hold keeps
      a well-damped position loop (with k_ω_hold: s² + k_ω s + k_ω k); the hold weight's rate scale is
      k_hold·hold_deg;
    * ``reverse_below_N``: see :class:`RateServo` (no fan reversal for small reverse requests).
    ``mode`` is always "track"; ``inside`` tells whether |θ̂| ≤ δ.
    """

    law_id = LawId.HEADING
    name = "heading"

    def __init__(self, vehicle, heading: float, tolerance_deg: float, k: float, omega: float, alpha: float,
                 k_omega: float, k1: float, gamma: float, v_dump_max: float, f_max: float, cone_deg: float,
                 f_rev_lat: float, latch_deg: float, side_hysteresis_N: float, omega_tau_s: float = 0.0,
                 vx_band: float = 0.0, hold_deg: float = 0.0,
                 k_omega_hold: float | None = None, k_hold: float | None = None,
                 reverse_below_N: float = 0.0) -> None:
        super().__init__(vehicle)
        self.k_hold = k if k_hold is None else k_hold
        self._w = 0.0
        self.heading = heading
        self.delta = math.radians(tolerance_deg)
        self.k, self.omega, self.alpha, self.k_omega = k, omega, alpha, k_omega
        self.omega_lp = FirstOrderLowPass(omega_tau_s)
        self.hold = math.radians(hold_deg)
        self.k_omega_hold = k_omega if k_omega_hold is None else k_omega_hold
        self.latch = math.radians(latch_deg)
        self.servo = RateServo(self.p, k_omega, k1, gamma, v_dump_max, f_max, cone_deg, f_rev_lat,
                               side_hysteresis_N, vx_band, reverse_below_N)
        self.mode = "track"
        self.inside = False
        self._err = None

    def error(self, s: State) -> float:
        """The latched heading error (rad): continuous from step to step, re-wrapped beyond π + latch."""
        e = wrap_pi(s.theta - self.heading)
        if self._err is not None:
            e += 2.0 * math.pi * round((self._err - e) / (2.0 * math.pi))
            if abs(e) > math.pi + self.latch:
                e = wrap_pi(e)
        return e

    def force(self, s: State) -> tuple[float, float]:
        err = self.error(s)
        self._err = err
        self.inside = abs(wrap_pi(err)) <= self.delta
        k = self.k + self._w * (self.k_hold - self.k)
        om_ref = braking_rate_reference(err, k, self.alpha, self.omega)
        return self.servo.force(s, om_ref)

    def hold_weight(self, err: float, omega: float = 0.0) -> float:
        """How much of the hold's settings apply at the error ``err`` (rad) and rate ``omega`` (rad/s): 1 while
        both are within ``hold_deg`` and the rate k·hold_deg the linear reference asks there, 0 when either is
        beyond twice that, linear between (1 everywhere with ``hold_deg`` 0).  The rate keeps an arrival
        that still has to brake on the stiff servo."""
        if self.hold <= 0.0:
            return 1.0
        x = max(abs(err) / self.hold, abs(omega) / (self.k_hold * self.hold))
        return min(1.0, max(0.0, 2.0 - x))

    def step(self, t: float, s: State) -> ControlOutput:
        w = self._w = self.hold_weight(wrap_pi(s.theta - self.heading), s.omega)
        if self.omega_lp.tau > 0.0:
            om = self.omega_lp.update(t, s.omega)
            s = replace(s, omega=s.omega + w * (om - s.omega))
        self.servo.k_omega = self.k_omega + w * (self.k_omega_hold - self.k_omega)
        return self.out(*self.force(s))
