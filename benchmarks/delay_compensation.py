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

The runs go through the sweep engine (``groundstation/sweep``, the runs of ``hover-gs sweep``); the default grid
is ``missions/sweeps/delay_compensation.toml`` (``hover-gs sweep delay_compensation`` writes the same figures
per run into sweep.csv; this script adds the floor and the verdict, also for a sweep's rows:
``--from-sweep runs/<...>/sweep.csv`` prints this table without flying anything).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from groundstation.sweep.figures import (  # noqa: E402  (the study's figures live with the sweep engine)
    CONVERGE_FRACTION, CONVERGE_WITHIN_S, FLOOR_FACTOR, FULL_THRUST_FRACTION, REVERSALS_PER_S_MAX, RPM_MAX,
    TAIL_S, energy_figures, full_thrust_reversals, reference_floor_J, tail_figures, time_staying_below, verdict)

__all__ = ["CONVERGE_FRACTION", "FULL_THRUST_FRACTION", "REVERSALS_PER_S_MAX", "RPM_MAX", "full_thrust_reversals",
           "tail_figures", "time_staying_below"]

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
DURATION_S = 40.0             # long enough that the tail starts 15 s after the issue's 15 s
REFERENCE = ("rest", THESIS_GAINS[0], THESIS_GAINS[1], False)   # start, k1, k2, compensation
REFERENCE_SEEDS = (1, 2, 3)   # the floor is always measured on these, whatever seeds a study flies
SWEEP_SPEC = "delay_compensation"   # missions/sweeps/delay_compensation.toml: this study's grid as a sweep


def study_settings(start: str, k1: float, k2: float, dc: bool, duration: float) -> dict:
    """The sweep settings of one job: the shipped zero-velocity mission with these gains, start, compensation,
    duration and the slow link (``PROFILE``), at real fidelity."""
    out = {f"initial.{k}": float(v) for k, v in STARTS[start].items()}
    out.update(k1=float(k1), k2=float(k2), delay_compensation=bool(dc), duration=float(duration),
               link_profile=PROFILE, fidelity="real")
    return out


def judge(t, energy, rpm, floor_J: float) -> dict:
    """Verdict and figures from the true energy (eq. 2.14) and the commanded RPM per controller step
    (:func:`groundstation.sweep.figures.verdict` of :func:`~groundstation.sweep.figures.energy_figures`)."""
    return verdict(energy_figures(t, energy, rpm), floor_J)


def fly_jobs(jobs, workers: int = 1) -> dict:
    """Fly the jobs (start, k1, k2, seed, compensation, duration) through the sweep engine (the run of
    ``hover-gs sweep``, in ``workers`` processes); job -> its ``delay_compensation`` figures and wall s."""
    from groundstation.sweep.engine import study_figures

    jobs = list(dict.fromkeys(jobs))
    return study_figures([(j, "zero_velocity", study_settings(j[0], j[1], j[2], j[4], j[5]), j[3]) for j in jobs],
                         "delay_compensation", workers)


def _figures(job, fig: dict, floor_J: float) -> dict:
    start, k1, k2, seed, dc, duration = job
    out = verdict(fig, floor_J)
    out.update(start=start, k1=k1, k2=k2, seed=seed, compensation=dc, flips_per_s=fig["flips_per_s"],
               wall_s=fig["wall_s"])
    return out


def _reference_jobs(duration: float):
    return [(REFERENCE[0], REFERENCE[1], REFERENCE[2], sd, REFERENCE[3], duration) for sd in REFERENCE_SEEDS]


def measure_floor(duration: float = DURATION_S) -> float:
    """The noise floor (J) from the reference runs (:data:`REFERENCE` on :data:`REFERENCE_SEEDS`):
    :func:`reference_floor_J`."""
    return reference_floor_J(list(fly_jobs(_reference_jobs(duration)).values()))


def fly(job, floor_J: float) -> dict:
    """One run, (start, k1, k2, seed, compensation, duration), judged against the noise floor ``floor_J``."""
    return _figures(job, fly_jobs([job])[job], floor_J)


def run_study(jobs, processes: int):
    """Fly every job (plus the reference runs) in one sweep, then judge all of them against one floor."""
    ref_jobs = _reference_jobs(jobs[0][5])
    figs = fly_jobs(list(jobs) + ref_jobs, processes)
    floor_J = reference_floor_J([figs[j] for j in ref_jobs])
    return [_figures(j, figs[j], floor_J) for j in jobs], floor_J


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
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--json", action="store_true", help="one JSON object with every run")
    ap.add_argument("--from-sweep", metavar="CSV", help="no runs: the table from the sweep.csv of "
                    "`hover-gs sweep delay_compensation` (the floor from its reference rows)")
    a = ap.parse_args(argv)
    if a.from_sweep:
        try:
            results, floor_J, note = study_from_sweep(a.from_sweep)
        except (OSError, KeyError, ValueError) as exc:
            print(f"delay_compensation: --from-sweep {a.from_sweep}: {exc}", file=sys.stderr)
            return 2
        starts = list(dict.fromkeys(r["start"] for r in results))
        gains = sorted({(r["k1"], r["k2"]) for r in results})
        seeds = sorted({r["seed"] for r in results})
        a.duration = results[0]["duration"]
        print(note)
        return print_study(a, results, floor_J, starts, gains, seeds, len(results), None)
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
    return print_study(a, results, floor_J, starts, gains, seeds, len(jobs), wall)


def study_from_sweep(path: str):
    """(results, floor, a note) from a ``hover-gs sweep delay_compensation`` sweep.csv: each row's
    ``figures.*`` judged against the floor of its reference rows (:data:`REFERENCE` on the
    :data:`REFERENCE_SEEDS` it has)."""
    import csv

    def num(v):
        return None if v == "" else float(v)

    keys = ("initial_J", "t_below_2pct_s", "t_below_5pct_s", "t_below_10pct_s", "energy_15s_pct", "tail_mean_J",
            "tail_max_J", "tail_full_reversals_per_s", "flips_per_s")
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            fig = {k: num(r[f"figures.{k}"]) for k in keys}
            fig["wall_s"] = num(r["wall_time_s"])
            job = (r["start"], float(r["k1"]), float(r["k2"]), int(r["seed"]), r["delay_compensation"] == "True",
                   float(r["settings.duration_s"]))
            rows.append((job, fig))
    if not rows:
        raise ValueError("no runs")
    refs = [fig for (s, k1, k2, sd, dc, _), fig in rows
            if (s, k1, k2, dc) == REFERENCE and sd in REFERENCE_SEEDS]
    if not refs:
        raise ValueError("no reference rows (start rest, k1 1, k2 2.5, compensation off, seeds 1-3)")
    floor_J = reference_floor_J(refs)
    got = sorted({j[3] for j, _ in rows if (j[0], j[1], j[2], j[4]) == REFERENCE and j[3] in REFERENCE_SEEDS})
    note = (f"from {path}: {len(rows)} runs; floor from reference seeds {','.join(map(str, got))}"
            + ("" if len(got) == len(REFERENCE_SEEDS) else f" (the study's: {','.join(map(str, REFERENCE_SEEDS))})"))
    results = []
    for job, fig in rows:
        out = _figures(job, fig, floor_J)
        out["duration"] = job[5]
        results.append(out)
    return results, floor_J, note


def print_study(a, results, floor_J: float, starts, gains, seeds, n_jobs: int, wall) -> int:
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
    if wall is not None:
        print(f"\n{n_jobs} runs (+ reference) in {wall:.1f} s wall ({a.jobs} processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
