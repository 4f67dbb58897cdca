"""The "Heading at real fidelity" study of docs/control.md (not a test: ``python benchmarks/heading_real_fidelity.py``).

Flies the §6.1.6 and §6.2.2.5 heading scenarios in lockstep at real fidelity (emulated sensors, INS, the
mission's link profile, ESC brake, servo slew, motor lag) on a few seeds.  Two modes:

* ``--mode missions`` (default): each heading law (the thesis's bang-bang and proportional, our smooth one) with
  the parameters of the shipped mission at real fidelity, and each once in the ideal twin (law + eq. 2.11).
* ``--mode sweep``: the parameter sweep behind the real-fidelity parameters of the thesis's two hybrid laws
  (§2.3.3 unchanged; §2.3.3 itself says real parameters are to be chosen "with the aid of a simulator").
  Bang-bang: turn rate |Ω̄| (rad/s) × pointing tolerance δ (deg) × delay compensation off/on; proportional: gain
  k (1/s, Ω̄ = −k θ̂) × δ × delay compensation.  Every setting flies all three scenarios on every seed, and the
  setting is picked by :func:`choose` — a rule fixed before the sweep was run:

  1. a run *passes* when the final truth heading error (mean of the last 0.5 s) is within δ and the largest
     |error| in the last 5 s is within δ + the INS allowance (2°, as tests/acceptance/test_real_fidelity.py);
  2. a setting *passes* when every run (3 scenarios × every seed) passes;
  3. among passing settings, the smallest δ; then the fastest (smallest worst settling time, the time after
     which |error| stays within δ + the INS allowance); then delay compensation off (the simpler loop).

* ``--mode diagnose``: what blocks step (5) of the proportional law, per run (:func:`stillness_diagnosis`).

Printed per run: final error (deg), largest |error| in the last 5 s, settling time, law switches per second,
fan reversals, final speed and |Ω|.  The allocator's direction rule can be changed with
``HOVER_GS_ALLOC_DIRECTION`` (groundstation/control/allocation.py).
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import math
import os
import subprocess
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from groundstation.geometry import wrap_angle
from groundstation.mission import find_mission, load_mission

SCENARIOS = ("rest", "nonzero", "trial")
VARIANTS = ("bang_bang", "proportional", "smooth")
INS_ALLOWANCE_DEG = 2.0               # as tests/acceptance/test_real_fidelity.py
# The sweep grid.  |Ω̄| of the thesis simulator: 1.5 rad/s; k: 1.0 1/s; δ: 1 deg (§6.1.6).
SWEEP = {
    "bang_bang": {"omega": (0.3, 0.5, 0.8, 1.5), "k2": (2.5, 10.0, 20.0)},
    "proportional": {"k": (0.5, 1.0, 2.0), "k2": (2.5, 10.0, 20.0)},
}
SWEEP_TOLERANCES_DEG = (1.0, 2.0, 3.0)
SWEEP_DC = (False, True)


def mission_for(scenario: str, variant: str, seed: int | None = None, params: dict | None = None,
                delay_compensation: bool | None = None):
    """The shipped mission ``heading_<scenario>_<variant>`` as flown at real fidelity; ``params`` replace its
    phase's law parameters (heading kept), ``seed`` and ``delay_compensation`` its own."""
    m = load_mission(find_mission(f"heading_{scenario}_{variant}"))
    m = dataclasses.replace(m, fidelity="real")
    changes = {}
    if params is not None:
        p0 = m.phases[0]
        new = {"variant": variant, "heading": p0.params["heading"], **params}
        changes["phases"] = [dataclasses.replace(p0, params=new)]
    if seed is not None:
        changes["seed"] = int(seed)
    if delay_compensation is not None:
        changes["control"] = dict(m.control, delay_compensation=bool(delay_compensation))
    return dataclasses.replace(m, **changes) if changes else m


def heading_errors_deg(rows, target: float) -> np.ndarray:
    th = np.array([r["theta"] for r in rows], float)
    return np.degrees(np.remainder(th - target + math.pi, 2 * math.pi) - math.pi)


def settling_time_s(t: np.ndarray, err_deg: np.ndarray, band_deg: float) -> float:
    """The first time after which |error| stays within ``band_deg`` to the end (inf if it ends outside)."""
    out = np.abs(err_deg) > band_deg
    if out[-1]:
        return math.inf
    idx = np.nonzero(out)[0]
    return float(t[0] if len(idx) == 0 else t[idx[-1] + 1])


def figures(rows, target: float, duration: float, tolerance_deg: float) -> dict:
    err = heading_errors_deg(rows, target)
    t = np.array([r["t"] for r in rows], float)
    rpm = np.array([r.get("thrust_rpm", 0.0) for r in rows], float)
    nz = rpm[rpm != 0]
    return {
        "final_deg": float(np.mean(err[-25:])),
        "max_last5_deg": float(np.max(np.abs(err[t > t[-1] - 5.0]))),
        "settle_s": settling_time_s(t, err, tolerance_deg + INS_ALLOWANCE_DEG),
        "switches_per_s": float(rows[-1]["switches"]) / duration,
        "reversals": int(np.sum(nz[1:] * nz[:-1] < 0)) if len(nz) > 1 else 0,
        "speed_end": float(np.mean([math.hypot(r["vx"], r["vy"]) for r in rows[-25:]])),
        "omega_end": float(np.mean([abs(r["omega"]) for r in rows[-25:]])),
    }


def band_deg(variant: str, tolerance_deg: float, ideal_final_deg: float | None = None) -> float:
    """The band B a run must end in: δ for bang-bang; for the proportional law, which keeps a steady-state
    error even in the ideal model (§6.1.6), max(δ, |the ideal twin's final error|) — the acceptance's rule."""
    if variant == "proportional" and ideal_final_deg is not None:
        return max(tolerance_deg, abs(ideal_final_deg))
    return tolerance_deg


def run_passes(f: dict, band: float) -> bool:
    """Rule step 1: final error within the band B, the last 5 s within B + the INS allowance."""
    return abs(f["final_deg"]) <= band and f["max_last5_deg"] <= band + INS_ALLOWANCE_DEG


# Not a mission parameter: the hybrid laws' stillness test on low-passed velocities (step (4)/(5) of §2.3.3,
# groundstation/control/heading.py), switched per setting through the class default.
BENCH_ONLY = ("stillness_tau_s",)


@contextlib.contextmanager
def bench_only_settings(params: dict | None):
    """Pops the bench-only settings out of ``params`` (in place) and applies them while the block runs."""
    from groundstation.control.heading import HybridHeadingLaw

    tau = (params or {}).pop("stillness_tau_s", None)
    old = dict(HybridHeadingLaw.STILLNESS_TAU_S)
    if tau is not None:
        variant = (params or {}).get("variant")
        for v in ([variant] if variant else list(old)):
            HybridHeadingLaw.STILLNESS_TAU_S[v] = float(tau)
    try:
        yield
    finally:
        HybridHeadingLaw.STILLNESS_TAU_S.clear()
        HybridHeadingLaw.STILLNESS_TAU_S.update(old)


def fly(task) -> tuple:
    """One lockstep run: ``task`` = (scenario, variant, seed, params, delay_compensation)."""
    from groundstation.runs.lockstep import run_lockstep

    scenario, variant, seed, params, dc = task
    params = dict(params) if params is not None else None
    with bench_only_settings(params):
        m = mission_for(scenario, variant, seed, params, dc)
        p = m.phases[0].params
        res = run_lockstep(m, delay_compensation=bool(m.control.get("delay_compensation")),
                           link_profile=m.link_profile)
    rows = [r for r in res.rows if math.isfinite(r["vx"])]
    return task, figures(rows, p["heading"], m.duration, p["tolerance_deg"])


def fly_ideal(scenario: str, variant: str, params: dict | None = None) -> dict:
    from groundstation.runs.driver import simulate_ideal_rows

    params = dict(params) if params is not None else None
    with bench_only_settings(params):
        m = mission_for(scenario, variant, params=params)
        p = m.phases[0].params
        return figures(simulate_ideal_rows(m), p["heading"], m.duration, p["tolerance_deg"])


def sweep_settings(variant: str, grid: dict | None = None, tolerances=SWEEP_TOLERANCES_DEG, dcs=SWEEP_DC):
    """Every (params, delay_compensation) of the sweep grid for ``variant``: params is a tuple of (name, value)
    pairs, tolerance_deg first."""
    grid = SWEEP[variant] if grid is None else grid
    names = list(grid)
    return [((("tolerance_deg", tol), *zip(names, values)), dc)
            for tol in tolerances for values in itertools.product(*(grid[n] for n in names)) for dc in dcs]


def choose(results: dict):
    """The rule of the module doc: ``results`` maps (params, dc) -> list of (figures, band) of every run (all
    scenarios, all seeds).  Returns the chosen (params, dc) or None when no setting passes."""
    passing = []
    for (params, dc), runs in results.items():
        if runs and all(run_passes(f, b) for f, b in runs):
            passing.append((max(b for _, b in runs), max(f["settle_s"] for f, _ in runs), dc, params))
    if not passing:
        return None
    _band, _settle, dc, params = min(passing, key=lambda x: (x[0], x[1], x[2]))
    return params, dc


def _fmt_run(f: dict) -> str:
    settle = "never" if math.isinf(f["settle_s"]) else f"{f['settle_s']:.1f}"
    return (f"{f['final_deg']:+.2f} {f['max_last5_deg']:.2f} {settle} {f['switches_per_s']:.2f} "
            f"{f['reversals']} {f['speed_end']:.3f} {f['omega_end']:.3f}")


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip() or "?"
    except OSError:
        return "?"


def main_missions(a, seeds) -> None:
    print("law scenario seed | final_deg max_last5_deg settle_s switches/s reversals speed_end omega_end")
    tasks = [(sc, v, s, None, None) for v in a.laws.split(",") for sc in a.scenarios.split(",") for s in seeds]
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        done = dict(ex.map(fly, tasks))
    for v in a.laws.split(","):
        for sc in a.scenarios.split(","):
            m = mission_for(sc, v)
            p = m.phases[0].params
            extra = {k: p[k] for k in ("omega", "k") if k in p}
            dc = "on" if m.control.get("delay_compensation") else "off"
            print(f"# {m.name}: tolerance {p['tolerance_deg']:g} deg, {extra}, delay compensation {dc}")
            ideal = fly_ideal(sc, v)
            print(f"{v} {sc} ideal | {_fmt_run(ideal)}")
            for s in seeds:
                f = done[(sc, v, s, None, None)]
                mark = "" if run_passes(f, band_deg(v, p["tolerance_deg"], ideal["final_deg"])) else "  (outside)"
                print(f"{v} {sc} {s} | {_fmt_run(f)}{mark}", flush=True)


def stillness_diagnosis(rows, target: float, tolerance_deg: float, k: float, vehicle, tau: float = 0.25) -> dict:
    """What blocks step (5) in one run.  Over the controller steps in mode "stop" with the estimate's heading
    error outside δ (after the first second): the fraction where eq. 2.48, V < ε(−J k θ̂), holds on the truth, on
    the raw estimate and on the estimate's velocities low-passed with ``tau``; the median of V/ε for each; and per
    stop episode the c = Π + d P_Y of the truth at its start (law 2.16 changes c only by ċ = −d P_X Π/J) with
    :func:`reentry_error_min` of it and the truth heading's drift over the episode."""
    from groundstation.control import laws
    from groundstation.control.heading import reentry_error_min
    from groundstation.control.state import VehicleParams

    p = VehicleParams.from_vehicle(vehicle)
    col = {n: np.array([r[n] for r in rows], float)
           for n in ("t", "theta", "est_theta", "vx", "vy", "omega", "est_vx", "est_vy", "est_omega")}
    t = col["t"]
    err_t, err_e = wrap_angle(col["theta"] - target), wrap_angle(col["est_theta"] - target)
    mode = np.array([r["mode"] for r in rows])

    def energy(vx, vy, om):   # eq. 2.14 on the columns
        return laws.lyapunov_2_14(p.m * vx, p.m * vy, p.J * om, p)

    def lowpass(x):
        y = np.empty_like(x)
        y[0] = x[0]
        for i in range(1, len(x)):
            y[i] = y[i - 1] + (1.0 - math.exp(-(t[i] - t[i - 1]) / tau)) * (x[i] - y[i - 1])
        return y

    v_true = energy(col["vx"], col["vy"], col["omega"])
    v_est = energy(col["est_vx"], col["est_vy"], col["est_omega"])
    v_lp = energy(lowpass(col["est_vx"]), lowpass(col["est_vy"]), lowpass(col["est_omega"]))
    eps = np.array([laws.epsilon_2_48(-p.J * k * e, p) for e in err_e])
    sel = (mode == "stop") & (np.abs(err_e) > math.radians(tolerance_deg)) & (t > 1.0)
    out = {"n": int(sel.sum())}
    for name, v in (("truth", v_true), ("est", v_est), ("lowpass", v_lp)):
        out[f"holds_{name}"] = float(np.mean(v[sel] < eps[sel])) if sel.any() else math.nan
        out[f"v_over_eps_{name}"] = float(np.median(v[sel] / eps[sel])) if sel.any() else math.nan
    c = p.J * col["omega"] + p.d * p.m * col["vy"]
    episodes, i = [], 0
    while i < len(mode):
        if mode[i] == "stop" and (i == 0 or mode[i - 1] != "stop"):
            j = i
            while j < len(mode) and mode[j] == "stop":
                j += 1
            if t[j - 1] - t[i] >= 0.5:
                episodes.append((float(t[i]), float(t[j - 1]), float(c[i]),
                                 math.degrees(reentry_error_min(c[i], k, p)),
                                 math.degrees(err_t[j - 1] - err_t[i])))
            i = j
        else:
            i += 1
    out["episodes"] = episodes
    return out


@contextlib.contextmanager
def turn_log():
    """Records, at every controller step of a HybridHeadingLaw in mode "turn" (after the step), the state the
    law saw, its Π̄ and |v| of eq. 2.69 with ε = W_Π̄ (eq. 2.36): step (8)'s provisioning on the real traces."""
    from groundstation.control import laws
    from groundstation.control.heading import HybridHeadingLaw

    log = []
    orig = HybridHeadingLaw.step

    def step(self, t, s):
        out = orig(self, t, s)
        if self.mode == "turn":
            Px, Py, Pi = s.momenta(self.p)
            w = laws.lyapunov_2_36(Px, Py, Pi, self.pi_bar, self.p)
            log.append((t, self.error(s), s.omega, self.pi_bar,
                        laws.provisioning_bound_2_69(w, self.pi_bar, self.p), self.p.J * self.k, self.p.J))
        return out

    HybridHeadingLaw.step = step
    try:
        yield log
    finally:
        HybridHeadingLaw.step = orig


def provisioning_figures(log) -> dict:
    """From :func:`turn_log`: the fraction of turn steps where |v| (not J k |θ̂|) sets Π̄* (step 8), the fraction
    where Π̄ points against the error (sign(Π̄) = −sign(θ̂)), and the median |Ω|/|Ω̄| (Ω̄ = Π̄/J: how far the
    craft's turn rate is above the reference)."""
    if not log:
        return {"v_binds": math.nan, "sign_ok": math.nan, "omega_over_ref": math.nan}
    a = np.array(log, float)
    err, om, pib, v, jk, J = a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6]
    return {"v_binds": float(np.mean(v > jk * np.abs(err))),
            "sign_ok": float(np.mean(np.sign(pib) == -np.sign(err))),
            "omega_over_ref": float(np.median(np.abs(om) / np.maximum(np.abs(pib) / J, 1e-12)))}


def fly_diagnose(task) -> str:
    from groundstation.runs.lockstep import run_lockstep

    scenario, variant, seed, params, dc = task
    params = dict(params) if params is not None else None
    with bench_only_settings(params), turn_log() as log:
        m = mission_for(scenario, variant, seed, params, dc)
        p = m.phases[0].params
        res = run_lockstep(m, delay_compensation=bool(m.control.get("delay_compensation")),
                           link_profile=m.link_profile)
    rows = [r for r in res.rows if math.isfinite(r["vx"])]
    f = figures(rows, p["heading"], m.duration, p["tolerance_deg"])
    d = stillness_diagnosis(rows, p["heading"], p["tolerance_deg"], p.get("k", 1.0), m.vehicle)
    pv = provisioning_figures(log)
    last = rows[-100:]                      # the last 2 s: at law 2.39's bad limit point of the last Π̄?
    in_turn = sum(r["mode"] == "turn" for r in last) / len(last)
    vy_end = float(np.mean([r["vy"] for r in last]))
    om_end = float(np.mean([r["omega"] for r in last]))
    from groundstation.control.state import VehicleParams

    bad_vy = -VehicleParams.from_vehicle(m.vehicle).d * log[-1][3] / log[-1][6] if log else math.nan
    eps_txt = " ".join(f"[{a:.1f}-{b:.1f} s: c {c:+.4f}, needs |err| > {th:.1f} deg, drift {dr:+.1f} deg]"
                       for a, b, c, th, dr in d["episodes"])
    return (f"{scenario} {seed} | final {f['final_deg']:+.1f} | stop&outside {d['n']} steps: 2.48 holds "
            f"truth {d['holds_truth']:.2f} est {d['holds_est']:.2f} lowpass {d['holds_lowpass']:.2f}; "
            f"median V/eps {d['v_over_eps_truth']:.1f} / {d['v_over_eps_est']:.1f} / "
            f"{d['v_over_eps_lowpass']:.1f} | turn steps {len(log)}: |v| sets Pi* {pv['v_binds']:.2f}, Pi against "
            f"the error {pv['sign_ok']:.2f}, median |Omega|/|Omega_ref| {pv['omega_over_ref']:.2f} | last 2 s: "
            f"in turn {in_turn:.2f}, V_Y {vy_end:+.4f} (bad point of the last Pi_bar {bad_vy:+.4f}), "
            f"Omega {om_end:+.4f} | "
            f"stops >= 0.5 s: {eps_txt}")


def main_diagnose(a, seeds) -> None:
    """``--mode diagnose``: :func:`stillness_diagnosis` of the proportional law on every scenario and seed,
    with the parameters of ``--grid`` (one value each; default: the shipped missions')."""
    grid = parse_grid(a.grid)
    params = None
    if grid:
        params = tuple((n, v[0]) for n, v in
                       (("tolerance_deg", (float(a.tolerances.split(",")[0]),)), *grid.items()))
    dc = None if a.dc == "off,on" else {"off": False, "on": True}[a.dc]
    tasks = [(sc, "proportional", s, params, dc) for sc in a.scenarios.split(",") for s in seeds]
    print(f"# proportional, {dict(params) if params else 'the missions parameters'}, delay compensation "
          f"{'mission' if dc is None else dc} (commit {_commit()})")
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for line in ex.map(fly_diagnose, tasks):
            print(line, flush=True)


def parse_grid(text: str | None) -> dict | None:
    """``"omega=0.3,0.5;k2=2.5,10"`` -> {"omega": (0.3, 0.5), "k2": (2.5, 10.0)} (None: the default grid)."""
    if not text:
        return None
    out = {}
    for part in text.split(";"):
        name, _, values = part.partition("=")
        out[name.strip()] = tuple(float(x) for x in values.split(","))
    return out


def main_sweep(a, seeds) -> None:
    variants = [v for v in a.laws.split(",") if v in SWEEP]
    scenarios = a.scenarios.split(",")
    grid = parse_grid(a.grid)
    tols = tuple(float(x) for x in a.tolerances.split(","))
    dcs = tuple({"off": False, "on": True}[x] for x in a.dc.split(","))
    settings = {v: sweep_settings(v, grid, tols, dcs) for v in variants}
    tasks = [(sc, v, s, params, dc) for v in variants for params, dc in settings[v]
             for sc in scenarios for s in seeds]
    print(f"sweep at commit {_commit()}: {len(tasks)} lockstep runs, seeds {seeds}, scenarios {scenarios}")
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        done = dict(ex.map(fly, tasks, chunksize=2))
    for v in variants:
        print(f"\n## {v}: per setting, worst |final| (deg), worst max last 5 s, worst settling (s), the band B "
              f"(deg, worst), runs passing / {len(scenarios) * len(seeds)}; then the final errors per scenario "
              f"(seeds {seeds}; proportional: [the ideal twin's])")
        results = {}
        for params, dc in settings[v]:
            ideal = {sc: fly_ideal(sc, v, dict(params))["final_deg"] for sc in scenarios}
            bands = {sc: band_deg(v, dict(params)["tolerance_deg"], ideal[sc]) for sc in scenarios}
            runs = [(done[(sc, v, s, params, dc)], bands[sc]) for sc in scenarios for s in seeds]
            results[(params, dc)] = runs
            n_ok = sum(run_passes(f, b) for f, b in runs)
            worst_settle = max(f["settle_s"] for f, _ in runs)
            worst_band = max(bands.values())
            per_sc = "  ".join(
                sc + " " + "/".join(f"{done[(sc, v, s, params, dc)]['final_deg']:+.1f}" for s in seeds)
                + (f" [{ideal[sc]:+.1f}]" if v == "proportional" else "") for sc in scenarios)
            label = " ".join(f"{n} {x:g}" for n, x in params)
            print(f"{label} dc {'on ' if dc else 'off'} | "
                  f"{max(abs(f['final_deg']) for f, _ in runs):6.2f} {max(f['max_last5_deg'] for f, _ in runs):6.2f} "
                  f"{'never' if math.isinf(worst_settle) else f'{worst_settle:.1f}':>5} {worst_band:5.2f} "
                  f"{n_ok}/{len(runs)} | "
                  f"{per_sc}", flush=True)
        pick = choose(results)
        if pick is None:
            print(f"{v}: no setting passes on every scenario and seed")
        else:
            params, dc = pick
            print(f"{v}: chosen {dict(params)}, delay compensation {'on' if dc else 'off'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("missions", "sweep", "diagnose"), default="missions")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--laws", default=",".join(VARIANTS))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--grid", help='sweep grid, e.g. "omega=0.3,0.5;k2=2.5,10" (default: SWEEP)')
    ap.add_argument("--tolerances", default=",".join(f"{x:g}" for x in SWEEP_TOLERANCES_DEG),
                    help="sweep: pointing tolerances δ, deg")
    ap.add_argument("--dc", default="off,on", help="sweep: delay compensation settings")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    if a.mode == "sweep":
        main_sweep(a, seeds)
    elif a.mode == "diagnose":
        main_diagnose(a, seeds)
    else:
        main_missions(a, seeds)


if __name__ == "__main__":
    main()
