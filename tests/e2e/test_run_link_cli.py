"""``hover-gs run MISSION --link URL`` against a ``hover-vehicle --hardware emulated --link URL`` this test starts
(issue 7 ``run``, issue 6): over UDP and over zenoh on loopback.  No truth channel: the truth columns are NaN."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from e2e_helpers import (CORE_COLUMNS, HOVER_VEHICLE, STATE, ZERO_VELOCITY,
                         assert_realtime_mission_completed, column, env,
                         free_tcp_port, free_udp_port, hover_gs, processes_mentioning, read_trace, write_mission)
from test_realtime_cli import UdpListener, check_step_times

DURATION = 2.0


def _start_vehicle(url: str, tmp_path, *extra: str):
    log = open(tmp_path / "vehicle.log", "w")
    proc = subprocess.Popen(HOVER_VEHICLE + ["--hardware", "emulated", "--link", url, *extra], stdout=log,
                            stderr=subprocess.STDOUT, env=env(), cwd=tmp_path, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    return proc, log


def _stop_vehicle(proc, log) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    log.close()
    return proc.returncode


@pytest.mark.parametrize("kind", ["udp", "zenoh"])
def test_run_against_vehicle_agent(tmp_path, kind, dialect_installed):
    if kind == "udp":
        port = free_udp_port()
        vehicle_url, gs_url = f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    else:
        port = free_tcp_port()
        vehicle_url = gs_url = f"zenoh:tcp/127.0.0.1:{port}"
    mission = write_mission(tmp_path, "run_zero", DURATION, [ZERO_VELOCITY], seed=3)
    fwd_port = free_udp_port()
    listener = UdpListener(fwd_port)
    proc, log = _start_vehicle(vehicle_url, tmp_path)
    out = tmp_path / "out"
    try:
        p = hover_gs("run", mission, "--link", gs_url, "--out", out, "--no-plots",
                     "--forward", f"udpout:127.0.0.1:{fwd_port}", timeout=90)
        time.sleep(0.3)
        agent_alive_after_run = proc.poll() is None
    finally:
        counts = listener.stop()
        code = _stop_vehicle(proc, log)
    vehicle_log = (tmp_path / "vehicle.log").read_text()
    assert_realtime_mission_completed(p, out)
    assert agent_alive_after_run       # `run` flies an agent it does not own: it leaves it running
    assert code == 0, vehicle_log      # SIGTERM stops the agent cleanly
    assert not processes_mentioning(vehicle_url)

    header, rows = read_trace(out / "trace.csv")
    assert header[:len(CORE_COLUMNS)] == CORE_COLUMNS
    check_step_times(np.array(column(rows, "t")), DURATION)   # late steps catch up, none skipped or early
    for k in STATE:
        assert np.all(np.isnan(column(rows, k))), k            # no truth channel to a real vehicle
        assert np.all(np.isfinite(column(rows, f"est_{k}"))), k
    # the agent starts at rest in the default room; the INS must say so (|v| small, position in the room)
    assert np.max(np.abs(column(rows, "est_vx"))) < 0.3
    met = json.loads((out / "metrics.json").read_text())
    assert "first command received" in met["meta"]["vehicle_statustext"]
    assert met["link"]["gs"]["msgs_in"] > DURATION / 0.0065536 * 0.7   # every IMU sample (152.6 Hz) came in
    assert met["link"]["gs"]["msgs_out"] >= len(rows)                    # one HOVER_ACTUATOR_CMD per step
    # --forward on `run`: the vehicle's stream and the GS estimates reached pymavlink
    assert counts[("HIGHRES_IMU", 1, 1)] > 0.7 * DURATION / 0.0065536
    assert counts[("ATTITUDE", 1, 191)] >= DURATION / 0.1 - 5
    assert counts[("HEARTBEAT", 255, 190)] >= 1


def test_run_flies_the_agent_named_by_sysid(tmp_path):
    """``--sysid N`` reaches the agent whose system id is N (it used to be parsed and ignored: always 1)."""
    port = free_tcp_port()
    url = f"zenoh:tcp/127.0.0.1:{port}"
    mission = write_mission(tmp_path, "run_sysid", 1.0, [ZERO_VELOCITY], seed=3)
    proc, log = _start_vehicle(url, tmp_path, "--sysid", "7")
    out = tmp_path / "out"
    try:
        p = hover_gs("run", mission, "--link", url, "--sysid", "7", "--out", out, "--no-plots", timeout=90)
    finally:
        _stop_vehicle(proc, log)
    assert_realtime_mission_completed(p, out)
    met = json.loads((out / "metrics.json").read_text())
    assert "first command received" in met["meta"]["vehicle_statustext"]
    header, rows = read_trace(out / "trace.csv")
    check_step_times(np.array(column(rows, "t")), 1.0)


def test_run_sysid_out_of_range(tmp_path):
    mission = write_mission(tmp_path, "m", 1.0, [ZERO_VELOCITY])
    p = hover_gs("run", mission, "--link", "zenoh:", "--sysid", "300", "--out", tmp_path / "out", timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "--sysid" in p.stderr
    assert not (tmp_path / "out").exists()
