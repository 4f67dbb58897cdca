"""The ground-station autopilot loop (thesis Fig. 5.1/5.2, the dSPACE side).

One IMU sample's path through the ground station, all on the clock's loop:

1. ``_on_message`` gets HIGHRES_IMU from the endpoint and hands it to the INS at the sample's own time;
   Cricket reports go to the INS stamped with their measurement time.
2. Every controller period (20 ms, the servo/ESC frame) ``_step`` takes the INS estimate, optionally
   predicts it forward to the moment the command will act (delay compensation), runs the mission phase's
   law, allocates the force to a servo pulse and an RPM, and sends HOVER_ACTUATOR_CMD.

The loop knows nothing of lockstep or realtime: it is given a clock and an endpoint.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

from links.endpoint import MavEndpoint
from links.mavlink_constants import GCS_COMPID, GCS_SYSID

from .mavlink_codec import INS_MESSAGES, estimate_messages, feed_ins, hover_control_message, statustext_messages
from .telemetry.tlog import LINK_MAIN, LINK_TRUTH, mission_statustext

CONTROL_PERIOD_S = 0.020


@dataclass
class StepRow:
    """What one controller step did (truth columns are filled in afterwards from HOVER_SIM_TRUTH)."""

    t: float
    phase: int
    law: str
    mode: str
    est_x: float
    est_y: float
    est_theta: float
    est_vx: float
    est_vy: float
    est_omega: float
    fx_cmd: float
    fy_cmd: float
    fx_applied: float
    fy_applied: float
    rudder_pulse_us: float
    thrust_rpm: float
    switches: int = 0
    predicted: bool = False


class MissionExecutive:
    """Runs the mission's ordered phases: each ``[[phase]]`` has a law and ``until`` (mission time in s or
    "end").  One law instance per phase, created when the phase starts, so hybrid laws keep their state."""

    def __init__(self, phases, vehicle: dict, make_law: Callable) -> None:
        self.phases = list(phases)
        self.vehicle = vehicle
        self._make_law = make_law
        self._index = -1
        self._law = None
        self._override = None  # (name, law) set by the console ("switch to zero velocity")

    def _until(self, i: int) -> float:
        until = self.phases[i].until
        return math.inf if until == "end" else float(until)

    def law_at(self, t_mission: float):
        if self._override is not None:
            return len(self.phases), self._override[0], self._override[1]
        i = max(self._index, 0)
        while i < len(self.phases) - 1 and t_mission >= self._until(i):
            i += 1
        if i != self._index:
            self._index = i
            p = self.phases[i]
            self._law = self._make_law(p.law, p.params, self.vehicle)
        return self._index, self.phases[self._index].law, self._law

    @property
    def current_law(self):
        """The law running now (the console's override, else the phase's; None before the first step)."""
        return self._override[1] if self._override is not None else self._law

    def override(self, law_name: str, params: dict) -> None:
        self._override = (law_name, self._make_law(law_name, params, self.vehicle))


class Autopilot:
    def __init__(
        self,
        clock,
        endpoint: MavEndpoint,
        *,
        vehicle: dict,
        executive: MissionExecutive,
        estimator,
        allocator,
        state_factory: Callable,
        target_system: int = 1,
        predictor=None,
        delay_model: Callable[[], tuple[float, float, float]] | None = None,
        on_raw: Callable[[float, bytes], None] | None = None,
        truth_endpoint: MavEndpoint | None = None,
        lift: bool = True,
        mission_name: str | None = None,
        session_id: int = 0,
        row_sink=None,
    ) -> None:
        self.clock = clock
        self.ep = endpoint
        self.vehicle = vehicle
        self.executive = executive
        self.estimator = estimator
        self.allocator = allocator
        self.state_factory = state_factory
        self.target_system = target_system
        self.predictor = predictor
        # () -> (clock offset vehicle-minus-gs s, uplink delay s, actuator delay s)
        self.delay_model = delay_model
        self.on_raw = on_raw
        self.lift = lift
        self.mission_name = mission_name
        self.session_id = session_id   # the control session (vehicle_session.py) the commands belong to
        # a second MAVLink packer for local (logged, not sent) messages: its own sequence numbers
        self._log_mav = endpoint.mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        # row_sink (runs/trace_stream.py) gets start(t0), step(StepRow), truth(sample) as they happen; then
        # rows and truth keep only the latest (console, forwarder): memory stays flat in a long run
        self.row_sink = row_sink
        self.rows: list[StepRow] = [] if row_sink is None else deque(maxlen=1)
        self.truth: list[tuple] = [] if row_sink is None else deque(maxlen=1)  # (t_vehicle, x, y, theta, ...)
        self.status = None  # last HOVER_ACTUATOR_STATUS
        self.vehicle_link = None  # last HOVER_LINK_STATUS: the vehicle's view of the uplink
        self.sys_status = None    # last SYS_STATUS: sensor health, device error counts
        self.last_heartbeat = None
        self.imu_count = 0
        self.cricket_count = 0
        self._seq = 0
        self._t0 = None
        self._timer = None
        self.last_output = None
        self.supervisor = None          # groundstation.supervision.Supervisor: safe outputs on a stale estimate
        self.steps = 0
        self.late_steps = 0             # steps that ran more than half a period after their slot
        self.worst_lateness = 0.0
        self.room_origin = None  # a telemetry.room_origin.RoomOrigin: GLOBAL_POSITION_INT in the tlog
        endpoint.on_message(self._on_message)
        if truth_endpoint is not None:
            truth_endpoint.on_message(self._on_truth)

    # -- lifecycle -----------------------------------------------------------------------------------
    def start(self, t0: float | None = None) -> None:
        self._t0 = self.clock.now() if t0 is None else t0
        if self.row_sink is not None:
            self.row_sink.start(self._t0)
        self._timer = self.clock.call_every(CONTROL_PERIOD_S, self._step, start=self._t0 + CONTROL_PERIOD_S)
        if self.on_raw is not None and self.mission_name:
            # "hover-gs mission NAME" marks the mission's time origin in the tlog (hover-gs replay)
            self._log_local(mission_statustext(self.ep.mav, self.mission_name))

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        # leave the vehicle safe: thrust zero, rudder centred, lift off
        self._send_command(self.allocator.pulse_for_rudder(0.0), 0.0, lift=False)

    @property
    def t0(self) -> float:
        return self._t0

    # -- downlink ------------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        buf = self.ep.send(msg)
        if self.on_raw is not None:
            self.on_raw(self.clock.now(), bytes(buf), LINK_MAIN)

    def _on_message(self, msg, t_rx: float) -> None:
        if self.on_raw is not None:
            self.on_raw(t_rx, bytes(msg.get_msgbuf()), LINK_MAIN)
        mtype = msg.get_type()
        if mtype in INS_MESSAGES:
            if self._t0 is None:
                return  # the INS starts with the mission (aligned to its [initial] state), not with the link
            feed_ins(self.estimator, msg, mtype)
            if mtype == "HIGHRES_IMU":
                self.imu_count += 1
            elif mtype == "HOVER_CRICKET_FIX":
                self.cricket_count += 1
        elif mtype == "HOVER_ACTUATOR_STATUS":
            self.status = msg
        elif mtype == "HOVER_LINK_STATUS":
            self.vehicle_link = msg
        elif mtype == "SYS_STATUS":
            self.sys_status = msg
        elif mtype == "HEARTBEAT":
            self.last_heartbeat = (t_rx, msg)
        elif mtype == "HOVER_SIM_TRUTH":
            self._record_truth(msg)

    def _on_truth(self, msg, t_rx: float) -> None:
        if self.on_raw is not None:
            self.on_raw(t_rx, bytes(msg.get_msgbuf()), LINK_TRUTH)
        if msg.get_type() == "HOVER_SIM_TRUTH":
            self._record_truth(msg)

    def _record_truth(self, msg) -> None:
        self.truth.append(
                (msg.time_usec * 1e-6, msg.x, msg.y, msg.theta, msg.vx, msg.vy, msg.omega, msg.fx, msg.fy)
            )
        if self.row_sink is not None:
            self.row_sink.truth(self.truth[-1])

    # -- the controller step -------------------------------------------------------------------------
    def _step(self) -> None:
        now = self.clock.now()
        self.steps += 1
        lateness = now - (self._t0 + self.steps * CONTROL_PERIOD_S)
        if lateness > 0.5 * CONTROL_PERIOD_S:
            self.late_steps += 1
        if lateness > self.worst_lateness:
            self.worst_lateness = lateness
        t_mission = now - self._t0
        sup = self.supervisor
        if sup is not None and sup.hold_safe:
            self._send_command(self.allocator.pulse_for_rudder(0.0), 0.0, lift=self.lift)
            return
        phase, law_name, law = self.executive.law_at(t_mission)
        est = self.estimator.estimate()
        state = self.state_factory(est)
        predicted = False
        if self.predictor is not None and self.delay_model is not None:
            # Delay compensation: predict the estimate (taken at the IMU sample's time) through the believed
            # actuator chain to the moment this step's command will act; the predictor keeps the commands in
            # flight itself (control/prediction.py).
            offset, uplink, actuator = self.delay_model()
            t_est_gs = est.t - offset  # the estimate's time on the GS clock
            t_act = now + uplink + actuator
            state = self.predictor.predict(state, t_est_gs, t_act)
            predicted = True
        out = law.step(t_mission, state)
        cmd = self.allocator.allocate(out.fx, out.fy)
        self._send_command(cmd.rudder_pulse_us, cmd.thrust_rpm, lift=self.lift)
        if predicted:
            self.predictor.sent(t_act, cmd.rudder_pulse_us, cmd.thrust_rpm)
        self.last_output = out
        self.rows.append(
            StepRow(
                t=t_mission, phase=phase, law=law_name, mode=getattr(out, "mode", ""),
                est_x=est.x, est_y=est.y, est_theta=est.theta, est_vx=est.vx, est_vy=est.vy,
                est_omega=est.omega, fx_cmd=out.fx, fy_cmd=out.fy, fx_applied=cmd.fx_applied,
                fy_applied=cmd.fy_applied, rudder_pulse_us=cmd.rudder_pulse_us, thrust_rpm=cmd.thrust_rpm,
                switches=getattr(out, "switches", 0), predicted=predicted,
            )
        )
        if self.row_sink is not None:
            self.row_sink.step(self.rows[-1])
        # Ground-station telemetry for the tlog and forwards, not for the uplink: the law's forces and the
        # estimate it used (mavlink_codec.py: ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT).
        if self.on_raw is not None:
            mav = self.ep.mav
            t_us = int(now * 1e6)
            # the estimate first, then the step it fed (hover-gs replay pairs each step with the estimate
            # logged before it)
            for m in estimate_messages(mav, int(now * 1e3), est.x, est.y, est.theta, est.vx, est.vy, est.omega,
                                       self.room_origin):
                self._log_local(m)
            self._log_local(hover_control_message(mav, t_us, getattr(out, "law_id", 0), phase, out.fx, out.fy,
                                                  cmd.fx_applied, cmd.fy_applied))

    def log_statustext(self, text: str, severity: int = 4) -> None:
        """A ground-station event into the tlog as STATUSTEXT (sysid 255; chunked over 50 bytes)."""
        if self.on_raw is None:
            return
        text_id = getattr(self, "_text_id", 0) % 65535 + 1
        msgs = statustext_messages(self.ep.mav, text, severity, text_id)
        if len(msgs) > 1:   # a chunked text took the id
            self._text_id = text_id
        for m in msgs:
            self._log_local(m)

    def _log_local(self, msg) -> None:
        """Log a ground-station message that is not sent up the link (own sequence numbers, sysid 255)."""
        buf = msg.pack(self._log_mav)
        self._log_mav.seq = (self._log_mav.seq + 1) % 256
        self.on_raw(self.clock.now(), bytes(buf), LINK_MAIN)

    def _send_command(self, pulse_us: float, rpm: float, *, lift: bool) -> None:
        self._seq = (self._seq + 1) & 0xFFFF
        self._send(
            self.ep.mav.hover_actuator_cmd_encode(
                int(self.clock.now() * 1e6), self.target_system, 1, self._seq, float(pulse_us), float(rpm),
                1 if lift else 0, self.session_id,
            )
        )
