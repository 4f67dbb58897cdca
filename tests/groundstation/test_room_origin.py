"""[room] origin in mission files (groundstation/mission.py): defaults, values, one-line errors."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.errors import MissionError
from groundstation.mission import ROOM_ORIGIN_DEFAULTS, ROOM_ORIGIN_KEYS, load_mission
from groundstation.telemetry.room_origin import DEFAULT_ROOM_ORIGIN, RoomOrigin

BASE = '''name = "o"
duration = 1.0
[initial]
x = 0.0
y = 0.0
theta = 0.0
vx = 0.0
vy = 0.0
omega = 0.0
[[phase]]
law = "zero_velocity"
until = "end"
'''


def _write(tmp_path, extra=""):
    p = tmp_path / "m.toml"
    p.write_text(BASE + extra)
    return p


def test_default_origin(tmp_path):
    m = load_mission(_write(tmp_path))
    assert m.room_origin == ROOM_ORIGIN_DEFAULTS
    assert RoomOrigin.from_table(m.room_origin) == DEFAULT_ROOM_ORIGIN


def test_origin_beside_the_room_file(tmp_path):
    m = load_mission(_write(tmp_path, '[room]\nfile = "rooms/lab.toml"\n[room.origin]\nlat_deg = 38.99\n'
                                      'lon_deg = -76.94\nalt_m = 20\nx_heading_deg = 30\n'))
    assert m.room_origin == {"lat_deg": 38.99, "lon_deg": -76.94, "alt_m": 20.0, "x_heading_deg": 30.0}
    assert "origin" not in m.room and len(m.room["beacons"]) > 3


def test_origin_alone_keeps_the_default_room(tmp_path):
    m = load_mission(_write(tmp_path, '[room.origin]\nlat_deg = 10\n'))
    assert m.room_origin["lat_deg"] == 10.0 and m.room_origin["lon_deg"] == 0.0
    assert m.room == load_mission(_write(tmp_path)).room


@pytest.mark.parametrize("body, field", [
    ('[room.origin]\nlat_deg = 91\n', "room.origin.lat_deg"),
    ('[room.origin]\nlon_deg = "east"\n', "room.origin.lon_deg"),
    ('[room.origin]\nheight = 3\n', "room.origin.height"),
    ('[room]\norigin = 3\n', "room.origin"),
])
def test_bad_origin_one_line(tmp_path, body, field):
    with pytest.raises(MissionError) as e:
        load_mission(_write(tmp_path, body))
    msg = str(e.value)
    assert field in msg and "\n" not in msg


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(sorted(ROOM_ORIGIN_KEYS)), v=st.floats(-2e4, 2e4, allow_nan=False))
def test_origin_values_in_range_load_out_of_range_fail(tmp_path_factory, key, v):
    p = _write(tmp_path_factory.mktemp("o"), f"[room.origin]\n{key} = {v!r}\n")
    lo, hi = ROOM_ORIGIN_KEYS[key]
    if lo <= v <= hi:
        assert load_mission(p).room_origin[key] == v
    else:
        with pytest.raises(MissionError, match=f"room.origin.{key}"):
            load_mission(p)
