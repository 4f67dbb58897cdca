"""The thrust-fan RPM regulator that runs on the vehicle agent (thesis §4.3.2.1, §5.2).

The thesis's master microcontroller read a 100 CPR incremental encoder on the thrust motor shaft and ran a
"simple PI controller" that set the ESC command, because the ESCs have no speed loop of their own and the
motor slows as the battery sags (§4.2.1).  This module is that PI loop, plus a feedforward term from the
throttle->steady-state-RPM map so the loop only has to remove the map's error.

Units: RPM (revolutions per minute) for speeds, throttle normalised -1 (full reverse) .. +1 (full
forward), seconds for time.
"""
from __future__ import annotations

import math


def rpm_from_counts(delta_counts: int, cpr: int, dt_s: float) -> float:
    """Shaft speed in RPM from an encoder count difference over ``dt_s`` seconds (``cpr`` counts/rev)."""
    if dt_s <= 0:
        return 0.0
    return delta_counts / cpr / dt_s * 60.0


def feedforward_throttle(rpm_setpoint: float, rpm_at_full_throttle: float, rpm_no_load: float = 0.0,
                         deadband: float = 0.0) -> float:
    """Open-loop throttle expected to hold ``rpm_setpoint`` in steady state, clamped to -1..1.

    A brushed motor driven at duty u against its back-EMF and a fan load torque growing with the square
    of the speed settles where u = w/w_nl + a*w^2, with a = (1 - w_full/w_nl)/w_full^2 so that full duty
    gives w_full (thesis §4.2.1: ~12,000 RPM under load, ~19,200 RPM no-load, Speed 400 motor).  An ESC
    dead band ``deadband`` (fraction of full stick) is added in front.  ``rpm_no_load <= 0`` selects the
    linear map u = w/w_full.
    """
    w = min(abs(rpm_setpoint), rpm_at_full_throttle)
    if w == 0.0:
        return 0.0
    if rpm_no_load > rpm_at_full_throttle:
        a = (1.0 - rpm_at_full_throttle / rpm_no_load) / (rpm_at_full_throttle ** 2)
        u = w / rpm_no_load + a * w * w
    else:
        u = w / rpm_at_full_throttle
    u = deadband + (1.0 - deadband) * min(1.0, u)
    return math.copysign(min(1.0, u), rpm_setpoint)


class RpmRegulator:
    """PI (+ feedforward) speed loop: ``step(count, t)`` once per control period returns the throttle.

    The throttle keeps the set-point's direction: a forward set-point gives 0..1, a reverse one -1..0.  (An
    integral wound up in reverse, e.g. on a sagging battery, would otherwise make a small forward set-point a
    small *reverse* command; the ESC resets its reverse->forward brake on every reverse command (thesis
    §6.1.1), so set-points alternating about that point kept the fan braked with no force for over a second.)

    Anti-windup by conditional integration: the integrator does not grow while the output is held at a bound
    (full throttle, or zero against the set-point's direction) in the direction of the error, nor while the
    ESC is in its reverse->forward brake (the motor cannot follow then, §4.2.1: ~150 ms).
    """

    def __init__(
        self,
        *,
        kp: float,
        ki: float,
        cpr: int,
        rpm_max: float,
        rpm_at_full_throttle: float,
        feedforward: bool = True,
        esc_brake_s: float = 0.150,
        rpm_no_load: float = 0.0,
        deadband: float = 0.0,
    ) -> None:
        self.rpm_no_load = float(rpm_no_load)
        self.deadband = float(deadband)
        self.kp = float(kp)
        self.ki = float(ki)
        self.cpr = int(cpr)
        self.rpm_max = float(rpm_max)
        self.rpm_at_full_throttle = float(rpm_at_full_throttle)
        self.feedforward = bool(feedforward)
        self.esc_brake_s = float(esc_brake_s)
        self.setpoint_rpm = 0.0
        self.measured_rpm = 0.0
        self.throttle = 0.0
        self._integral = 0.0
        self._last_count: int | None = None
        self._last_t: float | None = None
        self._braking_until = -math.inf
        self._last_sign = 0

    # -- inputs ----------------------------------------------------------------------------------
    def set_setpoint(self, rpm: float) -> None:
        self.setpoint_rpm = max(-self.rpm_max, min(self.rpm_max, float(rpm)))

    def reset(self) -> None:
        """Forget the integrator (failsafe, RC override hand-back)."""
        self._integral = 0.0

    # -- the loop --------------------------------------------------------------------------------
    def measure(self, count: int, t: float) -> float:
        """Update the measured speed from the encoder's cumulative ``count`` read at time ``t``."""
        if self._last_count is not None and self._last_t is not None and t > self._last_t:
            self.measured_rpm = rpm_from_counts(count - self._last_count, self.cpr, t - self._last_t)
        self._last_count, self._last_t = count, t
        return self.measured_rpm

    def feedforward_for(self, rpm: float) -> float:
        if not self.feedforward:
            return 0.0
        return feedforward_throttle(rpm, self.rpm_at_full_throttle, self.rpm_no_load, self.deadband)

    def braking(self, t: float) -> bool:
        return t < self._braking_until

    def output(self, t: float) -> float:
        """Throttle for the current set-point and the last measurement (no integrator update); used
        right when a new set-point arrives so the ESC gets it at its next frame."""
        sp = self.setpoint_rpm
        if sp == 0.0:
            u = 0.0
        else:
            ff = self.feedforward_for(sp)
            u = ff + self.kp * (sp - self.measured_rpm) + self._integral
            u = min(1.0, max(0.0, u)) if sp > 0.0 else max(-1.0, min(0.0, u))
        self._note_direction(u, t)
        self.throttle = u
        return u

    def step(self, count: int, t: float, dt: float) -> float:
        """One control period: measure, integrate (with anti-windup), return the new throttle."""
        self.measure(count, t)
        sp = self.setpoint_rpm
        if sp == 0.0:
            self._integral = 0.0
            return self.output(t)
        err = sp - self.measured_rpm
        ff = self.feedforward_for(sp)
        u_unclamped = ff + self.kp * err + self._integral
        hi, lo = (1.0, 0.0) if sp > 0.0 else (0.0, -1.0)      # the set-point's direction bounds the throttle
        saturated_same_way = (u_unclamped >= hi and err > 0) or (u_unclamped <= lo and err < 0)
        if not saturated_same_way and not self.braking(t):
            self._integral += self.ki * err * dt
            self._integral = max(-1.0, min(1.0, self._integral))
        return self.output(t)

    def _note_direction(self, u: float, t: float) -> None:
        sign = (u > 0) - (u < 0)
        if sign > 0 and self._last_sign < 0:
            self._braking_until = t + self.esc_brake_s
        if sign != 0:
            self._last_sign = sign
