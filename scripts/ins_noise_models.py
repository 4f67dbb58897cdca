"""The INS noise model both ways (docs/ins.md, "The noise model"): the thesis filters' Q read as printed per
6.5536 ms step ("thesis") or as the variance of one sample with per-second bias walks ("sampled"), on the
rotating-platform bench (cases (a), (b) at -115 deg/s) and in real-fidelity flights (lockstep, mission
seeds).  Prints two tables.

    python scripts/ins_noise_models.py [--quick]
"""
import argparse
import dataclasses
import math

import numpy as np

from groundstation import bench_ins as bench
from groundstation.mission import find_mission, load_mission
from groundstation.reproduce.gaps import run_rows

FLIGHTS = ("zero_velocity", "forward_velocity", "spin", "heading_rest_smooth")


def ins_errors(rows):
    """rms INS error over the run: heading (deg), velocity (cm/s, vector), position (cm)."""
    r = [x for x in rows if not math.isnan(x["vx"])]
    th = np.array([x["est_theta"] - x["theta"] for x in r])
    th = (th + math.pi) % (2 * math.pi) - math.pi
    dv = np.array([math.hypot(x["est_vx"] - x["vx"], x["est_vy"] - x["vy"]) for x in r])
    dp = np.array([math.hypot(x["est_x"] - x["x"], x["est_y"] - x["y"]) for x in r])
    rms = lambda a: float(np.sqrt(np.mean(a * a)))  # noqa: E731
    return math.degrees(rms(th)), 100 * rms(dv), 100 * rms(dp)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="15 s bench cases")
    a = ap.parse_args()
    print("bench (seed 0), thesis filters: rms Omega deg/s, heading deg, velocity cm/s, position cm")
    for model in ("thesis", "sampled"):
        cases = [c for c in bench.bench_cases() if c.case == "a" or (c.case == "b" and c.rate_dps == -115.0)]
        for c in cases:
            c.filters = [(k, l, dict(cfg, noise_model=model)) for k, l, cfg in c.filters if k == "thesis"]
        for r in bench.bench_rows(seed=0, cases=cases, duration_s=15.0 if a.quick else None):
            print(f"  {model:8s} case {r['case']} {r['rate_dps']:+.0f} deg/s: {r['rms_omega_dps']:.2f}, "
                  f"{r['rms_heading_deg']:.2f}, {r['rms_velocity_cms']:.2f}, {r['rms_position_cm']:.2f}")
    print("flights (real fidelity, thesis estimator): INS rms heading deg, velocity cm/s, position cm")
    for name in FLIGHTS:
        m = load_mission(find_mission(name))
        for model in ("thesis", "sampled"):
            ins = dict(m.control.get("ins") or {}, noise_model=model)
            mv = dataclasses.replace(m, control={**m.control, "ins": ins})
            h, v, p = ins_errors(run_rows(mv)[0])
            print(f"  {name:20s} {model:8s}: {h:.2f}, {v:.2f}, {p:.2f}")


if __name__ == "__main__":
    main()
