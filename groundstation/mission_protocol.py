"""The MAVLink mission protocol, vehicle side, for the waypoint list of the mission's ``goto`` phase.

The ground station is the autopilot as far as a ground control station on its ``--forward`` link sees it
(groundstation/forward.py), so it answers the mission microservice (mavlink.io, "Mission Protocol") itself:

* **upload** — MISSION_COUNT(n) → MISSION_REQUEST_INT(0) → MISSION_ITEM_INT(0) → … → MISSION_ACK.  Each request
  is repeated after :data:`ITEM_TIMEOUT_S` without the item, :data:`ITEM_RETRIES` times, then the upload ends
  with MISSION_ACK MAV_MISSION_OPERATION_CANCELLED and the old list stays.  A MISSION_COUNT during an upload
  starts it again; a MISSION_ACK from the client cancels it; an item of another sequence number is not taken
  (the expected one is requested again).  The deprecated float MISSION_ITEM is taken too, as an answer.
* **download** — MISSION_REQUEST_LIST → MISSION_COUNT(n); MISSION_REQUEST_INT(i) (or MISSION_REQUEST) →
  MISSION_ITEM_INT(i) (MISSION_ITEM); the client's MISSION_ACK ends it (the client drives the download).
* MISSION_CLEAR_ALL and MISSION_COUNT(0) are refused (MAV_MISSION_DENIED: a goto phase needs a waypoint), as
  are all requests when the mission has no goto phase (MAV_MISSION_UNSUPPORTED) and other mission types
  (geofence, rally: MAV_MISSION_UNSUPPORTED); partial lists and MISSION_SET_CURRENT likewise.

Items: MAV_CMD_NAV_WAYPOINT in MAV_FRAME_LOCAL_NED, the room frame (x, y in m, z down, angles clockwise —
thesis ch. 2 — which is the NED convention with room x as "north").  MISSION_ITEM_INT carries local x, y as
int32 metres × 1e4 (its field description), MISSION_ITEM as float metres; param4 (yaw, deg, clockwise) is the
waypoint's heading, NaN for none; z, params 1–3 are ignored.  Another frame is MAV_MISSION_UNSUPPORTED_FRAME,
another command MAV_MISSION_UNSUPPORTED, a non-finite x/y MAV_MISSION_INVALID_PARAM5_X/PARAM6_Y.  (MAVProxy's
``wp load`` sends MISSION_ITEM_INT with x, y × 1e7 whatever the frame; ``set wp_use_mission_int 0`` makes it
send MISSION_ITEM.)

Where the list goes: the parameter table of the mission's first goto phase (``phase.params["waypoints"]``, the
one home of the list: the executive builds the law from it when the phase starts, the metrics' per-leg figures
read it), checked by the control registry like a mission file's; if a goto law is flying it takes the new list
at its next step (:meth:`~groundstation.control.goto.GotoLaw.set_waypoints`) and starts over from its first
waypoint.  The per-leg metrics (``legs``) run from the phase's start.
"""
from __future__ import annotations

import math
import sys

from .control.goto import GotoLaw
from .control.registry import LawParamError, validate_law_params

ITEM_TIMEOUT_S = 1.5      # s: a request without its item is repeated after this long (the microservice's 1500 ms)
ITEM_RETRIES = 5          # repeats of one request before the upload is cancelled
MAX_ITEMS = 1000          # a longer list is MAV_MISSION_NO_SPACE
LOCAL_SCALE = 1e4         # MISSION_ITEM_INT: local-frame x, y are int32 metres × 1e4


class ItemError(ValueError):
    """A mission item this vehicle cannot fly: ``result`` is the MAV_MISSION_RESULT to answer."""

    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result = result


def item_to_waypoint(msg, m) -> list:
    """[x, y] or [x, y, heading] (m, m, rad) of a MISSION_ITEM_INT or MISSION_ITEM (``m`` the dialect module),
    or :class:`ItemError`."""
    if msg.frame != m.MAV_FRAME_LOCAL_NED:
        raise ItemError(m.MAV_MISSION_UNSUPPORTED_FRAME, f"item {msg.seq}: frame {msg.frame} (only LOCAL_NED)")
    if msg.command != m.MAV_CMD_NAV_WAYPOINT:
        raise ItemError(m.MAV_MISSION_UNSUPPORTED, f"item {msg.seq}: command {msg.command} (only NAV_WAYPOINT)")
    scale = LOCAL_SCALE if msg.get_type() == "MISSION_ITEM_INT" else 1.0
    x, y = msg.x / scale, msg.y / scale
    if not math.isfinite(x):
        raise ItemError(m.MAV_MISSION_INVALID_PARAM5_X, f"item {msg.seq}: x {x!r}")
    if not math.isfinite(y):
        raise ItemError(m.MAV_MISSION_INVALID_PARAM6_Y, f"item {msg.seq}: y {y!r}")
    if math.isnan(msg.param4):
        return [x, y]
    if not math.isfinite(msg.param4):
        raise ItemError(m.MAV_MISSION_INVALID_PARAM4, f"item {msg.seq}: yaw {msg.param4!r}")
    return [x, y, math.radians(msg.param4)]


def waypoint_item(mav, seq: int, wp, target: tuple, as_int: bool = True):
    """The MISSION_ITEM_INT (or MISSION_ITEM) of waypoint ``wp`` ([x, y] or [x, y, heading], m, m, rad)."""
    m = _dialect_of(mav)
    yaw = math.degrees(wp[2]) if len(wp) > 2 else math.nan
    args = (target[0], target[1], seq, m.MAV_FRAME_LOCAL_NED, m.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, yaw)
    if as_int:
        return mav.mission_item_int_encode(*args, int(round(wp[0] * LOCAL_SCALE)), int(round(wp[1] * LOCAL_SCALE)),
                                           0.0, m.MAV_MISSION_TYPE_MISSION)
    return mav.mission_item_encode(*args, float(wp[0]), float(wp[1]), 0.0, m.MAV_MISSION_TYPE_MISSION)


def _dialect_of(mav):
    """The generated dialect module a packer belongs to (its constants)."""
    return sys.modules[type(mav).__module__]


class MissionServer:
    """The mission protocol for one ground-station session.  ``executive``: the autopilot's MissionExecutive
    (its ``phases``, ``vehicle``, ``current_law``), or None (every request answered MAV_MISSION_UNSUPPORTED);
    ``mav``: the packer the answers go out with (the vehicle's ids); ``log(text)``: a STATUSTEXT-like note."""

    def __init__(self, clock, mav, executive, *, log=None, timeout_s: float = ITEM_TIMEOUT_S,
                 retries: int = ITEM_RETRIES) -> None:
        self.clock, self.mav, self.executive = clock, mav, executive
        self.m = _dialect_of(mav)
        self.log = log or (lambda text: None)
        self.timeout_s, self.retries = timeout_s, retries
        self._up = None           # the upload in progress: dict(client, send, count, items, tries, timer)
        self.uploads = 0          # accepted uploads
        self.refused = 0          # requests answered with an error (any MAV_MISSION_* but ACCEPTED)
        self.rerequests = 0       # requests repeated after a timeout or an out-of-order item

    # ------------------------------------------------------------------ the list
    def goto_phase(self):
        """The mission's first goto phase (whose ``params["waypoints"]`` is the list), or None."""
        if self.executive is None:
            return None
        return next((p for p in self.executive.phases if p.law == "goto"), None)

    def waypoints(self) -> list:
        ph = self.goto_phase()
        return [] if ph is None else list(ph.params.get("waypoints") or [])

    def _apply(self, wps: list) -> None:
        ph = self.goto_phase()
        given = {k: v for k, v in ph.params.items() if k != "warnings"}
        q = validate_law_params("goto", dict(given, waypoints=wps), self.executive.vehicle)
        ph.params["waypoints"] = q["waypoints"]
        law = self.executive.current_law
        if isinstance(law, GotoLaw):
            law.set_waypoints(q["waypoints"])

    # ------------------------------------------------------------------ messages
    def handle(self, send, msg) -> None:
        """One mission-protocol message from a client; ``send(msg)`` writes an answer to that client."""
        m = self.m
        mtype = msg.get_type()
        mission_type = getattr(msg, "mission_type", 0) or 0
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.goto_phase() is None or mission_type != m.MAV_MISSION_TYPE_MISSION:
            return self._ack(send, client, m.MAV_MISSION_UNSUPPORTED, mission_type)
        if mtype == "MISSION_COUNT":
            return self._start_upload(send, client, msg.count)
        if mtype in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(send, client, msg)
        if mtype == "MISSION_ACK":
            if self._up is not None and self._up["client"] == client:
                self._end_upload()
            return None
        if mtype == "MISSION_REQUEST_LIST":
            return send(self.mav.mission_count_encode(*client, len(self.waypoints()), m.MAV_MISSION_TYPE_MISSION))
        if mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            wps = self.waypoints()
            if not 0 <= msg.seq < len(wps):
                return self._ack(send, client, m.MAV_MISSION_INVALID_SEQUENCE)
            return send(waypoint_item(self.mav, msg.seq, wps[msg.seq], client, mtype == "MISSION_REQUEST_INT"))
        if mtype == "MISSION_CLEAR_ALL":
            self.log("mission: a goto phase needs at least one waypoint (clear refused)")
            return self._ack(send, client, m.MAV_MISSION_DENIED)
        return self._ack(send, client, m.MAV_MISSION_UNSUPPORTED)

    def _ack(self, send, client, result: int, mission_type: int | None = None) -> None:
        if result != self.m.MAV_MISSION_ACCEPTED:
            self.refused += 1
        mt = self.m.MAV_MISSION_TYPE_MISSION if mission_type is None else mission_type
        send(self.mav.mission_ack_encode(*client, result, mt))

    # ------------------------------------------------------------------ upload
    def _start_upload(self, send, client, count: int) -> None:
        m = self.m
        self._end_upload()
        if count == 0:
            self.log("mission: a goto phase needs at least one waypoint (empty upload refused)")
            return self._ack(send, client, m.MAV_MISSION_DENIED)
        if count > MAX_ITEMS:
            return self._ack(send, client, m.MAV_MISSION_NO_SPACE)
        self._up = {"client": client, "send": send, "count": count, "items": [], "tries": 0, "timer": None}
        self._request()

    def _request(self) -> None:
        up = self._up
        up["send"](self.mav.mission_request_int_encode(*up["client"], len(up["items"]),
                                                       self.m.MAV_MISSION_TYPE_MISSION))
        if up["timer"] is not None:
            up["timer"].cancel()
        up["timer"] = self.clock.call_later(self.timeout_s, self._timeout, up)

    def _timeout(self, up) -> None:
        if up is not self._up:
            return
        if up["tries"] >= self.retries:
            send, client = up["send"], up["client"]
            self._end_upload()
            self.log("mission: upload timed out, the old list stays")
            return self._ack(send, client, self.m.MAV_MISSION_OPERATION_CANCELLED)
        up["tries"] += 1
        self.rerequests += 1
        self._request()

    def _item(self, send, client, msg) -> None:
        up = self._up
        if up is None or up["client"] != client:
            return None                    # not uploading (or another client's): nothing asked for it
        if msg.seq != len(up["items"]):
            if msg.seq > len(up["items"]):  # one was lost: ask for it again (an earlier one is a duplicate)
                self.rerequests += 1
                self._request()
            return None
        try:
            up["items"].append(item_to_waypoint(msg, self.m))
        except ItemError as exc:
            self._end_upload()
            self.log(f"mission: {exc}")
            return self._ack(send, client, exc.result)
        if len(up["items"]) < up["count"]:
            up["tries"] = 0
            return self._request()
        wps = up["items"]
        self._end_upload()
        try:
            self._apply(wps)
        except LawParamError as exc:
            self.log(f"mission: {exc}")
            return self._ack(send, client, self.m.MAV_MISSION_INVALID)
        self.uploads += 1
        self.log(f"mission: {len(wps)} waypoints for the goto phase")
        return self._ack(send, client, self.m.MAV_MISSION_ACCEPTED)

    def _end_upload(self) -> None:
        if self._up is not None and self._up["timer"] is not None:
            self._up["timer"].cancel()
        self._up = None

    def close(self) -> None:
        self._end_upload()
