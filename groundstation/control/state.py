"""State, vehicle parameters and the law output shared by every module of ``groundstation.control``.

Conventions (thesis §2.1): z into the plane, so angles (``theta``, rudder) are positive clockwise; body X from
tail to nose; ``vx, vy`` are *body-frame* velocities (m/s), ``omega`` = dθ/dt (rad/s).  The momenta of the
reduced dynamics (eq. 2.10) are P_X = m vx, P_Y = m vy, Π = J ω.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..geometry import wrap_angle as wrap_pi  # noqa: F401  (the laws' name for the one angle wrap)


@dataclass(frozen=True)
class VehicleParams:
    """m (kg), d (m, centre of mass to the point of thrust), J (kg m²) — Table 4.1 (m corrected to 2.6 kg)."""

    m: float = 2.6
    d: float = 0.32
    J: float = 0.096

    @classmethod
    def from_vehicle(cls, vehicle: dict | "VehicleParams" | None) -> "VehicleParams":
        """From a parsed vehicle file (``[body]`` mass_kg, lever_arm_m, inertia_kgm2), or pass-through."""
        if vehicle is None:
            return cls()
        if isinstance(vehicle, VehicleParams):
            return vehicle
        body = vehicle.get("body", vehicle)
        return cls(m=float(body.get("mass_kg", cls.m)), d=float(body.get("lever_arm_m", cls.d)),
                   J=float(body.get("inertia_kgm2", cls.J)))


@dataclass(frozen=True)
class State:
    """Room-frame position x, y (m), heading theta (rad, clockwise from room x), body velocities vx, vy (m/s),
    angular velocity omega (rad/s)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0

    @classmethod
    def from_dict(cls, d: dict) -> "State":
        return cls(**{k: float(d.get(k, 0.0)) for k in ("x", "y", "theta", "vx", "vy", "omega")})

    def as_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "theta": self.theta, "vx": self.vx, "vy": self.vy, "omega": self.omega}

    def momenta(self, p: VehicleParams) -> tuple[float, float, float]:
        """(P_X, P_Y, Π) = (m vx, m vy, J ω) of eq. 2.10."""
        return p.m * self.vx, p.m * self.vy, p.J * self.omega


@dataclass(frozen=True)
class ControlOutput:
    """What a phase law asks for: body forces fx, fy (N); ``law_id`` the HOVER_LAW enum value of
    links/dialect/hovercraft.xml; ``mode`` a short string (e.g. "stop"/"turn" of the hybrid laws);
    ``switches`` the number of law (mode) switches so far in this phase."""

    fx: float
    fy: float
    law_id: int
    mode: str = ""
    switches: int = 0

