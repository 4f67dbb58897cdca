"""The allocator's thrust-direction rules side by side at real fidelity (issue 5; docs/control.md, "Allocation:
thrust direction").  A script:

    python benchmarks/allocation_direction.py                      # every shipped mission, seeds 1-3
    python benchmarks/allocation_direction.py --missions spin,zero_velocity --seeds 1 --json

Each shipped mission (``missions/*.toml``) is flown in lockstep (``run_lockstep``: emulated sensors, INS, the
mission's link profile, ESC, motor and servo) once per direction rule and seed, with the mission's own seed
replaced by the study's (so "seed 1" is the same noise for every rule).  The rule is selected through the
``HOVER_GS_ALLOC_DIRECTION`` environment variable that ``Allocator.from_vehicle`` reads.

Figures per run, all from the *true* state (HOVER_SIM_TRUTH) at the controller steps:

* every mission: ``flips_per_s`` (thrust-direction reversals per second: sign changes of the commanded RPM)
  and ``brake_s_per_s`` (the share of the time the ESC is braking: 150 ms per reverse→forward reversal);
* ``zero_velocity`` / ``default``-like stop missions: the energy of eq. 2.14 at the end (% of its start) and
  the time from which it stays below 2 % (s);
* ``forward_velocity`` / ``reverse_velocity``: mean Vx over the last 30 % against P̄x/m (error %);
* ``spin``: mean Ω over the last 30 % against Π̄/J (error %), mean |Vx|, |Vy|;
* heading missions: the final heading error (deg, mean of the last 25 steps) and whether it is within the
  acceptance band (tolerance + 2° INS allowance for bang-bang and smooth; for proportional, the ideal twin's
  steady-state error + 2°), and the rms heading error over the last 30 % (a limit cycle's final error is
  wherever the cycle happens to be at the end; the rms is not);
* ``waypoints``: how many waypoints the true track came within 0.2 m of, in order, before the goto phase ended,
  and the final distance to the last one.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from groundstation.control.laws import lyapunov_2_14  # noqa: E402  (after the path: run from a checkout)
from groundstation.control.state import VehicleParams  # noqa: E402
from groundstation.geometry import wrap_angle  # noqa: E402

ENV = "HOVER_GS_ALLOC_DIRECTION"
RULES = ("hysteresis", "best")
ESC_BRAKE_S = 0.150                   # §4.2.1, the ESC block of §6.1.1
INS_ALLOWANCE_DEG = 2.0               # as tests/acceptance/test_real_fidelity.py
WAYPOINT_REACH_M = 0.2


def shipped_missions() -> list[str]:
    return sorted(p.stem for p in (ROOT / "missions").glob("*.toml"))


def reversals(rpm: list[float]) -> tuple[int, int]:
    """(reversals, reverse→forward reversals) of a commanded RPM sequence, zeros skipped."""
    nz = [r for r in rpm if r != 0.0]
    rev = sum(1 for a, b in zip(nz, nz[1:]) if (a > 0) != (b > 0))
    r2f = sum(1 for a, b in zip(nz, nz[1:]) if a < 0 < b)
    return rev, r2f


def heading_band_deg(mission) -> float:
    p = mission.phases[-1].params
    if p.get("variant") == "proportional":
        from groundstation.runs.driver import simulate_ideal_rows

        ideal = simulate_ideal_rows(mission)
        err = abs(sum(math.degrees(wrap_angle(r["theta"] - p["heading"])) for r in ideal[-25:]) / 25)
        return max(p["tolerance_deg"], err) + INS_ALLOWANCE_DEG
    return p.get("tolerance_deg", 1.0) + INS_ALLOWANCE_DEG


def figures(mission, rows) -> dict:
    """The figures of one run (see the module docstring)."""
    rows = [r for r in rows if math.isfinite(r["vx"])]
    vp = VehicleParams.from_vehicle(mission.vehicle)
    dur = float(mission.duration)
    rev, r2f = reversals([r["thrust_rpm"] for r in rows])
    out = {"flips_per_s": rev / dur, "brake_s_per_s": r2f * ESC_BRAKE_S / dur}
    n = len(rows)
    tail = rows[int(0.7 * n):]

    def mean(key, rs=tail):
        return sum(r[key] for r in rs) / len(rs)

    laws = {ph.law for ph in mission.phases}
    last = mission.phases[-1]
    if "goto" in laws:
        goto = mission.phases[0]
        wps = goto.params["waypoints"]
        t_end = float(goto.until) if not isinstance(goto.until, str) else dur
        k = 0
        for r in rows:
            if r["t"] >= t_end or k >= len(wps):
                break
            if math.hypot(r["x"] - wps[k][0], r["y"] - wps[k][1]) < WAYPOINT_REACH_M:
                k += 1
        out["waypoints_reached"] = k
        out["waypoints"] = len(wps)
        out["final_dist_m"] = math.hypot(rows[-1]["x"] - wps[-1][0], rows[-1]["y"] - wps[-1][1])
    elif last.law == "heading":
        target = last.params["heading"]
        err = sum(math.degrees(wrap_angle(r["theta"] - target)) for r in rows[-25:]) / 25
        band = heading_band_deg(mission)
        tail_err = [math.degrees(wrap_angle(r["theta"] - target)) for r in tail]
        rms = math.sqrt(sum(e * e for e in tail_err) / len(tail_err))
        out.update(final_error_deg=err, band_deg=band, within=abs(err) <= band, rms_tail_deg=rms)
    elif last.law == "zero_velocity":
        e = [lyapunov_2_14(vp.m * r["vx"], vp.m * r["vy"], vp.J * r["omega"], vp) for r in rows]   # eq. 2.14
        t2 = None
        for r, ei in zip(reversed(rows), reversed(e)):
            if ei >= 0.02 * e[0]:
                break
            t2 = r["t"]
        out.update(energy_end_pct=100 * sum(e[-25:]) / 25 / e[0], t_below_2pct_s=t2)
    elif last.law == "constant_px":
        p = last.params
        ref = p["px"] / vp.m if "px" in p else p["vx"]
        out.update(vx_mean=mean("vx"), vx_ref=ref, vx_err_pct=100 * (mean("vx") - ref) / abs(ref),
                   vy_mean=mean("vy"), omega_mean=mean("omega"))
    elif last.law == "constant_pi":
        p = last.params
        ref = p["pi"] / vp.J if "pi" in p else p["omega"]
        out.update(omega_mean=mean("omega"), omega_ref=ref, omega_err_pct=100 * (mean("omega") - ref) / abs(ref),
                   vx_abs=abs(mean("vx")), vy_abs=abs(mean("vy")))
    return out


def fly(job) -> dict:
    """One lockstep run: (mission name, rule, seed) -> figures."""
    name, rule, seed = job
    os.environ[ENV] = rule
    from groundstation.mission import find_mission, load_mission
    from groundstation.runs.lockstep import run_lockstep

    m = load_mission(find_mission(name))
    m = dataclasses.replace(m, seed=int(seed), fidelity="real")
    wall = time.perf_counter()
    res = run_lockstep(m, delay_compensation=bool(m.control.get("delay_compensation")),
                       link_profile=m.link_profile)
    out = figures(m, res.rows)
    out.update(mission=name, rule=rule, seed=seed, wall_s=time.perf_counter() - wall)
    return out


def cell(r: dict) -> str:
    """The mission's headline figure, then the reversal rate."""
    if "waypoints_reached" in r:
        head = f"{r['waypoints_reached']}/{r['waypoints']} wp, end {r['final_dist_m']:.2f} m"
    elif "final_error_deg" in r:
        head = (f"{r['final_error_deg']:+.1f}°{'' if r['within'] else ' (out)'}, rms {r['rms_tail_deg']:.1f}°")
    elif "energy_end_pct" in r:
        t2 = "—" if r["t_below_2pct_s"] is None else f"{r['t_below_2pct_s']:.2f} s"
        head = f"E {r['energy_end_pct']:.2f} %, t2% {t2}"
    elif "vx_err_pct" in r:
        head = f"Vx {r['vx_err_pct']:+.1f} %"
    elif "omega_err_pct" in r:
        head = f"Ω {r['omega_err_pct']:+.1f} %, |Vy| {r['vy_abs']:.2f}"
    else:
        head = "—"
    return f"{head}; {r['flips_per_s']:.2f} rev/s"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--missions", default="", help="comma-separated names (default: every shipped mission)")
    ap.add_argument("--rules", default=",".join(RULES))
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    names = [s for s in a.missions.split(",") if s] or shipped_missions()
    rules = [s for s in a.rules.split(",") if s]
    try:
        seeds = [int(s) for s in a.seeds.split(",") if s]
    except ValueError as exc:
        print(f"allocation_direction: bad --seeds: {exc}", file=sys.stderr)
        return 2
    from groundstation.control.allocation import DIRECTIONS

    bad = [r for r in rules if r not in DIRECTIONS] + [n for n in names if n not in shipped_missions()]
    if bad or not seeds:
        print(f"allocation_direction: unknown rule/mission {bad} or no seed", file=sys.stderr)
        return 2
    jobs = [(n, r, s) for n in names for s in seeds for r in rules]
    wall = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            results = list(ex.map(fly, jobs))
    else:
        results = [fly(j) for j in jobs]
    wall = time.perf_counter() - wall
    if a.json:
        print(json.dumps({"runs": results, "wall_s": wall}, indent=1))
        return 0
    by = {(r["mission"], r["rule"], r["seed"]): r for r in results}
    print("| mission | seed | " + " | ".join(rules) + " |")
    print("|---|---|" + "---|" * len(rules))
    for n in names:
        for s in seeds:
            print(f"| {n} | {s} | " + " | ".join(cell(by[(n, r, s)]) for r in rules) + " |")
    print(f"\n{len(jobs)} runs in {wall:.1f} s wall ({a.jobs} processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
