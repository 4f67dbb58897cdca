"""SIGKILL of a realtime ground station (issue 13, "nothing lost on a crash"): ``hover-gs sim --realtime`` with
its ``hover-vehicle`` process, killed mid-mission.  Its ``telemetry.tlog`` must decode with pymavlink's own
``mavutil`` to within 0.2 s of the kill without a partial record, ``trace.csv`` must hold the rows up to then,
each whole, and no half-written ``metrics.json`` may exist."""
from __future__ import annotations

import csv
import os
import signal
import struct
import subprocess
import time
from pathlib import Path

from e2e_helpers import HOVER_GS, REPO, env, processes_mentioning, write_mission

DURATION = 60.0           # long enough never to end by itself before the kill
KILL_AFTER_ROWS = 200     # 4 s of 50 Hz controller steps streamed to trace.csv
LOSS_LIMIT_S = 0.2        # the bound


def _frame_len(buf: bytes, i: int) -> int | None:
    """Length of the MAVLink frame starting at ``buf[i]`` from its own header, None if not a frame start."""
    if i + 3 > len(buf):
        return None
    if buf[i] == 0xFD:
        return buf[i + 1] + 12 + (13 if buf[i + 2] & 0x01 else 0)
    if buf[i] == 0xFE:
        return buf[i + 1] + 8
    return None


def walk_records(data: bytes) -> tuple[list[int], int]:
    """(record timestamps in µs, bytes of the trailing partial record) walking stamp + frame headers."""
    stamps, i = [], 0
    while i + 8 <= len(data):
        n = _frame_len(data, i + 8)
        if n is None or i + 8 + n > len(data):
            break
        stamps.append(struct.unpack(">Q", data[i:i + 8])[0])
        i += 8 + n
    return stamps, len(data) - i


def _trace_rows(path: Path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except OSError:
        return 0


def test_sigkill_of_a_realtime_ground_station_loses_under_0p2_s(tmp_path, dialect_installed):
    mission = write_mission(tmp_path, "crash", DURATION, [{"law": "zero_velocity", "k1": 1.0, "k2": 2.5,
                                                           "until": "end"}], initial={"vx": 0.2}, seed=2)
    out = tmp_path / "out"
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    proc = subprocess.Popen(HOVER_GS + ["sim", str(mission), "--realtime", "--out", str(out), "--no-plots",
                                        "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            cwd=REPO, env=env(TMPDIR=tmpdir), stdin=subprocess.DEVNULL)
    agents: dict = {}
    left = None
    try:
        t_end = time.monotonic() + 120
        while _trace_rows(out / "trace.csv") < KILL_AFTER_ROWS:
            agents.update(processes_mentioning(f"{tmpdir}/hover-rt-"))
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < t_end, "the realtime run never streamed its trace"
            time.sleep(0.05)
        agents.update(processes_mentioning(f"{tmpdir}/hover-rt-"))
        # Stop it first: from this instant the ground station can write nothing more, so what the tlog lacks
        # after this is what the crash lost.  Then the kill, as a crash would.
        os.kill(proc.pid, signal.SIGSTOP)
        t_kill = time.time()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        # the agent this run started sees its ground station gone and stops itself (--exit-with-parent)
        deadline = time.monotonic() + 10
        while processes_mentioning(f"{tmpdir}/hover-rt-") and time.monotonic() < deadline:
            time.sleep(0.1)
        left = processes_mentioning(f"{tmpdir}/hover-rt-")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        for pid in set(agents) | set(processes_mentioning(f"{tmpdir}/hover-rt-")):
            try:
                os.kill(pid, signal.SIGKILL)      # the agent this run started (its own session)
            except OSError:
                pass
    assert proc.returncode == -signal.SIGKILL
    assert agents and left == {}, f"agents left running after the ground station's SIGKILL: {left}"

    data = (out / "telemetry.tlog").read_bytes()
    stamps, partial = walk_records(data)
    assert partial == 0, f"the tlog ends in {partial} bytes of a partial record"
    assert len(stamps) > 1000

    # pymavlink's own reader of MAVProxy logs decodes every record, with our dialect installed
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(out / "telemetry.tlog"), dialect="hovercraft")
    n, types, last_ts, t_mission0, ctrl, truth_t = 0, set(), 0.0, None, [], 0.0
    while True:
        m = conn.recv_match()
        if m is None:
            break
        assert m.get_type() != "BAD_DATA", m
        n += 1
        types.add(m.get_type())
        last_ts = m._timestamp
        if m.get_type() == "STATUSTEXT" and m.text == "hover-gs mission crash":
            t_mission0 = m._timestamp      # the mission's time origin (wall time of its first record)
        elif m.get_type() == "HOVER_CONTROL":
            ctrl.append(m.time_usec * 1e-6)          # each step's clock time (monotonic, s)
        elif m.get_type() == "HOVER_SIM_TRUTH":
            truth_t = max(truth_t, m.time_usec * 1e-6)
    assert n == len(stamps)
    assert {"HIGHRES_IMU", "HOVER_ACTUATOR_CMD", "ATTITUDE", "HOVER_SIM_TRUTH"} <= types
    loss_s = t_kill - last_ts
    print(f"tlog: {n} records, the last {loss_s:.3f} s before the kill")
    assert 0.0 <= loss_s <= LOSS_LIMIT_S

    # trace.csv: every line a whole row of the header's width, the last within the same bound of the mission
    # time the tlog reached (rows wait for the truth sample after them: 20 ms at 50 Hz)
    with open(out / "trace.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert len(body) >= KILL_AFTER_ROWS and all(len(r) == len(header) for r in body)
    assert (out / "trace.csv").read_bytes().endswith(b"\r\n")
    t_rows = [float(r[0]) for r in body]
    assert t_rows == sorted(t_rows)
    trace_loss_s = t_kill - (t_mission0 + t_rows[-1])
    # A row waits for the truth sample after its step (trace_stream.TruthJoin): the rows the crash may cost are
    # those the logged steps and truth allowed, i.e. up to the older of the last step and the newest truth.
    t0 = ctrl[0] - t_rows[0]                 # clock time of the mission's start (the first step is row 0)
    writable = min(ctrl[-1], truth_t) - t0
    lost_rows_s = writable - t_rows[-1]
    print(f"trace.csv: {len(body)} rows, the last {trace_loss_s:.3f} s before the kill, "
          f"{lost_rows_s:.3f} s short of what the logged steps and truth allowed")
    # the two files are flushed on their own (each at least every 100 ms): either may hold the last few steps
    # the other lost, never more than the loss bound's worth
    assert abs(len(ctrl) - len(body)) <= LOSS_LIMIT_S / 0.02
    assert lost_rows_s <= LOSS_LIMIT_S
    assert not (out / "metrics.json").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".metrics.json")]
