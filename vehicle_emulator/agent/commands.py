"""The agent's MAVLink command side: actuator commands, COMMAND_LONG/COMMAND_INT, SET_MODE, parameters, FTP.

Every COMMAND_LONG and COMMAND_INT addressed to this vehicle is answered with one COMMAND_ACK: ACCEPTED,
DENIED (``result_param2`` a HOVER_CONTROL_REFUSAL saying why, and a STATUSTEXT in words), or UNSUPPORTED.
Supported commands:

==========================================  =====================================================================
MAV_CMD_HOVER_CONTROL_SESSION (dialect)     start (REQUEST / TAKE_OVER) or end (RELEASE) a control session
MAV_CMD_COMPONENT_ARM_DISARM                arm (param1 = 1) / disarm (0); param2 = 21196 force-disarms from
                                            any paired ground station (an emergency stop)
MAV_CMD_DO_SET_MODE                         HOLD (outputs safe) or AUTO (ground-station commands drive)
MAV_CMD_REQUEST_MESSAGE                     AUTOPILOT_VERSION and the periodic status messages
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES      AUTOPILOT_VERSION
MAV_CMD_SET_MESSAGE_INTERVAL                HIGHRES_IMU (through the decimation) and the periodic messages
MAV_CMD_GET_MESSAGE_INTERVAL                answered with MESSAGE_INTERVAL
==========================================  =====================================================================

Who may do what (``authority.py``): state-changing commands, PARAM_SET and SET_MESSAGE_INTERVAL come from the
session holder; while nobody holds control a paired ground station (system id GCS_SYSID) that arms or sets a
mode gets an implicit session (id 0), so standard clients work without our session command.  Requests that
change nothing (REQUEST_MESSAGE, PARAM_REQUEST_*, GET_MESSAGE_INTERVAL) are answered for anyone.

MAVLink FTP is not implemented: every FILE_TRANSFER_PROTOCOL request gets an immediate NAK
(``kErrUnknownCommand``), so MAVProxy and QGroundControl fall back to the parameter protocol at once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import metadata
from typing import Callable

from links.mavlink_constants import session_ack_tag
from links.mavlink_dialect import dialect

from . import authority as auth
from .params import BY_NAME, ParamError, ParamStore, decode_param_set, encode_param_value

M = dialect()
FORCE_DISARM_MAGIC = 21196
FTP_OPCODE_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
SEVERITY_WARNING, SEVERITY_NOTICE, SEVERITY_INFO = 4, 5, 6
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
MODE_BY_LAYOUT = {(1, 0): "MANUAL", (4, 3): "HOLD", (4, 4): "AUTO"}   # (main, sub) of PX4's layout


@dataclass
class Counters:
    cmd_count: int = 0            # valid commands applied
    clamp_count: int = 0          # commands clamped to actuator limits
    refused_invalid: int = 0      # commands with non-finite fields
    other_target: int = 0         # commands addressed to another vehicle
    ignored_disarmed: int = 0     # valid commands of the holder while disarmed or holding (outputs stay safe)
    imu_samples: int = 0
    imu_sent: int = 0
    cricket_reports: int = 0
    refused_by_session: Callable[[], int] = field(default=lambda: 0, repr=False)
    refused_by_signing: Callable[[], int] = field(default=lambda: 0, repr=False)

    @property
    def refused_sender(self) -> int:
        """Actuator, arming or mode commands from senders that hold no control session."""
        return self.refused_by_session()

    def refused_total(self) -> int:
        """Commands refused: no session, invalid fields, and (with signing) unsigned or badly signed frames."""
        return self.refused_by_session() + self.refused_invalid + self.refused_by_signing()


def flight_sw_version() -> int:
    """AUTOPILOT_VERSION.flight_sw_version: major << 24 | minor << 16 | patch << 8 | type (0 = dev)."""
    try:
        parts = [int(p) for p in metadata.version("hovercraft-gs").split(".")[:3]]
    except (metadata.PackageNotFoundError, ValueError):
        parts = [0, 0, 0]
    parts += [0] * (3 - len(parts))
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8


def mode_from_set_mode(custom_main: float, custom_sub: float) -> str | None:
    """The mode a DO_SET_MODE asks for: PX4's layout (param2 main mode, param3 sub mode), or param2 holding a
    whole HOVER_CUSTOM_MODE value; None if it names no mode of ours."""
    whole = {M.HOVER_MODE_MANUAL: "MANUAL", M.HOVER_MODE_HOLD: "HOLD", M.HOVER_MODE_AUTO: "AUTO"}
    if not (math.isfinite(custom_main) and math.isfinite(custom_sub)):
        return None
    if int(custom_main) in whole:
        return whole[int(custom_main)]
    return MODE_BY_LAYOUT.get((int(custom_main), int(custom_sub)))


class CommandSide:
    def __init__(self, clock, ep, cfg, *, core, authority: auth.ControlAuthority, params: ParamStore,
                 telemetry, counters: Counters, say: Callable[[int, str], None]) -> None:
        self.clock = clock
        self.ep = ep
        self.cfg = cfg
        self.core = core
        self.authority = authority
        self.params = params
        self.telemetry = telemetry
        self.counters = counters
        self.say = say
        self.gcs_heartbeat_t: float | None = None
        self.ftp_naks = 0
        self._handlers = {
            M.MAV_CMD_HOVER_CONTROL_SESSION: self._cmd_control_session,
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_capabilities,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_interval,
        }

    @property
    def sysid(self) -> int:
        return self.cfg.sysid

    def _for_me(self, msg) -> bool:
        return msg.target_system in (0, self.sysid)

    # -- actuator commands ---------------------------------------------------------------------------
    def on_actuator_cmd(self, msg) -> None:
        c = self.counters
        if msg.target_system != self.sysid:
            c.other_target += 1
            return
        if not self.authority.accept_command(msg.get_srcSystem(), msg.get_srcComponent(),
                                             int(getattr(msg, "session", 0)), msg.seq):
            return
        if not (math.isfinite(msg.rudder_pulse_us) and math.isfinite(msg.thrust_rpm)):
            c.refused_invalid += 1
            return
        lim = self.cfg.actuators
        pulse = min(lim.servo_pulse_max_us, max(lim.servo_pulse_min_us, float(msg.rudder_pulse_us)))
        rpm = min(lim.thrust_rpm_max, max(-lim.thrust_rpm_max, float(msg.thrust_rpm)))
        if pulse != msg.rudder_pulse_us or rpm != msg.thrust_rpm:
            c.clamp_count += 1
        if self.core.command(pulse, rpm, bool(msg.lift)):
            c.cmd_count += 1
        else:
            c.ignored_disarmed += 1

    # -- COMMAND_LONG / COMMAND_INT -----------------------------------------------------------------
    def on_command(self, msg) -> None:
        if not self._for_me(msg) or msg.target_component not in (0, 1):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        handler = self._handlers.get(msg.command)
        if handler is None:
            self._ack(msg, M.MAV_RESULT_UNSUPPORTED)
            return
        result, reason = handler(msg, p)
        self._ack(msg, result, reason)

    def _ack(self, msg, result: int, reason: int = 0) -> None:
        self.ep.send(self.ep.mav.command_ack_encode(msg.command, result, 0, int(reason),
                                                    msg.get_srcSystem(), msg.get_srcComponent()))

    def _deny(self, code: int, text: str) -> tuple[int, int]:
        self.say(SEVERITY_WARNING, text)
        return M.MAV_RESULT_DENIED, code

    def _may_configure(self, msg) -> tuple[int, str] | None:
        """None if the sender may change settings (the holder; or anyone paired while nobody holds
        control), else (refusal code, text)."""
        s, c = msg.get_srcSystem(), msg.get_srcComponent()
        a = self.authority
        if a.holder is None and s == self.cfg.gcs_sysid:
            return None
        if a.holds(s, c):
            return None
        return a.refusal_for(s, c)

    def _holder_or_implicit(self, msg) -> tuple[int, str] | None:
        """None if the sender holds control, taking an implicit session when nobody does; else why not."""
        s, c = msg.get_srcSystem(), msg.get_srcComponent()
        a = self.authority
        if a.holds(s, c):
            return None
        if a.holder is None:
            code, text = a.request(s, c, 0, implicit=True)
            return None if code == auth.REFUSAL_NONE else (code, text)
        a.refused_commands += 1
        return a.refusal_for(s, c)

    def _cmd_control_session(self, msg, p):
        action = int(p[0]) if math.isfinite(p[0]) else -1
        if not (math.isfinite(p[1]) and math.isfinite(p[2])):
            return self._deny(M.HOVER_REFUSAL_BAD_VALUE, "control session: bad session id")
        session = auth.session_from_params(p[1], p[2])
        s, c = msg.get_srcSystem(), msg.get_srcComponent()
        if action in (M.HOVER_CONTROL_REQUEST, M.HOVER_CONTROL_TAKE_OVER):
            code, _ = self.authority.request(s, c, session, take_over=action == M.HOVER_CONTROL_TAKE_OVER)
        elif action == M.HOVER_CONTROL_RELEASE:
            code, text = self.authority.release(s, c, session)
            if code != auth.REFUSAL_NONE:
                self.say(SEVERITY_WARNING, text)
        else:
            return self._deny(M.HOVER_REFUSAL_BAD_VALUE, f"control session: unknown action {p[0]!r}")
        tagged = session_ack_tag(session, code)     # whose answer this is (dialect: the command's ACK)
        return (M.MAV_RESULT_ACCEPTED if code == auth.REFUSAL_NONE else M.MAV_RESULT_DENIED), tagged

    def _cmd_arm_disarm(self, msg, p):
        s = msg.get_srcSystem()
        if p[0] == 0.0 and p[1] == FORCE_DISARM_MAGIC and s == self.cfg.gcs_sysid:
            self.core.disarm(f"forced by {s}/{msg.get_srcComponent()}")
            return M.MAV_RESULT_ACCEPTED, 0
        if p[0] not in (0.0, 1.0):
            return self._deny(M.HOVER_REFUSAL_BAD_VALUE, f"arm: param1 must be 0 or 1, got {p[0]!r}")
        if p[0] == 1.0:
            if self.core.rc_override:
                return self._deny(M.HOVER_REFUSAL_RC_OVERRIDE, "arm refused: RC override on")
            if not self.telemetry.imu_healthy():
                return self._deny(M.HOVER_REFUSAL_NOT_READY, "arm refused: no IMU data")
        refusal = self._holder_or_implicit(msg)
        if refusal is not None:
            return self._deny(refusal[0], f"{'arm' if p[0] else 'disarm'} refused: {refusal[1]}")
        holder = self.authority.holder
        if p[0] == 1.0:
            self.core.arm(f"by {holder}")
        else:
            self.core.disarm(f"by {holder}")
            if holder is not None and holder.implicit:
                self.authority.release(holder.system, holder.component, holder.session)
        return M.MAV_RESULT_ACCEPTED, 0

    def _cmd_set_mode(self, msg, p):
        mode = mode_from_set_mode(p[1], p[2])
        return self._set_mode(msg, mode, f"param2 {p[1]:g} param3 {p[2]:g}")

    def on_set_mode(self, msg) -> None:
        """The SET_MODE message (no acknowledgement in the protocol): refusals are STATUSTEXTs."""
        if msg.target_system != self.sysid:
            return
        mode = mode_from_set_mode(float(msg.custom_mode), 0.0)
        self._set_mode(msg, mode, f"custom_mode {msg.custom_mode}")

    def _set_mode(self, msg, mode: str | None, asked: str):
        if mode is None:
            return self._deny(M.HOVER_REFUSAL_BAD_VALUE, f"mode refused: {asked} is not HOLD, AUTO or MANUAL")
        if mode == "MANUAL":
            return self._deny(M.HOVER_REFUSAL_BAD_VALUE,
                              "MANUAL is the safety pilot's RC switch; fly the GS manual law instead")
        refusal = self._holder_or_implicit(msg)
        if refusal is not None:
            return self._deny(refusal[0], f"mode refused: {refusal[1]}")
        if mode == "HOLD":
            self.core.set_hold(f"set by {self.authority.holder}")
        else:
            self.core.set_auto()
        return M.MAV_RESULT_ACCEPTED, 0

    def _cmd_request_message(self, msg, p):
        if not math.isfinite(p[0]):
            return M.MAV_RESULT_DENIED, M.HOVER_REFUSAL_BAD_VALUE
        msg_id = int(p[0])
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.send_autopilot_version()
            return M.MAV_RESULT_ACCEPTED, 0
        if msg_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return self._cmd_get_interval(msg, (p[1], 0.0, 0.0, 0.0))
        if self.telemetry.send_now(msg_id):
            return M.MAV_RESULT_ACCEPTED, 0
        return M.MAV_RESULT_DENIED, 0

    def _cmd_capabilities(self, msg, p):
        self.send_autopilot_version()
        return M.MAV_RESULT_ACCEPTED, 0

    def send_autopilot_version(self) -> None:
        self.ep.send(self.ep.mav.autopilot_version_encode(
            CAPABILITIES, flight_sw_version(), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
            self.cfg.uid or self.sysid))

    def _cmd_set_interval(self, msg, p):
        refusal = self._may_configure(msg)
        if refusal is not None:
            return self._deny(refusal[0], f"message interval refused: {refusal[1]}")
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return M.MAV_RESULT_DENIED, M.HOVER_REFUSAL_BAD_VALUE
        ok = self.telemetry.set_interval(int(p[0]), float(p[1]))
        return (M.MAV_RESULT_ACCEPTED, 0) if ok else (M.MAV_RESULT_DENIED, 0)

    def _cmd_get_interval(self, msg, p):
        if not math.isfinite(p[0]):
            return M.MAV_RESULT_DENIED, M.HOVER_REFUSAL_BAD_VALUE
        msg_id = int(p[0])
        self.ep.send(self.ep.mav.message_interval_encode(msg_id & 0xFFFF, self.telemetry.interval_us(msg_id)))
        return M.MAV_RESULT_ACCEPTED, 0

    # -- heartbeats of ground stations ---------------------------------------------------------------
    def on_heartbeat(self, msg) -> None:
        if msg.type == M.MAV_TYPE_GCS and msg.get_srcSystem() == self.cfg.gcs_sysid:
            self.gcs_heartbeat_t = self.clock.now()

    # -- FTP -----------------------------------------------------------------------------------------
    def on_ftp(self, msg) -> None:
        if not self._for_me(msg):
            return
        req = bytes(msg.payload)
        seq = (req[0] | req[1] << 8) if len(req) >= 2 else 0
        session = req[2] if len(req) > 2 else 0
        opcode = req[3] if len(req) > 3 else 0
        nak = bytearray(251)
        nak[0], nak[1] = (seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF
        nak[2], nak[3], nak[4], nak[5] = session, FTP_OPCODE_NAK, 1, opcode
        nak[12] = FTP_ERR_UNKNOWN_COMMAND
        self.ftp_naks += 1
        self.ep.send(self.ep.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(), msg.get_srcComponent(),
                                                               list(nak)))

    # -- parameters ----------------------------------------------------------------------------------
    def send_param(self, name: str) -> None:
        p = BY_NAME[name]
        store = self.params
        self.ep.send(self.ep.mav.param_value_encode(
            name.encode(), encode_param_value(p, store.get(name)), p.mav_type, len(store.names), store.index(name)))

    @staticmethod
    def _param_name(raw) -> str:
        if isinstance(raw, bytes):
            raw = raw.decode(errors="replace")
        return raw.split("\x00", 1)[0].strip()

    def on_param_set(self, msg) -> None:
        if not self._for_me(msg):
            return
        name = self._param_name(msg.param_id)
        if name not in self.params:
            self.say(SEVERITY_WARNING, f"unknown parameter {name}")
            return
        refusal = self._may_configure(msg)
        if refusal is not None:
            self.params.refused += 1
            self.say(SEVERITY_WARNING, f"{name} refused: {refusal[1]}")
        else:
            try:
                self.params.set(name, decode_param_set(BY_NAME[name], msg.param_value, msg.param_type))
                self.say(SEVERITY_INFO, f"{name} = {self.params.get(name):g}")
            except ParamError as exc:
                self.say(SEVERITY_WARNING, f"{name} refused: {exc}")
        self.send_param(name)

    def on_param_request_read(self, msg) -> None:
        if not self._for_me(msg):
            return
        names = self.params.names
        name = self._param_name(msg.param_id)
        if msg.param_index >= 0 and msg.param_index < len(names):
            name = names[msg.param_index]
        if name in self.params:
            self.send_param(name)

    def on_param_request_list(self, msg) -> None:
        if not self._for_me(msg):
            return
        for name in self.params.names:
            self.send_param(name)
