"""Lockstep run: the ground station and the embedded emulated vehicle share one virtual clock.

The same MAVLink bytes as a realtime run cross the same ``links`` code; only the clock (virtual) and the
transport (an in-memory pair behind the mission's link shaper) differ.  A 30 s mission runs in a few
seconds and is exactly repeatable for a given seed.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.mavlink_constants import GCS_COMPID, GCS_SYSID
from links.shaper import shapers_for
from links.transport import memory_pair

from ..forward import open_forwarder
from ..supervision import Supervisor
from .embedded import load_embedded_vehicle
from ..vehicle_session import VehicleSession, lockstep_session_id
from .session import build_session
from .trace_stream import attach_truth


@dataclass
class RunResult:
    mission: object
    rows: list
    truth: list
    health: dict
    status: object = None
    statustext: list = field(default_factory=list)
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)


def link_health(ep, ap) -> dict:
    """Both ends' view of the link: the GS endpoint's health and the vehicle's last HOVER_LINK_STATUS."""
    out = {"gs": ep.health.snapshot()}
    v = ap.vehicle_link
    if v is not None:
        out["vehicle"] = {k: getattr(v, k) for k in (
            "msgs_in", "lost", "crc_failures", "garbage_bytes", "unsigned_refused", "bad_signature_refused",
            "bytes_in_per_s", "bytes_out_per_s", "last_rx_age_s")}
    return out


def rows_of(ap) -> list | None:
    """A finished run's trace rows: its row sink's (closed now), or its recorded steps joined with the truth."""
    if ap.row_sink is not None:
        ap.row_sink.close()
        return ap.row_sink.rows
    return attach_truth(ap.rows, ap.truth, ap.t0)


def vehicle_spec(mission, sysid: int = 1, agent: dict | None = None) -> dict:
    """The embedded-vehicle spec (docs/design.md) for a mission."""
    return {
        "sysid": sysid,
        "gcs_sysid": GCS_SYSID,
        "vehicle_file": str(mission.vehicle_path),
        "vehicle_overrides": dict(mission.vehicle_overrides or {}),
        "room": dict(mission.room) if mission.room else None,
        "initial": dict(mission.initial),
        "seed": int(mission.seed),
        "fidelity": mission.fidelity,
        "agent": dict(agent or {}),
        "scenario": None,
    }


def start_supervision(clock, ep, ap, control, mission, *, say=None, stop=None):
    """A :class:`groundstation.supervision.Supervisor` watching this run's link from now on."""
    sup = Supervisor(clock, ep, ap, control, say=say, stop=stop)
    ap.supervisor = sup
    sup.start()
    return sup


def make_shapers(profile: str | None, seed: int):
    if not profile or profile == "none":
        return None, None
    return shapers_for(profile, seed)


def run_lockstep(mission, *, delay_compensation: bool, link_profile: str | None, on_raw=None,
                 progress=None, sysid: int = 1, forward=(), signing_key: bytes | None = None,
                 row_sink=None) -> RunResult:
    """``signing_key``: the embedded agent requires MAVLink 2 signing with it, and the ground station signs.
    ``row_sink``: a :class:`~groundstation.runs.trace_stream.TraceStream` that gets the rows as they happen
    (closed here at the end; the result's rows are then its ``rows``)."""
    clock = VirtualClock()
    up, down = make_shapers(link_profile, mission.seed)
    gs_t, veh_t = memory_pair("gs", "vehicle", shaper_ab=up, shaper_ba=down)
    truth_gs, truth_veh = memory_pair("gs-truth", "vehicle-truth")
    spec = vehicle_spec(mission, sysid)
    spec["truth_transport"] = truth_veh
    # The world waits at the mission's [initial] state until the ground station arms the vehicle: the
    # mission's time origin is the arming, after the control session opened (vehicle_session.py).
    spec["hold_until_commanded"] = True
    if signing_key is not None:
        spec["signing_key"] = signing_key.hex()
    start_vehicle = load_embedded_vehicle()

    ep = MavEndpoint(gs_t, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="gs",
                     signing_key=signing_key, require_signing=signing_key is not None)
    truth_ep = MavEndpoint(truth_gs, clock, src_system=GCS_SYSID, src_component=GCS_COMPID, name="truth")
    session = build_session(
        mission, clock, ep, delay_compensation=delay_compensation, target_system=sysid,
        on_raw=on_raw, truth_endpoint=truth_ep, session_id=lockstep_session_id(mission.seed),
        row_sink=row_sink,
    )
    control = VehicleSession(clock, ep, sysid, session.autopilot.session_id,
                             on_raw=(lambda t, buf: on_raw(t, buf, 0)) if on_raw is not None else None)
    # --forward URL: the vehicle's stream and the GS estimates, on the virtual clock's time base
    fwd = open_forwarder(clock, ep, forward, autopilot=session.autopilot, vehicle_sysid=sysid)
    ep.start()
    truth_ep.start()
    handle = start_vehicle(clock, veh_t, spec)
    ap = session.autopilot
    wall0 = time.perf_counter()
    sup = None
    try:
        control.open()
        ap.start()
        sup = start_supervision(clock, ep, ap, control, mission)
        if session.latency is not None:
            session.latency.start()
        duration = float(mission.duration)
        t0 = ap.t0
        chunk = 0.5
        t = 0.0
        while t < duration and sup.abandoned is None:
            t = min(t + chunk, duration)
            clock.run_until(t0 + t)
            if progress is not None:
                progress(t, duration)
        sup.stop()
        ap.stop()
        if session.latency is not None:
            session.latency.stop()
        clock.run_until(t0 + duration + 0.1)
        control.close()
    finally:
        handle.stop()
        if fwd is not None:
            fwd.close()
    wall = time.perf_counter() - wall0
    rows = rows_of(ap)
    return RunResult(
        mission=mission, rows=rows, truth=list(ap.truth), health=link_health(ep, ap),
        status=ap.status, statustext=control.statustext, wall_s=wall,
        extra={"imu_samples": ap.imu_count, "cricket_reports": ap.cricket_count,
               "real_time_factor": float(mission.duration) / wall if wall > 0 else None,
               "latency": session.latency.snapshot() if session.latency is not None else None,
               "control": control.report(), "supervision": sup.summary() if sup is not None else None,
               "alignment": {"source": "mission [initial]: the emulated vehicle was set up there"}},
    )
