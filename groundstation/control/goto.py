"""Waypoint navigation (full dynamics, thesis §2.3.1): the six-step hybrid algorithm, and a better one of ours.

Waypoints are ``[x, y]`` or ``[x, y, heading]`` (room frame, m, rad); ``tolerance_m`` / ``tolerance_deg`` are
the position and heading tolerances; ``speed`` (m/s) the cruise speed; ``omega`` (rad/s) the turn rate.

``variant="six_step"`` — the thesis's algorithm with the thesis's primitives, at every waypoint: (1) compute the
error vector; (2) turn in place to align with it (the bang-bang hybrid heading law; nose or tail first,
whichever needs less turning); (3) move forward (law 2.24) or backward (law 2.30) with a reference P̄_X that
decreases near the target, until the along-track error (less the distance law 2.16 needs to stop) is within
tolerance; (4) stop (law 2.16); (5) turn in place to the waypoint's heading, if it has one; (6) if a tolerance is
not met go back to (1), else the next waypoint; after the last one hold (law 2.16).

``variant="direct"`` (default) — ours, using two freedoms the six-step algorithm leaves unused:

* Intermediate waypoints without a heading are *flown through* ("cruise"): law 2.24 at the cruise momentum
  with the heading term of the pilot-in-the-loop law (Π replaced by Π − Π_h, Π_h = −J k (θ − bearing)) steering
  toward the waypoint while moving; the next leg starts when the waypoint is within reach (0.25 m or
  the tolerance) — no stop, no turn in place.
* A turn in place from rest slides the craft sideways, which the six-step algorithm then has to correct by
  going round again.  With the smooth heading law (:mod:`.heading`: P_X held at 0 and c = Π + d P_Y = 0) the
  slide is exactly Δr = −(J/(m d))·(cos θ₁ − cos θ₀, sin θ₁ − sin θ₀) (eq. 2.10 and 2.5,
  :func:`turn_displacement`): 11.5 cm per radian of turn for the HoverDemon, more than a 10 cm tolerance.  So
  the alignment heading is solved with the slide included, and the final approach aims at the target minus
  the slide of the final turn: the last turn ends on the target.
"""
from __future__ import annotations

import math

from . import laws
from .heading import HybridHeadingLaw, smooth_heading_force
from .phase import TABLE_6_2_K2, TABLE_6_3_BETA, TABLE_6_3_K2, PhaseLaw
from .spec import LawId
from .state import ControlOutput, State, wrap_pi


def turn_displacement(theta0: float, theta1: float, p) -> tuple[float, float]:
    """Room-frame displacement of a turn in place from rest, θ0 → θ1, with P_X = 0 and Π + d P_Y = 0:
    ṙ = B(θ)(0, −Π/(m d)) integrates to −(J/(m d))·(cos θ1 − cos θ0, sin θ1 − sin θ0)."""
    g = p.J / (p.m * p.d)
    return (-g * (math.cos(theta1) - math.cos(theta0)), -g * (math.sin(theta1) - math.sin(theta0)))


class _SmoothTurn:
    """The smooth heading law as a turn-in-place primitive with the same interface as HybridHeadingLaw;
    ``gains`` are the smooth law's parameters (:func:`~.heading.smooth_heading_force`)."""

    OMEGA_STILL = 0.05      # rad/s: |Ω| (low-passed) below which the turn counts as stopped
    TAU_S = 0.25            # s: time constant of that low-pass (the INS's Ω is noisy, σ ≈ 0.04 rad/s)

    def __init__(self, p, heading, tol_rad, gains, omega_still: float | None = None):
        self.p, self.heading, self.delta, self.gains = p, heading, tol_rad, gains
        self.omega_still = self.OMEGA_STILL if omega_still is None else omega_still
        self.mode = "turn"
        self._t = None
        self._om = 0.0

    def error(self, s):
        return wrap_pi(s.theta - self.heading)

    def step(self, t, s):
        if self._t is None:
            self._om = s.omega
        else:
            a = min(1.0, max(0.0, t - self._t) / self.TAU_S)
            self._om += a * (s.omega - self._om)
        self._t = t
        still = abs(self._om) < self.omega_still
        self.mode = "stop" if abs(self.error(s)) <= self.delta and still else "turn"
        fx, fy = smooth_heading_force(s, self.p, self.heading, **self.gains)
        return ControlOutput(fx, fy, LawId.HEADING, self.mode)


class GotoLaw(PhaseLaw):
    law_id = LawId.GOTO
    name = "goto"
    OFF_MAX = math.radians(60.0)   # move → stop when the aim is this far off the direction of travel
    STEER_MIN_M = 0.3              # no steering closer to the aim than this (m)
    STEER_OMEGA_MAX = 0.5          # rad/s: the steering's largest turn rate while moving
    K2_MOVE = TABLE_6_2_K2         # kg/s: k2 of law 2.24 while moving forward (Table 6.2's)
    K2_REVERSE, BETA_REVERSE = TABLE_6_3_K2, TABLE_6_3_BETA   # k2 (kg/s) and β of law 2.30 backward (Table 6.3's)
    K1_MOVE = 3.0                  # kg/s: F_X gain of the move and stop primitives (stops in ~1 s)
    K_STEER = 1.5                  # 1/s: heading gain while moving
    V_SETTLED = 0.02               # m/s: the stop primitive ends below the kinetic energy of this speed ...
    STOP_TIMEOUT_S = 4.0           # s: ... or after this long
    ALIGN_TOL_MAX = math.radians(30.0)   # rad: the coarsest alignment tolerance (``align_miss``)
    SETTLE_S = 0.5                 # s: a turn counts as done after this long inside its tolerance, stopped

    def __init__(self, vehicle, waypoints, variant: str, tolerance_m: float, tolerance_deg: float, speed: float,
                 omega: float, k1: float, k2: float, smooth: dict, align_miss: float | None = None,
                 approach_k: float = 0.4, pass_m: float | None = None, stop_vx: float | None = None,
                 align_omega: float | None = None, align_settle_s: float | None = None,
                 straight_m: float | None = None, stop_lead_s: float | None = None,
                 turn_drift_s: float | None = None, correct_k: float | None = None,
                 slide_m: float | None = None) -> None:
        """``smooth``: the smooth heading law's parameters (its spec's defaults), the direct variant's turn
        and hold, flown at this law's ``omega``; ``k1``, ``k2``: law 2.16's gains for the hold and the
        six-step variant's turns; ``align_miss``: see :meth:`_align_tolerance` (None: the alignment
        always to ``tolerance_deg``); ``approach_k`` (1/s): the move's speed reference near the aim,
        min(speed, approach_k × distance); ``pass_m``: see :meth:`_passed` (None: off); ``stop_vx`` (m/s): the
        stop before a turn ends once |V_X| is below it (None: once V of eq. 2.14 is below that of
        ``V_SETTLED``) — the turn that follows takes the rest of Ω and V_Y; ``align_omega`` (rad/s),
        ``align_settle_s`` (s): the alignment turn (direct variant) counts as stopped below this low-passed |Ω|
        (None: _SmoothTurn.OMEGA_STILL) and as done after this long inside its tolerance (None: SETTLE_S) — the
        move that follows steers, so it need not wait for the turn's last creep in the allocator's dead zone;
        ``straight_m`` (m): a miss after a stop whose part across the heading is within this is corrected by a
        straight hop, forward or in reverse, without a turn in place (None: off) — see :meth:`_straight_hop`;
        ``stop_lead_s`` (s): a forward move's stop before a waypoint's own heading starts this much earlier, its
        distance counted as |V_X| × this more than law 2.16's (None: 0) — see :meth:`_coast`; ``turn_drift_s`` (s): the alignment
        turn's slide counts the sideways drift of the c = Π + d P_Y it starts with, c/(m d) × this along the
        start's body Y axis (None: the slide from rest alone) — see :meth:`_turn_drift`; ``correct_k`` (1/s): the
        smooth law's k (its rate gain k_omega = 4 k with it) in the turns of a correction, the alignments after
        a stop that missed its waypoint (None: the law's own k in every turn); ``slide_m`` (m): a miss that a
        turn in place's own slide reaches within this is corrected by that turn alone, no hop (None: off) —
        see :meth:`_slide_heading`."""
        super().__init__(vehicle)
        self.waypoints = [list(map(float, w)) for w in waypoints]
        self.variant = variant
        self.tol, self.tol_h = tolerance_m, math.radians(tolerance_deg)
        self.speed, self.omega, self.k1, self.k2 = speed, omega, k1, k2
        self.smooth = dict(smooth, omega=omega)
        self.k1_move, self.k_steer = self.K1_MOVE, self.K_STEER
        self.align_miss = align_miss
        self.approach_k, self.pass_m, self.stop_vx = approach_k, pass_m, stop_vx
        self.align_omega = align_omega
        self.align_settle_s = self.SETTLE_S if align_settle_s is None else align_settle_s
        self._settle_s = self.SETTLE_S    # of the current turn
        self.straight_m = straight_m
        self.stop_lead_s = stop_lead_s
        self.turn_drift_s = turn_drift_s
        self.correct_k = correct_k
        self.slide_m = slide_m
        self.correcting = False           # the current alignment is a correction (after a stop that missed)
        self.closest = math.inf           # the estimate's closest approach to the current waypoint (pass_m)
        self.idx = 0
        self.t_mode = 0.0
        self.sub = None
        self.t_in = None
        self.dir = 1.0
        self.hold_heading = None
        self.aim = (0.0, 0.0)
        self.along0 = None
        self.reached: list = []           # (t, index) of each waypoint reached
        self._pending = None              # a new waypoint list, taken at the next step
        self.mode = ""
        self._start_leg(0.0, None)

    # ------------------------------------------------------------------ helpers
    def _wp(self):
        return self.waypoints[min(self.idx, len(self.waypoints) - 1)]

    def _final_heading(self):
        w = self._wp()
        return w[2] if len(w) > 2 else None

    def _stops_here(self) -> bool:
        return True   # every waypoint is stopped at (flying through would need thrust vectoring; see docs)

    def _passed(self, s: State) -> bool:
        """``pass_m`` given, the current waypoint without a heading, and the estimate came within ``pass_m`` of
        it since it became current: reached, even if the stop that followed slid out of ``tolerance_m`` (the
        goal is the closest approach; going round again for a stop's slide costs a turn in place)."""
        if self.pass_m is None or self._final_heading() is not None:
            return False
        w = self._wp()
        self.closest = min(self.closest, math.hypot(w[0] - s.x, w[1] - s.y))
        return self.closest <= self.pass_m

    def _go(self, mode: str, t: float) -> None:
        self._set_mode(mode)
        self.t_mode = t
        self.sub = None
        self.t_in = None
        self.along0 = None

    def _start_leg(self, t, s):
        self.correcting = False
        self._go("cruise" if not self._stops_here() else "align", t)

    def _next(self, t: float, s: State) -> None:
        self.reached.append((t, self.idx))
        self.idx += 1
        self.closest = math.inf
        if self.idx >= len(self.waypoints):
            hd = self.waypoints[-1][2] if len(self.waypoints[-1]) > 2 else s.theta
            self.hold_heading = hd
            self._go("hold", t)
        else:
            self._start_leg(t, s)

    def _turn_law(self, heading, align: bool = False):
        self._settle_s = self.align_settle_s if align and self.variant == "direct" else self.SETTLE_S
        if self.variant == "six_step":
            return HybridHeadingLaw(self.p, heading, math.degrees(self.tol_h), "bang_bang", omega=self.omega,
                                    k1=self.k1, k2=self.k2)
        gains = self.smooth
        if align and self.correcting and self.correct_k is not None:
            # a correction's turn is short (a coarse tolerance, `align_miss`) and starts where a stop ended; at
            # the law's own gains its braking torque, clipped on the rudder's cone and lost in the fan's
            # reversals, comes late, and the turn can swing through its tolerance band for 10-20 s
            gains = dict(self.smooth, k=self.correct_k)
            if self.smooth.get("k_omega") is not None:
                gains["k_omega"] = self.smooth["k_omega"] * self.correct_k / self.smooth["k"]
        return _SmoothTurn(self.p, heading, self.tol_h, gains, self.align_omega if align else None)

    def _aim(self, s: State, theta_now: float):
        """Where to stop before the final turn: the target, less the turn's slide (direct variant)."""
        w = self._wp()
        hd = self._final_heading()
        if self.variant == "six_step" or hd is None:
            return w[0], w[1]
        dx, dy = turn_displacement(theta_now, hd, self.p)
        return w[0] - dx, w[1] - dy

    def _align_heading(self, s: State):
        """Heading (and direction) to move to the aim: nose or tail first, whichever turns less.  The direct
        variant includes the slide of this turn and aims the move at the target less the slide of the final
        turn from the move's heading (fixed-point iteration); the aim is kept for the move (``self.aim``)."""
        th = s.theta
        for _ in range(1 if self.variant == "six_step" else 5):
            ax, ay = self._aim(s, th)
            ox, oy = (0.0, 0.0) if self.variant == "six_step" else turn_displacement(s.theta, th, self.p)
            if self.variant == "direct" and self.turn_drift_s is not None:
                dx, dy = self._turn_drift(s)
                ox, oy = ox + dx, oy + dy
            b = math.atan2(ay - s.y - oy, ax - s.x - ox)
            fwd = abs(wrap_pi(b - s.theta)) <= math.pi / 2
            th = b if fwd else b + math.pi
            self.dir = 1.0 if fwd else -1.0
        self.aim = self._aim(s, th)
        return th

    def _align_tolerance(self, s: State) -> float:
        """Heading tolerance (rad) of the alignment turn (direct variant, ``align_miss`` given): the move may miss
        the aim sideways by ``align_miss`` × the position tolerance, so a short correction needs only a coarse
        alignment (a small turn in place ends in the allocator's dead zone and can take many seconds); never
        finer than ``tolerance_deg``, never coarser than ALIGN_TOL_MAX."""
        ax, ay = self.aim
        dist = math.hypot(ax - s.x, ay - s.y)
        miss = self.align_miss * self.tol
        coarse = math.asin(min(1.0, miss / dist)) if dist > 0 else math.pi
        return max(self.tol_h, min(self.ALIGN_TOL_MAX, coarse))

    def _straight_hop(self, s: State) -> bool:
        """``straight_m`` given: if the aim's offset across the heading is within it, set up a move straight to it
        along the body axis (forward if ahead, reverse — the fan's reversed thrust, law 2.30 — if behind) and say
        so; a turn in place for a miss of a few tenths of a metre costs seconds and slides the craft
        J/(m d) ≈ 11.5 cm per radian (:func:`turn_displacement`), more than it corrects."""
        if self.straight_m is None or self.variant != "direct":
            return False
        ax, ay = self._aim(s, s.theta)
        ex, ey = ax - s.x, ay - s.y
        along = ex * math.cos(s.theta) + ey * math.sin(s.theta)
        across = -ex * math.sin(s.theta) + ey * math.cos(s.theta)
        if abs(across) > self.straight_m or abs(along) <= 0.5 * self.tol:   # too far across, or nothing to hop
            return False
        self.dir = 1.0 if along >= 0 else -1.0
        self.aim = (ax, ay)
        return True

    def _turn_drift(self, s: State) -> tuple[float, float]:
        """Room-frame drift (m) a turn in place starting in state ``s`` adds to :func:`turn_displacement` (``turn_drift_s``
        given; else none).  That slide holds from rest (c = Π + d P_Y = 0); a turn that starts where a stop
        ended (|V_X| below ``stop_vx``) has the c the stop left, which the smooth law sculls away during the turn
        while the craft drifts with it: c/(m d) × ``turn_drift_s`` along the body Y axis of the turn's start.
        Fitted on the tuning seeds 11-20 (405 turns of more than 25°, both links): the flown slide less the
        predicted one, across the start heading, ≈ 2.1 s × V_Y at the start (rms 0.045 m, 0.024 m once that is
        taken out)."""
        if self.turn_drift_s is None:
            return 0.0, 0.0
        p = self.p
        _, Py, Pi = s.momenta(p)
        side = (Pi + p.d * Py) / (p.m * p.d) * self.turn_drift_s
        return -math.sin(s.theta) * side, math.cos(s.theta) * side

    def _slide_heading(self, s: State):
        """``slide_m`` given and the current waypoint without a heading: the heading of a turn in place whose own
        slide (:func:`turn_displacement`, with :meth:`_turn_drift`) passes the waypoint within ``slide_m``, or
        None.  From rest the turn keeps the point J/(m d) ahead of the centre of mass still (c = 0), so the craft
        ends on the circle of that radius about it, opposite the new heading: a waypoint at distance ρ from the
        circle's centre is reached within |ρ − J/(m d)| (a stop that slid 0.1 m beside its corner, the corner a
        few cm ahead, is within 2 cm of it), by a turn of some 50° and no hop — the hop after a turn that
        ended anywhere in a coarse tolerance goes where the turn's slide left it, which is what made the
        corrections go back and forth."""
        if self.slide_m is None or self.variant != "direct" or self._final_heading() is not None:
            return None
        p = self.p
        g = p.J / (p.m * p.d)
        dx, dy = self._turn_drift(s)
        cx, cy = s.x + dx + g * math.cos(s.theta), s.y + dy + g * math.sin(s.theta)
        w = self._wp()
        rho = math.hypot(cx - w[0], cy - w[1])
        if abs(rho - g) > self.slide_m or rho == 0.0:
            return None
        return math.atan2(cy - w[1], cx - w[0])

    def _coast(self, s: State) -> float:
        """The distance the stop after the move needs (m): law 2.16's, |V_X| m / k1 (F_X = −k1 P_X/m from a P_X
        of m V_X), and with ``stop_lead_s`` given, for a forward move to a waypoint with a heading, |V_X| × that
        more: its brake is the fan reversed, and no braking force acts before the ESC's 150 ms brake and the
        spin-up in reverse are over (measured on the tuning seeds 11-20: the forward stops end 0.06-0.14 m
        beyond their aim, the reverse ones, braked by forward thrust, 0.01-0.05 m).  Only there does the stop
        have to land on its aim (the final turn's slide then ends on the waypoint); a waypoint without one is
        reached by passing it (``pass_m``), so a stop beyond it along the track costs nothing."""
        coast = abs(s.vx) * self.p.m / self.k1_move
        if self.stop_lead_s is not None and self.dir > 0 and self._final_heading() is not None:
            coast += abs(s.vx) * self.stop_lead_s
        return coast

    def set_waypoints(self, waypoints) -> None:
        """A new waypoint list (validated, as the registry's ``waypoints``), flown from its first waypoint from
        the next step on (the mission protocol's upload, groundstation/mission_protocol.py)."""
        self._pending = [list(map(float, w)) for w in waypoints]

    def step(self, t: float, s: State) -> ControlOutput:
        if self._pending is not None:
            self.waypoints, self._pending = self._pending, None
            self.idx = 0
            self.closest = math.inf
            self._start_leg(t, s)
        fx, fy = self._step(t, s)
        return self.out(fx, fy)

    def _settled_turn(self, t, s) -> bool:
        if self.sub.mode == "stop" and abs(self.sub.error(s)) <= self.sub.delta:
            self.t_in = t if self.t_in is None else self.t_in
            return t - self.t_in >= self._settle_s
        self.t_in = None
        return False

    # ------------------------------------------------------------------ the hybrid algorithm
    def _step(self, t, s):
        p = self.p
        self._passed(s)                                  # the closest approach, every step
        Px, Py, Pi = s.momenta(p)
        V = laws.lyapunov_2_14(Px, Py, Pi, p)
        v_settle = 0.5 * p.m * self.V_SETTLED ** 2
        for _ in range(8):   # mode changes resolve within one controller step
            m = self.mode
            w = self._wp()
            if m == "cruise":                                              # direct: fly through
                ex, ey = w[0] - s.x, w[1] - s.y
                if math.hypot(ex, ey) <= max(self.tol, 0.25):
                    self._next(t, s)
                    continue
                bearing = math.atan2(ey, ex)
                pi_h = -p.J * self.k_steer * wrap_pi(s.theta - bearing)
                pi_h = max(-p.J * self.omega, min(p.J * self.omega, pi_h))
                along = ex * math.cos(s.theta) + ey * math.sin(s.theta)
                px = p.m * self.speed * max(0.2, min(1.0, along / max(math.hypot(ex, ey), 1e-9)))
                return laws.constant_px_2_24(Px, Py, Pi - pi_h, p, px, self.k1_move, self.K2_MOVE)
            if m == "align":
                if self.sub is None:
                    ax, ay = self._aim(s, s.theta)
                    if math.hypot(ax - s.x, ay - s.y) <= 0.5 * self.tol:
                        self._go("point", t)
                        continue
                    self.sub = self._turn_law(self._align_heading(s), align=True)
                    if self.variant == "direct" and self.align_miss is not None:
                        self.sub.delta = self._align_tolerance(s)
                if self._settled_turn(t, s):
                    self._go("move", t)
                    continue
                out = self.sub.step(t, s)
                return out.fx, out.fy
            if m == "move":
                ax, ay = self.aim
                ex, ey = ax - s.x, ay - s.y
                along = self.dir * (ex * math.cos(s.theta) + ey * math.sin(s.theta))
                coast = self._coast(s)                          # distance the stop needs
                if self.along0 is None:
                    self.along0 = along
                b = math.atan2(ey, ex) if self.dir > 0 else math.atan2(-ey, -ex)
                off = wrap_pi(s.theta - b)        # bearing of the aim off the direction of travel
                if along - coast <= 0.25 * self.tol or along > self.along0 + 0.3 or abs(off) > self.OFF_MAX:
                    self._go("stop", t)           # there, overshooting, or passing beside the aim
                    continue
                v = min(self.speed, self.approach_k * along)
                px = self.dir * p.m * max(v, 0.05)
                pi_h = 0.0
                if self.variant == "direct" and math.hypot(ex, ey) > self.STEER_MIN_M:
                    # steer at the aim while moving (nose or tail), at most STEER_OMEGA_MAX: near the aim
                    # the bearing swings and chasing it orbits the aim instead of stopping at it
                    lim = p.J * self.STEER_OMEGA_MAX
                    pi_h = max(-lim, min(lim, -p.J * self.k_steer * off))
                if self.dir > 0:                  # law 2.24, Π − Π_h for the heading term (direct variant)
                    return laws.constant_px_2_24(Px, Py, Pi - pi_h, p, px, self.k1_move, self.K2_MOVE)
                return laws.reverse_px_2_30(Px, Py, Pi - pi_h, p, px, self.k1_move, self.K2_REVERSE,
                                            self.BETA_REVERSE)
            if m == "stop":
                settled = V < v_settle if self.stop_vx is None else abs(s.vx) < self.stop_vx
                if settled or t - self.t_mode > self.STOP_TIMEOUT_S:
                    self._go("point", t)
                    continue
                return laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1_move, self.k2)
            if m == "point":
                hd = self._final_heading()
                if hd is not None:
                    if self.sub is None:
                        self.sub = self._turn_law(hd)
                    if not self._settled_turn(t, s):
                        out = self.sub.step(t, s)
                        return out.fx, out.fy
                # step (6): tolerances met -> next waypoint, else back to (1)
                dist = math.hypot(w[0] - s.x, w[1] - s.y)
                at_rest_here = dist <= self.tol and (hd is None or abs(wrap_pi(s.theta - hd)) <= self.tol_h)
                if self._passed(s) or at_rest_here:
                    self._next(t, s)
                elif self._straight_hop(s):
                    self._go("move", t)
                elif (hs := self._slide_heading(s)) is not None:
                    self._go("slide", t)
                    self.sub = self._turn_law(hs, align=True)
                    self.sub.delta = max(self.tol_h, self.slide_m / (p.J / (p.m * p.d)))
                else:
                    self.correcting = True
                    self._go("align", t)
                continue
            if m == "slide":                                   # a correction by a turn's own slide
                if self._passed(s) or self._settled_turn(t, s):
                    self._go("point", t)
                    continue
                out = self.sub.step(t, s)
                return out.fx, out.fy
            if m == "hold":
                if self.variant == "six_step":
                    return laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1, self.k2)
                return smooth_heading_force(s, p, self.hold_heading, **self.smooth)
        return laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1, self.k2)
