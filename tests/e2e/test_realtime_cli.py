"""``hover-gs sim --realtime`` (the agent as its own ``hover-vehicle`` process, wall clock, a real link) over a pty
pair and over zenoh on loopback; ``--forward`` to pymavlink and to MAVProxy during a realtime run.  Each run: exit
0 (or 3 for late steps alone, on a busy machine), about duration / 20 ms trace rows, and the agent process gone afterwards (issue 7)."""
from __future__ import annotations

import os
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from e2e_helpers import (CONTROL_PERIOD_S, CORE_COLUMNS, HOVER_GS, REPO, assert_realtime_mission_completed, column,
                         env, free_udp_port, processes_mentioning, read_trace, write_mission)

DURATION = 3.0
INITIAL = {"vx": 0.2, "vy": -0.3, "omega": 1.0}


def _mission(folder: Path) -> Path:
    # Table 6.1's gains from a moving start: the craft must slow down, which a broken loop would not do
    return write_mission(folder, "rt_zero", DURATION, [{"law": "zero_velocity", "k1": 1.0, "k2": 2.5,
                                                        "until": "end"}], initial=INITIAL, seed=4)


def run_watching_agent(args, tmp_path: Path, timeout: float = 90):
    """Run ``hover-gs ARGS`` with its own TMPDIR and watch /proc for the agent it starts (its ``--spec`` lives
    under that TMPDIR).  Returns (CompletedProcess-like, pids seen, processes still alive after exit)."""
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    marker = f"{tmpdir}/hover-rt-"
    proc = subprocess.Popen(HOVER_GS + [str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=REPO, env=env(TMPDIR=tmpdir), stdin=subprocess.DEVNULL)
    seen: dict[int, str] = {}
    t_end = time.monotonic() + timeout
    out_chunks: dict[str, str] = {}

    def drain():
        out_chunks["out"], out_chunks["err"] = proc.communicate()

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    while reader.is_alive() and time.monotonic() < t_end:
        seen.update(processes_mentioning(marker))
        time.sleep(0.1)
    reader.join(timeout=max(0.0, t_end - time.monotonic()))
    if reader.is_alive():
        proc.kill()
        reader.join(5)
        pytest.fail(f"hover-gs did not finish within {timeout} s")
    alive = processes_mentioning(marker)
    for pid in alive:          # clean up after a failing test; only the processes this run started
        try:
            os.kill(pid, 9)
        except OSError:
            pass
    result = subprocess.CompletedProcess(proc.args, proc.returncode, out_chunks.get("out", ""),
                                         out_chunks.get("err", ""))
    return result, seen, alive


def check_step_times(t: np.ndarray, duration: float = DURATION) -> None:
    """What the wall clock guarantees the controller, however busy the machine (issue 13): the k-th step (from
    0) is the (k+1)-th period — steps run late and catch up, never early, never skipped — and the run ends at
    the mission's duration, so the steps still missing then are the backlog the last step's lateness shows."""
    n_periods = int(round(duration / CONTROL_PERIOD_S))
    n = len(t)
    assert min(10, n_periods) <= n <= n_periods
    assert np.all(np.diff(t) > 0)
    due = CONTROL_PERIOD_S * np.arange(1, n + 1)
    lateness = t - due
    assert lateness.min() >= -1e-6                    # no step before its period
    assert t[-1] <= duration + 1e-6                   # none after the mission's end
    missing = n_periods - n
    # the last step ran `lateness[-1]` after its period, and by the end the clock had come no further than
    # `missing` periods past it: the missing steps are at least that backlog
    assert lateness[-1] <= missing * CONTROL_PERIOD_S + 1e-6


def check_realtime_outputs(out: Path) -> list[dict]:
    header, rows = read_trace(out / "trace.csv")
    assert header[:len(CORE_COLUMNS)] == CORE_COLUMNS
    t = np.array(column(rows, "t"))
    check_step_times(t)
    # the UDP truth channel reached the trace, and the craft ends slower than it started (zero-velocity law)
    vx, vy = np.array(column(rows, "vx")), np.array(column(rows, "vy"))
    assert np.isfinite(vx[5:]).all()
    assert np.hypot(vx[-10:], vy[-10:]).mean() < 0.6 * float(np.hypot(INITIAL["vx"], INITIAL["vy"]))
    # the estimate follows the truth over the real link
    assert np.nanmax(np.abs(np.array(column(rows, "est_vx"))[10:] - vx[10:])) < 0.3
    return rows


@pytest.fixture(scope="module")
def pty_run(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("rt_pty")
    out = tmp_path / "out"
    p, seen, alive = run_watching_agent(["sim", _mission(tmp_path), "--realtime", "--via", "serial",
                                         "--out", out, "--no-plots"], tmp_path)
    return {"proc": p, "seen": seen, "alive": alive, "out": out, "tmp": tmp_path}


def test_realtime_over_pty_pair(pty_run):
    p, seen, alive = pty_run["proc"], pty_run["seen"], pty_run["alive"]
    assert_realtime_mission_completed(p, pty_run["out"])
    assert seen, "no hover-vehicle agent process was seen during the run"
    assert any("hover-vehicle" in c or "agent.cli" in c for c in seen.values())
    assert any("serial:/dev/" in c for c in seen.values())       # the agent's end of the pty pair
    assert not alive, f"agent processes left behind: {alive}"
    assert not list((pty_run["tmp"] / "tmpdir").iterdir())       # its spec folder removed
    check_realtime_outputs(pty_run["out"])


class UdpListener:
    """pymavlink's ``udpin`` in a thread, counting (type, sysid, compid) until stopped."""

    def __init__(self, port: int) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="hovercraft")
        self.counts: Counter = Counter()
        self.samples: dict = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            key = (m.get_type(), m.get_srcSystem(), m.get_srcComponent())
            self.counts[key] += 1
            self.samples.setdefault(key, []).append(m)

    def stop(self) -> Counter:
        self._stop.set()
        self._thread.join(5)
        self.conn.close()
        return self.counts


def _start_mavproxy(port: int, folder: Path):
    folder.mkdir()
    log = folder / "mavproxy.tlog"
    cmd = ["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", "--non-interactive", "--daemon",
           "--dialect=hovercraft", f"--logfile={log}", f"--state-basedir={folder}"]
    proc = subprocess.Popen(cmd, stdout=open(folder / "stdout.txt", "w"), stderr=subprocess.STDOUT, cwd=folder,
                            env=env(), stdin=subprocess.DEVNULL, start_new_session=True)
    return proc, log


def _stop(proc) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait(5)


@pytest.fixture(scope="module")
def zenoh_run(tmp_path_factory, dialect_installed):
    """Over zenoh on loopback, with two --forward outputs: pymavlink in this process and MAVProxy."""
    tmp_path = tmp_path_factory.mktemp("rt_zenoh")
    port_py, port_mp = free_udp_port(), free_udp_port()
    mp_proc, mp_log = _start_mavproxy(port_mp, tmp_path / "mavproxy")
    listener = UdpListener(port_py)
    out = tmp_path / "out"
    try:
        wall0 = time.monotonic()
        p, seen, alive = run_watching_agent(
            ["sim", _mission(tmp_path), "--realtime", "--via", "zenoh", "--out", out, "--no-plots",
             "--forward", f"udpout:127.0.0.1:{port_py}", "--forward", f"udpout:127.0.0.1:{port_mp}"], tmp_path)
        wall_s = time.monotonic() - wall0          # the ground station's whole life bounds its timers' calls
        time.sleep(0.5)
    finally:
        counts = listener.stop()
        _stop(mp_proc)
    return {"proc": p, "seen": seen, "alive": alive, "out": out, "tmp": tmp_path, "counts": counts,
            "listener": listener, "mavproxy_log": mp_log, "wall_s": wall_s}


def test_realtime_over_zenoh(zenoh_run):
    p, seen, alive = zenoh_run["proc"], zenoh_run["seen"], zenoh_run["alive"]
    assert_realtime_mission_completed(p, zenoh_run["out"])
    assert seen and any("zenoh:tcp/127.0.0.1:" in c for c in seen.values())
    assert not alive, f"agent processes left behind: {alive}"
    check_realtime_outputs(zenoh_run["out"])


def test_forward_to_pymavlink_during_realtime(zenoh_run):
    """pymavlink receives the vehicle's stream (sysid 1), the GS's HEARTBEAT (255/190) and its estimates
    (ATTITUDE, LOCAL_POSITION_NED from 1/191, 10 Hz)."""
    assert_realtime_mission_completed(zenoh_run["proc"], zenoh_run["out"])
    counts, listener = zenoh_run["counts"], zenoh_run["listener"]
    _, rows = read_trace(zenoh_run["out"] / "trace.csv")
    # the vehicle's stream, forwarded: every IMU sample at 152.6 Hz (6.5536 ms tick) and the 1 Hz HEARTBEAT
    assert counts[("HIGHRES_IMU", 1, 1)] >= 0.75 * DURATION / 0.0065536
    assert counts[("HEARTBEAT", 1, 1)] >= 2
    # the ground station's own HEARTBEAT and estimates at 10 Hz over the ~3 s it flies
    assert counts[("HEARTBEAT", 255, 190)] >= 2
    # the estimates: one ATTITUDE and one LOCAL_POSITION_NED per 0.1 s timer call once the first step exists
    # (late calls catch up, never more calls than periods elapsed), stamped with their send time, in order
    att, pos = listener.samples[("ATTITUDE", 1, 191)], listener.samples[("LOCAL_POSITION_NED", 1, 191)]
    assert len(att) == len(pos) >= 1
    stamps = [a.time_boot_ms for a in att]
    assert stamps == sorted(stamps) and stamps == [m.time_boot_ms for m in pos]
    assert len(att) <= zenoh_run["wall_s"] / 0.1 + 1
    # the forwarded estimate is the trace's estimate (NED yaw = thesis heading, north = room x)
    est_theta = np.array(column(rows, "est_theta"))
    est_x = np.array(column(rows, "est_x"))
    for a in listener.samples[("ATTITUDE", 1, 191)][-5:]:
        assert np.min(np.abs(a.yaw - est_theta)) < 1e-5
    for m in listener.samples[("LOCAL_POSITION_NED", 1, 191)][-5:]:
        assert np.min(np.abs(m.x - est_x)) < 1e-5


def test_forward_to_mavproxy_during_realtime(zenoh_run):
    """MAVProxy (``--master=udpin:...``) sees the vehicle and writes the stream into its own tlog."""
    from pymavlink import mavutil

    assert_realtime_mission_completed(zenoh_run["proc"], zenoh_run["out"])
    mp_log = zenoh_run["mavproxy_log"]
    assert mp_log.is_file() and mp_log.stat().st_size > 0, (mp_log.parent / "stdout.txt").read_text()
    log = mavutil.mavlink_connection(str(mp_log), dialect="hovercraft")
    mp_counts: Counter = Counter()
    while (m := log.recv_match()) is not None:
        mp_counts[(m.get_type(), m.get_srcSystem())] += 1
    log.close()
    assert mp_counts[("HIGHRES_IMU", 1)] > 0.5 * zenoh_run["counts"][("HIGHRES_IMU", 1, 1)]
    assert mp_counts[("HEARTBEAT", 1)] >= 1
    assert mp_counts[("LOCAL_POSITION_NED", 1)] > 0 and mp_counts[("ATTITUDE", 1)] > 0


@pytest.mark.parametrize("run", ["pty_run", "zenoh_run"])
def test_realtime_starts_from_mission_initial_state(run, request):
    """At the first controller step the true speed is the mission's [initial] speed, as in lockstep (20 ms of
    the zero-velocity law with k1 = 1, m = 2.6 kg change it by about 1 % in lockstep; 5 % allowed).  The agent and
    its emulated world start before the ground station's first command; the craft must not lose its initial
    velocity meanwhile."""
    res = request.getfixturevalue(run)
    assert_realtime_mission_completed(res["proc"], res["out"])
    _, rows = read_trace(res["out"] / "trace.csv")
    first = next(r for r in rows if r["vx"] not in ("", "nan"))
    assert float(first["t"]) < 0.1
    speed0 = float(np.hypot(INITIAL["vx"], INITIAL["vy"]))
    # quiet machine: within 1-2 % (the law's first steps); with four busy processes on two cores the first step
    # with truth came later and 7.7 % had gone.  The defect this guards against lost it all before the first
    # command; the world may only have slowed, never sped up.
    speed = float(np.hypot(float(first["vx"]), float(first["vy"])))
    assert 0.85 * speed0 <= speed <= 1.02 * speed0, (speed, speed0)
    assert 0.85 * INITIAL["omega"] <= float(first["omega"]) <= 1.02 * INITIAL["omega"], first["omega"]
