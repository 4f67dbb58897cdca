"""Where the room is on Earth, and the room frame's estimate in the frames of the standard messages.

The ground station's MAVLink codec (``groundstation/mavlink_codec.py``) encodes the estimate as ATTITUDE,
LOCAL_POSITION_NED and GLOBAL_POSITION_INT with these conversions.

Frames.  The room frame (x, y on the floor, z down, headings clockwise from x) is the *local* frame of
ATTITUDE and LOCAL_POSITION_NED: room x is their "north", room y their "east", and the thesis's heading θ their
yaw (that is what ``hover-gs replay`` reads back).  GLOBAL_POSITION_INT is geodetic: with the room origin of the
mission's ``[room] origin`` (latitude, longitude and altitude of the room's (0, 0, 0), and the true heading of
the room's x axis; :data:`DEFAULT_ROOM_ORIGIN` when not given) the room position becomes latitude/longitude by the
flat-earth approximation (:func:`room_to_geodetic`), and its velocity and heading are turned to true north.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..geometry import rotate_body_to_room

# WGS-84 ellipsoid (NIMA TR8350.2, Table 3.1): semi-major axis (m) and flattening
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


@dataclass(frozen=True)
class RoomOrigin:
    """Where the room is on Earth: latitude and longitude (degrees) and altitude above mean sea level (m) of the
    room frame's origin, and the true heading of the room's x axis (degrees clockwise from north)."""

    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    x_heading_deg: float = 0.0

    @classmethod
    def from_table(cls, table: dict | None) -> "RoomOrigin":
        """From the (already validated) ``[room] origin`` table; missing keys take the defaults."""
        t = dict(table or {})
        return cls(float(t.get("lat_deg", 0.0)), float(t.get("lon_deg", 0.0)), float(t.get("alt_m", 0.0)),
                   float(t.get("x_heading_deg", 0.0)))


# The default: latitude 0, longitude 0, altitude 0, room x pointing north — a map client always gets a position
# (give your site's origin in the mission's or the room file's ``[room] origin`` table).
DEFAULT_ROOM_ORIGIN = RoomOrigin()


def room_to_north_east(x: float, y: float, x_heading_rad: float) -> tuple[float, float]:
    """Room axes (x, y; z down) to true north/east: the room is the local NED frame turned about the down axis by
    the x axis's true heading (clockwise from north): the rotation B of eq. 3.6 by that heading."""
    return rotate_body_to_room(x_heading_rad, x, y)


def room_to_geodetic(x: float, y: float, origin: RoomOrigin) -> tuple[float, float]:
    """Room position (m) to (latitude, longitude) in degrees by the flat-earth approximation.

    Flat earth (the local tangent plane at the origin; e.g. Stevens, Lewis & Johnson, *Aircraft Control and
    Simulation*, 3rd ed., sec. 1.6, and MATLAB's ``flat2lla``): with the north/east offsets dN, dE of the point
    from the origin at latitude φ0 on the WGS-84 ellipsoid (a, e²),

        R_N = a / sqrt(1 − e² sin² φ0)                 (prime-vertical radius of curvature)
        R_M = R_N (1 − e²) / (1 − e² sin² φ0)          (meridian radius of curvature)
        φ = φ0 + dN / R_M,        λ = λ0 + dE / (R_N cos φ0)

    valid for offsets small against the radii (a room: errors far below a millimetre)."""
    dn, de = room_to_north_east(x, y, math.radians(origin.x_heading_deg))
    lat0 = math.radians(origin.lat_deg)
    w = 1.0 - WGS84_E2 * math.sin(lat0) ** 2
    r_n = WGS84_A_M / math.sqrt(w)
    r_m = r_n * (1.0 - WGS84_E2) / w
    lat = lat0 + dn / r_m
    lon = math.radians(origin.lon_deg) + de / (r_n * math.cos(lat0))
    lon_deg = (math.degrees(lon) + 180.0) % 360.0 - 180.0
    return math.degrees(lat), lon_deg
