"""The ground-station autopilot loop (thesis Fig. 5.1/5.2, the dSPACE side).

One IMU sample's path through the ground station, all on the clock's loop (docs/design.md draws it):

1. The endpoint hands HIGHRES_IMU straight to the codec's :class:`~groundstation.mavlink_codec.InsFeed`
   (subscribed by message type when the mission starts), which gives it to the INS at the sample's own time;
   Cricket reports go to the INS stamped with their measurement time.  Every frame received goes to the tlog
   first (``telemetry.tlog.frames_to``); ``_on_message`` keeps the vehicle's status messages.
2. Every controller period (20 ms, the servo/ESC frame) ``_step`` takes the INS estimate, optionally
   predicts it forward to the moment the command will act (delay compensation), runs the mission phase's
   law, allocates the force to a servo pulse and an RPM, sends HOVER_ACTUATOR_CMD and publishes what it did
   (a :class:`ControlStep`) to its listeners: the trace rows (here), the tlog's records
   (``telemetry/gs_records.py``), the forwarder and the console subscribe (PX4's uORB idea in miniature).

The loop knows nothing of lockstep or realtime: it is given a clock and an endpoint.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

from links.endpoint import MavEndpoint

from .control.state import State
from .mavlink_codec import InsFeed
from .telemetry.gs_records import GroundStationLog
from .telemetry.tlog import LINK_MAIN, LINK_TRUTH, frames_to

CONTROL_PERIOD_S = 0.020


@dataclass(frozen=True)
class ControlStep:
    """What one controller step did, as it publishes it: the clock time ``t_clock`` and mission time ``t`` (s),
    the phase and its law's name, the INS estimate it took (``est``, a NavEstimate), whether the state was
    predicted forward (delay compensation), the law's output (``out``: forces, law id, mode) and the
    allocation (``cmd``: rudder pulse, RPM, forces applied)."""

    t_clock: float
    t: float
    phase: int
    law: str
    est: object
    predicted: bool
    out: object
    cmd: object


def state_from_estimate(est) -> State:
    """The control laws' state (control/state.py) of an INS estimate (ins/estimate.py): the same six numbers."""
    return State(x=est.x, y=est.y, theta=est.theta, vx=est.vx, vy=est.vy, omega=est.omega)


@dataclass
class StepRow:
    """A control step as a trace row (truth columns are filled in afterwards from HOVER_SIM_TRUTH)."""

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

    @classmethod
    def of(cls, step: ControlStep) -> "StepRow":
        est, out, cmd = step.est, step.out, step.cmd
        return cls(t=step.t, phase=step.phase, law=step.law, mode=getattr(out, "mode", ""),
                   est_x=est.x, est_y=est.y, est_theta=est.theta, est_vx=est.vx, est_vy=est.vy,
                   est_omega=est.omega, fx_cmd=out.fx, fy_cmd=out.fy, fx_applied=cmd.fx_applied,
                   fy_applied=cmd.fy_applied, rudder_pulse_us=cmd.rudder_pulse_us, thrust_rpm=cmd.thrust_rpm,
                   switches=getattr(out, "switches", 0), predicted=step.predicted)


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
        target_system: int = 1,
        predictor=None,
        delay_model: Callable[[], tuple[float, float, float]] | None = None,
        on_raw: Callable[[float, bytes], None] | None = None,
        truth_endpoint: MavEndpoint | None = None,
        lift: bool = True,
        mission_name: str | None = None,
        session_id: int = 0,
        row_sink=None,
        room_origin=None,
    ) -> None:
        self.clock = clock
        self.ep = endpoint
        self.vehicle = vehicle
        self.executive = executive
        self.estimator = estimator
        self.allocator = allocator
        self.target_system = target_system
        self.predictor = predictor
        # () -> (clock offset vehicle-minus-gs s, uplink delay s, actuator delay s)
        self.delay_model = delay_model
        self.on_raw = on_raw
        self.lift = lift
        self.mission_name = mission_name
        self.session_id = session_id   # the control session (vehicle_session.py) the commands belong to
        # the ground station's own records in the tlog (not sent): a listener of the steps, own packer
        self.log = GroundStationLog(clock, on_raw, endpoint.mavlink) if on_raw is not None else None
        self._listeners: list[Callable[[ControlStep], None]] = []
        self.last_step: ControlStep | None = None
        # row_sink (runs/trace_stream.py) gets start(t0), step(StepRow), truth(sample) as they happen; then
        # rows and truth keep only the latest (console, forwarder): memory stays flat in a long run
        self.row_sink = row_sink
        self.rows: list[StepRow] = [] if row_sink is None else deque(maxlen=1)
        self.truth: list[tuple] = [] if row_sink is None else deque(maxlen=1)  # (t_vehicle, x, y, theta, ...)
        self.status = None  # last HOVER_ACTUATOR_STATUS
        self.vehicle_link = None  # last HOVER_LINK_STATUS: the vehicle's view of the uplink
        self.sys_status = None    # last SYS_STATUS: sensor health, device error counts
        self.last_heartbeat = None
        self.ins_feed = InsFeed(estimator)   # subscribed at start(): the INS starts with the mission
        self._cmd_class = endpoint.mavlink.MAVLink_hover_actuator_cmd_message
        self._seq = 0
        self._t0 = None
        self._timer = None
        self._ins_fed = False
        self.supervisor = None          # groundstation.supervision.Supervisor: safe outputs on a stale estimate
        self.steps = 0
        self.late_steps = 0             # steps that ran more than half a period after their slot
        self.worst_lateness = 0.0
        self.room_origin = room_origin  # a telemetry.room_origin.RoomOrigin: GLOBAL_POSITION_INT in the tlog
        self.subscribe(self._record_step)
        if self.log is not None:
            self.subscribe(self.log.on_step)
        if on_raw is not None:   # every frame received into the tlog, before anyone acts on it
            endpoint.on_message(frames_to(on_raw, LINK_MAIN))
        endpoint.on_message(self._on_message, types=("HOVER_ACTUATOR_STATUS", "HOVER_LINK_STATUS", "SYS_STATUS",
                                                     "HEARTBEAT", "HOVER_SIM_TRUTH"))
        if truth_endpoint is not None:
            truth_endpoint.on_message(self._on_truth)

    @property
    def imu_count(self) -> int:
        """HIGHRES_IMU messages handed to the INS."""
        return self.ins_feed.imu

    @property
    def cricket_count(self) -> int:
        """HOVER_CRICKET_FIX messages handed to the INS (valid or not)."""
        return self.ins_feed.cricket_fixes

    @property
    def room_origin(self):
        return self._room_origin

    @room_origin.setter
    def room_origin(self, origin) -> None:
        self._room_origin = origin
        if self.log is not None:
            self.log.room_origin = origin

    # -- listeners -----------------------------------------------------------------------------------
    def subscribe(self, listener: Callable[[ControlStep], None]) -> None:
        """Call ``listener(step)`` after every control step, in the order subscribed."""
        self._listeners.append(listener)

    def unsubscribe(self, listener: Callable[[ControlStep], None]) -> None:
        if listener in self._listeners:
            self._listeners.remove(listener)

    def _record_step(self, step: ControlStep) -> None:
        """The trace's listener: the step as a row, kept (or only the latest) and given to the row sink."""
        self.rows.append(StepRow.of(step))
        if self.row_sink is not None:
            self.row_sink.step(self.rows[-1])

    # -- lifecycle -----------------------------------------------------------------------------------
    def start(self, t0: float | None = None) -> None:
        self._t0 = self.clock.now() if t0 is None else t0
        if self.row_sink is not None:
            self.row_sink.start(self._t0)
        self._timer = self.clock.call_every(CONTROL_PERIOD_S, self._step, start=self._t0 + CONTROL_PERIOD_S)
        if not self._ins_fed:   # the INS starts with the mission (aligned to its [initial] state), not the link
            self.ins_feed.subscribe(self.ep)
            self._ins_fed = True
        if self.log is not None and self.mission_name:
            self.log.mission_start(self.mission_name)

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
    def _on_message(self, msg, t_rx: float) -> None:
        """The vehicle's status messages (the INS messages go to :attr:`ins_feed`, the frames to the tlog)."""
        mtype = msg.get_type()
        if mtype == "HOVER_ACTUATOR_STATUS":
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
        state = state_from_estimate(est)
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
        self._publish(ControlStep(now, t_mission, phase, law_name, est, predicted, out, cmd))

    def _publish(self, step: ControlStep) -> None:
        self.last_step = step
        for listener in self._listeners:
            listener(step)

    def log_statustext(self, text: str, severity: int = 4) -> None:
        """A ground-station event into the tlog as STATUSTEXT (sysid 255; chunked over 50 bytes)."""
        if self.log is not None:
            self.log.statustext(text, severity)

    def _send_command(self, pulse_us: float, rpm: float, *, lift: bool) -> None:
        """HOVER_ACTUATOR_CMD, packed from its field values (the endpoint's cached packer) and logged."""
        self._seq = (self._seq + 1) & 0xFFFF
        buf = self.ep.send_values(self._cmd_class, (int(self.clock.now() * 1e6), self.target_system, 1, self._seq,
                                                    float(pulse_us), float(rpm), 1 if lift else 0, self.session_id))
        if self.on_raw is not None:
            self.on_raw(self.clock.now(), buf, LINK_MAIN)
