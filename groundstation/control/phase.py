"""Phase laws: one stateful object per mission phase, ``step(t, s) -> ControlOutput``.

The simple ones here wrap the reduced-dynamics laws of :mod:`.laws`; the hybrid heading laws are in
:mod:`.heading`, waypoints in :mod:`.goto`, the pilot in :mod:`.manual`.
"""
from __future__ import annotations

from . import laws
from .spec import LawId
from .state import ControlOutput, State, VehicleParams

TABLE_6_2_K2 = 4.0                     # kg/s: k2 of law 2.24 in Table 6.2 (forward)
TABLE_6_3_K2, TABLE_6_3_BETA = 1.0, 1.44   # kg/s and β of law 2.30 in Table 6.3 (reverse)


class PhaseLaw:
    """Base class.  Subclasses set ``law_id`` and implement :meth:`step`.  ``mode`` is the current mode (a short
    string), ``switches`` the number of mode switches so far, ``history`` nothing but the last output."""

    law_id: int = LawId.NONE
    name: str = "none"

    def __init__(self, vehicle) -> None:
        self.p = VehicleParams.from_vehicle(vehicle)
        self.mode = ""
        self.switches = 0

    def _set_mode(self, mode: str) -> None:
        if mode != self.mode:
            if self.mode:
                self.switches += 1
            self.mode = mode

    def out(self, fx: float, fy: float) -> ControlOutput:
        return ControlOutput(float(fx), float(fy), int(self.law_id), self.mode, self.switches)

    def step(self, t: float, s: State) -> ControlOutput:  # pragma: no cover - interface
        raise NotImplementedError


class IdleLaw(PhaseLaw):
    """``law = "idle"``: no force at all (HOVER_LAW_NONE; the fan stopped, the rudder centred): a craft at rest
    stays at rest, e.g. while the INS aligns its gyro bias before a turn (missions/turn_fast.toml)."""

    law_id = LawId.NONE
    name = "idle"

    def __init__(self, vehicle) -> None:
        super().__init__(vehicle)
        self.mode = "idle"

    def step(self, t: float, s: State) -> ControlOutput:
        return self.out(0.0, 0.0)


class ZeroVelocityLaw(PhaseLaw):
    """Law 2.16 (zero velocity)."""

    law_id = LawId.ZERO_VELOCITY
    name = "zero_velocity"

    def __init__(self, vehicle, k1: float, k2: float) -> None:
        super().__init__(vehicle)
        self.k1, self.k2 = k1, k2
        self.mode = "stop"

    def step(self, t: float, s: State) -> ControlOutput:
        fx, fy = laws.zero_velocity_2_16(*s.momenta(self.p), self.p, self.k1, self.k2)
        return self.out(fx, fy)


class ConstantPxLaw(PhaseLaw):
    """Constant P̄_X: law 2.24 (``form="2.24"``, default) or 2.29 (``form="2.29"``) when P̄_X > 0, law 2.30 when
    P̄_X < 0 (law id HOVER_LAW_CONSTANT_PX_REVERSE, ``beta`` needed), law 2.16 when P̄_X = 0."""

    name = "constant_px"

    def __init__(self, vehicle, px: float, k1: float, k2: float, form: str, beta: float | None = None) -> None:
        super().__init__(vehicle)
        self.px, self.k1, self.k2, self.beta, self.form = px, k1, k2, beta, form
        if px < 0:
            self.law_id = LawId.CONSTANT_PX_REVERSE
            self.mode = "reverse"
        else:
            self.law_id = LawId.CONSTANT_PX
            self.mode = "forward" if px > 0 else "stop"

    def step(self, t: float, s: State) -> ControlOutput:
        Px, Py, Pi = s.momenta(self.p)
        if self.px < 0:
            fx, fy = laws.reverse_px_2_30(Px, Py, Pi, self.p, self.px, self.k1, self.k2, self.beta)
        elif self.px == 0:
            fx, fy = laws.zero_velocity_2_16(Px, Py, Pi, self.p, self.k1, self.k2)
        elif self.form == "2.29":
            fx, fy = laws.constant_px_2_29(Px, Py, Pi, self.p, self.px, self.k1)
        else:
            fx, fy = laws.constant_px_2_24(Px, Py, Pi, self.p, self.px, self.k1, self.k2)
        return self.out(fx, fy)


class ConstantPiLaw(PhaseLaw):
    """Constant Π̄ (law 2.39), switched to only once V < ε(Π̄) of eq. 2.48 holds (§2.2.6); until then the zero
    velocity law 2.16 with the same gains brings the craft to rest (mode "stop", then "spin")."""

    law_id = LawId.CONSTANT_PI
    name = "constant_pi"

    def __init__(self, vehicle, pi: float, k1: float, k2: float) -> None:
        super().__init__(vehicle)
        self.pi, self.k1, self.k2 = pi, k1, k2
        self.eps = laws.epsilon_2_48(pi, self.p)
        self.mode = "stop"

    def step(self, t: float, s: State) -> ControlOutput:
        Px, Py, Pi = s.momenta(self.p)
        if self.mode == "stop" and laws.lyapunov_2_14(Px, Py, Pi, self.p) < self.eps:
            self._set_mode("spin")
        if self.mode == "spin":
            fx, fy = laws.constant_pi_2_39(Px, Py, Pi, self.p, self.pi, self.k1, self.k2)
        else:
            fx, fy = laws.zero_velocity_2_16(Px, Py, Pi, self.p, self.k1, self.k2)
        return self.out(fx, fy)
