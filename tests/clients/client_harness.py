"""Harness for the client acceptance tests of issue 14: real processes on loopback, clients nobody here wrote.

* :class:`Agent` (fixture ``agent``) — ``hover-vehicle --hardware emulated --link udpout:127.0.0.1:PORT`` with a known agent
  configuration (:data:`AGENT_CONFIG`, whose values the parameter tests expect);
* :class:`GroundStation` — ``hover-gs sim MISSION --realtime --forward udpout:127.0.0.1:PORT`` flying a manual-phase
  mission (:data:`MANUAL_MISSION`) long enough for a client session;
* :class:`MavProxy` — MAVProxy 1.8.75 as a subprocess driven through its stdin, every output line timestamped;
* :func:`mavsdk_connect` — MAVSDK-Python's ``System`` (gRPC, its bundled mavsdk_server) on its own gRPC port,
  connected to a UDP port; coroutines run with :func:`run_async` (no pytest-asyncio needed).
"""
from __future__ import annotations

import asyncio
import os
import queue
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# The agent's settings for the client tests: every parameter differs from its default, so a client that reads
# the default or a mis-decoded value fails.  name -> (config path, value), PARAM names of the agent.
AGENT_CONFIG = """gcs_sysid = 255
[agent]
imu_decimation = 3
failsafe_timeout_s = 0.4
lift_off_delay_s = 1.5
[actuators]
thrust_rpm_max = 11500.0
[rpm]
kp = 3.0e-5
ki = 2.5e-4
ff_rpm_at_full = 11000.0
"""
AGENT_PARAMS_INT = {"IMU_DECIM": 3, "GCS_SYSID": 255}
AGENT_PARAMS_FLOAT = {"FS_TIMEOUT": 0.4, "FS_LIFT_DELAY": 1.5, "RPM_MAX": 11500.0, "RPM_KP": 3.0e-5,
                      "RPM_KI": 2.5e-4, "RPM_FF_FULL": 11000.0}

# A mission whose only phase is the pilot's (control/manual.py), from rest at the origin.
MANUAL_MISSION = """name = "pilot"
duration = {duration}
fidelity = "real"
seed = 3
[initial]
x = 0.0
y = 0.0
theta = 0.0
vx = 0.0
vy = 0.0
omega = 0.0
[room.origin]
lat_deg = 38.99
lon_deg = -76.94
alt_m = 20.0
x_heading_deg = 30.0
[[phase]]
law = "manual"
until = "end"
"""


def _script(name: str, module: str) -> list[str]:
    exe = shutil.which(name)
    return [exe] if exe else [sys.executable, "-m", module]


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e["MAVLINK20"] = "1"
    e.pop("HOVER_MISSIONS", None)
    return e


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc) -> None:
    """End a process this test started (its own session: the group is only its children)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


class Agent:
    def __init__(self, port: int, folder: Path, duration: float = 120.0) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        cfg = folder / "agent.toml"
        cfg.write_text(AGENT_CONFIG)
        self.port = port
        self.log = folder / "agent.log"
        cmd = _script("hover-vehicle", "vehicle_emulator.agent.cli") + [
            "--hardware", "emulated", "--link", f"udpout:127.0.0.1:{port}", "--config", str(cfg),
            "--duration", str(duration)]
        self.proc = subprocess.Popen(cmd, stdout=open(self.log, "w"), stderr=subprocess.STDOUT, env=env(),
                                     cwd=folder, stdin=subprocess.DEVNULL, start_new_session=True)

    def close(self) -> None:
        stop(self.proc)


class GroundStation:
    """``hover-gs sim`` realtime flying :data:`MANUAL_MISSION` with ``--forward udpout:127.0.0.1:PORT``."""

    def __init__(self, ports, folder: Path, duration: float = 60.0) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        mission = folder / "pilot.toml"
        mission.write_text(MANUAL_MISSION.format(duration=duration))
        self.ports = list(ports)
        self.out = folder / "out"
        self.stdout = folder / "gs.log"
        forwards = [a for port in self.ports for a in ("--forward", f"udpout:127.0.0.1:{port}")]
        cmd = _script("hover-gs", "groundstation.cli") + [
            "sim", str(mission), "--realtime", "--via", "zenoh", *forwards,
            "--out", str(self.out), "--no-plots", "--quiet"]
        self.proc = subprocess.Popen(cmd, stdout=open(self.stdout, "w"), stderr=subprocess.STDOUT, env=env(),
                                     cwd=folder, stdin=subprocess.DEVNULL, start_new_session=True)

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout)

    def trace(self) -> list[dict]:
        import csv

        with open(self.out / "trace.csv") as f:
            return list(csv.DictReader(f))

    def close(self) -> None:
        stop(self.proc)


class MavProxy:
    """MAVProxy on ``--master=udpin:127.0.0.1:PORT``, commands written to its stdin, output lines collected
    with their arrival time (``time.monotonic()``)."""

    def __init__(self, port: int, folder: Path, dialect: str | None = None) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        cmd = ["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={folder}",
               f"--logfile={folder / 'mavproxy.tlog'}"]
        if dialect:
            cmd.append(f"--dialect={dialect}")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, bufsize=1, env=env(), cwd=folder, start_new_session=True)
        self.lines: list[tuple[float, str]] = []
        self._q: queue.Queue = queue.Queue()
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            item = (time.monotonic(), line.rstrip("\n"))
            self.lines.append(item)
            self._q.put(item)

    def send(self, command: str) -> float:
        t = time.monotonic()
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return t

    def wait_for(self, pattern: str, timeout: float, since: float = 0.0):
        """The first output line at or after ``since`` matching ``pattern`` (regex) as (t, line), or None."""
        rx = re.compile(pattern)
        t_end = time.monotonic() + timeout
        for t, line in list(self.lines):
            if t >= since and rx.search(line):
                return t, line
        while time.monotonic() < t_end:
            try:
                t, line = self._q.get(timeout=0.1)
            except queue.Empty:
                continue
            if t >= since and rx.search(line):
                return t, line
        return None

    def text(self) -> str:
        return "\n".join(line for _, line in self.lines)

    def close(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        stop(self.proc)


async def first(aiter_, timeout: float):
    """The first item of an async iterator (a MAVSDK telemetry subscription), or None after ``timeout``."""
    async def get():
        async for v in aiter_:
            return v

    try:
        return await asyncio.wait_for(get(), timeout)
    except asyncio.TimeoutError:
        return None


async def last(aiter_, seconds: float):
    """The last item an async iterator gave within ``seconds`` (None if it gave none)."""
    got = None

    async def take():
        nonlocal got
        async for v in aiter_:
            got = v

    try:
        await asyncio.wait_for(take(), seconds)
    except asyncio.TimeoutError:
        pass
    return got


async def every(aiter_, seconds: float) -> list:
    """Every item an async iterator gave within ``seconds``."""
    got = []

    async def take():
        async for v in aiter_:
            got.append(v)

    try:
        await asyncio.wait_for(take(), seconds)
    except asyncio.TimeoutError:
        pass
    return got


def mavsdk_server_stop(drone) -> None:
    server = getattr(drone, "_server_process", None)
    if server is not None and server.poll() is None:
        server.terminate()
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(5)


async def mavsdk_connect(port: int, timeout: float = 30.0, sysid: int = 245):
    """A MAVSDK ``System`` (its bundled mavsdk_server on a free gRPC port, so tests never share the default
    50051; MAVSDK's own system id ``sysid``, its default 245) connected to udpin 127.0.0.1:PORT; call
    :func:`mavsdk_server_stop` when done."""
    import warnings

    warnings.filterwarnings("ignore", category=FutureWarning)
    from mavsdk import System

    drone = System(port=free_port(socket.SOCK_STREAM), sysid=sysid)
    await drone.connect(system_address=f"udpin://127.0.0.1:{port}")

    async def connected():
        async for state in drone.core.connection_state():
            if state.is_connected:
                return

    try:
        await asyncio.wait_for(connected(), timeout)
    except BaseException:
        mavsdk_server_stop(drone)
        raise
    return drone


def run_async(coro, timeout: float):
    """Run a coroutine to completion in a fresh event loop, bounded by ``timeout`` seconds."""
    return asyncio.run(asyncio.wait_for(coro, timeout))
