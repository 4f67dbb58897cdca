"""The ground-station side of a run, built from a mission around a clock and an endpoint.

Lockstep and realtime runs call :func:`build_session` the same way; only the clock and the endpoint differ.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..autopilot import Autopilot, MissionExecutive
from ..control.allocation import Allocator
from ..control.prediction import Predictor
from ..control.registry import make_law
from ..delay_model import actuator_frame_wait_s, profile_uplink_mean_s
from ..delay_model import static_delay_model  # noqa: F401  (re-exported: runs import it from here)
from ..ins import make_estimator
from ..latency.monitor import LatencyMonitor
from ..telemetry.room_origin import RoomOrigin


@dataclass
class Session:
    autopilot: Autopilot
    estimator: object
    allocator: object
    executive: MissionExecutive
    latency: object | None = None


def build_session(
    mission,
    clock,
    endpoint,
    *,
    delay_compensation: bool,
    target_system: int = 1,
    on_raw=None,
    truth_endpoint=None,
    latency_monitor=None,
    delay_model=None,
    probe_hz: float | None = 1.0,
    measured_delays: bool = False,
    session_id: int = 0,
    row_sink=None,
) -> Session:
    """The GS side of a run.  ``probe_hz``: CLOCK_TIME probes between the IMU stream during the mission
    (issue 8; the results go to the run's metrics; None = no probes).  ``measured_delays``: delay
    compensation uses the probes' running estimates (realtime) instead of the link profile's known
    statistics (lockstep).  ``row_sink``: the autopilot streams its rows and truth samples there instead of
    keeping them (:class:`~groundstation.runs.trace_stream.TraceStream`)."""
    vehicle = mission.vehicle
    estimator = make_estimator(
        mission.control.get("estimator", "thesis"),
        vehicle,
        mission.room,
        mission.control.get("ins"),
        initial=dict(mission.initial),
    )
    rule = mission.control.get("allocation_direction")   # issue 15: a mission/CLI setting, in metrics.json
    allocator = Allocator.from_vehicle(vehicle, mission.vehicle_path, **({"direction": rule} if rule else {}))
    executive = MissionExecutive(mission.phases, vehicle, make_law)
    if latency_monitor is None and probe_hz:
        latency_monitor = LatencyMonitor(endpoint, clock, probe_hz, target_system=target_system)
    predictor = None
    if delay_compensation and measured_delays and latency_monitor is not None and delay_model is None:
        delay_model = latency_monitor.delay_model(actuator_frame_wait_s(vehicle),
                                                  profile_uplink_mean_s(mission.link_profile))
    if delay_compensation:
        predictor = Predictor(vehicle, allocator)
        if delay_model is None:
            delay_model = static_delay_model(mission)
    autopilot = Autopilot(
        clock,
        endpoint,
        vehicle=vehicle,
        executive=executive,
        estimator=estimator,
        allocator=allocator,
        target_system=target_system,
        predictor=predictor,
        delay_model=delay_model if delay_compensation else None,
        on_raw=on_raw,
        truth_endpoint=truth_endpoint,
        mission_name=mission.name,
        session_id=session_id,
        row_sink=row_sink,
        room_origin=RoomOrigin.from_table(getattr(mission, "room_origin", None)),
    )
    return Session(autopilot, estimator, allocator, executive, latency_monitor)
