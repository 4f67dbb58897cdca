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
                 straight_m: float | None = None, correct_omega: float | None = None) -> None:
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
        ``correct_omega`` (rad/s): a correction's alignment turn (after a stop that missed) is done at its first
        step inside its tolerance with the estimate's |Ω| below this — its first stop in the band, not a low-passed
        stillness held for the settling time (None: off) — see :meth:`_settled_turn`."""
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
        self.correct_omega = correct_omega
        self.correcting = False           # the current alignment is a correction (step 6 sent it back to step 1)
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
        return _SmoothTurn(self.p, heading, self.tol_h, self.smooth, self.align_omega if align else None)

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
        """The turn is done: stopped (its low-passed |Ω|) inside its tolerance for the settling time; or, with
        ``correct_omega`` in a correction's alignment, at its first step inside the tolerance with |Ω| below that:
        a coarse correction turn whose braking is lost in the fan's reversals swings through its band again and
        again (a limit cycle of up to 19 s, docs/control.md), but each swing stops once, and a stop inside the
        band is all the hop that follows needs."""
        if (self.correct_omega is not None and self.correcting and self.mode == "align"
                and abs(self.sub.error(s)) <= self.sub.delta and abs(s.omega) < self.correct_omega):
            return True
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
                coast = abs(s.vx) * p.m / self.k1_move          # distance law 2.16 needs to stop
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
                else:
                    self.correcting = True
                    self._go("align", t)
                continue
            if m == "hold":
                if self.variant == "six_step":
                    return laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1, self.k2)
                return smooth_heading_force(s, p, self.hold_heading, **self.smooth)
        return laws.zero_velocity_2_16(Px, Py, Pi, p, self.k1, self.k2)
