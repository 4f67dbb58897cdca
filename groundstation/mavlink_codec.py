"""The ground station's MAVLink codec: the one place that turns the vehicle's messages into INS samples and
the ground station's own results into messages.

In (vehicle → INS), :func:`feed_ins`:

* HIGHRES_IMU → ``on_imu(t, (ax, ay, az), (gx, gy, gz), (mx, my, mz) or None)``, at the sample's own time
  (``time_usec``), the field only when ``fields_updated`` has the magnetometer bits
  (:data:`links.mavlink_constants.HIGHRES_IMU_MAG`);
* HOVER_CRICKET_FIX (valid ones) → ``on_cricket_fix(unit, t_meas, x, y, z)``;
* HOVER_CRICKET_RANGES → ``on_cricket_ranges(unit, t_meas, beacon_ids, ranges_m)``.

The INS (``groundstation/ins``), the autopilot and the INS bench all take their samples through it; the
autopilot subscribes an :class:`InsFeed` to the endpoint by message type, so a sample goes endpoint → feed →
INS.

Out (ground station → tlog and ``--forward`` clients):

* the estimate as ATTITUDE, LOCAL_POSITION_NED and, with a room origin, GLOBAL_POSITION_INT
  (:func:`estimate_messages`, or their field values :func:`estimate_fields`; frames and the geodetic
  conversion in ``telemetry/room_origin.py``);
* a control step's law output and allocation as HOVER_CONTROL (:func:`hover_control_message`,
  :func:`hover_control_fields`);
* a ground-station event as STATUSTEXT, chunked over 50 bytes (:func:`statustext_messages`).

The encoders take a pymavlink ``MAVLink`` object (the caller's packer: its system and component ids and
sequence numbers) and return messages; they pack and send nothing.
"""
from __future__ import annotations

import math

from links.mavlink_constants import HIGHRES_IMU_MAG

from .geometry import rotate_body_to_room
from .telemetry.room_origin import RoomOrigin, room_to_geodetic, room_to_north_east

FLOAT32_MAX = 3.4028234663852886e38
STATUSTEXT_CHUNK = 50     # STATUSTEXT.text bytes


# -- in: the vehicle's sensor messages → INS samples ----------------------------------------------------
def feed_highres_imu(ins, msg) -> None:
    """HIGHRES_IMU → ``ins.on_imu`` at the sample's time (``time_usec``); the field only when ``fields_updated``
    has the magnetometer bits."""
    ins.on_imu(msg.time_usec * 1e-6, (msg.xacc, msg.yacc, msg.zacc), (msg.xgyro, msg.ygyro, msg.zgyro),
               (msg.xmag, msg.ymag, msg.zmag) if (msg.fields_updated & HIGHRES_IMU_MAG) else None)


def feed_cricket_fix(ins, msg) -> None:
    """A valid HOVER_CRICKET_FIX → ``ins.on_cricket_fix`` at its measurement time."""
    if msg.valid:
        ins.on_cricket_fix(msg.unit_id, msg.time_usec * 1e-6, msg.x, msg.y, msg.z)


def feed_cricket_ranges(ins, msg) -> None:
    """HOVER_CRICKET_RANGES → ``ins.on_cricket_ranges`` (the ``count`` valid entries) at its measurement time."""
    n = msg.count
    ins.on_cricket_ranges(msg.unit_id, msg.time_usec * 1e-6, tuple(msg.beacon_id[:n]), tuple(msg.range_m[:n]))


_FEEDS = {"HIGHRES_IMU": feed_highres_imu, "HOVER_CRICKET_FIX": feed_cricket_fix,
          "HOVER_CRICKET_RANGES": feed_cricket_ranges}
INS_MESSAGES = frozenset(_FEEDS)


def feed_ins(ins, msg, mtype: str) -> bool:
    """Hand ``msg`` (of type ``mtype``) to ``ins`` (anything with ``on_imu``, ``on_cricket_fix`` and
    ``on_cricket_ranges``: an estimator, the INS bench's recorder).  True if it was an INS message."""
    feed = _FEEDS.get(mtype)
    if feed is None:
        return False
    feed(ins, msg)
    return True


class InsFeed:
    """The endpoint's listeners for the INS messages (:meth:`subscribe`): each message type goes straight from
    the endpoint to its feed and on into ``ins``, nothing else in between.  Counts what it handed over:
    ``imu`` (HIGHRES_IMU), ``cricket_fixes`` (HOVER_CRICKET_FIX, valid or not), ``cricket_ranges``."""

    def __init__(self, ins) -> None:
        self.ins = ins
        self.imu = 0
        self.cricket_fixes = 0
        self.cricket_ranges = 0

    def subscribe(self, ep) -> None:
        ep.on_message(self.on_highres_imu, types=("HIGHRES_IMU",))
        ep.on_message(self.on_cricket_fix, types=("HOVER_CRICKET_FIX",))
        ep.on_message(self.on_cricket_ranges, types=("HOVER_CRICKET_RANGES",))

    def on_highres_imu(self, msg, t_rx: float) -> None:
        feed_highres_imu(self.ins, msg)
        self.imu += 1

    def on_cricket_fix(self, msg, t_rx: float) -> None:
        feed_cricket_fix(self.ins, msg)
        self.cricket_fixes += 1

    def on_cricket_ranges(self, msg, t_rx: float) -> None:
        feed_cricket_ranges(self.ins, msg)
        self.cricket_ranges += 1


# -- out: the ground station's results → messages -------------------------------------------------------
def _int32(v: float) -> int:
    return int(max(-2**31, min(2**31 - 1, round(v))))


def _int16(v: float) -> int:
    return int(max(-32768, min(32767, round(v))))


def float32_field(v: float) -> float:
    """A value as a MAVLink float field can carry it (a diverged estimate can ask for more than float32 holds;
    NaN stays NaN): encoding never raises."""
    return v if not (v > FLOAT32_MAX or v < -FLOAT32_MAX) else math.copysign(FLOAT32_MAX, v)


def estimate_fields(t_boot_ms: int, x: float, y: float, theta: float, vx: float, vy: float, omega: float,
                    origin: RoomOrigin | None = None) -> list[tuple[str, tuple]]:
    """The estimate (room position m, heading θ rad, body velocity m/s, yaw rate rad/s) as the field values of
    ATTITUDE, LOCAL_POSITION_NED and, with a room ``origin``, GLOBAL_POSITION_INT: ``(message name, values in
    the generated constructor's order)``.  ``t_boot_ms`` is the ground station's clock in ms."""
    t_ms = int(t_boot_ms) & 0xFFFFFFFF
    vrx, vry = rotate_body_to_room(theta, vx, vy)   # body velocity in room axes (eq. 3.6)
    out = [("ATTITUDE", (t_ms, 0.0, 0.0, theta, 0.0, 0.0, omega)),
           ("LOCAL_POSITION_NED", (t_ms, x, y, 0.0, vrx, vry, 0.0))]
    if origin is not None:
        psi0 = math.radians(origin.x_heading_deg)
        lat, lon = room_to_geodetic(x, y, origin)
        vn, ve = room_to_north_east(vrx, vry, psi0)
        hdg_cdeg = int(round(math.degrees(theta + psi0) * 100.0)) % 36000
        out.append(("GLOBAL_POSITION_INT", (t_ms, _int32(lat * 1e7), _int32(lon * 1e7), _int32(origin.alt_m * 1000.0),
                                            0, _int16(vn * 100.0), _int16(ve * 100.0), 0, hdg_cdeg)))
    return out


def estimate_messages(mav, t_boot_ms: int, x: float, y: float, theta: float, vx: float, vy: float, omega: float,
                      origin: RoomOrigin | None = None) -> list:
    """:func:`estimate_fields` as messages encoded with ``mav`` (a pymavlink MAVLink object; the caller packs
    and sends them)."""
    return [getattr(mav, name.lower() + "_encode")(*values)
            for name, values in estimate_fields(t_boot_ms, x, y, theta, vx, vy, omega, origin)]


def hover_control_fields(t_us: int, law_id: int, phase: int, fx: float, fy: float, fx_applied: float,
                         fy_applied: float) -> tuple[str, tuple]:
    """HOVER_CONTROL's field values: the law (HOVER_LAW id) and mission phase of a step, the forces it asked for
    and those the allocation could give (N, body axes), clamped to float32."""
    return "HOVER_CONTROL", (t_us, int(law_id), phase & 0xFF, float32_field(fx), float32_field(fy),
                             float32_field(fx_applied), float32_field(fy_applied))


def hover_control_message(mav, t_us: int, law_id: int, phase: int, fx: float, fy: float, fx_applied: float,
                          fy_applied: float):
    """HOVER_CONTROL (:func:`hover_control_fields`) encoded with ``mav``."""
    return mav.hover_control_encode(*hover_control_fields(t_us, law_id, phase, fx, fy, fx_applied, fy_applied)[1])


def statustext_messages(mav, text: str, severity: int, text_id: int) -> list:
    """STATUSTEXT for ``text``: one message up to 50 bytes, else 50-byte chunks numbered under ``text_id``
    (1..65535), ended by an empty chunk when the last one is full (common.xml STATUSTEXT)."""
    raw = text.encode("utf-8", errors="replace")
    if len(raw) <= STATUSTEXT_CHUNK:
        return [mav.statustext_encode(severity, raw, 0, 0)]
    chunks = [raw[i:i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")
    return [mav.statustext_encode(severity, chunk, text_id, k) for k, chunk in enumerate(chunks)]
