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
  after: ``missions/turn_fast.toml`` (a still phase, then the turn: the figures count from the turn phase's
  start, the run lasts that much longer).  Figures: the first time within 1° (s); over the 10 s from the goal's
  time (3.2 s on thesis-sim, 1.5 × 3.2 = 4.8 s on f2m), the rms and largest |error| (deg) and the mode switches
  (chatter).  Goal: ≤ 3.2 s, ≤ 0.5° rms, ≤ 1° worst, no switches; on f2m all within 1.5×.
* ``waypoints`` — before: ``missions/waypoints.toml`` (the 2 m square, then home); after:
  ``missions/waypoints_fast.toml`` (the same square with our goto settings of issue 18).  Figures: the largest of
  the closest approaches to the corners (m) and the time home is first within 0.1 m (s) (:func:`leg_metrics`,
  in order).
  Goal: every corner within 0.1 m, home within 60 s.
* ``stop`` — Table 6.1's state.  before: ``missions/zero_velocity.toml`` (law 2.16, Table 6.1's gains); after:
  the stop mission when there is one.  Figures: the time from which the energy (eq. 2.14) stays below 0.1 % of
  its start (s); the largest |Ω| (rad/s) and |v| (m/s) over the last 0.5 s of 20 s.  Goal: ≤ 12 s, < 0.02 rad/s,
  < 0.01 m/s.

Printed per goal, link and setting: each figure's median and worst over the seeds, beside the goal, and how many
seeds meet every part of it.  "inf" = never (not within 1°, not home, not below 0.1 %).

The runs go through the sweep engine (``groundstation/sweep``, the runs of ``hover-gs sweep``) with its
``control_goals`` figure set (groundstation/sweep/figures.py, the one home of these figures).
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from groundstation.sweep.figures import (  # noqa: E402  (the goals' figures live with the sweep engine)
    SLOW_LINK_FACTOR, STOP_GOAL, TURN_GOAL, TURN_HOLD_S, WAYPOINT_GOAL)

LINKS = (("thesis-sim", None), ("f2m-f2m-22k", True))     # (profile, delay compensation: None = the mission's)
TURN_DURATION_S = 4.8 + TURN_HOLD_S                       # the slow link's window ends at 14.8 s
STOP_DURATION_S = 20.0
__all__ = ["SLOW_LINK_FACTOR", "STOP_GOAL", "TURN_GOAL", "WAYPOINT_GOAL"]

# The missions of the "after" settings (goal -> mission name); a goal without one has no "after" row.
AFTER = {"turn": "turn_fast", "waypoints": "waypoints_fast", "stop": "stop_terminal"}
SETTINGS = {"turn": ("before", "before_omega3", "after"), "waypoints": ("before", "after"),
            "stop": ("before", "after")}


def turn_start_s(name: str) -> float:
    """When the turn of mission ``name`` starts (s): 0, or the end of the still phases before it (turn_fast's
    INS alignment); the turn's figures count from there (:func:`groundstation.sweep.figures.turn_phase`)."""
    from groundstation.mission import find_mission, load_mission
    from groundstation.sweep.figures import turn_phase

    return turn_phase(load_mission(find_mission(name)))[1] or 0.0


def setting_of(goal: str, setting: str, profile: str, dc) -> tuple[str, dict]:
    """The mission a (goal, setting) flies over ``profile`` (``dc``: delay compensation, or None for the
    mission's own) and the sweep settings that make it, at real fidelity."""
    settings = {"fidelity": "real", "link_profile": profile}
    if dc is not None:
        settings["delay_compensation"] = bool(dc)
    if goal == "turn":
        if setting == "after":
            name = AFTER["turn"]
        else:
            name = "heading_rest_smooth"
            settings["phase[0].heading"] = math.pi
            if setting == "before_omega3":
                settings["phase[0].omega"] = 3.0
        settings["duration"] = TURN_DURATION_S + turn_start_s(name)
    elif goal == "waypoints":
        name = AFTER.get("waypoints") if setting == "after" else "waypoints"
    elif goal == "stop":
        name = AFTER.get("stop") if setting == "after" else "zero_velocity"
        settings["duration"] = STOP_DURATION_S
    else:
        raise ValueError(goal)
    return name, settings


def fly_tasks(tasks, workers: int = 1) -> list:
    """Fly the tasks (goal, setting, seed, profile, dc) through the sweep engine (the runs of ``hover-gs sweep``,
    in ``workers`` processes) with the ``control_goals`` figures; [(task, figures)] in order."""
    from groundstation.sweep.engine import study_figures

    jobs = [(t, *setting_of(t[0], t[1], t[3], t[4]), t[2]) for t in tasks]
    figs = study_figures(jobs, "control_goals", workers)
    return [(t, {k: v for k, v in figs[t].items() if k != "wall_s"}) for t in tasks]


def fly(task):
    """One lockstep run: task = (goal, setting, seed, profile, dc) -> (task, figures)."""
    return fly_tasks([task])[0]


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
    ap.add_argument("--turn-mission", default=AFTER["turn"],
                    help="the turn's 'after' mission (default turn_fast; e.g. turn_fast_wide, docs/control.md)")
    a = ap.parse_args(argv)
    AFTER["turn"] = a.turn_mission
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
    for (g, st, s, prof, _dc), fig in fly_tasks(tasks, a.jobs):
        results[(g, st, s, prof)] = fig
    print(f"# seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}), lockstep, real fidelity, truth figures")
    for g in goals:
        report(g, results, seeds, a.per_seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
