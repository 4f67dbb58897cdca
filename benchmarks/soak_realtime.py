"""Memory of a long realtime run (issue 13: "memory stays flat", goal < 2 MB of RSS growth over 10 minutes).

Flies the shipped default mission (heading 1 rad, our smooth law, the thesis simulator's link profile) for
``--minutes`` with ``hover-gs sim --realtime`` (the agent in its own ``hover-vehicle`` process, zenoh on
loopback) and samples the ground station's resident set (``VmRSS`` of ``/proc/PID/status``) once a second from
outside.  Prints RSS when the mission starts (its first trace row), after the first minute, at the end of the
flight (before the outputs are computed), the growth between them, and the slope of a straight line fitted to
the samples after the first minute (MB/min); the agent's RSS the same way.

    python benchmarks/soak_realtime.py [--minutes 10] [--via zenoh|serial]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
GOAL_MB = 2.0
END_MARGIN_S = 5.0


def rss_kib(pid: int) -> int | None:
    try:
        m = re.search(r"^VmRSS:\s+(\d+) kB", Path(f"/proc/{pid}/status").read_text(), re.M)
    except OSError:
        return None
    return int(m.group(1)) if m else None


def agent_of(pid: int) -> int | None:
    """The ``hover-vehicle --spec ...`` process the ground station ``pid`` started (its child)."""
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                cmd = (d / "cmdline").read_bytes()
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid and b"--spec" in cmd:
                return int(d.name)
    return None


def trace_rows(path: Path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except OSError:
        return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--via", choices=("zenoh", "serial"), default="zenoh")
    args = ap.parse_args()
    duration = 60.0 * args.minutes
    work = Path(tempfile.mkdtemp(prefix="hover-soak-"))
    try:
        text = (REPO / "missions" / "default.toml").read_text()
        text = re.sub(r"(?m)^duration = .*$", f"duration = {duration!r}", text)
        text = re.sub(r'(?m)^name = .*$', 'name = "soak"', text)
        mission = work / "soak.toml"
        mission.write_text(text)
        out = work / "out"
        exe = shutil.which("hover-gs")
        cmd = ([exe] if exe else [sys.executable, "-m", "groundstation.cli"]) + [
            "sim", str(mission), "--realtime", "--via", args.via, "--out", str(out), "--no-plots", "--quiet"]
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        proc = subprocess.Popen(cmd, cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        samples = []       # (mission time s from the first trace row, GS RSS KiB, agent RSS KiB)
        t_first = None
        agent = None
        while proc.poll() is None:
            rows = trace_rows(out / "trace.csv")
            now = time.monotonic()
            if rows and t_first is None:
                t_first = now
            if agent is None:
                agent = agent_of(proc.pid)
            # the flight only: the last seconds may already be the outputs' work (metrics read the trace back)
            if t_first is not None and now - t_first <= duration - END_MARGIN_S:
                gs = rss_kib(proc.pid)
                if gs is not None:
                    samples.append((now - t_first, gs, rss_kib(agent) if agent else None))
            time.sleep(1.0)
        log = proc.stdout.read()
        # exit 3 = the mission completed degraded (late steps on a busy machine): its memory still counts
        if proc.returncode not in (0, 3) or len(samples) < 3:
            print(log)
            print(f"hover-gs exited with {proc.returncode} after {len(samples)} samples")
            return 1
        t = np.array([s[0] for s in samples])
        gs = np.array([s[1] for s in samples], dtype=float) / 1024.0
        ag = np.array([s[2] if s[2] is not None else np.nan for s in samples], dtype=float) / 1024.0
        print(f"realtime soak: {duration:.0f} s of the default mission over {args.via}, "
              f"{len(samples)} RSS samples, {trace_rows(out / 'trace.csv')} trace rows")
        for name, y in (("ground station", gs), ("agent", ag)):
            ok = ~np.isnan(y)
            if ok.sum() < 3:
                continue
            tt, yy = t[ok], y[ok]
            j1 = min(int(np.searchsorted(tt, 60.0)), len(tt) - 2)
            slope = np.polyfit(tt[j1:], yy[j1:], 1)[0] * 60.0
            print(f"  {name:14s} RSS start {yy[0]:7.1f} MB, at 60 s {yy[j1]:7.1f} MB, end {yy[-1]:7.1f} MB; "
                  f"growth start->end {yy[-1] - yy[0]:+6.2f} MB, 60 s->end {yy[-1] - yy[j1]:+6.2f} MB; "
                  f"slope after 60 s {slope:+.3f} MB/min")
        growth = gs[-1] - gs[0]
        marks = [int(np.searchsorted(t, m * 60.0)) for m in range(int(duration // 60) + 1)]
        print("  ground station RSS each minute (MB): "
              + " ".join(f"{gs[min(i, len(gs) - 1)]:.1f}" for i in marks))
        print(f"goal: ground-station growth < {GOAL_MB} MB over the run: {'met' if growth < GOAL_MB else 'NOT met'} "
              f"({growth:+.2f} MB)")
        print("\n".join(log.strip().splitlines()[-2:]) if log.strip() else "")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
