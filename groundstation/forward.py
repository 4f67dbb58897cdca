"""``--forward URL`` (MAVProxy's ``--out``), both ways.

Down, to every forward client: the vehicle's stream as received, the ground station's own HEARTBEAT, and its
estimate (mavlink_codec.py: ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT with the room
origin) sent as coming from the vehicle's system id with component 191 (MAV_COMP_ID_ONBOARD_COMPUTER, the
convention for a companion estimator), so a ground control station shows them on the vehicle.

Up, what a client sends is routed by :func:`client_route`, never around the ground station's control session:

* ``vehicle`` — PARAM_*, MAVLink FTP, and COMMAND_LONG/COMMAND_INT that do not move the vehicle (REQUEST_MESSAGE,
  SET_MESSAGE_INTERVAL, REQUEST_AUTOPILOT_CAPABILITIES, ...) go to the vehicle with the client's own system and
  component ids (re-packed with the link's signing, if any), so the vehicle's answers (PARAM_VALUE,
  COMMAND_ACK addressed to the client) come back down the stream.
* ``deny`` — arming, mode, servo, motor and navigation commands (:data:`CONTROL_COMMANDS`) and SET_MODE: while the
  ground station flies a mission it answers COMMAND_ACK MAV_RESULT_DENIED itself, on the vehicle's behalf
  (system = vehicle, component 1, addressed to the client: what MAVSDK and MAVProxy match an ACK with); when it
  does not fly, they go to the vehicle like the others.
* ``home`` — REQUEST_MESSAGE(HOME_POSITION) and GET_HOME_POSITION: the ground station answers (COMMAND_ACK
  ACCEPTED on the vehicle's behalf, then HOME_POSITION at the room origin from the estimator component), since
  the room origin is the ground station's setting (``[room.origin]``), not the vehicle's.
* ``mission`` — the mission protocol (MISSION_REQUEST_LIST, MISSION_COUNT, ...): answered by the ground station
  (groundstation/mission_protocol.py): upload and download of the goto phase's waypoint list; the rest, and
  missions without a goto phase, MISSION_ACK MAV_MISSION_UNSUPPORTED.
* ``pilot`` — MANUAL_CONTROL and RC_CHANNELS_OVERRIDE: to the pilot input (groundstation/pilot.py), which drives
  the ``manual`` law's references; never to the vehicle.
* ``drop`` — HOVER_ACTUATOR_CMD (only the ground station's control session commands the actuators; counted in
  ``refused_actuator``), the clients' HEARTBEAT, TIMESYNC and delay probes (the vehicle's answers would reach
  the ground station's own delay estimator), and anything else.
"""
from __future__ import annotations

from links.mavlink_constants import ESTIMATOR_COMPID, GCS_COMPID, GCS_SYSID
from links.mavlink_dialect import dialect
from links.urls import open_endpoint

from .mavlink_codec import estimate_messages
from .mission_protocol import MissionServer
from .pilot import pilot_for_autopilot

AUTOPILOT_COMPID = 1
ESTIMATE_PERIOD_S = 0.1

_m = dialect()

# Commands that arm, change the mode or move the vehicle: only the ground station's control session gives them.
CONTROL_COMMANDS = frozenset({
    _m.MAV_CMD_COMPONENT_ARM_DISARM, _m.MAV_CMD_DO_SET_MODE, _m.MAV_CMD_DO_SET_SERVO, _m.MAV_CMD_DO_REPEAT_SERVO,
    _m.MAV_CMD_DO_SET_ACTUATOR, _m.MAV_CMD_DO_MOTOR_TEST, _m.MAV_CMD_DO_CHANGE_SPEED, _m.MAV_CMD_DO_REPOSITION,
    _m.MAV_CMD_DO_PAUSE_CONTINUE, _m.MAV_CMD_DO_SET_REVERSE, _m.MAV_CMD_DO_FLIGHTTERMINATION,
    _m.MAV_CMD_MISSION_START, _m.MAV_CMD_OVERRIDE_GOTO, _m.MAV_CMD_DO_ORBIT,
}) | frozenset(range(_m.MAV_CMD_NAV_WAYPOINT, _m.MAV_CMD_NAV_LAST + 1))  # MAV_CMD_NAV_*: 16..95

_TO_VEHICLE = frozenset({
    "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "PARAM_EXT_REQUEST_LIST", "PARAM_EXT_REQUEST_READ",
    "PARAM_EXT_SET", "FILE_TRANSFER_PROTOCOL", "AUTOPILOT_VERSION_REQUEST",
})
_MISSION = frozenset({
    "MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_ITEM", "MISSION_ITEM_INT",
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
    "MISSION_REQUEST_PARTIAL_LIST",
})
_PILOT = frozenset({"MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"})


def client_route(mtype: str, command: int | None = None, param1: float | None = None) -> str:
    """Where a forward client's message of type ``mtype`` (and, for COMMAND_LONG/COMMAND_INT, its ``command`` and
    ``param1``) goes: ``vehicle``, ``deny`` (refused while the ground station flies), ``home``, ``mission``,
    ``pilot`` or ``drop``."""
    if mtype in ("COMMAND_LONG", "COMMAND_INT"):
        if command == _m.MAV_CMD_GET_HOME_POSITION or (
                command == _m.MAV_CMD_REQUEST_MESSAGE and param1 == _m.MAVLINK_MSG_ID_HOME_POSITION):
            return "home"
        return "deny" if command in CONTROL_COMMANDS else "vehicle"
    if mtype == "SET_MODE":
        return "deny"
    if mtype in _TO_VEHICLE:
        return "vehicle"
    if mtype in _MISSION:
        return "mission"
    if mtype in _PILOT:
        return "pilot"
    return "drop"


class Forwarder:
    def __init__(self, clock, source_endpoint, outputs, *, autopilot, vehicle_sysid: int = 1, pilot=None) -> None:
        self.clock = clock
        self.outputs = list(outputs)
        self.ap = autopilot
        self.src = source_endpoint
        self.pilot = pilot              # a groundstation.pilot.PilotInput, or None (pilot messages dropped)
        self.vehicle_sysid = vehicle_sysid
        mod = dialect()
        self._gcs = mod.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self._est = mod.MAVLink(None, srcSystem=vehicle_sysid, srcComponent=ESTIMATOR_COMPID)
        self._veh = mod.MAVLink(None, srcSystem=vehicle_sysid, srcComponent=AUTOPILOT_COMPID)
        self._relay = {}                # (sysid, compid) -> packer for client frames relayed to the vehicle
        self._mod = mod
        self.forwarded = 0
        self.relayed = 0                # client messages sent on to the vehicle
        self.denied = 0                 # commands refused (COMMAND_ACK DENIED)
        self.refused_actuator = 0       # HOVER_ACTUATOR_CMD from clients, dropped
        self.missions = MissionServer(clock, self._veh, getattr(autopilot, "executive", None),
                                      log=getattr(autopilot, "log_statustext", None))
        self.pilot_messages = 0
        self._est_latest = None         # the estimate of the autopilot's latest control step
        autopilot.subscribe(self._on_step)
        source_endpoint.on_message(self._on_vehicle_message)
        for out in self.outputs:
            out.on_message(lambda msg, t_rx, out=out: self._on_client_message(out, msg, t_rx))
        self._timers = [
            clock.call_every(1.0, self._heartbeat),
            clock.call_every(ESTIMATE_PERIOD_S, self._estimates),
        ]

    # -- down ----------------------------------------------------------------------------------------
    def _write(self, buf: bytes) -> None:
        for out in self.outputs:
            out.transport.write(buf)
        self.forwarded += 1

    def _pack(self, mav, msg) -> bytes:
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return bytes(buf)

    def _on_vehicle_message(self, msg, t_rx: float) -> None:
        self._write(bytes(msg.get_msgbuf()))

    def _heartbeat(self) -> None:
        m = self._mod
        self._write(self._pack(self._gcs, self._gcs.heartbeat_encode(
            m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)))

    def _on_step(self, step) -> None:
        """The autopilot's listener: keep the step's estimate for the next ESTIMATE_PERIOD_S send."""
        self._est_latest = step.est

    def _estimates(self) -> None:
        e = self._est_latest
        if e is None:
            return
        for msg in estimate_messages(self._est, int(self.clock.now() * 1000), e.x, e.y, e.theta, e.vx, e.vy,
                                     e.omega, getattr(self.ap, "room_origin", None)):
            self._write(self._pack(self._est, msg))

    # -- up ------------------------------------------------------------------------------------------
    def flying(self) -> bool:
        """True while the ground station's control session flies a mission (its controller timer runs)."""
        return getattr(self.ap, "_timer", None) is not None

    def _on_client_message(self, out, msg, t_rx: float) -> None:
        mtype = msg.get_type()
        route = client_route(mtype, getattr(msg, "command", None), getattr(msg, "param1", None))
        if mtype == "HOVER_ACTUATOR_CMD":
            self.refused_actuator += 1
            return
        if route == "deny" and not self.flying():
            route = "vehicle"
        if route == "vehicle":
            self._relay_to_vehicle(msg)
        elif route == "deny":
            self._deny(out, msg)
        elif route == "home":
            self._home(out, msg)
        elif route == "mission":
            self.missions.handle(lambda reply: self._reply(out, reply), msg)
        elif route == "pilot":
            self.pilot_messages += 1
            if self.pilot is not None:
                self.pilot.on_mavlink(msg)

    def _relay_to_vehicle(self, msg) -> None:
        """Send a client's message on to the vehicle under the client's ids (and the link's signing)."""
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        mav = self._relay.get(key)
        if mav is None:
            mav = self._mod.MAVLink(None, srcSystem=key[0], srcComponent=key[1])
            mav.signing = self.src.mav.signing
            self._relay[key] = mav
        mav.seq = msg.get_seq()
        self.src.transport.write(bytes(msg.pack(mav)))
        self.relayed += 1

    def _reply(self, out, msg) -> None:
        out.transport.write(self._pack(self._veh, msg))

    def _deny(self, out, msg) -> None:
        m = self._mod
        self.denied += 1
        command = msg.command if msg.get_type() != "SET_MODE" else m.MAVLINK_MSG_ID_SET_MODE
        self._reply(out, self._veh.command_ack_encode(
            command, m.MAV_RESULT_DENIED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        self._reply(out, self._veh.statustext_encode(
            m.MAV_SEVERITY_WARNING, b"denied: the ground station is flying a mission"))

    def _home(self, out, msg) -> None:
        """HOME_POSITION = the room origin (room x, y = 0, 0), or MAV_RESULT_UNSUPPORTED without one."""
        m = self._mod
        origin = getattr(self.ap, "room_origin", None)
        self._reply(out, self._veh.command_ack_encode(
            msg.command, m.MAV_RESULT_ACCEPTED if origin is not None else m.MAV_RESULT_UNSUPPORTED, 0, 0,
            msg.get_srcSystem(), msg.get_srcComponent()))
        if origin is not None:
            out.transport.write(self._pack(self._est, self._est.home_position_encode(
                int(round(origin.lat_deg * 1e7)), int(round(origin.lon_deg * 1e7)), int(round(origin.alt_m * 1000)),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(self.clock.now() * 1e6))))

    def close(self) -> None:
        """Stop the timers and close the output endpoints (the forwarder owns them)."""
        for t in self._timers:
            t.cancel()
        self._timers = []
        self.ap.unsubscribe(self._on_step)
        self.missions.close()
        if self.pilot is not None and hasattr(self.pilot, "close"):
            self.pilot.close()
        for out in self.outputs:
            out.close()
        self.outputs = []


def open_forwarder(clock, source_endpoint, urls, *, autopilot, vehicle_sysid: int = 1, pilot=None):
    """A :class:`Forwarder` to every URL of ``urls`` (``--forward``, repeatable), or None when there is none.
    Its clients' MANUAL_CONTROL / RC_CHANNELS_OVERRIDE go to ``pilot`` (default: a
    :func:`groundstation.pilot.pilot_for_autopilot` of the session, closed with the forwarder).

    The runners (lockstep, realtime, ``hover-gs run``) call this once the session is built; before this
    function existed the URLs were opened but nothing was ever written to them (e2e test found it)."""
    urls = list(urls or ())
    if not urls:
        return None
    outputs = []
    try:
        for u in urls:
            outputs.append(open_endpoint(u, clock, role="gs", src_system=GCS_SYSID, src_component=GCS_COMPID,
                                         sysid=vehicle_sysid))
    except BaseException:
        for o in outputs:
            o.close()
        raise
    if pilot is None:
        pilot = pilot_for_autopilot(clock, autopilot, vehicle_sysid=vehicle_sysid)
    return Forwarder(clock, source_endpoint, outputs, autopilot=autopilot, vehicle_sysid=vehicle_sysid,
                     pilot=pilot)
