"""Real-time factor of the emulated world at full fidelity (issue 2's goal: >= 50x on this machine).

A 60 s run on a VirtualClock: 1 ms RK4 physics with the "lab" dissipation, servo and ESC frames, the
3DM-GX1 at 6.5536 ms, both Cricket units in their TDMA slots (Bancroft fixes), a fixed actuator pattern
(rudder sweep, forward/reverse thrust with ESC brakes) written at the controller's 50 Hz as the agent
would, and the encoder read at 100 Hz.  Printed side by side in the same run: the hovercraft world, the
same world with the sensors' callbacks unset (physics and actuators only), and the rotating platform.

Then the whole mission (issue 16): ``hover-gs sim`` of the shipped default mission (real fidelity: world,
agent, MAVLink both ways, the thesis-sim shaper, INS, law, allocation, tlog, trace) as the user runs it, in a
fresh process each, at 1 s, 10 s and 70 s of mission time.  The CPU time (user + system, of the command and
of its children) of the 10 s and 70 s runs gives the marginal real-time factor (60 s of flight over the
difference, start-up cancelled out); the 1 s run less one second at that marginal cost is the start-up.  The
20 s mission with plots against the same without gives the plots' CPU, split into the command's own process
and its plot worker.

    python benchmarks/bench_emulator.py [--seconds 60] [--no-mission]
"""
from __future__ import annotations

import argparse
import math
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from links.clock import VirtualClock
from vehicle_emulator.devices.emulated import make_emulated_devices

GOAL = 50.0
STARTUP_GOAL_CPU_S = 0.5
MISSION_GOAL_CPU_S = 1.5          # the 20 s default mission with --no-plots
PLOT_GOAL_CPU_S = 0.5
REPO = Path(__file__).resolve().parents[1]


def run(seconds: float, spec: dict, sensors: bool = True) -> tuple[float, int, int]:
    clock = VirtualClock()
    d = make_emulated_devices(clock, spec)
    n = {"imu": 0, "cricket": 0}
    if sensors:
        d.imu.start(clock, lambda s: n.__setitem__("imu", n["imu"] + 1))
        for u in d.crickets:
            u.start(clock, lambda r: n.__setitem__("cricket", n["cricket"] + 1))

    def command():
        t = clock.now()
        d.servo.set_pulse_us(1500.0 + 400.0 * math.sin(0.7 * t))
        d.esc.set_throttle(0.7 if math.sin(0.4 * t) > -0.3 else -0.6)

    clock.call_every(0.02, command)
    clock.call_every(0.01, d.encoder.count)
    t0 = time.process_time()         # CPU time, as the whole-mission rows count it
    clock.run_until(seconds)
    cpu = time.process_time() - t0
    d.close()
    return seconds / cpu, n["imu"], n["cricket"]


def sim_cpu(mission: Path, out: Path, *extra: str) -> tuple[float, float, float]:
    """(CPU s of the ``hover-gs sim`` process itself up to its exit call, CPU s of its children, CPU s of the
    whole command as its parent sees it: everything, interpreter shutdown included) for one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    probe = ("import resource, sys\n"
             "sys.argv = ['hover-gs'] + sys.argv[1:]\n"
             "from groundstation.cli import main\n"
             "try:\n    code = main()\nexcept SystemExit as e:\n    code = e.code\n"
             "s = resource.getrusage(resource.RUSAGE_SELF); c = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
             "print('CPU', s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime, file=sys.stderr)\n"
             "sys.exit(code or 0)\n")
    r = subprocess.run([sys.executable, "-c", probe, "sim", str(mission), "--quiet", "--out", str(out), *extra],
                       capture_output=True, text=True, cwd=REPO)
    if r.returncode != 0:
        raise SystemExit(f"hover-gs sim {mission.name} failed:\n{r.stderr}")
    own, children = (float(v) for v in re.search(r"CPU (\S+) (\S+)", r.stderr).groups())
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return own, children, total


def whole_mission(world_factor: float) -> None:
    text = (REPO / "missions" / "default.toml").read_text()
    with tempfile.TemporaryDirectory(prefix="bench-mission-") as tmp:
        work = Path(tmp)
        paths = {}
        for d in (1, 10, 20, 70):
            paths[d] = work / f"default_{d}s.toml"
            paths[d].write_text(re.sub(r"(?m)^duration = .*$", f"duration = {float(d)!r}", text))
        sim_cpu(paths[1], work / "warm", "--no-plots")          # the dialect's cache file, once
        cpu = {d: sim_cpu(paths[d], work / f"o{d}", "--no-plots")[2] for d in (1, 10, 70)}
        per_s = (cpu[70] - cpu[10]) / 60.0
        startup = cpu[1] - per_s
        whole = 20.0 / sim_cpu(paths[20], work / "o20n", "--no-plots")[2]
        own_p, child_p, _ = sim_cpu(paths[20], work / "o20p")
        own_n = sim_cpu(paths[20], work / "o20n2", "--no-plots")[0]
    print()
    print("whole mission, hover-gs sim of the default mission (CPU s of the command and its children)")
    print(f"  marginal: 60 s of flight in {cpu[70] - cpu[10]:.2f} CPU s -> {1.0 / per_s:.1f}x real time "
          f"(goal >= {GOAL:.0f}x: {1.0 / per_s / GOAL:.2f}x of it)")
    print(f"  of which the world alone (the full-fidelity row above, {1e3 / world_factor:.1f} ms per simulated s): "
          f"{100.0 / world_factor / per_s:.0f} %; the rest (agent, MAVLink both ways, shaper, GS, tlog, trace) "
          f"{(per_s - 1.0 / world_factor) * 1e3:.1f} ms per simulated s.  {GOAL:.0f}x allows {1e3 / GOAL:.0f} ms "
          f"for all of it")
    print(f"  whole 20 s command (--no-plots): {20.0 / whole:.2f} CPU s -> {whole:.1f}x real time "
          f"(goal <= {MISSION_GOAL_CPU_S} CPU s)")
    print(f"  start-up: 1 s mission {cpu[1]:.2f} CPU s less 1 s of flight = {startup:.2f} CPU s "
          f"(goal <= {STARTUP_GOAL_CPU_S})")
    print(f"  plots: the command's own process +{own_p - own_n:.2f} CPU s, its plot worker {child_p:.2f} CPU s "
          f"(goal <= {PLOT_GOAL_CPU_S} per mission, or off the critical path)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-mission", action="store_true", help="the world alone, not the whole-mission rows")
    a = ap.parse_args()
    hover = {"seed": 1, "fidelity": "real", "initial": {"vx": 0.2, "vy": -0.1, "omega": 0.5},
             "vehicle_overrides": {"dissipation": {"preset": "lab"}}}
    platform = {"seed": 1, "fidelity": "real",
                "scenario": {"kind": "rotating_platform", "rate_dps": -115, "profile": "square",
                             "square_amplitude_dps": 115, "square_period_s": 6.0}}
    rows = [("hovercraft, full fidelity", *run(a.seconds, hover)),
            ("hovercraft, sensors unread", *run(a.seconds, hover, sensors=False)),
            ("rotating platform", *run(a.seconds, platform))]
    print(f"emulated world, {a.seconds:.0f} s simulated per row, CPU time (goal >= {GOAL:.0f}x real time)")
    print(f"{'configuration':30s} {'real-time factor':>17s} {'vs goal':>8s} {'IMU samples':>12s} {'Cricket':>8s}")
    for name, rtf, n_imu, n_cr in rows:
        print(f"{name:30s} {rtf:16.1f}x {rtf / GOAL:7.2f}x {n_imu:12d} {n_cr:8d}")
    if not a.no_mission:
        whole_mission(rows[0][1])


if __name__ == "__main__":
    main()
