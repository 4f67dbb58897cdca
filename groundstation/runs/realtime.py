"""Realtime runs: wall clock, the vehicle agent in its own process, a real link.

``run_realtime`` starts ``hover-vehicle --hardware emulated`` as a subprocess over zenoh on loopback (or a
pty serial pair), with the mission's link-shaper profile applied at the ground station's end of the link,
a separate unshaped UDP channel for the simulation-only HOVER_SIM_TRUTH, and the live console.
``run_against_link`` flies a mission against an agent that is already running somewhere (``hover-gs run``).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import threading
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from links.clock import WallClock
from links.mavlink_constants import GCS_COMPID, GCS_SYSID

from ..errors import UserError
from ..forward import open_forwarder
from ..pilot import pilot_for_autopilot
from ..vehicle_session import VehicleSession, random_session_id
from ..vehicle_session import read_signing_key as _read_key
from .lockstep import RunResult, link_health, rows_of, start_supervision, vehicle_spec
from .session import build_session


HEARTBEAT_WAIT_S = 20.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def agent_command() -> list[str]:
    exe = shutil.which("hover-vehicle")
    return [exe] if exe else [sys.executable, "-m", "vehicle_emulator.agent.cli"]


def _open(url: str, clock, *, role: str, sysid: int, profile: str | None = None, seed: int = 0,
          signing_key: bytes | None = None):
    from links.urls import open_endpoint

    return open_endpoint(url, clock, role=role, src_system=GCS_SYSID, src_component=GCS_COMPID,
                         sysid=sysid, shaper_profile=profile, seed=seed, signing_key=signing_key,
                         require_signing=signing_key is not None)


def _link_urls(via: str, sysid: int, tmp: Path):
    """(gs_url, vehicle_url, cleanup) for a loopback link of kind ``via``."""
    if via == "zenoh":
        # zenoh peer: the vehicle listens on the endpoint, the ground station connects (links/urls.py)
        port = free_port()
        url = f"zenoh:tcp/127.0.0.1:{port}"
        return url, url, None
    if via == "serial":
        from links.ptys import NullModem

        modem = NullModem()
        a, b = modem.paths
        return f"serial:{a}:115200", f"serial:{b}:115200", modem.close
    raise UserError(f"--via {via}: unknown link kind (zenoh or serial)")


def _meet_vehicle(clock, control, proc, timeout: float, what: str, *, check_unique: bool = False) -> None:
    """Until the vehicle's first HEARTBEAT (asking for one every 0.1 s meanwhile: the agent answers a
    REQUEST_MESSAGE at once, so a link that comes up late — zenoh connecting — costs no 1 Hz tick); with
    ``check_unique`` refuse a system id two agents answer to (a shared network: ``hover-gs run``)."""
    m = control.ep.mavlink
    control.start_heartbeat()     # first: an agent that listens (udpin:) learns where we are
    t_end = clock.now() + timeout
    while control.heartbeat is None:
        control.request_message(m.MAVLINK_MSG_ID_HEARTBEAT)
        if check_unique:
            control.request_message(m.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        if proc is not None and proc.poll() is not None:
            log = Path(proc.args[proc.args.index("--spec") + 1]).with_name("agent.log") \
                if "--spec" in proc.args else None
            raise UserError(f"the vehicle agent exited with code {proc.returncode} before its first HEARTBEAT "
                            f"({what}){f'; its log: {log}' if log else ''}", exit_code=1)
        if clock.now() > t_end:
            raise UserError(f"no HEARTBEAT from the vehicle within {timeout:.0f} s over {what}", exit_code=1)
        clock.run_until(clock.now() + 0.1)
    if check_unique:
        zt = _zenoh_of(control.ep.transport)
        control.check_unique(zenoh_instances=zt.vehicle_instances().get(control.target, 1) if zt is not None else 1)


def _control(clock, ep, sysid, session_id, *, take_over, on_raw):
    return VehicleSession(clock, ep, sysid, session_id, take_over=take_over,
                          on_raw=(lambda t, buf: on_raw(t, buf, 0)) if on_raw is not None else None)


def _zenoh_of(transport):
    """The zenoh transport under shapers, or None."""
    for _ in range(4):
        if transport is None or hasattr(transport, "vehicle_instances"):
            return transport
        transport = getattr(transport, "inner", None)
    return None


def _fly(clock, mission, ep, session, control, *, quiet: bool, truth_ep=None, pilot=None, gamepad=None):
    """Fly the mission under supervision; returns the Supervisor (its summary goes into the metrics).
    ``pilot``: the session's :class:`groundstation.pilot.PilotInput` (forward clients, console keys and
    ``gamepad``, an evdev device path, drive the manual law through it)."""
    ap = session.autopilot
    if gamepad and pilot is not None:
        from ..pilot import start_gamepad

        start_gamepad(gamepad, pilot, clock)
    ap.start()
    console = None

    def say(text: str) -> None:
        if console is not None:
            console.message = text
        elif not quiet:
            print(f"hover-gs: {text}", file=sys.stderr, flush=True)

    sup = start_supervision(clock, ep, ap, control, mission, say=say, stop=clock.stop)
    if session.latency is not None:
        session.latency.start()
    t_end = ap.t0 + float(mission.duration)
    if not quiet and sys.stderr.isatty():
        from ..console import LiveConsole

        def zero_velocity():
            k = {"k1": 1.0, "k2": 2.5}
            ap.executive.override("zero_velocity", k)

        from ..pilot import KeyboardStick

        console = LiveConsole(clock, ap, ep, title=mission.name, on_stop=clock.stop,
                              on_zero_velocity=zero_velocity, supervisor=sup,
                              pilot_keys=KeyboardStick(pilot) if pilot is not None else None)
        console.start()
    try:
        clock.run_until(t_end)
    finally:
        sup.stop()
        if console is not None:
            console.stop()
        ap.stop()
        if session.latency is not None:
            session.latency.stop()
        clock.run_until(clock.now() + 0.2)  # let the safe command leave
    return sup


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def run_realtime(mission, *, via: str, delay_compensation: bool, tlog, forward=(), quiet=False,
                 sysid: int = 1, signing_key_file: str | None = None, gamepad: str | None = None,
                 row_sink=None) -> RunResult:
    clock = WallClock()
    tmp = Path(tempfile.mkdtemp(prefix="hover-rt-"))
    gs_url, veh_url, cleanup = _link_urls(via, sysid, tmp)
    truth_port = free_udp_port()
    spec = vehicle_spec(mission, sysid)
    # The agent process starts seconds before the mission: its world waits at the initial state until
    # the first command (lift on), so the mission begins where its [initial] table says.
    spec["hold_until_commanded"] = True
    spec_path = tmp / "spec.json"
    spec_path.write_text(json.dumps(spec))
    on_raw = (lambda t, buf, link=0: tlog.write(time.time(), buf, link)) if tlog is not None else None
    key = _read_key(signing_key_file)
    ep = _open(gs_url, clock, role="gs", sysid=sysid, profile=mission.link_profile, seed=mission.seed,
               signing_key=key)
    truth_ep = _open(f"udpin:127.0.0.1:{truth_port}", clock, role="gs", sysid=sysid)
    session = build_session(mission, clock, ep, delay_compensation=delay_compensation, target_system=sysid,
                            on_raw=on_raw, truth_endpoint=truth_ep, measured_delays=True,
                            session_id=random_session_id(), row_sink=row_sink)
    # --forward: before this, the URLs were opened but no Forwarder ever wrote to them
    pilot = pilot_for_autopilot(clock, session.autopilot, vehicle_sysid=sysid)
    fwd = open_forwarder(clock, ep, forward, autopilot=session.autopilot, vehicle_sysid=sysid, pilot=pilot)
    log = open(tmp / "agent.log", "w")
    cmd = agent_command() + ["--hardware", "emulated", "--link", veh_url, "--sysid", str(sysid),
                             "--spec", str(spec_path), "--truth-link", f"udpout:127.0.0.1:{truth_port}",
                             "--exit-with-parent", str(os.getpid())]
    if signing_key_file:
        cmd += ["--signing-key", str(Path(signing_key_file).resolve())]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    # SIGTERM (kill, a service manager) ends the run as Ctrl-C does: the cleanup below stops the agent; a SIGKILL
    # cannot be caught, and then the agent stops itself (--exit-with-parent)
    main_thread = threading.current_thread() is threading.main_thread()
    previous_sigterm = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    wall0 = time.perf_counter()
    control = _control(clock, ep, sysid, session.autopilot.session_id, take_over=False, on_raw=on_raw)
    try:
        t_ready = clock.now()
        _meet_vehicle(clock, control, proc, HEARTBEAT_WAIT_S, gs_url)
        control.open(HEARTBEAT_WAIT_S, t_start=t_ready)
        sup = _fly(clock, mission, ep, session, control, quiet=quiet, pilot=pilot, gamepad=gamepad)
        control.close()
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous_sigterm)
        pilot.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        log.close()
        if fwd is not None:
            fwd.close()
        for e in [ep, truth_ep]:
            e.close()
        if cleanup:
            cleanup()
    # The spec and the agent's log are only needed while it runs; they used to pile up as /tmp/hover-rt-*
    # (e2e test).  A failed run keeps them: its error names the log.
    shutil.rmtree(tmp, ignore_errors=True)
    result = _result(mission, session, ep, via, wall0, control, sup)
    result.extra["alignment"] = {"source": "mission [initial]: the emulated vehicle was set up there"}
    return result


def _result(mission, session, ep, link: str, wall0: float, control, sup) -> RunResult:
    """What a finished realtime run returns: the autopilot's rows with truth attached, health, status,
    the control session's timing and the supervision summary."""
    ap = session.autopilot
    rows = rows_of(ap)
    return RunResult(mission=mission, rows=rows, truth=list(ap.truth), health=link_health(ep, ap),
                     status=ap.status, statustext=control.statustext, wall_s=time.perf_counter() - wall0,
                     extra={"imu_samples": ap.imu_count, "cricket_reports": ap.cricket_count, "link": link,
                            "latency": session.latency.snapshot() if session.latency is not None else None,
                            "control": control.report(), "supervision": sup.summary()})


def run_against_link(mission, url: str, *, delay_compensation: bool, tlog, forward=(), quiet=False,
                     sysid: int = 1, take_control: bool = False, signing_key_file: str | None = None,
                     from_here: bool = False, gamepad: str | None = None, row_sink=None) -> RunResult:
    """Fly against an agent that runs elsewhere: meet it, align the INS from its sensors (alignment.py:
    ``[initial]`` is a check, ``from_here`` accepts any start), take control, arm, fly under supervision."""
    import dataclasses

    from ..alignment import align_from_sensors

    clock = WallClock()
    on_raw = (lambda t, buf, link=0: tlog.write(time.time(), buf, link)) if tlog is not None else None
    ep = _open(url, clock, role="gs", sysid=sysid, signing_key=_read_key(signing_key_file))
    try:
        control = _control(clock, ep, sysid, random_session_id(), take_over=take_control, on_raw=on_raw)
        t_ready = clock.now()
        _meet_vehicle(clock, control, None, HEARTBEAT_WAIT_S, url, check_unique=True)
        control.open(HEARTBEAT_WAIT_S, t_start=t_ready, arm=False)    # hold control while aligning
        alignment = align_from_sensors(clock, ep, sysid, mission)
        alignment.check(mission.initial, from_here=from_here)
    except BaseException:
        control.close()
        ep.close()
        raise
    mission = dataclasses.replace(mission, initial=alignment.initial())
    session = build_session(mission, clock, ep, delay_compensation=delay_compensation, target_system=sysid,
                            on_raw=on_raw, measured_delays=True, session_id=control.session_id, row_sink=row_sink)
    # --forward was ignored by `hover-gs run` before (e2e test found it)
    pilot = pilot_for_autopilot(clock, session.autopilot, vehicle_sysid=sysid)
    try:
        fwd = open_forwarder(clock, ep, forward, autopilot=session.autopilot, vehicle_sysid=sysid, pilot=pilot)
    except BaseException:
        ep.close()
        raise
    wall0 = time.perf_counter()
    try:
        control.arm(HEARTBEAT_WAIT_S)
        sup = _fly(clock, mission, ep, session, control, quiet=quiet, pilot=pilot, gamepad=gamepad)
        if sup.abandoned is None:
            control.close()
    finally:
        pilot.close()
        if fwd is not None:
            fwd.close()
        ep.close()
    result = _result(mission, session, ep, url, wall0, control, sup)
    result.extra["alignment"] = alignment.report()
    return result
