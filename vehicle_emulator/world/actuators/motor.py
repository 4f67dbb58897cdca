"""Thrust motor (Speed 400 on the 3x7 propeller, thesis section 4.2.1) and its 100 CPR shaft encoder.

Steady state: the ESC's duty u (after a dead band) against back-EMF and a fan load torque growing with the
square of the speed gives  u = w/w_nl + a w^2,  a = (1 - w_max/w_nl)/w_max^2,  so full throttle gives the
~12,000 RPM under load the thesis measured and the no-load speed w_nl = 19,200 RPM bounds it.  The shaft
follows the steady-state speed with a first-order lag (time constant ``[motor].time_constant_s``; the
shorter ``brake_time_constant_s`` while the ESC brakes).  Optional battery sag lowers the effective duty.
"""
from __future__ import annotations

import math

from ..vehicle_truth import VehicleTruth


def steady_state_rpm(throttle: float, truth: VehicleTruth, supply: float = 1.0) -> float:
    """Signed steady-state fan RPM for an ESC drive ``throttle`` in -1..1 (``supply`` = V/V_nominal)."""
    mag = abs(throttle)
    db = truth.throttle_deadband
    if mag <= db:
        return 0.0
    u = min(1.0, (mag - db) / (1.0 - db)) * supply
    w_nl, w_max = truth.rpm_no_load, truth.rpm_max
    a = (1.0 - w_max / w_nl) / (w_max * w_max)
    b = 1.0 / w_nl
    w = (-b + math.sqrt(b * b + 4.0 * a * u)) / (2.0 * a)
    return w if throttle > 0 else -w


def throttle_for_rpm(rpm: float, truth: VehicleTruth) -> float:
    """Inverse of :func:`steady_state_rpm` at nominal supply: the throttle that holds ``rpm`` in steady state."""
    if rpm == 0.0:
        return 0.0
    w = min(abs(rpm), truth.rpm_max)
    w_nl, w_max = truth.rpm_no_load, truth.rpm_max
    a = (1.0 - w_max / w_nl) / (w_max * w_max)
    u = w / w_nl + a * w * w
    db = truth.throttle_deadband
    thr = db + (1.0 - db) * u
    return math.copysign(thr, rpm)


class Motor:
    """Shaft speed (RPM, signed) with first-order lag, cumulative revolutions for the encoder."""

    __slots__ = ("truth", "rpm", "target", "tau", "revs", "used_s", "supply", "_h", "_e")

    def __init__(self, truth: VehicleTruth) -> None:
        self.truth = truth
        self.rpm = 0.0
        self.target = 0.0
        self.tau = truth.motor_tau
        self.revs = 0.0
        self.used_s = 0.0          # full-throttle-equivalent seconds drawn from the battery
        self.supply = 1.0
        self._h = -1.0
        self._e = 0.0

    def set_drive(self, throttle: float, braking: bool) -> None:
        """New ESC output: the steady-state target and the lag time constant that applies."""
        if braking:
            self.target, self.tau = 0.0, self.truth.brake_tau
        else:
            self.target = steady_state_rpm(throttle, self.truth, self.supply)
            self.tau = self.truth.motor_tau
        self._h = -1.0

    def _decay(self, h: float) -> float:
        if h != self._h:
            self._h, self._e = h, math.exp(-h / self.tau)
        return self._e

    def rpm_after(self, h: float) -> float:
        return self.target + (self.rpm - self.target) * self._decay(h)

    def revs_after(self, h: float) -> float:
        """Revolutions after ``h`` s: the exact integral of the exponential approach."""
        e = self._decay(h)
        return self.revs + (self.target * h + (self.rpm - self.target) * self.tau * (1.0 - e)) / 60.0

    def advance(self, h: float, drive: float, rpm_after: float | None = None) -> None:
        """Advance ``h`` s at ESC drive ``drive``; ``rpm_after``: :meth:`rpm_after` of ``h`` if known."""
        if h <= 0.0:
            return
        self.revs = self.revs_after(h)
        self.rpm = self.rpm_after(h) if rpm_after is None else rpm_after
        sag = self.truth.battery_sag_per_min
        if sag and drive:
            self.used_s += abs(drive) * h
            supply = max(0.5, 1.0 - sag * self.used_s / 60.0)
            if supply != self.supply:
                self.supply = supply
                if self.tau == self.truth.motor_tau:      # not braking: the sagging supply lowers the target
                    self.target = steady_state_rpm(drive, self.truth, supply)


class EmulatedEncoder:
    """100 CPR encoder on the thrust motor shaft: signed cumulative count of the true shaft rotation."""

    def __init__(self, count_fn, cpr: int) -> None:
        self._count_fn = count_fn
        self.cpr = cpr

    def count(self) -> int:
        return self._count_fn()
