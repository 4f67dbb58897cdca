"""The ground station's side of command authority: a control session with the vehicle agent, and arming.

Before a mission flies, :meth:`VehicleSession.open` (on the run's clock, lockstep or realtime alike):

1. sends the ground station's HEARTBEAT (MAV_TYPE_GCS, 1 Hz, from the first moment, so an agent that
   listens — ``udpin:`` — learns where to talk and can tell a lost ground station);
2. waits for the vehicle's HEARTBEAT and its IMU stream (the agent refuses to arm without IMU data);
3. asks for control (MAV_CMD_HOVER_CONTROL_SESSION REQUEST, or TAKE_OVER with ``--take-control``) and arms
   (MAV_CMD_COMPONENT_ARM_DISARM), each until its COMMAND_ACK comes (re-sent every 0.5 s: a lossy link may
   drop a command or its acknowledgement; both are idempotent on the agent).

A refusal raises :class:`ControlRefused` naming who holds control (from the agent's HOVER_CONTROL_SESSION).
:meth:`VehicleSession.close` disarms and releases the session (the mission's end).  The session id is a
random 32-bit number in realtime and a number derived from the mission's seed in lockstep (``session_id``),
so a lockstep run stays exactly repeatable.
"""
from __future__ import annotations

import secrets
from typing import Callable

from links.clock import Timer
from links.mavlink_constants import SESSION_TAG_MASK, session_of_ack_tag
from links.mavlink_dialect import dialect
from links.signing import load_key
from links.transport import LinkError

from .errors import UserError
from .statustext import StatusTextAssembler

M = dialect()
RESEND_S = 0.5
REFUSAL_TEXT = {
    M.HOVER_REFUSAL_HELD: "another ground station holds control",
    M.HOVER_REFUSAL_NOT_PAIRED: "this ground station's system id is not the vehicle's GCS_SYSID",
    M.HOVER_REFUSAL_NO_SESSION: "no control session",
    M.HOVER_REFUSAL_RC_OVERRIDE: "the safety pilot has the vehicle (RC override)",
    M.HOVER_REFUSAL_NOT_READY: "a pre-arm check failed (no IMU data)",
    M.HOVER_REFUSAL_BAD_VALUE: "a bad command parameter",
}


class ControlRefused(UserError):
    """The vehicle refused control or arming; the message says why (exit code 1)."""

    def __init__(self, msg: str) -> None:
        super().__init__(msg, exit_code=1)


def read_signing_key(path: str | None) -> bytes | None:
    """``--signing-key FILE``: the key (links.signing.load_key), or one line naming the file (exit 2)."""
    if not path:
        return None
    try:
        return load_key(path)
    except LinkError as exc:
        raise UserError(f"--signing-key: {exc}") from None


def lockstep_session_id(seed: int) -> int:
    """A lockstep run's session id: a function of the mission seed (the run stays exactly repeatable)."""
    return (int(seed) * 2654435761 + 0x5EED) & 0xFFFFFFFF or 1


def random_session_id() -> int:
    return secrets.randbits(32) or 1


class VehicleSession:
    def __init__(self, clock, ep, target_system: int, session_id: int, *, take_over: bool = False,
                 on_raw: Callable | None = None) -> None:
        """``on_raw(t, frame)``: log what this object sends (the run's tlog)."""
        self.clock = clock
        self.ep = ep
        self.target = int(target_system)
        self.session_id = int(session_id) & 0xFFFFFFFF
        self.take_over = bool(take_over)
        self.on_raw = on_raw
        self.acks: dict[int, object] = {}
        self.vehicle_session = None      # last HOVER_CONTROL_SESSION
        self.heartbeat = None            # last HEARTBEAT of the vehicle
        self.heartbeats_sent = 0
        self.uids: set[int] = set()      # AUTOPILOT_VERSION uids seen from the target system id
        self.statustext: list[tuple[float, str]] = []    # the vehicle's texts from the first moment
        self._texts = StatusTextAssembler()
        self.opened = False
        self.reopening = False
        self.timing: dict[str, float] = {}   # s from open(): heartbeat, granted, armed
        self._hb_timer: Timer | None = None
        self._reopen_timer: Timer | None = None
        ep.on_message(self._on_message, types=("COMMAND_ACK", "HOVER_CONTROL_SESSION", "HEARTBEAT",
                                               "AUTOPILOT_VERSION", "STATUSTEXT"))

    # -- wiring -----------------------------------------------------------------------------------------
    def start_heartbeat(self) -> None:
        if self._hb_timer is None:
            self._hb_timer = self.clock.call_every(1.0, self._send_heartbeat, start=self.clock.now())

    def stop_heartbeat(self) -> None:
        if self._hb_timer is not None:
            self._hb_timer.cancel()
            self._hb_timer = None

    def _send(self, msg) -> None:
        buf = self.ep.send(msg)
        if self.on_raw is not None:
            self.on_raw(self.clock.now(), bytes(buf))

    def _send_heartbeat(self) -> None:
        self.heartbeats_sent += 1
        self._send(self.ep.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                M.MAV_STATE_ACTIVE, 3))

    def _on_message(self, msg, t_rx: float) -> None:
        if msg.get_srcSystem() != self.target:
            return
        t = msg.get_type()
        if t == "COMMAND_ACK":
            if msg.target_system in (0, self.ep.mav.srcSystem) and \
                    msg.target_component in (0, self.ep.mav.srcComponent):
                if msg.command == M.MAV_CMD_HOVER_CONTROL_SESSION and \
                        session_of_ack_tag(msg.result_param2) != self.session_id & SESSION_TAG_MASK:
                    return      # the answer to another process with our system and component ids
                self.acks[msg.command] = msg
                if self.reopening:
                    self._reopen_step(msg)
        elif t == "HOVER_CONTROL_SESSION":
            self.vehicle_session = msg
        elif t == "HEARTBEAT":
            self.heartbeat = msg
        elif t == "AUTOPILOT_VERSION":
            self.uids.add(int(msg.uid))
        elif t == "STATUSTEXT":
            text = self._texts.feed(msg)
            if text is not None:
                self.statustext.append((t_rx, text))

    # -- state ------------------------------------------------------------------------------------------
    @property
    def imu_seen(self) -> bool:
        """An IMU sample has come from the vehicle (the link's health knows; nothing listens to the stream)."""
        return self.ep.health.last_rx_of(self.target, "HIGHRES_IMU") is not None

    @property
    def holds_control(self) -> bool:
        v = self.vehicle_session
        return (v is not None and v.holder_system == self.ep.mav.srcSystem
                and v.holder_component == self.ep.mav.srcComponent and v.session_id == self.session_id)

    def holder_text(self) -> str:
        v = self.vehicle_session
        if v is None or v.holder_system == 0:
            return "nobody"
        return f"{v.holder_system}/{v.holder_component} session {v.session_id:08x}"

    # -- commands ---------------------------------------------------------------------------------------
    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._send(self.ep.mav.command_long_encode(self.target, 1, command, 0, *p))

    def _until(self, predicate: Callable[[], bool], timeout_s: float, what: str,
               resend: Callable[[], None] | None = None) -> None:
        t_end = self.clock.now() + timeout_s
        t_resend = self.clock.now() + RESEND_S
        while not predicate():
            now = self.clock.now()
            if now >= t_end:
                raise UserError(f"vehicle {self.target}: {what} within {timeout_s:g} s", exit_code=1)
            if resend is not None and now >= t_resend:
                resend()
                t_resend = now + RESEND_S
            self.clock.run_until(min(t_end, now + 0.01))

    def _ack_for(self, command: int, send: Callable[[], None], timeout_s: float, what: str):
        self.acks.pop(command, None)
        send()
        self._until(lambda: command in self.acks, timeout_s, f"no COMMAND_ACK for {what}", resend=send)
        return self.acks[command]

    def _refused(self, ack, what: str) -> ControlRefused:
        code = ack.result_param2 & 0xFF
        why = REFUSAL_TEXT.get(code, f"MAV_RESULT {ack.result}")
        if code == M.HOVER_REFUSAL_HELD:
            why = f"control is held by {self.holder_text()} (hover-gs run --take-control takes it over)"
        return ControlRefused(f"vehicle {self.target} refused {what}: {why}")

    def request_message(self, msg_id: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE: the agent sends it at once (a HEARTBEAT need not wait for its 1 Hz tick)."""
        self._command(M.MAV_CMD_REQUEST_MESSAGE, float(msg_id))

    def check_unique(self, first_s: float = 1.0, more_s: float = 0.25, zenoh_instances: int = 1) -> None:
        """Refuse a system id that two agents answer to: ask for AUTOPILOT_VERSION and count the uids heard
        (up to ``first_s`` for the first, then ``more_s`` for another); ``zenoh_instances``: agents the
        zenoh liveliness tokens show for it."""
        if not self.uids:
            self.request_message(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        t_first = self.clock.now() + first_s
        while not self.uids and self.clock.now() < t_first:
            self.clock.run_until(min(t_first, self.clock.now() + 0.01))
        t_end = self.clock.now() + more_s
        while self.clock.now() < t_end and len(self.uids) < 2:
            self.clock.run_until(min(t_end, self.clock.now() + 0.01))
        n = max(len(self.uids), zenoh_instances)
        if n > 1:
            raise ControlRefused(f"{n} vehicle agents answer as system {self.target}: give each its own sysid "
                                 f"(hover-gs vehicles lists them); not flying an ambiguous id")

    def _request_control(self, take_over: bool) -> None:
        lo, hi = float(self.session_id & 0xFFFF), float(self.session_id >> 16)
        action = M.HOVER_CONTROL_TAKE_OVER if take_over else M.HOVER_CONTROL_REQUEST
        self._command(M.MAV_CMD_HOVER_CONTROL_SESSION, float(action), lo, hi)

    def open(self, timeout_s: float = 20.0, *, t_start: float | None = None, arm: bool = True) -> None:
        """Heartbeat, wait for the vehicle, take control, arm (``arm=False``: not yet, :meth:`arm` later).
        Raises UserError (exit 1) or ControlRefused.  ``t_start``: when the run began (for :attr:`timing`;
        default now)."""
        t0 = self.clock.now() if t_start is None else t_start
        self._t0 = t0
        self.start_heartbeat()
        self._until(lambda: self.heartbeat is not None, timeout_s, "no HEARTBEAT from the vehicle")
        self._until(lambda: self.imu_seen, timeout_s, "no IMU data from the vehicle")
        self.timing["vehicle_seen_after_s"] = round(self.clock.now() - t0, 4)
        ack = self._ack_for(M.MAV_CMD_HOVER_CONTROL_SESSION, lambda: self._request_control(self.take_over),
                            timeout_s, "the control request")
        if ack.result != M.MAV_RESULT_ACCEPTED:
            # the agent sends HOVER_CONTROL_SESSION at once on a refusal: wait a moment for the holder's name
            self._until(lambda: self.vehicle_session is not None, 1.0, "no HOVER_CONTROL_SESSION")
            raise self._refused(ack, "control")
        if self.take_over:
            taken = [t for _, t in self.statustext if "TAKEN OVER" in t]
            self.timing["took_over"] = taken[-1] if taken else "nobody held control"
        self.timing["granted_after_s"] = round(self.clock.now() - t0, 4)
        self.opened = True
        if arm:
            self.arm(timeout_s)

    def arm(self, timeout_s: float = 20.0) -> None:
        t0 = getattr(self, "_t0", self.clock.now())
        ack = self._ack_for(M.MAV_CMD_COMPONENT_ARM_DISARM,
                            lambda: self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), timeout_s, "arming")
        if ack.result != M.MAV_RESULT_ACCEPTED:
            raise self._refused(ack, "arming")
        self.timing["armed_after_s"] = round(self.clock.now() - t0, 4)

    # -- asking again during the mission (the vehicle ended the session: its failsafe, or a restart) ------
    def reopen(self) -> None:
        """Ask for control and arm again without blocking (answers arrive through ``_reopen_step``)."""
        self.reopening = True
        self._reopen_tries = 0
        self._request_control(False)
        self._reopen_timer = self.clock.call_every(RESEND_S, self._reopen_resend, start=self.clock.now() + RESEND_S)

    def _reopen_resend(self) -> None:
        self._reopen_tries += 1
        if self.vehicle_session is not None and self.holds_control:
            self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        else:
            self._request_control(False)

    def _reopen_step(self, ack) -> None:
        if ack.command == M.MAV_CMD_HOVER_CONTROL_SESSION and ack.result == M.MAV_RESULT_ACCEPTED:
            self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        elif ack.command == M.MAV_CMD_COMPONENT_ARM_DISARM and ack.result == M.MAV_RESULT_ACCEPTED:
            self.reopening = False
            self._reopen_timer.cancel()

    def report(self) -> dict:
        """For the run's metrics: the session id and how long each step of opening took."""
        return {"session": f"{self.session_id:08x}", "take_over": self.take_over, **self.timing}

    def close(self, timeout_s: float = 1.0) -> None:
        """Disarm and release (best effort: a vehicle that is gone ends the session by its failsafe)."""
        if self._reopen_timer is not None:
            self._reopen_timer.cancel()
        if not self.opened:
            self.stop_heartbeat()
            return
        self.opened = False
        lo, hi = float(self.session_id & 0xFFFF), float(self.session_id >> 16)
        for command, params in ((M.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,)),
                                (M.MAV_CMD_HOVER_CONTROL_SESSION, (float(M.HOVER_CONTROL_RELEASE), lo, hi))):
            try:
                self._ack_for(command, lambda c=command, p=params: self._command(c, *p), timeout_s, "closing")
            except UserError:
                break
        self.stop_heartbeat()
