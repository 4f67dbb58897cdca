"""Control at real fidelity, issue 18: each goal's figure over seeds 1-10 on both links, before and after.

Not a test: ``python benchmarks/bench_control.py [--seeds 1-10] [--goals turn,waypoints,stop] [--jobs 2]``.
Every run is a lockstep run at real fidelity (emulated sensors, INS, servo, ESC, motor lag, the link shaper)
against the emulated vehicle; all figures are on the *true* state (HOVER_SIM_TRUTH).  Two links:

* ``thesis-sim`` — the thesis simulator's delay chains (40 ms up, 36 ms down), with the mission's own
  ``[control]`` (delay compensation and estimator);
* ``f2m-f2m-22k`` — the slowest pairing of Table 5.1 (Free2Move/Free2Move 2.9/22.0 kbps, 62.8 ms up,
  100 ms down), delay compensation on.

Each goal flies a ``before`` setting (what the issue measured: our laws as shipped before issue 18) and an
``after`` setting (the mission that answers the goal), side by side in the same run:

* ``turn`` — 180° from rest.  before: the smooth heading law with the shipped mission's parameters
  (``heading_rest_smooth`` with θ̄ = π; k 1, ω 1.5) and with ``omega = 3`` (the issue's two figures);
  after: ``missions/turn_fast.toml``.  Figures: the first time within 1° (s); over the 10 s from the goal's
  time (3.2 s on thesis-sim, 1.5 × 3.2 = 4.8 s on f2m), the rms and largest |error| (deg) and the mode switches
  (chatter).  Goal: ≤ 3.2 s, ≤ 0.5° rms, ≤ 1° worst, no switches; on f2m all within 1.5×.
* ``waypoints`` — ``missions/waypoints.toml`` (the 2 m square, then home): the largest of the closest approaches
  to the corners (m) and the time home is first within 0.1 m (s) (:func:`leg_metrics`, in order).
  Goal: every corner within 0.1 m, home within 60 s.
* ``stop`` — Table 6.1's state.  before: ``missions/zero_velocity.toml`` (law 2.16, Table 6.1's gains); after:
  the stop mission when there is one.  Figures: the time from which the energy (eq. 2.14) stays below 0.1 % of
  its start (s); the largest |Ω| (rad/s) and |v| (m/s) over the last 0.5 s of 20 s.  Goal: ≤ 12 s, < 0.02 rad/s,
  < 0.01 m/s.

Printed per goal, link and setting: each figure's median and worst over the seeds, beside the goal, and how many
seeds meet every part of it.  "inf" = never (not within 1°, not home, not below 0.1 %).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

LINKS = (("thesis-sim", None), ("f2m-f2m-22k", True))     # (profile, delay compensation: None = the mission's)
SLOW_LINK_FACTOR = 1.5                                    # "the same within 1.5x" on f2m-f2m-22k
TURN_GOAL = {"time_s": 3.2, "rms_deg": 0.5, "worst_deg": 1.0, "switches": 0}
TURN_HOLD_S = 10.0
TURN_DURATION_S = 4.8 + TURN_HOLD_S                       # the slow link's window ends at 14.8 s
WAYPOINT_GOAL = {"corner_m": 0.1, "home_s": 60.0}
STOP_GOAL = {"t_0p1pct_s": 12.0, "omega_end": 0.02, "v_end": 0.01}
STOP_DURATION_S = 20.0
ENERGY_FRACTION = 1e-3


def _mission(name: str):
    from groundstation.mission import find_mission, load_mission

    return dataclasses.replace(load_mission(find_mission(name)), fidelity="real")


def setting_mission(goal: str, setting: str, seed: int, profile: str, dc):
    """The mission a (goal, setting) flies on ``seed`` over ``profile`` (``dc``: delay compensation, or None
    for the mission's own)."""
    if goal == "turn":
        if setting == "after":
            m = _mission("turn_fast")
        else:
            m = _mission("heading_rest_smooth")
            p0 = m.phases[0]
            params = dict(p0.params, heading=math.pi)
            if setting == "before_omega3":
                params["omega"] = 3.0
            m = dataclasses.replace(m, phases=[dataclasses.replace(p0, params=params)])
        m = dataclasses.replace(m, duration=TURN_DURATION_S)
    elif goal == "waypoints":
        m = _mission(AFTER.get("waypoints") if setting == "after" else "waypoints")
    elif goal == "stop":
        m = _mission(AFTER.get("stop") if setting == "after" else "zero_velocity")
        m = dataclasses.replace(m, duration=STOP_DURATION_S)
    else:
        raise ValueError(goal)
    control = dict(m.control)
    if dc is not None:
        control["delay_compensation"] = bool(dc)
    return dataclasses.replace(m, seed=int(seed), link_profile=profile, control=control)


# The missions of the "after" settings (goal -> mission name); a goal without one has no "after" row.
AFTER = {"turn": "turn_fast", "stop": "stop_terminal"}
SETTINGS = {"turn": ("before", "before_omega3", "after"), "waypoints": ("before", "after"),
            "stop": ("before", "after")}


def turn_figures(rows, target: float, t_goal: float) -> dict:
    t = np.array([r["t"] for r in rows])
    err = np.degrees(np.remainder(np.array([r["theta"] for r in rows]) - target + math.pi, 2 * math.pi) - math.pi)
    inside = np.flatnonzero(np.abs(err) <= 1.0)
    sel = (t >= t_goal) & (t <= t_goal + TURN_HOLD_S)
    modes = [r["mode"] for r in rows]
    sw = sum(1 for i in range(1, len(modes)) if sel[i] and modes[i] != modes[i - 1])
    est = np.degrees(np.remainder(np.array([r["est_theta"] for r in rows]) - np.array([r["theta"] for r in rows])
                                  + math.pi, 2 * math.pi) - math.pi)
    return {"time_s": float(t[inside[0]]) if len(inside) else math.inf,
            "rms_deg": float(np.sqrt(np.mean(err[sel] ** 2))), "worst_deg": float(np.max(np.abs(err[sel]))),
            "switches": float(sw), "est_rms_deg": float(np.sqrt(np.mean(est[sel] ** 2)))}


def waypoint_figures(rows, phase) -> dict:
    from groundstation.telemetry.metrics import leg_metrics
    from groundstation.telemetry.trace import as_trace

    wps = phase.params["waypoints"]
    legs = leg_metrics(as_trace(rows), 0.0, float(phase.until) if phase.until != "end" else math.inf, wps,
                       WAYPOINT_GOAL["corner_m"])
    closest = [lg["closest_m"] for lg in legs[:len(wps) - 1]]
    closest += [math.inf] * (len(wps) - 1 - len(closest))
    home = legs[-1]["t_reached_s"] if len(legs) == len(wps) and legs[-1]["reached"] else None
    return {"corner_m": max(closest), "home_s": math.inf if home is None else float(home)}


def stop_figures(rows, m: float, J: float) -> dict:
    t = np.array([r["t"] for r in rows])
    vx, vy, om = (np.array([r[c] for r in rows]) for c in ("vx", "vy", "omega"))
    E = 0.5 * m * (vx ** 2 + vy ** 2) + 0.5 * J * om ** 2
    above = np.flatnonzero(E > ENERGY_FRACTION * E[0])
    if len(above) == 0:
        t01 = 0.0
    elif above[-1] == len(E) - 1:
        t01 = math.inf
    else:
        t01 = float(t[above[-1] + 1])
    end = t >= t[-1] - 0.5
    return {"t_0p1pct_s": t01, "omega_end": float(np.max(np.abs(om[end]))),
            "v_end": float(np.max(np.hypot(vx, vy)[end]))}


def fly(task):
    """One lockstep run: task = (goal, setting, seed, profile, dc) -> (task, figures)."""
    from groundstation.runs.lockstep import run_lockstep

    goal, setting, seed, profile, dc = task
    m = setting_mission(goal, setting, seed, profile, dc)
    res = run_lockstep(m, delay_compensation=bool(m.control.get("delay_compensation")), link_profile=profile)
    rows = [r for r in res.rows if math.isfinite(r["vx"])]
    if goal == "turn":
        factor = 1.0 if profile == LINKS[0][0] else SLOW_LINK_FACTOR
        return task, turn_figures(rows, m.phases[0].params["heading"], TURN_GOAL["time_s"] * factor)
    if goal == "waypoints":
        return task, waypoint_figures(rows, m.phases[0])
    body = m.vehicle.get("body", {})
    return task, stop_figures(rows, float(body.get("mass_kg", 2.6)), float(body.get("inertia_kgm2", 0.096)))


def goal_for(goal: str, profile: str) -> dict:
    if goal == "turn":
        f = 1.0 if profile == LINKS[0][0] else SLOW_LINK_FACTOR
        return {k: v * f for k, v in TURN_GOAL.items()}
    return WAYPOINT_GOAL if goal == "waypoints" else STOP_GOAL


def meets(goal: str, fig: dict, want: dict) -> bool:
    return all(fig[k] <= v for k, v in want.items())


def _fmt(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:.3g}" if abs(v) < 0.1 else f"{v:.2f}"


def report(goal: str, results: dict, seeds, per_seed: bool = False) -> None:
    for profile, _dc in LINKS:
        want = goal_for(goal, profile)
        print(f"## {goal} on {profile}: goal " + ", ".join(f"{k} <= {_fmt(v)}" for k, v in want.items()))
        for setting in SETTINGS[goal]:
            figs = [results.get((goal, setting, s, profile)) for s in seeds]
            figs = [f for f in figs if f is not None]
            if not figs:
                continue
            cells = []
            for k in figs[0]:
                vals = np.array([f[k] for f in figs], float)
                cells.append(f"{k} {_fmt(float(np.median(vals)))} / {_fmt(float(np.max(vals)))}")
            ok = sum(1 for f in figs if meets(goal, f, want))
            print(f"  {setting:14s} (median / worst)  " + " | ".join(cells) + f" | meet the goal: {ok}/{len(figs)}")
            if per_seed:
                for s in seeds:
                    f = results.get((goal, setting, s, profile))
                    if f is not None:
                        print(f"    seed {s:3d}: " + " ".join(f"{k} {_fmt(v)}" for k, v in f.items())
                              + ("" if meets(goal, f, want) else "  (misses)"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-10", help="seeds: '1-10' or '1,2,3' (default 1-10)")
    ap.add_argument("--goals", default="turn,waypoints,stop")
    ap.add_argument("--settings", default=None, help="only these settings (e.g. 'after')")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--per-seed", action="store_true", help="also print every seed's figures")
    a = ap.parse_args(argv)
    if "-" in a.seeds:
        lo, hi = (int(x) for x in a.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(x) for x in a.seeds.split(",")]
    goals = a.goals.split(",")
    only = set(a.settings.split(",")) if a.settings else None
    tasks = [(g, st, s, prof, dc) for g in goals for st in SETTINGS[g]
             if (st != "after" or g in AFTER) and (only is None or st in only)
             for prof, dc in LINKS for s in seeds]
    results = {}
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for (g, st, s, prof, _dc), fig in ex.map(fly, tasks):
            results[(g, st, s, prof)] = fig
    print(f"# seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}), lockstep, real fidelity, truth figures")
    for g in goals:
        report(g, results, seeds, a.per_seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
