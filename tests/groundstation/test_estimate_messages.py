"""The estimate as ATTITUDE / LOCAL_POSITION_NED / GLOBAL_POSITION_INT (groundstation/mavlink_codec.py, groundstation/telemetry/room_origin.py).

The flat-earth room -> latitude/longitude is checked against geographiclib's geodesic direct problem on WGS-84
(Karney's algorithm, an independent implementation): a point at distance s and azimuth az from the origin."""
import math

import pytest
from geographiclib.geodesic import Geodesic
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.mavlink_codec import estimate_messages
from groundstation.telemetry.room_origin import RoomOrigin, room_to_geodetic
from links.mavlink_dialect import dialect


def _geodesic(x, y, o: RoomOrigin):
    # room x axis at true heading psi0: the point is at distance hypot(x, y), azimuth psi0 + atan2(y, x)
    az = o.x_heading_deg + math.degrees(math.atan2(y, x))
    g = Geodesic.WGS84.Direct(o.lat_deg, o.lon_deg, az, math.hypot(x, y))
    return g["lat2"], g["lon2"]


def _metres(lat1, lon1, lat2, lon2):
    return Geodesic.WGS84.Inverse(lat1, lon1, lat2, lon2)["s12"]


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), lat=st.floats(-80, 80), lon=st.floats(-180, 180),
       hdg=st.floats(-360, 360))
def test_flat_earth_agrees_with_the_geodesic_to_second_order(x, y, lat, lon, hdg):
    """The flat-earth error is second order in the offset d: the meridians converge (an east offset changes the
    latitude by about d² tan φ / 2R) and the plane departs from the sphere (d²/R), so it stays below
    d² (1 + |tan φ|) / R (about a millimetre for a 50 m room at 60° latitude)."""
    o = RoomOrigin(lat, lon, 10.0, hdg)
    la, lo = room_to_geodetic(x, y, o)
    lg, log = _geodesic(x, y, o)
    d2 = x * x + y * y
    assert _metres(la, lo, lg, log) <= 1e-6 + d2 * (1.0 + abs(math.tan(math.radians(lat)))) / 6.3e6


def test_flat_earth_within_a_millimetre_for_a_room():
    for lat in (-60.0, -38.99, 0.0, 38.99, 60.0):
        for x, y in ((50.0, 0.0), (0.0, 50.0), (-35.0, 35.0)):
            o = RoomOrigin(lat, 20.0, 0.0, 30.0)
            assert _metres(*room_to_geodetic(x, y, o), *_geodesic(x, y, o)) < 1e-3


def test_known_offsets_north_and_east():
    o = RoomOrigin(38.99, -76.94, 20.0, 0.0)
    la, lo = room_to_geodetic(10.0, 0.0, o)           # x north
    assert lo == pytest.approx(o.lon_deg, abs=1e-12)
    assert _metres(o.lat_deg, o.lon_deg, la, lo) == pytest.approx(10.0, abs=1e-4)
    o90 = RoomOrigin(38.99, -76.94, 20.0, 90.0)        # x east: latitude unchanged
    la, lo = room_to_geodetic(10.0, 0.0, o90)
    assert la == pytest.approx(o.lat_deg, abs=1e-9)
    assert lo > o.lon_deg


def test_messages_decode_to_the_estimate():
    mod = dialect()
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=191)
    o = RoomOrigin(38.99, -76.94, 20.0, 30.0)
    theta, vx, vy = 0.7, 1.2, -0.3
    msgs = estimate_messages(mav, 123456, 3.0, -2.0, theta, vx, vy, 0.25, o)
    parser = mod.MAVLink(None)
    got = {}
    for m in msgs:
        got[m.get_type()] = parser.decode(bytearray(m.pack(mav)))
    att, lpn, gpi = got["ATTITUDE"], got["LOCAL_POSITION_NED"], got["GLOBAL_POSITION_INT"]
    assert att.yaw == pytest.approx(theta, abs=1e-6) and att.yawspeed == pytest.approx(0.25, abs=1e-6)
    # body velocity turned by theta (room axes): speed conserved
    assert math.hypot(lpn.vx, lpn.vy) == pytest.approx(math.hypot(vx, vy), abs=1e-5)
    assert (lpn.x, lpn.y) == (pytest.approx(3.0), pytest.approx(-2.0))
    lat, lon = _geodesic(3.0, -2.0, o)
    assert gpi.lat == pytest.approx(lat * 1e7, abs=1.0) and gpi.lon == pytest.approx(lon * 1e7, abs=1.0)
    assert gpi.alt == 20000 and gpi.relative_alt == 0
    assert gpi.hdg == round(math.degrees(theta) * 100 + 3000) % 36000
    # true-north ground velocity: speed conserved, direction = heading of the room velocity + 30 deg
    assert math.hypot(gpi.vx, gpi.vy) == pytest.approx(100 * math.hypot(vx, vy), abs=1.5)
    course_room = math.degrees(math.atan2(lpn.vy, lpn.vx))
    assert math.degrees(math.atan2(gpi.vy, gpi.vx)) == pytest.approx(course_room + 30.0, abs=1.0)


def test_no_origin_no_global_position():
    mav = dialect().MAVLink(None, srcSystem=1, srcComponent=191)
    assert [m.get_type() for m in estimate_messages(mav, 0, 0, 0, 0, 0, 0, 0)] == ["ATTITUDE", "LOCAL_POSITION_NED"]
