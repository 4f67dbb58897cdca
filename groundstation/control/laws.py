"""The control laws of thesis ch. 2, one function per equation, and the algebra that goes with them.

Every law takes the momenta of the reduced dynamics (eq. 2.10) — P_X = m vx (kg m/s), P_Y = m vy, Π = J ω
(kg m²/s) — and the vehicle parameters, and returns the body force (F_X, F_Y) in N.  The gains k1, k2 are in
kg/s (they multiply velocities to give forces), β is dimensionless.
"""
from __future__ import annotations

import math

import numpy as np

from .state import VehicleParams



# ---------------------------------------------------------------------------------------------- Lyapunov
def lyapunov_2_14(Px: float, Py: float, Pi: float, p: VehicleParams) -> float:
    """Eq. 2.14 (= 2.40): V = (P_X² + P_Y²)/(2m) + Π²/(2J), the kinetic energy."""
    return (Px * Px + Py * Py) / (2.0 * p.m) + Pi * Pi / (2.0 * p.J)


def lyapunov_2_36(Px: float, Py: float, Pi: float, pi_bar: float, p: VehicleParams) -> float:
    """Eq. 2.36: W_Π̄ = (P_X² + P_Y²)/(2m) + (Π − Π̄)²/(2J) (eq. 2.34 hat variables)."""
    e = Pi - pi_bar
    return (Px * Px + Py * Py) / (2.0 * p.m) + e * e / (2.0 * p.J)


def vdot_2_17(Px: float, Py: float, Pi: float, p: VehicleParams, k1: float, k2: float) -> float:
    """Eq. 2.17: V̇ = −k1 P_X²/m² − k2 (P_Y/m − dΠ/J)² under law 2.16."""
    s = Py / p.m - p.d * Pi / p.J
    return -k1 * Px * Px / (p.m * p.m) - k2 * s * s


def wdot_2_23(Px: float, Py: float, Pi: float, p: VehicleParams, px_bar: float, k1: float, k2: float) -> float:
    """Eq. 2.23: Ẇ = −k1 P̂_X²/m² − k2 (P̂_Y/m − d̂ Π̂/J)² − d̂ P̄_X Π̂²/J² under law 2.24, with
    d̂ = d − P̄_X/k2 and W of eq. 2.19 with α = d̂/d."""
    dh = p.d - px_bar / k2
    dx = Px - px_bar
    s = Py / p.m - dh * Pi / p.J
    return -k1 * dx * dx / (p.m * p.m) - k2 * s * s - dh * px_bar * Pi * Pi / (p.J * p.J)


# ---------------------------------------------------------------------------------------------- laws
def zero_velocity_2_16(Px: float, Py: float, Pi: float, p: VehicleParams, k1: float, k2: float):
    """Eq. 2.16: F_X = −k1 P_X/m, F_Y = −k2 (P_Y/m − dΠ/J); k1, k2 > 0.  Globally asymptotically
    stabilises (0, 0, 0) (Proposition 2.2.2; V̇ of eq. 2.17)."""
    return -k1 * Px / p.m, -k2 * (Py / p.m - p.d * Pi / p.J)


def constant_px_2_24(Px: float, Py: float, Pi: float, p: VehicleParams, px_bar: float, k1: float, k2: float):
    """Eq. 2.24: F_X = −k1 (P_X − P̄_X)/m, F_Y = −k2 (P_Y/m − dΠ/J); k1, P̄_X > 0, k2 > P̄_X/d for the global
    Lyapunov proof (eq. 2.23).  Below P̄_X/d (Table 6.2: k2 = 4 < 8.75) the linearisation at (P̄_X, 0, 0) is
    still stable (trace −k2/m − k2 d²/J < 0, determinant k2 d P̄_X/(mJ) > 0): local, not global."""
    return -k1 * (Px - px_bar) / p.m, -k2 * (Py / p.m - p.d * Pi / p.J)


def constant_px_2_29(Px: float, Py: float, Pi: float, p: VehicleParams, px_bar: float, k1: float):
    """Eq. 2.29: F_X = −k1 (P_X − P̄_X)/m, F_Y = −(P̄_X/(2d)) (P_Y/m − dΠ/J); P̄_X, k1 > 0 (eq. 2.28 choice;
    globally asymptotically stable by eq. 2.27 with α = 1)."""
    return constant_px_2_24(Px, Py, Pi, p, px_bar, k1, px_bar / (2.0 * p.d))


def reverse_px_2_30(Px: float, Py: float, Pi: float, p: VehicleParams, px_bar: float, k1: float, k2: float,
                    beta: float):
    """Eq. 2.30: F_X = −(k1/m)(P_X − P̄_X), F_Y = k2 (P_Y/m + β dΠ/J); k1, k2, β > 0, P̄_X < 0.  Locally
    asymptotically stable for β > J/(d²m) (eigenvalues eq. 2.33)."""
    return -k1 * (Px - px_bar) / p.m, k2 * (Py / p.m + beta * p.d * Pi / p.J)


def constant_pi_2_39(Px: float, Py: float, Pi: float, p: VehicleParams, pi_bar: float, k1: float, k2: float):
    """Eq. 2.39: F_X = −k1 P_X/m, F_Y = −k2 (P_Y/m − d(Π − Π̄)/J); k1, k2 > 0.  Converges to (0, 0, Π̄) or to the
    bad limit point (0, −m d Π̄/J, 0); the first is guaranteed when started with V < ε(Π̄) of eq. 2.48."""
    return -k1 * Px / p.m, -k2 * (Py / p.m - p.d * (Pi - pi_bar) / p.J)


# ---------------------------------------------------------------------------------------------- algebra
def reverse_beta_min(p: VehicleParams) -> float:
    """The bound of §2.2.4: law 2.30 needs β > J/(d² m)."""
    return p.J / (p.d * p.d * p.m)


def jacobian_2_31(p: VehicleParams, px_bar: float, k1: float, k2: float, beta: float) -> np.ndarray:
    """Eq. 2.31: the Jacobian of the closed loop 2.30 at (P̄_X, 0, 0)."""
    m, d, J = p.m, p.d, p.J
    return np.array([[-k1 / m, 0.0, 0.0],
                     [0.0, k2 / m, (k2 * d * beta - px_bar) / J],
                     [0.0, -k2 * d / m, -k2 * d * d * beta / J]])


def eigenvalues_2_33(p: VehicleParams, px_bar: float, k1: float, k2: float, beta: float) -> tuple:
    """Eq. 2.33: s1 = −k1/m, s2,3 = −k2(d²βm − J)/(2mJ) ± √(k2²(d²βm − J)² + 4 k2 P̄_X d m J)/(2mJ)
    (complex when the radicand is negative)."""
    m, d, J = p.m, p.d, p.J
    a = d * d * beta * m - J
    rad = complex(k2 * k2 * a * a + 4.0 * k2 * px_bar * d * m * J)
    root = rad ** 0.5
    base = -k2 * a / (2.0 * m * J)
    return (complex(-k1 / m), base + root / (2.0 * m * J), base - root / (2.0 * m * J))


def epsilon_2_48(pi_bar: float, p: VehicleParams) -> float:
    """Eq. 2.48: ε(Π̄) = (d²m)² Π̄² / (8 J² (J + d²m)), the stillness V < ε that makes law 2.39 converge to
    (0, 0, Π̄) and not to the bad limit point."""
    dm = p.d * p.d * p.m
    return dm * dm * pi_bar * pi_bar / (8.0 * p.J * p.J * (p.J + dm))


def provisioning_bound_2_69(eps: float, pi_bar: float, p: VehicleParams) -> float:
    """Eq. 2.69: |v| = √J (√(2εJ) + |Π̄|)(√(J + d²m) − √J)/(d²m).  A new reference Π̄* is safe (eq. 2.70)
    when 0 < |v| < |Π̄*| ≤ |Π̄| and W_Π̄ < ε (eq. 2.62)."""
    dm = p.d * p.d * p.m
    sj = math.sqrt(p.J)
    return sj * (math.sqrt(2.0 * eps * p.J) + abs(pi_bar)) * (math.sqrt(p.J + dm) - sj) / dm


def k2_bound_2_24(px_bar: float, p: VehicleParams) -> float:
    """The condition of law 2.24: k2 > P̄_X/d."""
    return px_bar / p.d


def forward_linear_eigenvalues(p: VehicleParams, px_bar: float, k1: float, k2: float) -> np.ndarray:
    """Eigenvalues of law 2.24 linearised at (P̄_X, 0, 0) (the local check used when k2 ≤ P̄_X/d)."""
    m, d, J = p.m, p.d, p.J
    A = np.array([[-k1 / m, 0.0, 0.0],
                  [0.0, -k2 / m, (k2 * d - px_bar) / J],
                  [0.0, k2 * d / m, -k2 * d * d / J]])
    return np.linalg.eigvals(A)
