"""Where a lockstep mission's time goes (issue 16's "profile top ten"): ``hover-gs sim`` of the default mission
under cProfile, in this process, its own time (tottime) summed by subsystem (a built-in function's time goes to the subsystems of its callers)
and listed by function.

    python benchmarks/profile_mission.py [--seconds 60] [--top 10] [--mission NAME]

The subsystems are the modules' homes (see the table below); the shares are of the whole command's profiled
time, start-up and output files included.  cProfile's own overhead inflates the many small calls, so the
shares say where the time goes, not how fast it runs (``bench_emulator.py`` gives the real-time factors).
The timer is the wall clock (a CPU-time timer costs a system call per event and skews the shares toward small
calls): other processes' load inflates the total, and spreads over the shares in proportion.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import re
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# (pattern on the file path, subsystem), first match wins
SUBSYSTEMS = [
    (r"groundstation/ins/", "GS: INS (Kalman filters)"),
    (r"links/_generated/|pymavlink/", "MAVLink codec (pymavlink, generated dialect)"),
    (r"links/clock\.py|heapq", "clock / event queue"),
    (r"links/(endpoint|transport|shaper|health)\.py", "link (endpoint, memory transport, shaper)"),
    (r"groundstation/control/(ideal|rigid_body)\.py", "GS: ideal twin"),
    (r"groundstation/control/", "GS: law and allocation"),
    (r"groundstation/(autopilot|mavlink_codec|supervision|vehicle_session)\.py", "GS: autopilot loop"),
    (r"groundstation/(telemetry|runs/trace_stream)", "GS: trace, tlog, metrics"),
    (r"vehicle_emulator/world/dynamics\.py", "world: physics (RK4)"),
    (r"vehicle_emulator/world/actuators/", "world: actuators"),
    (r"vehicle_emulator/world/sensors/|vehicle_emulator/devices/(bancroft|cone_angle)", "world: sensors"),
    (r"vehicle_emulator/world/", "world: scheduling"),
    (r"vehicle_emulator/agent/", "agent"),
    (r"<frozen importlib|importlib|marshal|built-in method builtins.compile", "imports"),
]


def subsystem(filename: str, funcname: str) -> str:
    key = filename + " " + funcname
    for pat, name in SUBSYSTEMS:
        if re.search(pat, key):
            return name
    return "other (numpy, the standard library, the rest)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="mission duration (s)")
    ap.add_argument("--mission", default="default")
    ap.add_argument("--top", type=int, default=10)
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from groundstation.cli import main as cli_main
    from groundstation.mission import find_mission

    text = Path(find_mission(a.mission)).read_text()
    with tempfile.TemporaryDirectory(prefix="profile-mission-") as tmp:
        m = Path(tmp) / f"{a.mission}.toml"
        m.write_text(re.sub(r"(?m)^duration = .*$", f"duration = {a.seconds!r}", text))
        prof = cProfile.Profile()   # wall clock: a CPU-time timer is a system call per event (it skews the shares)
        argv = ["sim", str(m), "--no-plots", "--quiet", "--out", str(Path(tmp) / "out")]
        prof.enable()
        try:
            cli_main(argv)
        except SystemExit:
            pass
        prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values())
    by_sub: dict = defaultdict(float)
    rows = []
    for (fname, line, func), (cc, nc, tt, ct, callers) in st.stats.items():
        if fname == "~" and callers:     # a built-in (math, struct, dict, ...): the time of each caller's calls
            for (cf, _cl, cfunc), c in callers.items():
                by_sub[subsystem(cf, cfunc)] += c[2]
        else:
            by_sub[subsystem(fname, func)] += tt
        short = fname.replace(str(REPO) + "/", "")
        short = re.sub(r".*site-packages/", "", short)
        rows.append((tt, nc, f"{short}:{line}({func})"))
    print(f"{a.mission}, {a.seconds:g} s lockstep, under cProfile: {total:.2f} s profiled in all")
    print(f"\n{'subsystem':48s} {'own time s':>10s} {'share':>6s}")
    for name, tt in sorted(by_sub.items(), key=lambda kv: -kv[1]):
        print(f"{name:48s} {tt:10.2f} {100 * tt / total:5.1f}%")
    print(f"\ntop {a.top} functions by own time")
    for tt, nc, where in sorted(rows, reverse=True)[:a.top]:
        print(f"{tt:7.2f} s {100 * tt / total:5.1f}% {nc:8d} calls  {where}")


if __name__ == "__main__":
    main()
