"""Delay compensation at real fidelity: the zero-velocity gain sweep of issue 5, with and without, side by side.

Each row flies law 2.16 (``missions/zero_velocity.toml``, gains k1 and k2 = ratio·k1) in lockstep against the
emulated vehicle at real fidelity (sensors, INS, ESC, motor, servo) behind the slowest pairing of Table 5.1
(``f2m-f2m-22k``: Free2Move/Free2Move 2.9/22.0 kbps, 62.8 ms up, 100.0 ms down), once with delay compensation
off and once on, same seed.  The energy is eq. 2.14 of the *true* state (HOVER_SIM_TRUTH).

Three starts:

* ``table6.1`` — Table 6.1's initial state (vx 0.2, vy −0.7 m/s, Ω 6.4 rad/s; 2.64 J), the issue's test.
* ``disturbance`` — a smaller disturbance (vx 0.2 m/s, Ω 2.0 rad/s, vy = −JΩ/(m d) = −0.231 m/s so that
  c = Π + d P_Y = 0; 0.31 J).
* ``rest`` — the origin itself, excited only by the INS's errors: a loop that has lost asymptotic stability
  leaves it by itself.

The verdict (``judge``; docs/delay_compensation.md, "Verdict"), fixed before the study was run and applied
identically to both sides, judges stability of the origin, not of the start:

* ``stable`` — (i) the issue's criterion, the energy falls below 2 % of its start within 15 s and stays below
  (vacuous from rest), (ii) the mean energy of the last 10 s is at the noise floor, and (iii) the last 10 s have
  at most 0.2 full-thrust reversals per second (reversals between runs of the commanded RPM that each reach
  half of 12,000 RPM);
* ``diverges`` — the last 10 s hold more energy on average than the start;
* ``limit cycle`` — anything else.

The noise floor is measured in the same study: twice the largest tail peak of law 2.16 at Table 6.1's gains,
compensation off, from rest, over seeds 1-3 whatever seeds the study flies (``reference_floor_J``).

Columns: ``t10%``/``t2%`` the time from which the energy stays below 10 %/2 % of its start (s), ``tail mJ`` the
mean energy of the last 10 s, ``rev/s`` the tail's full-thrust reversals per second, ``flips/s`` all thrust
direction reversals per second over the run (each reverse→forward costs the ESC's 150 ms brake).

    python benchmarks/delay_compensation.py            # 3 starts, k1 = 1 .. 32 (+ 4/8), seeds 1-3: ~5 min
    python benchmarks/delay_compensation.py --quick    # seed 1, k1 = 1, 4, 8, 32 (+ 4/8): ~1 min
    python benchmarks/delay_compensation.py --start disturbance --gains 4,5,8 --seeds 1,2 --json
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

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

PROFILE = "f2m-f2m-22k"
THESIS_GAINS = (1.0, 2.5)                         # Table 6.1
STARTS = {
    "table6.1": {"x": 0.0, "y": 0.0, "theta": 0.0, "vx": 0.2, "vy": -0.7, "omega": 6.4},
    # c = J*omega + d*m*vy = 0 with m = 2.6 kg, d = 0.32 m, J = 0.096 kg m^2 (Table 4.1, m corrected)
    "disturbance": {"x": 0.0, "y": 0.0, "theta": 0.0, "vx": 0.2, "vy": -0.096 * 2.0 / (2.6 * 0.32),
                    "omega": 2.0},
    # at rest: the origin itself, excited only by the INS's errors (and the reference loop of the floor)
    "rest": {"x": 0.0, "y": 0.0, "theta": 0.0, "vx": 0.0, "vy": 0.0, "omega": 0.0},
}
CONVERGE_FRACTION = 0.02
CONVERGE_WITHIN_S = 15.0
TAIL_S = 10.0                 # the verdict's tail: the last 10 s of the run
DURATION_S = 40.0             # long enough that the tail starts 15 s after the issue's 15 s
RPM_MAX = 12000.0             # [actuators].thrust_rpm_max of the vehicle file (section 4.2.1)
FULL_THRUST_FRACTION = 0.5    # a reversal between runs that each reach half of RPM_MAX (~0.5 N) is a full one
REVERSALS_PER_S_MAX = 0.2     # more full-thrust reversals per second in the tail: a sustained oscillation
FLOOR_FACTOR = 2.0            # the floor: twice the reference loop's tail peak (see reference_floor_J)
REFERENCE = ("rest", THESIS_GAINS[0], THESIS_GAINS[1], False)   # start, k1, k2, compensation
REFERENCE_SEEDS = (1, 2, 3)   # the floor is always measured on these, whatever seeds a study flies


def study_mission(k1: float, k2: float, start: str, seed: int, duration: float):
    """The shipped zero-velocity mission with these gains, start, seed and the slow link."""
    from groundstation.mission import find_mission, load_mission

    m = load_mission(find_mission("zero_velocity"))
    ph = m.phases[0]
    params = dict(ph.params, k1=float(k1), k2=float(k2))
    return dataclasses.replace(m, phases=[dataclasses.replace(ph, params=params)], seed=int(seed),
                               duration=float(duration), link_profile=PROFILE, initial=dict(STARTS[start]),
                               fidelity="real")


def time_staying_below(t, frac, level: float):
    """The time from which ``frac`` stays below ``level`` to the end of the run (None if it ends above)."""
    t_in = None
    for ti, f in zip(reversed(t), reversed(frac)):
        if f >= level:
            break
        t_in = ti
    return t_in


def full_thrust_reversals(rpm) -> int:
    """Thrust reversals between full-thrust runs in a commanded RPM sequence: the sign changes of the nonzero
    RPMs where the run before and the run after each reach ``FULL_THRUST_FRACTION``·``RPM_MAX`` (a delay limit
    cycle of saturated law 2.16 swings the fan from full forward to full reverse; the loop at rest dithers
    around the dead zone at a few thousand RPM and is not counted)."""
    runs = []                    # (sign, peak |rpm|) of each run of one sign, zeros skipped
    for r in rpm:
        if r == 0.0:
            continue
        s = 1 if r > 0 else -1
        if runs and runs[-1][0] == s:
            runs[-1][1] = max(runs[-1][1], abs(r))
        else:
            runs.append([s, abs(r)])
    full = FULL_THRUST_FRACTION * RPM_MAX
    return sum(1 for a, b in zip(runs, runs[1:]) if a[1] >= full and b[1] >= full)


def tail_figures(t, energy, rpm) -> dict:
    """Figures of the last ``TAIL_S`` seconds: energy mean/max (J), full-thrust reversals per second."""
    t_end = t[-1]
    sel = [i for i, ti in enumerate(t) if ti >= t_end - TAIL_S] or [len(t) - 1]
    et = [energy[i] for i in sel]
    span = max(t[sel[-1]] - t[sel[0]], 1e-9)
    return {"tail_mean_J": sum(et) / len(et), "tail_max_J": max(et),
            "tail_full_reversals_per_s": full_thrust_reversals([rpm[i] for i in sel]) / span}


def reference_floor_J(reference_runs) -> float:
    """The noise floor (J): ``FLOOR_FACTOR`` times the largest tail peak of the reference runs — law 2.16 at
    Table 6.1's gains, compensation off, from rest, one run per seed of the study.  From rest that loop only
    ever sees the INS's errors (velocity and Ω noise, the initial alignment) and the dead zone, so its tail
    energy is what the estimator's noise leaves when the loop is doing nothing wrong."""
    return FLOOR_FACTOR * max(r["tail_max_J"] for r in reference_runs)


def judge(t, energy, rpm, floor_J: float) -> dict:
    """Verdict and figures from the true energy (eq. 2.14) and the commanded RPM per controller step.

    * ``diverges``: the tail's mean energy is above the start's;
    * ``stable``: all three of (i) the issue's criterion — the energy falls below 2 % of its start within 15 s
      and stays below (``t_below_2pct_s`` is the time from which it stays there to the end of the run), (ii)
      the tail's mean energy is at the noise floor (≤ ``floor_J``), and (iii) the tail has no sustained
      full-thrust reversal oscillation (≤ ``REVERSALS_PER_S_MAX`` per second);
    * ``limit cycle``: anything else — the loop has lost asymptotic stability (or, never reaching the floor, has
      not shown it), whatever its start.
    (ii) and (iii) do not depend on the start energy: a limit cycle of 0.02 J is one whether the start was
    0.3 J or 2.6 J."""
    e0 = energy[0]
    tail = tail_figures(t, energy, rpm)
    floor_ok = tail["tail_mean_J"] <= floor_J
    rev_ok = tail["tail_full_reversals_per_s"] <= REVERSALS_PER_S_MAX
    out = {"floor_J": floor_J, "initial_J": e0, "at_floor": floor_ok, "no_reversal_cycle": rev_ok}
    if e0 > floor_J:
        frac = [e / e0 for e in energy]
        t2 = time_staying_below(t, frac, CONVERGE_FRACTION)
        i15 = min(range(len(t)), key=lambda i: abs(t[i] - CONVERGE_WITHIN_S))
        issue_ok = t2 is not None and t2 <= CONVERGE_WITHIN_S
        out.update(t_below_2pct_s=t2, energy_15s_pct=100 * frac[i15],
                   t_below_10pct_s=time_staying_below(t, frac, 0.10),
                   t_below_5pct_s=time_staying_below(t, frac, 0.05))
    else:
        # from rest (a start at or below the floor) there is nothing to fall from: (ii) and (iii) decide
        issue_ok = True
        out.update(t_below_2pct_s=None, energy_15s_pct=None, t_below_10pct_s=None, t_below_5pct_s=None)
    if e0 > floor_J and tail["tail_mean_J"] > e0:
        verdict = "diverges"
    elif issue_ok and floor_ok and rev_ok:
        verdict = "stable"
    else:
        verdict = "limit cycle"
    out.update(verdict=verdict, issue_2pct_15s=issue_ok)
    out.update(tail)
    out["tail_mean_pct"] = 100 * tail["tail_mean_J"] / e0 if e0 > floor_J else None
    out["tail_max_pct"] = 100 * tail["tail_max_J"] / e0 if e0 > floor_J else None
    return out


def fly_series(job):
    """One lockstep run: (start, k1, k2, seed, compensation, duration) -> (t, true energy eq. 2.14, commanded
    RPM, wall s), per controller step."""
    start, k1, k2, seed, dc, duration = job
    from groundstation.control.laws import lyapunov_2_14
    from groundstation.control.state import VehicleParams
    from groundstation.runs.lockstep import run_lockstep

    m = study_mission(k1, k2, start, seed, duration)
    p = VehicleParams.from_vehicle(m.vehicle)
    wall = time.perf_counter()
    r = run_lockstep(m, delay_compensation=dc, link_profile=m.link_profile)
    wall = time.perf_counter() - wall
    t, e, rpm = [], [], []
    for row in r.rows:
        if math.isnan(row["vx"]):
            continue
        t.append(row["t"])
        e.append(lyapunov_2_14(p.m * row["vx"], p.m * row["vy"], p.J * row["omega"], p))   # eq. 2.14
        rpm.append(row["thrust_rpm"])
    return t, e, rpm, wall


def _figures(job, series, floor_J: float) -> dict:
    start, k1, k2, seed, dc, duration = job
    t, e, rpm, wall = series
    nz = [r for r in rpm if r != 0.0]
    flips = sum(1 for a, b in zip(nz, nz[1:]) if (a > 0) != (b > 0))
    out = judge(t, e, rpm, floor_J)
    out.update(start=start, k1=k1, k2=k2, seed=seed, compensation=dc, flips_per_s=flips / duration, wall_s=wall)
    return out


def measure_floor(duration: float = DURATION_S) -> float:
    """The noise floor (J) from the reference runs (:data:`REFERENCE` on :data:`REFERENCE_SEEDS`):
    :func:`reference_floor_J`."""
    refs = [tail_figures(*fly_series((REFERENCE[0], REFERENCE[1], REFERENCE[2], sd, REFERENCE[3], duration))[:3])
            for sd in REFERENCE_SEEDS]
    return reference_floor_J(refs)


def fly(job, floor_J: float) -> dict:
    """One run, (start, k1, k2, seed, compensation, duration), judged against the noise floor ``floor_J``."""
    return _figures(job, fly_series(job), floor_J)


def _fly_unjudged(job):
    t, e, rpm, wall = fly_series(job)
    return job, (t, e, rpm, wall)


def run_study(jobs, processes: int):
    """Fly every job (plus the reference runs), then judge all of them against one floor."""
    ref_jobs = [(REFERENCE[0], REFERENCE[1], REFERENCE[2], sd, REFERENCE[3], jobs[0][5]) for sd in REFERENCE_SEEDS]
    todo = list(dict.fromkeys(list(jobs) + ref_jobs))
    if processes > 1:
        with ProcessPoolExecutor(processes) as ex:
            series = dict(ex.map(_fly_unjudged, todo))
    else:
        series = dict(_fly_unjudged(j) for j in todo)
    refs = [tail_figures(*series[j][:3]) for j in ref_jobs]
    floor_J = reference_floor_J(refs)
    results = [_figures(j, series[j], floor_J) for j in jobs]
    return results, floor_J


def largest_stable(results, start: str, dc: bool, seeds, ratio: float):
    """The largest k1 of the k2 = ratio·k1 line below which every gain is stable on every seed (None if the
    smallest is not); and whether that is every gain tried."""
    by = {(r["start"], r["k1"], r["k2"], r["seed"], r["compensation"]): r for r in results}
    line = sorted({r["k1"] for r in results if r["start"] == start and r["k2"] == ratio * r["k1"]})
    largest = None
    for k1 in line:
        if not all(by[(start, k1, ratio * k1, sd, dc)]["verdict"] == "stable" for sd in seeds):
            break
        largest = k1
    return largest, (largest is not None and largest == line[-1])


def parse_list(text: str, kind=float) -> list:
    return [kind(x) for x in text.split(",") if x.strip()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--start", choices=[*STARTS, "all"], default="all")
    ap.add_argument("--gains", default="1,2,4,5,8,16,32", help="k1 values (kg/s), k2 = ratio·k1")
    ap.add_argument("--ratio", type=float, default=2.5, help="k2/k1 (Table 6.1: 2.5)")
    ap.add_argument("--no-issue-pair", dest="issue_pair", action="store_false",
                    help="leave out the issue's k1 = 4, k2 = 8")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--duration", type=float, default=DURATION_S)
    ap.add_argument("--quick", action="store_true", help="seed 1, k1 = 1, 4, 8, 32 (and 4/8)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--json", action="store_true", help="one JSON object with every run")
    a = ap.parse_args(argv)
    if a.quick:
        a.gains, a.seeds = "1,4,8,32", "1"
    try:
        gains = [(k, a.ratio * k) for k in parse_list(a.gains)]
        seeds = parse_list(a.seeds, int)
    except ValueError as exc:
        print(f"delay_compensation: bad --gains/--seeds: {exc}", file=sys.stderr)
        return 2
    if (not gains or not seeds or any(k <= 0 for k, _ in gains)
            or a.duration < CONVERGE_WITHIN_S + TAIL_S):
        print(f"delay_compensation: need positive gains, a seed, and --duration >= "
              f"{CONVERGE_WITHIN_S + TAIL_S:g} s", file=sys.stderr)
        return 2
    if a.issue_pair and (4.0, 8.0) not in gains:
        gains.append((4.0, 8.0))
    if THESIS_GAINS not in gains:
        gains.insert(0, THESIS_GAINS)
    starts = list(STARTS) if a.start == "all" else [a.start]
    jobs = [(s, k1, k2, seed, dc, a.duration) for s in starts for (k1, k2) in gains for seed in seeds
            for dc in (False, True)]
    wall = time.perf_counter()
    results, floor_J = run_study(jobs, a.jobs)
    wall = time.perf_counter() - wall
    if a.json:
        print(json.dumps({"profile": PROFILE, "floor_J": floor_J, "runs": results, "wall_s": wall}, indent=1))
        return 0
    by = {(r["start"], r["k1"], r["k2"], r["seed"], r["compensation"]): r for r in results}

    def cell(r):
        t2 = "  -  " if r["t_below_2pct_s"] is None else f"{r['t_below_2pct_s']:5.2f}"
        t10 = "  -  " if r["t_below_10pct_s"] is None else f"{r['t_below_10pct_s']:5.2f}"
        return (f"{r['verdict']:<11} {t10} {t2} {1e3 * r['tail_mean_J']:7.2f} "
                f"{r['tail_full_reversals_per_s']:4.1f} {r['flips_per_s']:4.1f}")

    print(f"law 2.16, real fidelity, link {PROFILE}, {a.duration:g} s; energy eq. 2.14 of the true state")
    print(f"noise floor {1e3 * floor_J:.2f} mJ = {FLOOR_FACTOR:g} x the tail peak of law 2.16 at Table 6.1's gains "
          f"from rest, compensation off (seeds {','.join(map(str, REFERENCE_SEEDS))})")
    head = "verdict       t10%   t2%  tail mJ  rev/s flips/s"
    for s in starts:
        e0 = next(r["initial_J"] for r in results if r["start"] == s)
        print(f"\nstart {s} (E0 = {e0:.3f} J)")
        print(f"{'k1':>5} {'k2':>6} {'seed':>4} | off: {head} | on: {head}")
        for (k1, k2) in sorted(gains):
            for seed in seeds:
                off, on = by[(s, k1, k2, seed, False)], by[(s, k1, k2, seed, True)]
                print(f"{k1:5.1f} {k2:6.1f} {seed:4d} | {cell(off)} | {cell(on)}")
        for dc in (False, True):
            largest, every = largest_stable(results, s, dc, seeds, a.ratio)
            lab = "on " if dc else "off"
            txt = "none" if largest is None else f"k1 = {largest:g}, k2 = {a.ratio * largest:g}"
            print(f"  largest stable gain, compensation {lab}: {txt}{' (every gain tried)' if every else ''}")
    print(f"\n{len(jobs)} runs (+ reference) in {wall:.1f} s wall ({a.jobs} processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
