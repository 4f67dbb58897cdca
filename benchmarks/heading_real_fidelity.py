"""The "Heading at real fidelity" study of docs/control.md (not a test: ``python benchmarks/heading_real_fidelity.py``).

Flies the §6.1.6 and §6.2.2.5 heading scenarios in lockstep at real fidelity (emulated sensors, INS, the
mission's link profile, ESC brake, servo slew, motor lag) on a few seeds.  Three modes:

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

* ``--mode diagnose``: what blocks step (5) of the proportional law, per run (the ``heading_diagnose`` figure set:
  :func:`~groundstation.sweep.figures.stillness_diagnosis`, :func:`~groundstation.sweep.figures.turn_log`).

Printed per run: final error (deg), largest |error| in the last 5 s, settling time, law switches per second,
fan reversals, final speed and |Ω| — the ``heading`` figure set of the sweep engine
(``groundstation/sweep/figures.py``: :func:`~groundstation.sweep.figures.heading_run_figures`, the band and the
pass rule with it; :func:`choose` is :func:`~groundstation.sweep.figures.choose_heading_setting`).  The runs go
through the sweep engine (``groundstation/sweep``, the runs of ``hover-gs sweep``), ``--jobs`` worker processes.
The default sweep grid is the sweep definitions ``missions/sweeps/heading_bang_bang.toml`` and
``heading_proportional.toml`` (``hover-gs sweep heading_bang_bang`` flies the same runs and writes their figures
into sweep.csv; ``--from-sweep runs/<...>/sweep.csv`` prints this script's table and applies :func:`choose` to a
sweep's rows without flying anything).

A setting's parameters replace the phase's law parameters (heading kept): a parameter the shipped mission sets
(its ``[phase.real]`` table too) and the setting does not is the law's default (:func:`job_settings`; the
proportional missions' k1 = 6 and ``stillness_tau_s`` = 0.25 are k1 = 1 and off in the default grid).  The
allocator's direction rule can be changed with ``HOVER_GS_ALLOC_DIRECTION`` (groundstation/control/allocation.py).

    python benchmarks/heading_real_fidelity.py --seeds 1                 # missions mode: 9 runs
    python benchmarks/heading_real_fidelity.py --mode sweep --laws bang_bang --grid "omega=0.5;k2=10" \
        --tolerances 3 --seeds 1
    hover-gs sweep heading_bang_bang --seeds 1 --out runs/hbb && \
        python benchmarks/heading_real_fidelity.py --from-sweep runs/hbb/sweep.csv
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from groundstation.sweep.figures import (  # noqa: E402  (the study's figures live with the sweep engine)
    INS_ALLOWANCE_DEG, choose_heading_setting as choose, heading_pass_band_deg as band_deg,
    heading_run_passes as run_passes)

__all__ = ["INS_ALLOWANCE_DEG", "band_deg", "choose", "run_passes"]

SCENARIOS = ("rest", "nonzero", "trial")
VARIANTS = ("bang_bang", "proportional", "smooth")
# The default sweep grid of each law: its sweep definition, missions/sweeps/<name>.toml (|Ω̄| of the thesis
# simulator: 1.5 rad/s; k: 1.0 1/s; δ: 1 deg, §6.1.6)
SWEEP_SPECS = {"bang_bang": "heading_bang_bang", "proportional": "heading_proportional"}
NOT_LAW_PARAMETERS = ("law", "variant", "heading", "until", "real")


def default_grid(variant: str) -> tuple[dict, tuple, tuple]:
    """The default sweep grid of ``variant``, from its sweep definition (:data:`SWEEP_SPECS`): ({law parameter:
    values} of its axes other than the tolerance and delay compensation, the tolerances δ (deg), the delay
    compensation settings)."""
    from groundstation.sweep.spec import load_spec

    axes = {a.name: tuple(a.labels) for a in load_spec(SWEEP_SPECS[variant]).axes}
    tolerances, dcs = axes.pop("tolerance_deg"), axes.pop("delay_compensation")
    return axes, tolerances, dcs


def mission_name(scenario: str, variant: str) -> str:
    return f"heading_{scenario}_{variant}"


def law_defaults(variant: str) -> dict:
    """The heading law's default parameters for ``variant`` (the registry's; ``stillness_tau_s``, which the
    registry leaves to the law, the law's own default)."""
    from groundstation.control.heading import HybridHeadingLaw
    from groundstation.control.registry import law_spec

    out = {q.name: q.default for q in law_spec("heading").params_of(variant) if q.default is not None}
    if variant in HybridHeadingLaw.STILLNESS_TAU_S:
        out["stillness_tau_s"] = HybridHeadingLaw.STILLNESS_TAU_S[variant]
    return out


def job_settings(scenario: str, variant: str, params=None, delay_compensation: bool | None = None) -> dict:
    """The sweep settings of one job: the shipped mission ``heading_<scenario>_<variant>`` at real fidelity;
    ``params`` ((name, value) pairs) replace its phase's law parameters — each parameter its phase (or
    ``[phase.real]``) sets and ``params`` do not is set to the law's default (:func:`law_defaults`) — and
    ``delay_compensation`` its own (None: the mission's)."""
    from groundstation.mission import find_mission, read_mission_doc

    out = {"fidelity": "real"}
    if params is not None:
        params = dict(params)
        phase = read_mission_doc(find_mission(mission_name(scenario, variant)))["phase"][0]
        defaults = law_defaults(variant)
        for name in sorted({*phase, *phase.get("real", {})} - set(NOT_LAW_PARAMETERS) - set(params)):
            out[name] = defaults[name]
        out.update(params)
    if delay_compensation is not None:
        out["delay_compensation"] = bool(delay_compensation)
    return out


def jobs_for(tasks):
    """The sweep engine's jobs (key, mission, settings, seed) of tasks (scenario, variant, seed, params, dc)."""
    return [(t, mission_name(t[0], t[1]), job_settings(t[0], t[1], t[3], t[4]), t[2]) for t in tasks]


def fly_jobs(tasks, workers: int = 1, figures: str = "heading") -> dict:
    """Fly the tasks (scenario, variant, seed, params, dc) through the sweep engine (the runs of ``hover-gs
    sweep``, in ``workers`` processes): task -> its figures (the ``heading`` figure set: the run's, ``ideal`` of
    its ideal twin, ``band_deg``, ``passes``; or ``heading_diagnose``'s) and ``wall_s``."""
    from groundstation.sweep.engine import study_figures

    tasks = list(dict.fromkeys(tasks))
    return study_figures(jobs_for(tasks), figures, workers)


def sweep_settings(variant: str, grid: dict | None = None, tolerances=None, dcs=None):
    """Every (params, delay_compensation) of the sweep grid for ``variant`` (each of ``grid``, ``tolerances``
    and ``dcs`` None: :func:`default_grid`'s): params is a tuple of (name, value) pairs, tolerance_deg first."""
    import itertools

    if grid is None or tolerances is None or dcs is None:
        own = default_grid(variant)
        grid, tolerances, dcs = (own[0] if grid is None else grid, own[1] if tolerances is None else tolerances,
                                 own[2] if dcs is None else dcs)
    names = list(grid)
    return [((("tolerance_deg", tol), *zip(names, values)), dc)
            for tol in tolerances for values in itertools.product(*(grid[n] for n in names)) for dc in dcs]


def sweep_tasks(variant: str, scenarios, seeds, grid=None, tolerances=None, dcs=None):
    return [(sc, variant, s, params, dc) for params, dc in sweep_settings(variant, grid, tolerances, dcs)
            for sc in scenarios for s in seeds]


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
    from groundstation.mission import find_mission, load_mission

    print("law scenario seed | final_deg max_last5_deg settle_s switches/s reversals speed_end omega_end")
    tasks = [(sc, v, s, None, None) for v in a.laws.split(",") for sc in a.scenarios.split(",") for s in seeds]
    done = fly_jobs(tasks, a.jobs)
    for v in a.laws.split(","):
        for sc in a.scenarios.split(","):
            m = load_mission(find_mission(mission_name(sc, v)))
            p = m.phases[0].params
            extra = {k: p[k] for k in ("omega", "k") if k in p}
            dc = "on" if m.control.get("delay_compensation") else "off"
            print(f"# {m.name}: tolerance {p['tolerance_deg']:g} deg, {extra}, delay compensation {dc}")
            ideal = done[(sc, v, seeds[0], None, None)]["ideal"]      # the ideal twin: the same for every seed
            print(f"{v} {sc} ideal | {_fmt_run(ideal)}")
            for s in seeds:
                f = done[(sc, v, s, None, None)]
                mark = "" if f["passes"] else "  (outside)"
                print(f"{v} {sc} {s} | {_fmt_run(f)}{mark}", flush=True)


def diagnosis_line(scenario: str, seed: int, g: dict) -> str:
    """One run's line of ``--mode diagnose`` from its ``heading_diagnose`` figures."""
    f, d, pv = g["run"], g["stillness"], g["provisioning"]
    eps_txt = " ".join(f"[{a:.1f}-{b:.1f} s: c {c:+.4f}, needs |err| > {th:.1f} deg, drift {dr:+.1f} deg]"
                       for a, b, c, th, dr in d["episodes"])
    return (f"{scenario} {seed} | final {f['final_deg']:+.1f} | stop&outside {d['n']} steps: 2.48 holds "
            f"truth {d['holds_truth']:.2f} est {d['holds_est']:.2f} lowpass {d['holds_lowpass']:.2f}; "
            f"median V/eps {d['v_over_eps_truth']:.1f} / {d['v_over_eps_est']:.1f} / "
            f"{d['v_over_eps_lowpass']:.1f} | turn steps {g['turn_steps']}: |v| sets Pi* {pv['v_binds']:.2f}, "
            f"Pi against the error {pv['sign_ok']:.2f}, median |Omega|/|Omega_ref| {pv['omega_over_ref']:.2f} | "
            f"last 2 s: in turn {g['in_turn_last2s']:.2f}, V_Y {g['vy_end']:+.4f} (bad point of the last Pi_bar "
            f"{g['bad_vy']:+.4f}), Omega {g['omega_end']:+.4f} | "
            f"stops >= 0.5 s: {eps_txt}")


def main_diagnose(a, seeds) -> None:
    """``--mode diagnose``: the ``heading_diagnose`` figures (what blocks step (5)) of the proportional law on
    every scenario and seed, with the parameters of ``--grid`` (one value each; default: the shipped
    missions')."""
    grid = parse_grid(a.grid)
    params = None
    if grid:
        params = tuple((n, v[0]) for n, v in
                       (("tolerance_deg", parse_tolerances(a.tolerances, "proportional")[:1]), *grid.items()))
    dc = None if a.dc is None or a.dc == "off,on" else {"off": False, "on": True}[a.dc]
    tasks = [(sc, "proportional", s, params, dc) for sc in a.scenarios.split(",") for s in seeds]
    print(f"# proportional, {dict(params) if params else 'the missions parameters'}, delay compensation "
          f"{'mission' if dc is None else dc} (commit {_commit()})")
    done = fly_jobs(tasks, a.jobs, figures="heading_diagnose")
    for t in tasks:
        print(diagnosis_line(t[0], t[2], done[t]), flush=True)


def parse_tolerances(text: str | None, variant: str | None) -> tuple:
    """``--tolerances "1,2"`` -> (1.0, 2.0); None: ``variant``'s default grid's."""
    if text is None:
        return default_grid(variant)[1]
    return tuple(float(x) for x in text.split(","))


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
    variants = [v for v in a.laws.split(",") if v in SWEEP_SPECS]
    scenarios = a.scenarios.split(",")
    grid = parse_grid(a.grid)
    tols = None if a.tolerances is None else parse_tolerances(a.tolerances, None)
    dcs = None if a.dc is None else tuple({"off": False, "on": True}[x] for x in a.dc.split(","))
    settings = {v: sweep_settings(v, grid, tols, dcs) for v in variants}
    tasks = [t for v in variants for t in sweep_tasks(v, scenarios, seeds, grid, tols, dcs)]
    print(f"sweep at commit {_commit()}: {len(tasks)} lockstep runs, seeds {seeds}, scenarios {scenarios}")
    done = fly_jobs(tasks, a.jobs)
    for v in variants:
        print_sweep(v, settings[v], scenarios, seeds, done)


def print_sweep(v: str, settings, scenarios, seeds, done: dict) -> None:
    """The table of one law's settings (``done``: task -> figures) and the setting :func:`choose` picks."""
    print(f"\n## {v}: per setting, worst |final| (deg), worst max last 5 s, worst settling (s), the band B "
          f"(deg, worst), runs passing / {len(scenarios) * len(seeds)}; then the final errors per scenario "
          f"(seeds {seeds}; proportional: [the ideal twin's])")
    results = {}
    for params, dc in settings:
        figs = {(sc, s): done[(sc, v, s, params, dc)] for sc in scenarios for s in seeds}
        ideal = {sc: figs[(sc, seeds[0])]["ideal"]["final_deg"] for sc in scenarios}   # the same for every seed
        runs = [(figs[(sc, s)], figs[(sc, s)]["band_deg"]) for sc in scenarios for s in seeds]
        results[(params, dc)] = runs
        n_ok = sum(run_passes(f, b) for f, b in runs)
        worst_settle = max(f["settle_s"] for f, _ in runs)
        worst_band = max(b for _, b in runs)
        per_sc = "  ".join(
            sc + " " + "/".join(f"{figs[(sc, s)]['final_deg']:+.1f}" for s in seeds)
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


RUN_KEYS = ("final_deg", "max_last5_deg", "settle_s", "switches_per_s", "speed_end", "omega_end")


def study_from_sweep(path: str):
    """A ``hover-gs sweep heading_bang_bang`` / ``heading_proportional`` sweep.csv as this script's sweep:
    (variant -> its settings in grid order, scenarios, seeds, task -> figures).  A row's setting is its axes
    other than the mission (tolerance_deg first, delay_compensation last)."""
    import csv

    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        cols = reader.fieldnames or []
        rows = list(reader)
    if not rows:
        raise ValueError("no runs")
    for need in ("mission", "seed", "tolerance_deg", "delay_compensation", "figures.final_deg"):
        if need not in cols:
            raise KeyError(f"no column {need!r} (a sweep of heading missions with figures = \"heading\")")
    axes = cols[cols.index("point") + 1:cols.index("seed")]
    names = [c for c in axes if c not in ("mission", "tolerance_deg", "delay_compensation")]
    settings, scenarios, seeds, done = {}, [], [], {}
    for r in rows:
        if r["error"]:
            raise ValueError(f"run {r['run']} failed: {r['error']}")
        sc, v = scenario_variant(r["mission"])
        params = (("tolerance_deg", float(r["tolerance_deg"])), *((n, float(r[n])) for n in names))
        dc = r["delay_compensation"] == "True"
        settings.setdefault(v, {}).setdefault((params, dc), None)
        scenarios += [sc] if sc not in scenarios else []
        seeds += [int(r["seed"])] if int(r["seed"]) not in seeds else []
        fig = {k: float(r[f"figures.{k}"]) for k in RUN_KEYS}
        fig.update(reversals=int(r["figures.reversals"]), band_deg=float(r["figures.band_deg"]),
                   passes=r["figures.passes"] == "True",
                   ideal={k: float(r[f"figures.ideal.{k}"]) for k in RUN_KEYS})
        fig["ideal"]["reversals"] = int(r["figures.ideal.reversals"])
        done[(sc, v, int(r["seed"]), params, dc)] = fig
    return {v: list(s) for v, s in settings.items()}, scenarios, seeds, done


def scenario_variant(name: str) -> tuple[str, str]:
    """``heading_rest_bang_bang`` -> ("rest", "bang_bang")."""
    for sc in SCENARIOS:
        for v in VARIANTS:
            if name == mission_name(sc, v):
                return sc, v
    raise ValueError(f"mission {name!r} is not one of the study's heading_<scenario>_<law> missions")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("missions", "sweep", "diagnose"), default="missions")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--laws", default=",".join(VARIANTS))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--grid", help='sweep grid, e.g. "omega=0.3,0.5;k2=2.5,10" (default: the law\'s sweep '
                    'definition, missions/sweeps/heading_<law>.toml)')
    ap.add_argument("--tolerances", help="sweep: pointing tolerances δ, deg, e.g. 1,2,3 (default: the definition's)")
    ap.add_argument("--dc", help="sweep: delay compensation settings, e.g. off,on (default: the definition's; "
                    "diagnose: the mission's)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    ap.add_argument("--from-sweep", metavar="CSV", help="no runs: the sweep table and the chosen setting from the "
                    "sweep.csv of `hover-gs sweep heading_bang_bang` (or heading_proportional)")
    a = ap.parse_args(argv)
    if a.from_sweep:
        try:
            settings, scenarios, seeds, done = study_from_sweep(a.from_sweep)
            print(f"from {a.from_sweep}: {len(done)} runs, seeds {seeds}, scenarios {scenarios}")
            for v, st in settings.items():
                print_sweep(v, st, scenarios, seeds, done)
        except (OSError, KeyError, ValueError) as exc:
            print(f"heading_real_fidelity: --from-sweep {a.from_sweep}: {exc}", file=sys.stderr)
            return 2
        return 0
    seeds = [int(s) for s in a.seeds.split(",")]
    if a.mode == "sweep":
        main_sweep(a, seeds)
    elif a.mode == "diagnose":
        main_diagnose(a, seeds)
    else:
        main_missions(a, seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
