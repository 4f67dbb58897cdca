"""Cricket fix rate and accuracy for both firmwares' timings, side by side in one run (issue 19).

    python benchmarks/cricket_timing.py [--seeds 0 1 2] [--platform-s 30] [--mission forward_velocity]

- ``umd-slots``: the thesis's own firmware (§5.5.1): each unit pings in its 100 ms slot, every beacon in
  range answers, the unit solves a fix (cone compensation, Bancroft): HOVER_CRICKET_FIX.
- ``mit-stock``: MIT's stock timing (§5.5.6, Cricket v2 manual defaults): each beacon chirps on its own
  every 668-1332 ms, each range reaches the ground station alone; the thesis chain's windowed,
  motion-compensated multilateration (groundstation/ins/windowed_fix.py) turns them into fixes.

Two settings: the rotating platform of §6.2.1 at -115 deg/s (``hover-gs bench ins`` case (b)'s platform,
the thesis's filters with Cricket heading and position and the estimator's default settings; the bench's
"as printed" settings, raw two-unit heading with R1 and no gate, are run too as ``platform-printed``) and a
lockstep flight (a mission, default ``forward_velocity``: from rest to 1.1 m/s).  Per timing: fixes per second
per unit, the fixes' error against the true unit position at their time (rms, 95th percentile), and the rms
position error of the thesis INS (in flight: the closed loop's own) and of the raw-range EKF (which fuses
every range itself).  Fix errors are of every fix produced (before the filters' gate and the 1 s thinning).
On the platform the stock timing's ranges also go through a window fed the true track instead of the INS:
the fix error the window itself makes.
"""
from __future__ import annotations

import argparse
import bisect
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from groundstation import bench_ins as bench  # noqa: E402
from groundstation.geometry import rotate_body_to_room, wrap_angle  # noqa: E402
from groundstation.mavlink_codec import INS_MESSAGES, feed_ins  # noqa: E402

TIMINGS = ("umd-slots", "mit-stock")


def truth_at(truth, t):
    """(x, y, theta) of the reference point at ``t``, linear between the 50 Hz truth samples."""
    ts = [r[0] for r in truth]
    i = bisect.bisect_left(ts, t)
    if i <= 0 or i >= len(ts):
        return None
    a, b = truth[i - 1], truth[i]
    f = (t - a[0]) / (b[0] - a[0])
    th = a[3] + f * wrap_angle(b[3] - a[3])
    return a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), th


def fix_errors(fixes, truth, arms, warmup):
    """Distance of each fix (unit, t, x, y) from the true unit position at t (unit = reference + arm)."""
    err = []
    for unit, t, x, y in fixes:
        if t < warmup or unit not in arms:
            continue
        p = truth_at(truth, t)
        if p is None:
            continue
        lx, ly = rotate_body_to_room(p[2], *arms[unit])
        err.append(math.hypot(x - p[0] - lx, y - p[1] - ly))
    return np.asarray(err)


def summarise(err, n_fixes_per_unit_s):
    if not len(err):
        return {"rate": n_fixes_per_unit_s, "rms_cm": float("nan"), "p95_cm": float("nan"), "n": 0}
    return {"rate": n_fixes_per_unit_s, "rms_cm": 100 * float(np.sqrt(np.mean(err ** 2))),
            "p95_cm": 100 * float(np.percentile(err, 95)), "n": int(len(err))}


# -- rotating platform ------------------------------------------------------------------------------
CRICKET_DEFAULTS = {"mag_heading": False, "reference_position": False, "cricket_position": True,
                    "cricket_heading": True}


def platform_run(timing: str, seed: int, duration: float, printed: bool = False) -> dict:
    base = next(c for c in bench.bench_cases() if c.case == "b" and c.rate_dps == -115.0)
    over = dict(base.vehicle_overrides)
    over["cricket"] = {"firmware": timing}
    cfg = bench.CRICKET_THESIS if printed else CRICKET_DEFAULTS
    case = bench.Case("b", base.rate_dps, base.scenario,
                      [("thesis", "thesis", dict(cfg)), ("range_ekf", "range_ekf", dict(bench.CRICKET_EKF))], None,
                      duration_s=duration, vehicle_overrides=over)
    run = bench.run_case(case, seed=seed)
    track = run.tracks[0]
    arms = {k: tuple(u) for k, u in enumerate(bench.UNITS_IMU_FRAME)}
    if timing == "umd-slots":
        fixes = [tuple(e[:4]) for k, e in run.events if k == 1 and e[0] != 255]
    else:
        fixes = [(u, t, x, y) for (u, t, x, y, *_rest) in track.est.window.fixes]
    span = duration - bench.WARMUP_S
    n = sum(1 for f in fixes if f[1] >= bench.WARMUP_S)
    out = summarise(fix_errors(fixes, run.truth, arms, bench.WARMUP_S), n / span / len(arms))
    out["ins_rms_position_cm"] = run.score(track)["rms_position_cm"]
    out["ekf_rms_position_cm"] = run.score(run.tracks[1])["rms_position_cm"]
    out["window"] = dict(track.est.window.stats)
    out["true_track_fix_rms_cm"] = true_track_window(run, arms) if timing == "mit-stock" else float("nan")
    return out


def true_pose(truth, t):
    """An INS that is the truth, (theta, x, y) at ``t``: what the window's fixes are worth without its track error."""
    p = truth_at(truth, t)
    return None if p is None else (p[2], p[0], p[1])


def true_track_window(run, arms) -> float:
    """The same platform run's ranges through a multilateration window fed the true track (rms fix error, cm)."""
    from groundstation.ins.config import geometry_from, merged_config
    from groundstation.ins.windowed_fix import WindowedMultilateration

    w = WindowedMultilateration(merged_config({"cricket_window": True}, "thesis"),
                                geometry_from(bench.bench_vehicle(bench._read_toml(bench.VEHICLE_FILE)), run._room))
    for k, e in run.events:
        if k == 2 and e[0] in arms:
            w.add(e[0], e[1], list(zip(e[2], e[3])), true_pose(run.truth, e[1]))
    err = fix_errors([(u, t, x, y) for (u, t, x, y, *_r) in w.fixes], run.truth, arms, bench.WARMUP_S)
    return 100 * float(np.sqrt(np.mean(err ** 2))) if len(err) else float("nan")


# -- flight -----------------------------------------------------------------------------------------
def flight_run(timing: str, seed: int, mission_name: str) -> dict:
    import dataclasses

    from groundstation.ins import make_estimator
    from groundstation.mission import load_mission
    from groundstation.runs.lockstep import run_lockstep
    from links.mavlink_dialect import dialect

    m = load_mission(REPO / "missions" / f"{mission_name}.toml")
    over = {k: dict(v) if isinstance(v, dict) else v for k, v in (m.vehicle_overrides or {}).items()}
    over.setdefault("cricket", {})
    over["cricket"] = dict(over["cricket"], firmware=timing)
    m = dataclasses.replace(m, vehicle_overrides=over, seed=seed)
    parser = dialect().MAVLink(None)
    parser.robust_parsing = True
    est = make_estimator(m.control.get("estimator", "thesis"), m.vehicle, m.room, m.control.get("ins"),
                         initial=dict(m.initial))
    ekf = make_estimator("range_ekf", m.vehicle, m.room, m.control.get("ins"), initial=dict(m.initial))
    ekf_pos = []
    fixes, truth = [], []

    def on_raw(t, buf, link):
        for msg in parser.parse_buffer(buf) or ():
            kind = msg.get_type()
            if kind in INS_MESSAGES:
                if kind == "HOVER_CRICKET_FIX" and msg.valid:
                    fixes.append((msg.unit_id, msg.time_usec * 1e-6, msg.x, msg.y))
                for e in (est, ekf):
                    feed_ins(e, msg, kind)
                if kind == "HIGHRES_IMU":
                    ekf_pos.append(ekf.estimate())
            elif kind == "HOVER_SIM_TRUTH":
                truth.append((msg.time_usec * 1e-6, msg.x, msg.y, msg.theta))

    res = run_lockstep(m, delay_compensation=bool(m.control.get("delay_compensation", True)),
                       link_profile=m.link_profile, on_raw=on_raw)
    units = m.vehicle.get("cricket", {}).get("units", [])
    arms = {k: (float(u[0]), float(u[1])) for k, u in enumerate(units)}
    if timing == "mit-stock":
        fixes = [(u, t, x, y) for (u, t, x, y, *_r) in est.window.fixes]
    warm = 2.0
    span = float(m.duration) - warm
    n = sum(1 for f in fixes if f[1] >= warm)
    out = summarise(fix_errors(fixes, truth, arms, warm), n / span / max(1, len(arms)))
    pos = [math.hypot(r["est_x"] - r["x"], r["est_y"] - r["y"]) for r in res.rows
           if math.isfinite(r["x"]) and r["t"] >= warm]
    out["ins_rms_position_cm"] = 100 * float(np.sqrt(np.mean(np.square(pos)))) if pos else float("nan")
    eerr = []
    for e in ekf_pos:
        p = truth_at(truth, e.t)
        if p is not None and e.t >= warm:
            eerr.append(math.hypot(e.x - p[0], e.y - p[1]))
    out["ekf_rms_position_cm"] = 100 * float(np.sqrt(np.mean(np.square(eerr)))) if eerr else float("nan")
    out["window"] = dict(est.window.stats)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--platform-s", type=float, default=30.0)
    ap.add_argument("--mission", default="forward_velocity")
    ap.add_argument("--only", choices=("platform", "platform-printed", "flight"))
    a = ap.parse_args(argv)
    print("setting          timing     seed  fixes/s/unit  fix rms cm  fix p95 cm  thesis INS cm  range EKF cm"
          "  window fixes/attempts  window on the true track: fix rms cm")
    for setting in ("platform", "platform-printed", "flight"):
        if a.only and a.only != setting:
            continue
        for timing in TIMINGS:
            for seed in a.seeds:
                r = (flight_run(timing, seed, a.mission) if setting == "flight"
                     else platform_run(timing, seed, a.platform_s, printed=setting == "platform-printed"))
                w = r["window"]
                print(f"{setting:16s} {timing:10s} {seed:4d}  {r['rate']:12.2f}  {r['rms_cm']:10.1f}  {r['p95_cm']:10.1f}"
                      f"  {r['ins_rms_position_cm']:13.1f}  {r['ekf_rms_position_cm']:12.1f}"
                      f"  {w['window_fixes']}/{w['window_attempts']}  {r.get('true_track_fix_rms_cm', float('nan')):.1f}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
