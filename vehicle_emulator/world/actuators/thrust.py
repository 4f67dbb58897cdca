"""Thrust force from the true fan RPM and the true rudder angle (thesis section 4.3, Fig. 4.5, eq. 4.3, 4.4)."""
from __future__ import annotations

import math

from ..vehicle_truth import VehicleTruth


def force_angle_from_rudder(phi: float, truth: VehicleTruth) -> float:
    """Direction alpha (rad, clockwise from body X) of the thrust force for rudder angle ``phi`` (rad).

    Eq. 4.3: phi = -1.40 psi + 0.566 deg, with psi the hovercraft (force) angle of eq. 4.1-4.2
    (F_X = |F| cos psi, F_Y = -|F| sin psi), so alpha = -psi = (phi - offset) / (-slope).
    """
    return (phi - truth.regression_offset) / (-truth.regression_slope)


def rudder_loss_factor(phi: float, truth: VehicleTruth) -> float:
    """Fig. 4.5's loss of thrust with the rudder out of line: 1 - rudder_loss (phi / phi_stop)^2, phi in rad and
    phi_stop the larger mechanical stop."""
    r = phi / max(abs(truth.rudder_min), abs(truth.rudder_max))
    return 1.0 - truth.rudder_loss * r * r


def forward_thrust(rpm: float, phi: float, truth: VehicleTruth) -> float:
    """Forward thrust magnitude (N) at ``rpm`` >= 0 and rudder angle ``phi`` (rad): Fig. 4.5 shape.

    F = c2 krpm^2 (1 - rudder_loss (phi / phi_stop)^2), krpm = rpm/1000 (:func:`rudder_loss_factor`).
    """
    k = rpm * 1e-3
    return truth.c2 * k * k * rudder_loss_factor(phi, truth)


def reverse_ratio(krpm: float, truth: VehicleTruth) -> float:
    """Reverse-to-forward thrust ratio y(x), x = |RPM|/1000, by the cubic of eq. 4.4 on its valid range.

    Below the range the ratio is the value at its lower end scaled by (x/lower)^2; above, the value at the
    upper end (the fit is not extrapolated).
    """
    lo, hi = truth.reverse_ratio_valid_krpm
    x = min(krpm, hi)
    scale = 1.0
    if x < lo:
        scale = (x / lo) ** 2
        x = lo
    y = 0.0
    for c in truth.reverse_ratio_poly:
        y = y * x + c
    return max(0.0, y) * scale


def thrust_force(rpm: float, phi: float, truth: VehicleTruth) -> tuple[float, float]:
    """Body-frame force (F_X, F_Y) in N from the signed fan RPM and the rudder angle (rad).

    The force lies along alpha of eq. 4.3; reverse RPM reverses it with the magnitude scaled by eq. 4.4.
    """
    if rpm == 0.0:
        return 0.0, 0.0
    a = force_angle_from_rudder(phi, truth)
    return _thrust_along(rpm, rudder_loss_factor(phi, truth), math.cos(a), math.sin(a), truth)


def _thrust_along(rpm: float, loss: float, cos_a: float, sin_a: float, truth: VehicleTruth) -> tuple[float, float]:
    """(F_X, F_Y) for a nonzero signed ``rpm`` along the direction (cos_a, sin_a) with the rudder's loss factor:
    forward c2 krpm^2 loss, reverse the same at |RPM| times eq. 4.4's ratio, opposite."""
    if rpm > 0.0:
        k = rpm * 1e-3
        t = truth.c2 * k * k * loss
    else:
        k = -rpm * 1e-3
        t = -(truth.c2 * k * k * loss) * reverse_ratio(-rpm * 1e-3, truth)
    return t * cos_a, t * sin_a


class ThrustOfRudder:
    """:func:`thrust_force` for a stream of (RPM, rudder angle) pairs, the rudder's part (the force direction
    of eq. 4.3, its cosine and sine, the loss factor) kept for the last angle: the servo rests at its target
    between commands, so the same angle comes back physics step after physics step.  The same floats as
    :func:`thrust_force` (``tests/emulator/test_thrust_cache.py``)."""

    __slots__ = ("truth", "_phi", "_loss", "_cos", "_sin")

    def __init__(self, truth: VehicleTruth) -> None:
        self.truth = truth
        self._phi = None
        self._loss = self._cos = self._sin = 0.0

    def __call__(self, rpm: float, phi: float) -> tuple[float, float]:
        if rpm == 0.0:
            return 0.0, 0.0
        if phi != self._phi:
            a = force_angle_from_rudder(phi, self.truth)
            self._loss = rudder_loss_factor(phi, self.truth)
            self._cos, self._sin = math.cos(a), math.sin(a)
            self._phi = phi
        return _thrust_along(rpm, self._loss, self._cos, self._sin, self.truth)
