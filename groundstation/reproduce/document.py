"""``results.md``: every reproduced table and figure of the thesis's chapters 4–6, from one set of runs.

:func:`run_all` runs the reproductions (each in its own module of this package, or the project's own
commands' code) and :func:`render` writes the document; the PNGs lie in ``figures/`` beside it and each
mission flight's full output (trace, metrics, tlog, plots) in ``runs/<name>/``.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

from ..report import fmt, ideal_value
from . import cone, flights, gaps, gyro, latency
from .figures import cone_figure, fig_name, gyro_figure, heading_figure, velocity_figure

# Circular reproductions and what each still tests (issue 15: say it plainly).
CIRCULAR = {
    "5.1": "the link shaper draws each delay from Table 5.1's own statistics (a Beta on [min, max] with the "
           "row's mean and std), so the rows come back within sampling error. Still tested: the CLOCK_TIME "
           "probe protocol, the agent's echo ahead of its queued telemetry and the one-way arithmetic measure "
           "what the link did; the shaper's correlated delay process keeps the marginal statistics",
    "5.4": "the rate-dependent profiles interpolate between Table 5.1's rows. Still tested: the downlink data "
           "rate the agent produces at each IMU decimation (PARAM_SET IMU_DECIM), and the sweep itself",
    "5.2": "the emulated Cricket lengthens each range by eq. 5.7, the thesis's fit to Table 5.2, so the ratios "
           "come back as eq. 5.7 (which matches the table to ~1e-4) plus noise and the speed-of-sound error. "
           "Still tested: the cone geometry (θ in radians from the unit's place and the beacon height), the "
           "averaging, the range path over MAVLink",
    "6.5": "the emulated gyro is eq. 6.2 plus two samples of delay, so the uncompensated column is eq. 6.2's "
           "own response and the compensated one two samples of pure delay (the thesis's real gyro departed "
           "from its model above 20 Hz). Still tested: platform, IMU tick, MAVLink time stamps, the ground "
           "station's inverse filter and the FFT reading of gain, phase and Δt",
    "4": "the measurement CSVs are drawn from the emulator's truth (missions/calibration/generate_measurements.py), "
         "so the fits recover the emulator's own curves. Still tested: the fitting and table building of §4.3 "
         "(eq. 4.3 regression, eq. 4.4 polynomial, the 14 × 161 table, eq. 4.5 on a spin-up log) against a "
         "known answer, and eq. 4.5 on Table 4.2's own printed numbers",
    "6.24": "the `lab` dissipation preset was chosen so that law 2.39 settles near the experiment's 1.75 rad/s "
            "(docs/vehicle.md): that final value is fitted, not predicted. Still tested: the transient and the "
            "other missions under the same preset",
}


def _say(say, text):
    if say is not None:
        say(text)


def run_all(out: Path, *, quick: bool = False, say=print) -> dict:
    """Run every reproduction into ``out``; return what :func:`render` needs."""
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    runs = out / "runs"
    R: dict = {"quick": quick}
    _say(say, "Table 5.2: cone-angle ratios (emulated Cricket)")
    R["table_5_2"] = cone.table_5_2(samples=60 if quick else cone.SAMPLES)
    R["fig_5_7"] = cone_figure(figs, R["table_5_2"])
    _say(say, "Table 6.5: gyro gain and phase (emulated platform)")
    R["table_6_5"] = gyro.table_6_5()
    R["fig_6_16"] = gyro_figure(figs, R["table_6_5"])
    _say(say, "Table 5.1: latency through the shaper profiles (lockstep)")
    n = 100 if quick else 300
    R["table_5_1"] = [(p, latency.measure_profile(p, count=n)) for p in latency.TABLE_PROFILES]
    _say(say, "Fig. 5.4: rate sweep")
    R["fig_5_4_tables"] = {p: latency.sweep_profile(p, count=30 if quick else 100) for p in latency.SWEEP_PROFILES}
    from ..latency.plot import plot_round_trip_vs_rate

    R["fig_5_4"] = [plot_round_trip_vs_rate(t, figs / fig_name("5.4", p), title=f"Fig. 5.4: round trip vs "
                                            f"downlink rate, profile {p}") for p, t in R["fig_5_4_tables"].items()]
    _say(say, "Chapter 4: calibration")
    R["calibration"] = run_calibration(out / "calibration")
    _say(say, "Tables 6.6/6.7: INS on the rotating platform")
    from .. import bench_ins as bench

    cases = bench.bench_cases()
    if quick:
        cases = [c for c in cases if c.case != "b" or c.rate_dps == -115.0]
    R["bench"] = bench.bench_rows(seed=0, cases=cases, duration_s=15.0 if quick else None)
    R["bench_table"] = bench.format_table(R["bench"])
    _say(say, "Tables 6.1-6.4, Figs. 6.7-6.10: velocity missions")
    R["velocity"] = []
    for fig, table, name in flights.VELOCITY_FIGURES:
        m = flights.load(name)
        a = flights.fly(m, runs, name)
        b = flights.fly(flights.improved(m), runs, f"{name}_improved")
        R["velocity"].append((fig, table, a, b, velocity_figure(figs, fig, m.description, a, b)))
    _say(say, "Figs. 6.11-6.12: heading")
    R["heading"] = []
    for fig, scen in flights.HEADING_FIGURES:
        fl = {law: flights.fly(flights.load(f"{scen}_{law}"), runs, f"{scen}_{law}") for law in flights.HEADING_LAWS}
        sm = flights.load(f"{scen}_smooth")
        smooth = flights.fly(flights.variant(sm, control={"estimator": "range_ekf"}), runs, f"{scen}_smooth_improved")
        R["heading"].append((fig, scen, fl, smooth, heading_figure(figs, fig, sm.description, fl, smooth)))
    _say(say, "Section 6.2.2: the experiments (lab dissipation)")
    R["experiments"] = []
    for fig, name in flights.EXPERIMENT_FIGURES:
        m = flights.variant(flights.load(name), vehicle_overrides=flights.LAB)
        f = flights.fly(m, runs, f"{name}_lab")
        R["experiments"].append((fig, f, velocity_figure(figs, fig, f"{m.description}, `lab` dissipation", f,
                                                         real_label="emulated craft, lab dissipation")))
    fig, scen = flights.TRIAL
    R["trial"] = (fig, {law: flights.fly(flights.load(f"{scen}_{law}"), runs, f"{scen}_{law}")
                        for law in flights.HEADING_LAWS + ("smooth",)})
    R["trial_png"] = heading_figure(figs, fig.replace("/", "_"), "heading trial of §6.2.2.5",
                                    {k: v for k, v in R["trial"][1].items() if k != "smooth"}, R["trial"][1]["smooth"])
    _say(say, "Item 3: the gaps to the thesis, cause by cause")
    R["gaps"] = gaps.diagnose(seeds=(1,) if quick else (1, 2, 3))
    return R


def run_calibration(out: Path) -> dict:
    """``hover-gs calibrate``'s build on the shipped measurements into ``out`` (the shipped tables untouched)."""
    import tomllib

    from ..commands.calibrate import DEFAULT_MEAS, DEFAULT_VEHICLE, table_4_2_check
    from ..control import calibration

    veh = tomllib.loads(Path(DEFAULT_VEHICLE).read_text())
    d = float(veh["body"]["lever_arm_m"])
    res = calibration.build(Path(DEFAULT_MEAS), Path(out), d=d,
                            rpm_max=float(veh["actuators"]["thrust_rpm_max"]), plots=True)
    return {"fits": res["fits"], "plots": res["plots"], "table_4_2": table_4_2_check(d),
            "J_truth": float(veh["body"]["inertia_kgm2"]), "shape": res["table_shape"]}


# -- rendering -------------------------------------------------------------------------------------------------
def _rel(p: Path, out: Path) -> str:
    return str(Path(p).resolve().relative_to(out.resolve()))


def _img(p, out, alt) -> str:
    return f"![{alt}]({_rel(p, out)})"


def _f(v, d=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:.{d}f}"


def _expect_cells(flight, key):
    s = flight.metrics.get("summary", {})
    return s.get(key), ideal_value(s, key)


def render(R: dict, out: Path) -> Path:
    out = Path(out)
    L = ["# Results against the thesis, regenerated",
         "",
         "Written by `hover-gs reproduce" + (" --quick" if R["quick"] else "") + "`: every figure below comes from "
         "the runs of this command (lockstep, each mission's seed; `runs/<name>/` holds each flight's trace.csv, "
         "metrics.json with its `settings`, telemetry.tlog and plots). Kulis (2006) reports its results as plots "
         "and a few numbers in the text; the *thesis* columns quote those, the PNGs are ours drawn as the thesis "
         "draws them. *Improved*: our variant — the raw-range EKF (ch. 7) with delay compensation, and for "
         "heading our smooth law.",
         "", "## Index", "",
         "| thesis | reproduction | status |", "|---|---|---|"]
    index = [("Table 4.2, eq. 4.3–4.5, Figs. 4.x", "calibration", "circular (inputs drawn from the emulator's truth)"),
             ("Table 5.1", "latency through the shaper profiles", "circular (the shaper replays Table 5.1)"),
             ("Fig. 5.4", "rate sweep", "circular (profiles interpolate Table 5.1)"),
             ("Table 5.2, Fig. 5.7", "emulated Cricket at 5 cone angles", "circular (emulator applies eq. 5.7)"),
             ("Tables 6.1–6.4, Figs. 6.7–6.10", "velocity missions, real and ideal, + improved", "side by side"),
             ("Figs. 6.11, 6.12", "heading missions, both laws on one set of axes, + smooth law", "side by side"),
             ("Table 6.5, Fig. 6.16", "emulated gyro on the sinusoidal platform, FFT", "circular in part (emulated gyro is eq. 6.2)"),
             ("Tables 6.6, 6.7", "`hover-gs bench ins`", "side by side (the 0.5° platform tilt is inferred from case (a))"),
             ("Figs. 6.21–6.24", "velocity missions with the `lab` dissipation preset", "side by side; 6.24's final value fitted"),
             ("Figs. 6.25, 6.26", "§6.2.2.5 heading trial", "side by side")]
    L += [f"| {a} | {b} | {c} |" for a, b, c in index]
    L += ["", "## Chapter 4: calibration (§4.3)", ""]
    c = R["calibration"]
    f = c["fits"]
    L += ["| figure | thesis | ours |", "|---|---|---|",
          f"| eq. 4.3 regression φ = a ψ + b | a = −1.40, b = 0.566° | a = {f.regression[0]:.3f}, b = {f.regression[1]:.3f}° |",
          f"| eq. 4.4 reverse ratio (cubic, {f.reverse_valid_krpm[0]:g}–{f.reverse_valid_krpm[1]:g} krpm) | "
          "9.734e-4, −3.277e-2, 3.833e-1, −1.099 | " + ", ".join(f"{x:.4g}" for x in f.reverse_poly) + " |",
          f"| eq. 4.5 Ĵ from the spin-up log | 0.096 kg m² (Table 4.2: 0.0952, 0.0967) | "
          f"{_f(f.j_hat, 4)} kg m² (emulator truth {c['J_truth']:g}) |",
          f"| thrust table | 14 × 161 | {c['shape'][0]} × {c['shape'][1]} |"]
    for t in c["table_4_2"]:
        L.append(f"| Table 4.2 trial {t['trial']}, eq. 4.5 on its own numbers | J = {t['printed']:.4f} | "
                 f"{t['from_fy']:.4f} with its F_Y, {t['from_psi']:.4f} with F_Y = −\\|F\\| sin ψ |")
    L += ["", f"Circular: {CIRCULAR['4']}.", ""]
    L += [_img(p, out, p.stem) for p in c["plots"]]
    L += ["", "## Chapter 5", "", "### Table 5.1: Bluetooth latency (ms, mean ± std (min–max))", "",
          "| profile | row | thesis | ours (lockstep, seed 0) |", "|---|---|---|---|"]
    for p, t in R["table_5_1"]:
        th = latency.thesis_rows(p)
        for lab, ours, thv in (("uplink", t.uplink, th[0]), ("downlink", t.downlink, th[1]),
                               ("round trip", t.round_trip, th[2])):
            L.append(f"| {p if lab == 'uplink' else ''} | {lab} | {thv.mean:.2f} ± {thv.std:.2f} ({thv.min:g}–{thv.max:g}) | "
                     f"{ours.mean:.2f} ± {ours.std:.2f} ({ours.min:.1f}–{ours.max:.1f}), n = {ours.n} |")
    L += ["", f"Circular: {CIRCULAR['5.1']}.", "", "### Fig. 5.4: round trip against downlink rate", ""]
    for p, tabs in R["fig_5_4_tables"].items():
        L.append(f"- `{p}`: " + "; ".join(f"{t.downlink_kbps:.1f} kbps → {t.round_trip.mean:.1f} ms" for t in tabs))
    L += [""] + [_img(p, out, "Fig. 5.4") for p in R["fig_5_4"]]
    L += ["", f"Circular: {CIRCULAR['5.4']}.", "", "### Table 5.2 and Fig. 5.7: cone-angle range ratios", "",
          "| cone angle | thesis r (cm) | thesis ρ (cm) | thesis r/ρ | ours ρ̄ (cm) | ours r/ρ̄ (± s.e.) | eq. 5.7 |",
          "|---|---|---|---|---|---|---|"]
    for r in R["table_5_2"]:
        t = r["thesis"]
        L.append(f"| {r['angle_deg']:g}° | {t[0]:.2f} | {t[1]:.2f} | {t[2]:.5f} | {r['measured_cm']:.2f} | "
                 f"{r['ratio']:.5f} (± {r['ratio_se']:.5f}) | {r['eq_5_7']:.5f} |")
    L += ["", f"{R['table_5_2'][0]['samples']} samples per angle. Circular: {CIRCULAR['5.2']}.", "",
          _img(R["fig_5_7"], out, "Fig. 5.7"), ""]
    L += ["## Chapter 6.1: the simulated autopilot", "",
          "### Tables 6.1–6.4, Figs. 6.7–6.10", "",
          "| figure | table | mission | figure of merit | thesis | ours, real | ours, ideal twin | improved, real |",
          "|---|---|---|---|---|---|---|---|"]
    for fig, table, a, b, _p in R["velocity"]:
        expect = (a.mission.thesis or {}).get("expect") or {}
        for key, tv in expect.items():
            if key.startswith("reference."):
                continue
            ra, ia = _expect_cells(a, key)
            rb, _ = _expect_cells(b, key)
            L.append(f"| {fig} | {table} | `{a.name}` | `{key}` | {fmt(tv)} | {fmt(ra)} | {fmt(ia)} | {fmt(rb)} |")
    L.append("")
    for fig, table, a, b, pngs in R["velocity"]:
        L += [f"**Fig. {fig}** ({(a.mission.thesis or {}).get('summary', '')}):", ""] + [_img(p, out, f"Fig. {fig}") for p in pngs] + [""]
    L += ["### Figs. 6.11–6.12: heading, both hybrid laws", "",
          "| figure | law | final θ error, real (deg) | ideal twin (deg) | law switches (1/s) | rms V_Y last 30 %, real (m/s) |",
          "|---|---|---|---|---|---|"]
    for fig, scen, fl, smooth, _p in R["heading"]:
        for law, fli in list(fl.items()) + [("smooth (improved)", smooth)]:
            s = fli.metrics.get("summary", {})
            L.append(f"| {fig} | {law} | {_f(s.get('final_error_deg.theta'), 2)} | {_f(s.get('ideal.final_error_deg.theta'), 2)} | "
                     f"{_f(s.get('law_switches_per_s'), 2)} | {_f(s.get('steady_rms_error.vy'), 3)} |")
    L += ["", "Thesis (§6.1.6): bang-bang within the 1° tolerance but chattering between laws near it; proportional "
          "slower with a steady-state error and V_Y driven closer to zero.", ""]
    for fig, scen, fl, smooth, pngs in R["heading"]:
        L += [f"**Fig. {fig}**:", ""] + [_img(p, out, f"Fig. {fig}") for p in pngs] + [""]
    L += ["## Chapter 6.2.1: the INS on the rotating platform", "", "### Table 6.5: gyro frequency compensation", "",
          "| f (Hz) | thesis uncomp gain, phase (rad) | ours | thesis comp gain, phase (rad) | ours | thesis Δt (ms) | ours Δt (ms) |",
          "|---|---|---|---|---|---|---|"]
    for r in R["table_6_5"]:
        t = r["thesis"]
        L.append(f"| {r['freq_hz']:g} | {t[0]:.2f}, {t[1]:.2f} | {r['uncomp_gain']:.2f}, {r['uncomp_phase_rad']:.2f} | "
                 f"{t[2]:.2f}, {t[3]:.2f} | {r['comp_gain']:.2f}, {r['comp_phase_rad']:.2f} | {t[4]:.2f} | {r['dt_ms']:.2f} |")
    L += ["", f"Circular in part: {CIRCULAR['6.5']}.", "", _img(R["fig_6_16"], out, "Table 6.5"), "",
          "### Tables 6.6 and 6.7 (`hover-gs bench ins`, seed 0" + (", quick: 15 s per case" if R["quick"] else "") + ")",
          "", "```", R["bench_table"], "```", ""]
    L += ["## Chapter 6.2.2: the experiments (emulated craft with the `lab` dissipation preset)", "",
          "| figure | mission | thesis | ours: final V_X, V_Y (m/s), Ω (rad/s), last 30 % |", "|---|---|---|---|"]
    words = {"6.21": "stabilises Ω faster than the simulation (friction)", "6.22": "agrees with the simulation",
             "6.23": "steady-state error in P_X", "6.24": "Ω ≈ 1.75 of 3 rad/s, ~2 s slower"}
    for fig, fl, _p in R["experiments"]:
        fin = fl.metrics.get("final", {})
        L.append(f"| {fig} | `{fl.name}` | {words[fig]} | {_f(fin.get('vx'))}, {_f(fin.get('vy'))}, {_f(fin.get('omega'))} |")
    L += ["", f"Fig. 6.24: {CIRCULAR['6.24']}.", ""]
    for fig, fl, pngs in R["experiments"]:
        L += [_img(p, out, f"Fig. {fig}") for p in pngs]
    fig, tr = R["trial"]
    L += ["", f"**Figs. {fig}** (§6.2.2.5 trial, θ̄ = 90° from the opposite heading): final θ error " +
          ", ".join(f"{law} {_f(f.metrics.get('summary', {}).get('final_error_deg.theta'), 2)}°" for law, f in tr.items()), ""]
    L += [_img(p, out, f"Fig. {fig}") for p in R["trial_png"]]
    L += ["", "## The gaps to the thesis, cause by cause (issue 15, item 3)", "",
          "Each cause removed alone from the shipped mission, then all together; share = (baseline − without) / "
          "(baseline − ideal twin), per seed (docs/results.md reads these).", "", gaps.render(R["gaps"])]
    path = out / "results.md"
    path.write_text("\n".join(L) + "\n")
    return path


def reproduce(out, *, quick: bool = False, say=print) -> Path:
    """Run everything into ``out`` and write ``out/results.md``."""
    out = Path(out)
    if (out / "figures").exists():
        shutil.rmtree(out / "figures")
    R = run_all(out, quick=quick, say=say)
    return render(R, out)
