"""The turn's heading information (issue 18, goal 1; docs/control.md, "Sixth round (branch turn9)").

Not a test: ``python benchmarks/turn_heading_bound.py [--mission turn_fast] [--seeds 21-60]
[--link thesis-sim] [--set KEY=VALUE ...] [--json FILE]``.

Flies the mission (lockstep, real fidelity, the sweep engine's settings syntax for ``--set``) on each seed and
records, at every controller step, the range EKF's own heading variance P[θ,θ] beside the trace's estimated and
true heading.  Over the turn goal's hold window (the 10 s from 3.2 s after the turn's start on thesis-sim, 4.8 s
on the slow links) it prints per seed: the truth's hold rms and worst error (the goal's figures), the estimate's
rms heading error, the filter's predicted σ over the window (the rms of √P), and the window's mean normalised
error squared e²/P (NEES of the heading, 1 for a consistent filter).  Then over the seeds:

* the consistency check: mean NEES, and the ratio of the seeds' mean squared estimate error to the mean of P
  (both 1 for a consistent filter; the 2-sided 95 % band of a mean of N independent χ²₁ values is printed
  beside, which is narrower than the truth's because the errors within one window are correlated);
* the distribution of the estimate's hold rms in units of the predicted σ (a consistent filter's own
  spread), and the fraction of seeds whose estimate rms, and whose truth hold rms, exceeds the goal's 0.5°,
  with the chance that all 10 seeds of one link meet at that rate, (1 − p)^10; the same for the whole turn goal;
* an independent check and a distribution (``--draws``, 0 for none): :func:`heading_model`, a reduced linear
  model of the filter (heading error, gyro bias, position; the Cricket schedule, the cone, the still phase's
  zero-rate updates) run along each seed's true path.  Its σ over the hold against the EKF's, and from its
  error draws (the truth's noise figures) the chance that a run's estimate hold rms exceeds the goal, for an
  initial heading drawn from the filter's prior and for one exactly known.

Every figure printed is measured in this run (``--json FILE`` keeps the per-seed figures of one mission and
settings, so a later call with the same ones only flies the seeds it lacks); nothing is typed in.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(x) for x in text.split(",")]


def parse_value(v: str):
    for conv in (int, float):
        try:
            return conv(v)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(v, v)


class CovarianceLog:
    """Records (t_mission, P[θ,θ]) of every controller step's estimate while installed (the Autopilot's
    publication of a step; the ideal twin flies no Autopilot)."""

    def __init__(self):
        self.log: dict[float, float] = {}

    def __enter__(self):
        from groundstation.autopilot import Autopilot

        self._orig = Autopilot._publish
        log = self.log
        orig = self._orig

        def publish(ap, step):
            cov = getattr(step.est, "cov", None)
            if cov is not None:
                log[step.t] = float(cov[0, 0])
            return orig(ap, step)

        Autopilot._publish = publish
        return self

    def __exit__(self, *exc):
        from groundstation.autopilot import Autopilot

        Autopilot._publish = self._orig
        return False


def hold_window(mission) -> tuple[float, float]:
    """(start, end) of the turn goal's hold window in mission time (s)."""
    from groundstation.sweep.figures import TURN_HOLD_S, turn_goal_time_s, turn_phase

    t0 = turn_phase(mission)[1] or 0.0
    tg = turn_goal_time_s(mission.link_profile)
    return t0 + tg, t0 + tg + TURN_HOLD_S


def fly(mission_name: str, settings: dict, seed: int) -> dict:
    """One lockstep run: the turn figures and the heading's estimate error and variance over the hold."""
    from groundstation.ins.equations import wrap_angle
    from groundstation.runs.driver import RunOptions, run_one
    from groundstation.sweep.figures import control_goals, finite_rows

    mission = mission_of(mission_name, settings, seed)
    out: dict = {}

    with CovarianceLog() as cl:
        def figures(m, rows):
            rows = finite_rows(rows)
            out.update(control_goals(m, rows))
            a, b = hold_window(m)
            sel = [r for r in rows if a <= r["t"] <= b and r["t"] in cl.log]
            e = np.array([wrap_angle(r["est_theta"] - r["theta"]) for r in sel])
            P = np.array([cl.log[r["t"]] for r in sel])
            tv = np.array([r["t"] for r in sel])
            t_still = max((tt for tt in cl.log if tt <= _turn(m)[1]), default=math.nan)
            out.update(n_hold=len(sel), est_ms=float(np.mean(e ** 2)), P_mean=float(np.mean(P)),
                       nees=float(np.mean(e ** 2 / P)),
                       sigma_start_deg=float(math.degrees(math.sqrt(P[0]))),
                       sigma_end_deg=float(math.degrees(math.sqrt(P[-1]))),
                       sigma_still_end_deg=float(math.degrees(math.sqrt(cl.log[t_still])))
                       if t_still == t_still else math.nan,
                       t_hold=(float(tv[0]), float(tv[-1])),
                       path=[[r["t"], r["x"], r["y"], r["theta"]] for r in rows])
            return {}

        with tempfile.TemporaryDirectory(prefix="turn-bound-") as tmp, contextlib.redirect_stdout(io.StringIO()):
            run_one(mission, Path(tmp) / "run", RunOptions(out=str(Path(tmp) / "run"), plots=False, quiet=True,
                                                          row_figures=figures, files=False))
    return out


def summary(per_seed: dict, want: dict) -> None:
    goal_rms = want["rms_deg"]
    seeds = sorted(per_seed)
    f = [per_seed[s] for s in seeds]
    n = len(f)
    est_rms = np.degrees(np.sqrt([x["est_ms"] for x in f]))
    sig = np.degrees(np.sqrt([x["P_mean"] for x in f]))
    nees = np.array([x["nees"] for x in f])
    truth = np.array([x["rms_deg"] for x in f])
    worst = np.array([x["worst_deg"] for x in f])
    ratio = float(np.mean([x["est_ms"] for x in f]) / np.mean([x["P_mean"] for x in f]))
    lo, hi = chi2_mean_band(n)
    print(f"# {n} seeds ({seeds[0]}..{seeds[-1]})")
    print(f"predicted heading sigma over the hold (rms of sqrt P): median {np.median(sig):.3f} deg, "
          f"range {sig.min():.3f} .. {sig.max():.3f} deg; at the hold's start {np.median([x['sigma_start_deg'] for x in f]):.3f},"
          f" its end {np.median([x['sigma_end_deg'] for x in f]):.3f}, the still phase's end "
          f"{np.median([x['sigma_still_end_deg'] for x in f]):.3f} deg (medians)")
    print(f"estimate's hold rms: median {np.median(est_rms):.3f}, worst {est_rms.max():.3f} deg; "
          f"rms over the seeds {math.degrees(math.sqrt(np.mean([x['est_ms'] for x in f]))):.3f} deg")
    print(f"consistency: mean NEES {nees.mean():.3f}, mean e^2 / mean P {ratio:.3f} "
          f"(independent chi2_1 samples: 95% band of a {n}-mean {lo:.2f} .. {hi:.2f}; "
          f"a window's errors are correlated, so the true band is wider)")
    z = est_rms / sig
    print("estimate hold rms / predicted sigma: quantiles 10/50/90 % "
          + " / ".join(f"{q:.2f}" for q in np.quantile(z, [0.1, 0.5, 0.9])) + f", max {z.max():.2f}")
    for what, vals in (("estimate rms", est_rms), ("truth hold rms", truth)):
        k = int(np.sum(vals > goal_rms))
        p = k / n
        print(f"{what} > {goal_rms:.2f} deg: {k}/{n} seeds (p = {p:.3f}, 95% Wilson "
              f"{wilson(k, n)[0]:.3f} .. {wilson(k, n)[1]:.3f}); all 10 seeds meet: (1-p)^10 = {(1 - p) ** 10:.3f}")
    kw = int(np.sum(worst > want["worst_deg"]))
    print(f"truth hold worst > {want['worst_deg']:.2f} deg: {kw}/{n} seeds")
    k = sum(1 for x in f if not all(x[key] <= v for key, v in want.items()))
    p = k / n
    print(f"the whole turn goal missed: {k}/{n} seeds (p = {p:.3f}, 95% Wilson {wilson(k, n)[0]:.3f} .. "
          f"{wilson(k, n)[1]:.3f}); all 10 seeds meet: (1-p)^10 = {(1 - p) ** 10:.3f}")


def range_rows(geom, th: float, unit: int, x: float = 0.0, y: float = 0.0,
               exact: bool = False) -> list[tuple[float, float, float]]:
    """(dρ/dθ, dρ/dx, dρ/dy) of each beacon range unit ``unit`` hears from the craft at (x, y) heading ``th``
    (45° cone): eq. 5.6 with the eq. 5.7 cone term held fixed in the derivative, as the EKF linearises it, or
    (``exact``, the EKF's ``cone_angle_jacobian``) differentiated too."""
    from groundstation.ins.equations import cone_angle_ratio, cone_range_slope, rotate_body_to_room

    lx, ly = rotate_body_to_room(th, *geom.units[unit])
    ux, uy = x + lx, y + ly
    h = geom.beacon_height_m
    rows = []
    for bx, by in geom.beacons:
        dx, dy = ux - bx, uy - by
        if dx * dx + dy * dy > h * h:           # beyond the 45 deg cone: not heard
            continue
        r = math.sqrt(dx * dx + dy * dy + h * h)
        cone = math.acos(h / r)
        sc = 1.0 / cone_angle_ratio(cone)
        if exact and r > h:
            sc = cone_range_slope(r, h, cone, sc)
        gx, gy = sc * dx / r, sc * dy / r
        rows.append((gx * (-ly) + gy * lx, gx, gy))
    return rows


def heading_model(mission, path=None, draws: int = 4000, seed: int = 0, placed_exactly: bool = False) -> dict:
    """The heading's information on the mission's hardware, without the flight: a reduced linear model of the
    range EKF (heading error, gyro bias, position) along ``path`` (rows [t, x, y, θ] of a flown run's truth;
    None: a craft still at ``[initial]``, then at the turn's target from the turn's start on), with the
    Cricket schedule of the vehicle (unit k in slot k of each cycle), the still phase's zero-rate updates, and
    the filter's noise settings ``[control.ins]`` for the gains.  The error is simulated with the *truth's*
    noise figures (the vehicle's gyro white noise and bias walk, range noise) in ``draws`` draws, so it is the
    error this filter makes on this hardware; ``placed_exactly``: no initial heading error (the emulator puts
    the craft at ``[initial]``), else one drawn from the filter's prior.  Returns the filter's σ over the hold
    window (deg, rms of √P), and per draw the hold window's rms heading error (deg)."""
    from groundstation.ins.config import geometry_from, merged_config
    from groundstation.ins.equations import gyro_model_inverse_dc_gain, gyro_model_inverse_noise_gain

    cfg = merged_config((mission.control or {}).get("ins"), "range_ekf")
    veh = mission.vehicle
    geom = geometry_from(veh, mission.room)
    imu, cr = veh["imu"], veh["cricket"]
    dt = float(imu["period_s"])
    dc2 = gyro_model_inverse_dc_gain() ** 2
    qg = cfg["gyro_noise_density"] * (gyro_model_inverse_noise_gain() if cfg["gyro_heading_noise_gain"] == "taps"
                                      else dc2)
    qg_true = float(imu["gyro_white_radps"]) ** 2 * dt * dc2
    qb, qb_true = cfg["gyro_bias_walk"], float(imu["gyro_bias_rw_radps_per_rts"]) ** 2
    r_rate = cfg["gyro_noise_density"] / cfg["nominal_dt_s"] * dc2
    r_rate_true = float(imu["gyro_white_radps"]) ** 2 * dc2
    r_rng, r_rng_true = cfg["range_sigma_m"] ** 2, float(cr["range_noise_m"]) ** 2
    slot, chirp = float(cr["slot_s"]), float(cr["chirp_delay_s"])
    n_units = len(geom.units)
    a, b = hold_window(mission)
    i_turn, t_turn = _turn(mission)
    th0 = float(mission.initial["theta"])
    th1 = float(mission.phases[i_turn].params["heading"])
    if path is not None:
        path = np.asarray(path, float)
    P0 = cfg["P0_ekf"]
    P = np.diag([P0[0], P0[5], P0[3], P0[4]])
    rng = np.random.default_rng(seed)
    E = rng.standard_normal((draws, 4)) * np.sqrt(np.diag(P))
    if placed_exactly:
        E[:, 0] = 0.0
    E[:, 2:] = 0.0                                    # the emulator starts the craft at [initial]
    F = np.eye(4)
    F[0, 1] = -dt
    Q = np.diag([qg * dt, qb * dt, 0.0, 0.0])
    sq = np.sqrt([qg_true * dt, qb_true * dt])
    cycle = n_units * slot
    chirps = sorted((k * slot + chirp + m * cycle, k) for k in range(n_units)
                    for m in range(int(b / cycle) + 2))
    ci = 0
    step = 0.020
    next_out = a
    P_hold, E_hold = [], []

    def update(h, r, r_true):
        nonlocal P, E
        h = np.asarray(h, float)
        ph = P @ h
        S = float(h @ ph) + r
        K = ph / S
        P = P - np.outer(K, ph)
        E = E - np.outer(E @ h + math.sqrt(r_true) * rng.standard_normal(draws), K)

    t = 0.0
    while t <= b + 1e-9:
        P = F @ P @ F.T + Q
        E = E @ F.T
        E[:, 0] += sq[0] * rng.standard_normal(draws)
        E[:, 1] += sq[1] * rng.standard_normal(draws)
        t += dt
        if t < cfg["rest_s"]:
            update((0.0, -1.0, 0.0, 0.0), r_rate, r_rate_true)
        while ci < len(chirps) and chirps[ci][0] <= t:
            tc = chirps[ci][0]
            if path is None:
                pose = (th0 if tc < t_turn else th1, float(mission.initial["x"]), float(mission.initial["y"]))
            else:
                j = max(0, int(np.searchsorted(path[:, 0], tc)) - 1)
                pose = (path[j, 3], path[j, 1], path[j, 2])
            for hrow in range_rows(geom, pose[0], chirps[ci][1], pose[1], pose[2], cfg["cone_angle_jacobian"]):
                update((hrow[0], 0.0, hrow[1], hrow[2]), r_rng, r_rng_true)
            ci += 1
        if t >= next_out and t <= b:
            P_hold.append(P[0, 0])
            E_hold.append(E[:, 0].copy())
            next_out += step
    P_hold = np.array(P_hold)
    E_hold = np.array(E_hold)
    return {"sigma_hold_deg": math.degrees(math.sqrt(float(np.mean(P_hold)))),
            "sigma_start_deg": math.degrees(math.sqrt(P_hold[0])), "sigma_end_deg": math.degrees(math.sqrt(P_hold[-1])),
            "rms_deg": np.degrees(np.sqrt(np.mean(E_hold ** 2, axis=0)))}


def _turn(mission):
    from groundstation.sweep.figures import turn_phase

    i, t0 = turn_phase(mission)
    return i, (t0 or 0.0)


def model_report(mission, goal_rms: float, draws: int, paths=()) -> None:
    """:func:`heading_model` along each of ``paths`` (``draws`` spread over them), or still at [initial]."""
    paths = list(paths) or [None]
    per = max(1, draws // len(paths))
    for exact in (False, True):
        ms = [heading_model(mission, p, draws=per, seed=i, placed_exactly=exact) for i, p in enumerate(paths)]
        rms = np.concatenate([m["rms_deg"] for m in ms])
        m = {k: float(np.sqrt(np.mean([x[k] ** 2 for x in ms]))) for k in ("sigma_hold_deg", "sigma_start_deg",
                                                                          "sigma_end_deg")}
        draws = len(rms)
        p = float(np.mean(rms > goal_rms))
        print(f"model ({'placed exactly, as the emulator does' if exact else 'initial heading drawn from the prior'}; "
              f"{draws} draws): filter sigma over the hold {m['sigma_hold_deg']:.3f} deg (start {m['sigma_start_deg']:.3f}, "
              f"end {m['sigma_end_deg']:.3f}); the error's hold rms median {np.median(rms):.3f}, 90 % "
              f"{np.quantile(rms, 0.9):.3f}, rms {math.sqrt(float(np.mean(rms ** 2))):.3f} deg; "
              f"P(rms > {goal_rms:.2f} deg) = {p:.3f}, (1-p)^10 = {(1 - p) ** 10:.3f}")


def chi2_mean_band(n: int) -> tuple[float, float]:
    """95 % band of the mean of n independent chi-square(1) values (Wilson-Hilferty)."""
    k = float(n)
    z = 1.959964
    lo = (1 - 2 / (9 * k) - z * math.sqrt(2 / (9 * k))) ** 3
    hi = (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3
    return lo, hi


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def main(argv=None) -> int:
    from groundstation.sweep.figures import SLOW_LINK_FACTOR, TURN_GOAL

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="turn_fast")
    ap.add_argument("--seeds", default="21-60")
    ap.add_argument("--link", default="thesis-sim")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a sweep setting (as hover-gs sweep --set), e.g. control.ins.gyro_bias_walk=1e-8")
    ap.add_argument("--draws", type=int, default=8000,
                    help="draws of the reduced model's error over the seeds' paths (0: no model)")
    ap.add_argument("--json", metavar="FILE", help="also write the per-seed figures here (and read it to resume)")
    a = ap.parse_args(argv)
    settings = {"fidelity": "real", "link_profile": a.link}
    if a.link != "thesis-sim":
        settings["delay_compensation"] = True
    for kv in a.set:
        if "=" not in kv:
            ap.error(f"--set {kv!r}: expected KEY=VALUE")
        k, v = kv.split("=", 1)
        settings[k] = parse_value(v)
    per_seed: dict = {}
    tag = {"mission": a.mission, "settings": settings}
    if a.json and os.path.exists(a.json):
        with open(a.json) as fh:
            saved = json.load(fh)
        if saved.get("run") != tag:
            ap.error(f"--json {a.json}: written for {saved.get('run')}, not for {tag}")
        per_seed = {int(k): v for k, v in saved["seeds"].items()}
    for s in parse_seeds(a.seeds):
        if s in per_seed:
            continue
        f = fly(a.mission, settings, s)
        per_seed[s] = f
        print(f"seed {s:3d}: hold rms {f['rms_deg']:.3f} worst {f['worst_deg']:.3f} deg | estimate rms "
              f"{math.degrees(math.sqrt(f['est_ms'])):.3f} deg, predicted sigma {math.degrees(math.sqrt(f['P_mean'])):.3f}"
              f" deg, NEES {f['nees']:.2f} | time {f['time_s']:.2f} s", flush=True)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump({"run": tag, "seeds": per_seed}, fh)
    want = {k: v * (1.0 if a.link == "thesis-sim" else SLOW_LINK_FACTOR) for k, v in TURN_GOAL.items()}
    goal = want["rms_deg"]
    chosen = {s: per_seed[s] for s in parse_seeds(a.seeds)}
    summary(chosen, want)
    if a.draws:
        mission = mission_of(a.mission, settings)
        paths = [chosen[s]["path"] for s in sorted(chosen)]
        ratio = [heading_model(mission, p, draws=1)["sigma_hold_deg"] / math.degrees(math.sqrt(chosen[s]["P_mean"]))
                 for s, p in zip(sorted(chosen), paths)]
        print(f"the reduced model's sigma over the hold along each seed's true path / the EKF's: "
              f"median {np.median(ratio):.3f}, range {min(ratio):.3f} .. {max(ratio):.3f}")
        model_report(mission, goal, a.draws, paths)
    return 0


def mission_of(name: str, settings: dict, seed: int = 0):
    """Mission ``name`` with the sweep ``settings`` applied (as ``hover-gs sweep --set``), flown on ``seed``."""
    from groundstation.mission import mission_from_doc
    from groundstation.sweep.engine import study_tasks

    t = study_tasks([(0, name, settings, seed)], None)[1][0]
    return mission_from_doc(t.doc, t.path)


if __name__ == "__main__":
    raise SystemExit(main())
