"""The allocator's thrust-direction rules side by side at real fidelity (issue 5; docs/control.md, "Allocation:
thrust direction").  A script:

    python benchmarks/allocation_direction.py                      # every shipped mission, seeds 1-3
    python benchmarks/allocation_direction.py --missions spin,zero_velocity --seeds 1 --json

Each shipped mission (``missions/*.toml``) is flown in lockstep (``run_lockstep``: emulated sensors, INS, the
mission's link profile, ESC, motor and servo) once per direction rule and seed, with the mission's own seed
replaced by the study's (so "seed 1" is the same noise for every rule).  The rule is the mission's
``[control].allocation_direction`` (``hover-gs sim --alloc-direction``; it takes precedence over the
``HOVER_GS_ALLOC_DIRECTION`` environment variable).  The runs go through the sweep engine (``groundstation/sweep``,
the runs of ``hover-gs sweep``); the default grid is ``missions/sweeps/allocation_direction.toml``, and the figures
are the sweep's ``allocation_direction`` figure set (``hover-gs sweep allocation_direction`` writes them per run).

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
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

RULES = ("hysteresis", "best")
SWEEP_SPEC = "allocation_direction"   # missions/sweeps/allocation_direction.toml: this study's grid as a sweep


def shipped_missions() -> list[str]:
    return sorted(p.stem for p in (ROOT / "missions").glob("*.toml"))


def fly_jobs(jobs, workers: int = 1) -> list[dict]:
    """Fly the jobs (mission name, rule, seed) through the sweep engine (the runs of ``hover-gs sweep``, in
    ``workers`` processes): each at real fidelity, the rule as the mission's ``allocation_direction``, with the
    ``allocation_direction`` figures (groundstation/sweep/figures.py)."""
    from groundstation.sweep.engine import study_figures

    jobs = list(jobs)
    figs = study_figures([(j, j[0], {"fidelity": "real", "alloc_direction": j[1]}, j[2]) for j in jobs],
                         "allocation_direction", workers)
    return [dict(figs[j], mission=j[0], rule=j[1], seed=j[2]) for j in jobs]


def fly(job) -> dict:
    """One lockstep run: (mission name, rule, seed) -> figures."""
    return fly_jobs([job])[0]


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
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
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
    results = fly_jobs(jobs, a.jobs)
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
