"""Study figures: what a study computes from a run's trace rows beyond ``metrics.json`` (a sweep's
``figures = "NAME"``; kept in the run's ``metrics.json`` under ``figures`` and in ``sweep.csv`` as
``figures.*``).  The study scripts (``benchmarks/delay_compensation.py``, ``benchmarks/allocation_direction.py``,
``benchmarks/heading_real_fidelity.py``) run their grids through the sweep engine and build their tables from
these same figures.

All figures are on the *true* state (HOVER_SIM_TRUTH) at the controller steps; rows whose true ``vx`` is NaN
(before the first truth sample) are left out.

* ``delay_compensation`` (docs/delay_compensation.md): the energy of eq. 2.14 against its start — the time from
  which it stays below 10 / 5 / 2 % (s), the share left at 15 s — the tail (last :data:`TAIL_S` s) mean and peak
  energy (J) and its full-thrust reversals per second, and all thrust-direction reversals per second.  The
  study's verdict (:func:`verdict`) also needs the noise floor, a figure of other runs of the grid
  (:func:`reference_floor_J`).
* ``allocation_direction`` (docs/control.md, "Allocation: thrust direction"): reversals and ESC brake time per
  second, and the mission's headline figure (energy, velocity or turn-rate error, heading error, waypoints).
* ``control_goals`` (docs/control.md, issue 18; ``benchmarks/bench_control.py``): the turn's, the waypoints' or
  the stop's figures, by the mission's first law.
* ``heading`` (docs/control.md, "Heading at real fidelity"; ``benchmarks/heading_real_fidelity.py``): a heading
  mission's final error, the largest |error| of the last 5 s, the settling time, law switches per second, fan
  reversals, the final speed and |Ω|; the ideal twin's same figures; the band B and whether the run passes
  (:func:`heading_run_passes`).  The study's choice of a setting over many runs is :func:`choose_heading_setting`.
* ``heading_diagnose`` (the script's ``--mode diagnose``): :func:`heading_diagnosis` — what blocks step (5) of
  the proportional law, and step (8)'s provisioning on the turn steps (:func:`turn_log`, recorded while the run
  flies: :data:`FIGURE_RECORDERS`).
"""
from __future__ import annotations

import contextlib
import math

from ..control.laws import lyapunov_2_14
from ..control.state import VehicleParams
from ..geometry import wrap_angle

# -- delay compensation (issue 5) ---------------------------------------------------------------------------------
CONVERGE_FRACTION = 0.02
CONVERGE_WITHIN_S = 15.0
TAIL_S = 10.0                 # the verdict's tail: the last 10 s of the run
RPM_MAX = 12000.0             # [actuators].thrust_rpm_max of the vehicle file (section 4.2.1)
FULL_THRUST_FRACTION = 0.5    # a reversal between runs that each reach half of RPM_MAX (~0.5 N) is a full one
REVERSALS_PER_S_MAX = 0.2     # more full-thrust reversals per second in the tail: a sustained oscillation
FLOOR_FACTOR = 2.0            # the floor: twice the reference loop's tail peak (see reference_floor_J)
# -- allocation direction ----------------------------------------------------------------------------------------
ESC_BRAKE_S = 0.150           # §4.2.1, the ESC block of §6.1.1
INS_ALLOWANCE_DEG = 2.0       # as tests/acceptance/test_real_fidelity.py
WAYPOINT_REACH_M = 0.2


def finite_rows(rows) -> list:
    return [r for r in rows if math.isfinite(r["vx"])]


def true_energy(rows, vehicle: dict) -> list[float]:
    """Eq. 2.14 of the true state of each row (J), with the vehicle file's m and J."""
    p = VehicleParams.from_vehicle(vehicle)
    return [lyapunov_2_14(p.m * r["vx"], p.m * r["vy"], p.J * r["omega"], p) for r in rows]


def time_staying_below(t, frac, level: float):
    """The time from which ``frac`` stays below ``level`` to the end of the run (None if it ends above)."""
    t_in = None
    for ti, f in zip(reversed(t), reversed(frac)):
        if f >= level:
            break
        t_in = ti
    return t_in


def direction_reversals(rpm) -> tuple[int, int]:
    """(reversals, reverse→forward reversals) of a commanded RPM sequence, zeros skipped (each reverse→forward
    reversal costs the ESC's 150 ms brake)."""
    nz = [r for r in rpm if r != 0.0]
    rev = sum(1 for a, b in zip(nz, nz[1:]) if (a > 0) != (b > 0))
    r2f = sum(1 for a, b in zip(nz, nz[1:]) if a < 0 < b)
    return rev, r2f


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


def energy_figures(t, energy, rpm) -> dict:
    """The start-relative and tail figures of one run (before any floor is known): ``initial_J``, the times from
    which the energy stays below 10 / 5 / 2 % of its start, the share left at 15 s (%), and the tail's."""
    e0 = energy[0]
    out = {"initial_J": e0}
    if e0 > 0:
        frac = [e / e0 for e in energy]
        i15 = min(range(len(t)), key=lambda i: abs(t[i] - CONVERGE_WITHIN_S))
        out.update(t_below_2pct_s=time_staying_below(t, frac, CONVERGE_FRACTION),
                   energy_15s_pct=100 * frac[i15],
                   t_below_10pct_s=time_staying_below(t, frac, 0.10),
                   t_below_5pct_s=time_staying_below(t, frac, 0.05))
    else:
        out.update(t_below_2pct_s=None, energy_15s_pct=None, t_below_10pct_s=None, t_below_5pct_s=None)
    out.update(tail_figures(t, energy, rpm))
    return out


def reference_floor_J(reference_runs) -> float:
    """The noise floor (J): ``FLOOR_FACTOR`` times the largest tail peak (``tail_max_J``) of the reference runs
    — law 2.16 at Table 6.1's gains, compensation off, from rest, one run per reference seed.  From rest that
    loop only ever sees the INS's errors (velocity and Ω noise, the initial alignment) and the dead zone, so its
    tail energy is what the estimator's noise leaves when the loop is doing nothing wrong."""
    return FLOOR_FACTOR * max(r["tail_max_J"] for r in reference_runs)


def verdict(fig: dict, floor_J: float) -> dict:
    """The study's verdict from one run's :func:`energy_figures` and the noise floor ``floor_J``:

    * ``diverges``: the tail's mean energy is above the start's;
    * ``stable``: all three of (i) the issue's criterion — the energy falls below 2 % of its start within 15 s
      and stays below (``t_below_2pct_s`` is the time from which it stays there to the end of the run), (ii)
      the tail's mean energy is at the noise floor (≤ ``floor_J``), and (iii) the tail has no sustained
      full-thrust reversal oscillation (≤ ``REVERSALS_PER_S_MAX`` per second);
    * ``limit cycle``: anything else — the loop has lost asymptotic stability (or, never reaching the floor, has
      not shown it), whatever its start.
    (ii) and (iii) do not depend on the start energy: a limit cycle of 0.02 J is one whether the start was
    0.3 J or 2.6 J.  From a start at or below the floor (rest) there is nothing to fall from: the start-relative
    figures are None and (ii), (iii) decide."""
    e0 = fig["initial_J"]
    floor_ok = fig["tail_mean_J"] <= floor_J
    rev_ok = fig["tail_full_reversals_per_s"] <= REVERSALS_PER_S_MAX
    out = {"floor_J": floor_J, "initial_J": e0, "at_floor": floor_ok, "no_reversal_cycle": rev_ok}
    if e0 > floor_J:
        t2 = fig["t_below_2pct_s"]
        issue_ok = t2 is not None and t2 <= CONVERGE_WITHIN_S
        out.update({k: fig[k] for k in ("t_below_2pct_s", "energy_15s_pct", "t_below_10pct_s", "t_below_5pct_s")})
    else:
        issue_ok = True
        out.update(t_below_2pct_s=None, energy_15s_pct=None, t_below_10pct_s=None, t_below_5pct_s=None)
    if e0 > floor_J and fig["tail_mean_J"] > e0:
        v = "diverges"
    elif issue_ok and floor_ok and rev_ok:
        v = "stable"
    else:
        v = "limit cycle"
    out.update(verdict=v, issue_2pct_15s=issue_ok)
    out.update({k: fig[k] for k in ("tail_mean_J", "tail_max_J", "tail_full_reversals_per_s")})
    out["tail_mean_pct"] = 100 * fig["tail_mean_J"] / e0 if e0 > floor_J else None
    out["tail_max_pct"] = 100 * fig["tail_max_J"] / e0 if e0 > floor_J else None
    return out


def delay_compensation(mission, rows) -> dict:
    """The ``delay_compensation`` figure set of one run (see the module doc)."""
    rows = finite_rows(rows)
    t = [r["t"] for r in rows]
    rpm = [r["thrust_rpm"] for r in rows]
    out = energy_figures(t, true_energy(rows, mission.vehicle), rpm)
    out["flips_per_s"] = direction_reversals(rpm)[0] / float(mission.duration)
    return out


# -- allocation direction ----------------------------------------------------------------------------------------
def heading_band_deg(mission) -> float:
    """The acceptance band of a heading mission's final error: tolerance + the INS allowance (bang-bang and
    smooth); for the proportional law max(tolerance, the ideal twin's steady error) + the allowance."""
    p = mission.phases[-1].params
    if p.get("variant") == "proportional":
        from ..runs.driver import simulate_ideal_rows

        ideal = simulate_ideal_rows(mission)
        err = abs(sum(math.degrees(wrap_angle(r["theta"] - p["heading"])) for r in ideal[-25:]) / 25)
        return max(p["tolerance_deg"], err) + INS_ALLOWANCE_DEG
    return p.get("tolerance_deg", 1.0) + INS_ALLOWANCE_DEG


def allocation_direction(mission, rows) -> dict:
    """The ``allocation_direction`` figure set of one run (see the module doc)."""
    from ..control.state import VehicleParams

    vp = VehicleParams.from_vehicle(mission.vehicle)
    rows = finite_rows(rows)
    dur = float(mission.duration)
    rev, r2f = direction_reversals([r["thrust_rpm"] for r in rows])
    out = {"flips_per_s": rev / dur, "brake_s_per_s": r2f * ESC_BRAKE_S / dur}
    n = len(rows)
    tail = rows[int(0.7 * n):]

    def mean(key, rs=tail):
        return sum(r[key] for r in rs) / len(rs)

    laws = {ph.law for ph in mission.phases}
    last = mission.phases[-1]
    if "goto" in laws:
        goto = mission.phases[0]
        wps = goto.params["waypoints"]
        t_end = float(goto.until) if not isinstance(goto.until, str) else dur
        k = 0
        for r in rows:
            if r["t"] >= t_end or k >= len(wps):
                break
            if math.hypot(r["x"] - wps[k][0], r["y"] - wps[k][1]) < WAYPOINT_REACH_M:
                k += 1
        out["waypoints_reached"] = k
        out["waypoints"] = len(wps)
        out["final_dist_m"] = math.hypot(rows[-1]["x"] - wps[-1][0], rows[-1]["y"] - wps[-1][1])
    elif last.law == "heading":
        target = last.params["heading"]
        err = sum(math.degrees(wrap_angle(r["theta"] - target)) for r in rows[-25:]) / 25
        band = heading_band_deg(mission)
        tail_err = [math.degrees(wrap_angle(r["theta"] - target)) for r in tail]
        rms = math.sqrt(sum(e * e for e in tail_err) / len(tail_err))
        out.update(final_error_deg=err, band_deg=band, within=abs(err) <= band, rms_tail_deg=rms)
    elif last.law == "zero_velocity":
        e = true_energy(rows, mission.vehicle)
        out.update(energy_end_pct=100 * sum(e[-25:]) / 25 / e[0],
                   t_below_2pct_s=time_staying_below([r["t"] for r in rows], [x / e[0] for x in e], 0.02))
    elif last.law == "constant_px":
        ref = last.params["px"] / vp.m
        out.update(vx_mean=mean("vx"), vx_ref=ref, vx_err_pct=100 * (mean("vx") - ref) / abs(ref),
                   vy_mean=mean("vy"), omega_mean=mean("omega"))
    elif last.law == "constant_pi":
        ref = last.params["pi"] / vp.J
        out.update(omega_mean=mean("omega"), omega_ref=ref, omega_err_pct=100 * (mean("omega") - ref) / abs(ref),
                   vx_abs=abs(mean("vx")), vy_abs=abs(mean("vy")))
    return out


# -- control goals (issue 18; benchmarks/bench_control.py) ---------------------------------------------------------
TURN_GOAL = {"time_s": 3.2, "rms_deg": 0.5, "worst_deg": 1.0, "switches": 0}
TURN_HOLD_S = 10.0
FAST_LINK = "thesis-sim"          # the turn's goal holds as it is on this link ...
SLOW_LINK_FACTOR = 1.5            # ... and within 1.5x on the others (f2m-f2m-22k)
WAYPOINT_GOAL = {"corner_m": 0.1, "home_s": 60.0}
STOP_GOAL = {"t_0p1pct_s": 12.0, "omega_end": 0.02, "v_end": 0.01}
ENERGY_FRACTION = 1e-3


def turn_figures(rows, target: float, t_goal: float, t_start: float = 0.0) -> dict:
    """The turn goal's figures: the first time within 1° (s); over the :data:`TURN_HOLD_S` from ``t_goal``, the
    rms and largest |error| (deg), the mode switches, and the estimate's rms heading error (deg).  Times count
    from ``t_start`` (s of mission time), the start of the turn's phase (rows before it are not counted)."""
    import numpy as np

    t = np.array([r["t"] for r in rows]) - t_start
    err = np.degrees(wrap_angle(np.array([r["theta"] for r in rows]) - target))
    inside = np.flatnonzero((np.abs(err) <= 1.0) & (t >= 0.0))
    sel = (t >= t_goal) & (t <= t_goal + TURN_HOLD_S)
    modes = [r["mode"] for r in rows]
    sw = sum(1 for i in range(1, len(modes)) if sel[i] and modes[i] != modes[i - 1])
    est = np.degrees(wrap_angle(np.array([r["est_theta"] for r in rows]) - np.array([r["theta"] for r in rows])))
    return {"time_s": float(t[inside[0]]) if len(inside) else math.inf,
            "rms_deg": float(np.sqrt(np.mean(err[sel] ** 2))), "worst_deg": float(np.max(np.abs(err[sel]))),
            "switches": float(sw), "est_rms_deg": float(np.sqrt(np.mean(est[sel] ** 2)))}


def waypoint_figures(rows, phase) -> dict:
    """The waypoints goal's figures: the largest of the closest approaches to the corners (m) and the time home
    is first within the corner tolerance (s) (:func:`groundstation.telemetry.metrics.leg_metrics`, in order)."""
    from ..telemetry.metrics import leg_metrics
    from ..telemetry.trace import as_trace

    wps = phase.params["waypoints"]
    legs = leg_metrics(as_trace(rows), 0.0, float(phase.until) if phase.until != "end" else math.inf, wps,
                       WAYPOINT_GOAL["corner_m"])
    closest = [lg["closest_m"] for lg in legs[:len(wps) - 1]]
    closest += [math.inf] * (len(wps) - 1 - len(closest))
    home = legs[-1]["t_reached_s"] if len(legs) == len(wps) and legs[-1]["reached"] else None
    return {"corner_m": max(closest), "home_s": math.inf if home is None else float(home)}


def stop_figures(rows, p: VehicleParams) -> dict:
    """The stop goal's figures: the time from which the energy (eq. 2.14) stays below 0.1 % of its start (s); the
    largest |Ω| (rad/s) and |v| (m/s) over the last 0.5 s."""
    import numpy as np

    t = np.array([r["t"] for r in rows])
    vx, vy, om = (np.array([r[c] for r in rows]) for c in ("vx", "vy", "omega"))
    E = lyapunov_2_14(p.m * vx, p.m * vy, p.J * om, p)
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


def turn_goal_time_s(link_profile: str | None) -> float:
    return TURN_GOAL["time_s"] * (1.0 if link_profile == FAST_LINK else SLOW_LINK_FACTOR)


def turn_phase(mission) -> tuple:
    """The turn of a turn mission: (index of its heading phase, its start in s), or (None, None).  The heading
    phase is the first phase, or follows still phases only (``idle``: no force on a craft at rest, e.g.
    turn_fast's INS alignment), whose end is then the turn's time zero ("from rest")."""
    for i, ph in enumerate(mission.phases):
        if ph.law == "heading":
            return i, (float(mission.phases[i - 1].until) if i else 0.0)
        if ph.law != "idle":
            break
    return None, None


def control_goals(mission, rows) -> dict:
    """The ``control_goals`` figure set: the turn's (a heading mission), the waypoints' (a goto mission) or the
    stop's (any other), as benchmarks/bench_control.py reports them."""
    rows = finite_rows(rows)
    law = mission.phases[0].law
    i, t_start = turn_phase(mission)
    if i is not None:
        return turn_figures(rows, mission.phases[i].params["heading"], turn_goal_time_s(mission.link_profile),
                            t_start)
    if law == "goto":
        return waypoint_figures(rows, mission.phases[0])
    return stop_figures(rows, VehicleParams.from_vehicle(mission.vehicle))


# -- heading (docs/control.md, "Heading at real fidelity"; benchmarks/heading_real_fidelity.py) ------------------
HEADING_LAST_S = 5.0          # the run's last 5 s: the largest |error| there
HEADING_FINAL_STEPS = 25      # the final error, speed and |Omega|: means over the last 25 controller steps (0.5 s)


def heading_errors_deg(rows, target: float):
    """The heading error of each row against ``target`` (rad), wrapped to [-180, 180) deg."""
    import numpy as np

    th = np.array([r["theta"] for r in rows], float)
    return np.degrees(np.remainder(th - target + math.pi, 2 * math.pi) - math.pi)


def settling_time_s(t, err_deg, band_deg: float) -> float:
    """The first time after which |error| stays within ``band_deg`` to the end (inf if it ends outside)."""
    import numpy as np

    out = np.abs(err_deg) > band_deg
    if out[-1]:
        return math.inf
    idx = np.nonzero(out)[0]
    return float(t[0] if len(idx) == 0 else t[idx[-1] + 1])


def heading_run_figures(rows, target: float, duration: float, tolerance_deg: float) -> dict:
    """One heading run's figures (rows with a finite true state): ``final_deg`` (mean error of the last 0.5 s),
    ``max_last5_deg`` (largest |error| in the last 5 s), ``settle_s`` (:func:`settling_time_s` within
    tolerance + :data:`INS_ALLOWANCE_DEG`), ``switches_per_s`` (the law's stop/turn switches per second of the
    mission), ``reversals`` (sign changes of the commanded fan RPM, zeros skipped), ``speed_end`` (m/s) and
    ``omega_end`` (|Omega|, rad/s) over the last 0.5 s.  Rows without ``thrust_rpm`` (the ideal twin) count 0."""
    import numpy as np

    err = heading_errors_deg(rows, target)
    t = np.array([r["t"] for r in rows], float)
    rpm = np.array([r.get("thrust_rpm", 0.0) for r in rows], float)
    nz = rpm[rpm != 0]
    n = HEADING_FINAL_STEPS
    return {
        "final_deg": float(np.mean(err[-n:])),
        "max_last5_deg": float(np.max(np.abs(err[t > t[-1] - HEADING_LAST_S]))),
        "settle_s": settling_time_s(t, err, tolerance_deg + INS_ALLOWANCE_DEG),
        "switches_per_s": float(rows[-1]["switches"]) / duration,
        "reversals": int(np.sum(nz[1:] * nz[:-1] < 0)) if len(nz) > 1 else 0,
        "speed_end": float(np.mean([math.hypot(r["vx"], r["vy"]) for r in rows[-n:]])),
        "omega_end": float(np.mean([abs(r["omega"]) for r in rows[-n:]])),
    }


def heading_pass_band_deg(variant: str, tolerance_deg: float, ideal_final_deg: float | None = None) -> float:
    """The band B a run must end in: δ for bang-bang; for the proportional law, which keeps a steady-state
    error even in the ideal model (§6.1.6), max(δ, |the ideal twin's final error|) — the acceptance's rule."""
    if variant == "proportional" and ideal_final_deg is not None:
        return max(tolerance_deg, abs(ideal_final_deg))
    return tolerance_deg


def heading_run_passes(f: dict, band: float) -> bool:
    """The study's rule, step 1: a run passes when its final error is within the band B and the largest |error|
    of its last 5 s within B + the INS allowance (2 deg, as tests/acceptance/test_real_fidelity.py)."""
    return abs(f["final_deg"]) <= band and f["max_last5_deg"] <= band + INS_ALLOWANCE_DEG


def choose_heading_setting(results: dict):
    """The study's rule, fixed before its sweep was run: ``results`` maps a setting (any hashable; the script's
    (params, delay compensation)) to the (figures, band) of every run of it (all scenarios, all seeds).
    Step 2: a setting passes when every run passes (:func:`heading_run_passes`); step 3: among the passing
    settings the smallest band, then the fastest (the smallest worst ``settle_s``), then delay compensation off
    (the simpler loop; the setting's last element).  Returns the chosen setting, or None when none passes."""
    passing = []
    for key, runs in results.items():
        if runs and all(heading_run_passes(f, b) for f, b in runs):
            passing.append((max(b for _, b in runs), max(f["settle_s"] for f, _ in runs), key[-1], key))
    if not passing:
        return None
    return min(passing, key=lambda x: (x[0], x[1], x[2]))[3]


def heading(mission, rows) -> dict:
    """The ``heading`` figure set of one run of a heading mission (its first phase): :func:`heading_run_figures`
    of the run, ``ideal`` the same of its ideal twin (:func:`groundstation.runs.driver.simulate_ideal_rows`),
    ``band_deg`` (:func:`heading_pass_band_deg`) and ``passes`` (:func:`heading_run_passes`)."""
    from ..runs.driver import simulate_ideal_rows

    p = mission.phases[0].params
    duration = float(mission.duration)
    out = heading_run_figures(finite_rows(rows), p["heading"], duration, p["tolerance_deg"])
    ideal = heading_run_figures(simulate_ideal_rows(mission), p["heading"], duration, p["tolerance_deg"])
    band = heading_pass_band_deg(p.get("variant"), p["tolerance_deg"], ideal["final_deg"])
    out.update(ideal=ideal, band_deg=band, passes=heading_run_passes(out, band))
    return out


def stillness_diagnosis(rows, target: float, tolerance_deg: float, k: float, vehicle, tau: float = 0.25) -> dict:
    """What blocks step (5) in one run.  Over the controller steps in mode "stop" with the estimate's heading
    error outside δ (after the first second): the fraction where eq. 2.48, V < ε(−J k θ̂), holds on the truth, on
    the raw estimate and on the estimate's velocities low-passed with ``tau``; the median of V/ε for each; and per
    stop episode the c = Π + d P_Y of the truth at its start (law 2.16 changes c only by ċ = −d P_X Π/J) with
    :func:`~groundstation.control.heading.reentry_error_min` of it and the truth heading's drift over the
    episode."""
    import numpy as np

    from ..control import laws
    from ..control.heading import reentry_error_min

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
    law saw, its Π̄ and |v| of eq. 2.69 with ε = W_Π̄ (eq. 2.36): step (8)'s provisioning on the real traces.
    Entries: (t, the law's heading error, Ω, Π̄, |v|, J k, J).  Only the lockstep run's steps are kept (the log
    is emptied when :func:`groundstation.runs.lockstep.run_lockstep` starts: the ideal twin flown before it
    steps the same law class)."""
    from ..control import laws
    from ..control.heading import HybridHeadingLaw
    from ..runs import lockstep

    log = []
    orig, orig_run = HybridHeadingLaw.step, lockstep.run_lockstep

    def step(self, t, s):
        out = orig(self, t, s)
        if self.mode == "turn":
            Px, Py, Pi = s.momenta(self.p)
            w = laws.lyapunov_2_36(Px, Py, Pi, self.pi_bar, self.p)
            log.append((t, self.error(s), s.omega, self.pi_bar,
                        laws.provisioning_bound_2_69(w, self.pi_bar, self.p), self.p.J * self.k, self.p.J))
        return out

    def run_lockstep(*args, **kwargs):
        del log[:]
        return orig_run(*args, **kwargs)

    HybridHeadingLaw.step, lockstep.run_lockstep = step, run_lockstep
    try:
        yield log
    finally:
        HybridHeadingLaw.step, lockstep.run_lockstep = orig, orig_run


def provisioning_figures(log) -> dict:
    """From :func:`turn_log`: the fraction of turn steps where |v| (not J k |θ̂|) sets Π̄* (step 8), the fraction
    where Π̄ points against the error (sign(Π̄) = −sign(θ̂)), and the median |Ω|/|Ω̄| (Ω̄ = Π̄/J: how far the
    craft's turn rate is above the reference)."""
    import numpy as np

    if not log:
        return {"v_binds": math.nan, "sign_ok": math.nan, "omega_over_ref": math.nan}
    a = np.array(log, float)
    err, om, pib, v, jk, J = a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5], a[:, 6]
    return {"v_binds": float(np.mean(v > jk * np.abs(err))),
            "sign_ok": float(np.mean(np.sign(pib) == -np.sign(err))),
            "omega_over_ref": float(np.median(np.abs(om) / np.maximum(np.abs(pib) / J, 1e-12)))}


def heading_diagnosis(mission, rows, log) -> dict:
    """The ``heading_diagnose`` figure set (``log``: the run's :func:`turn_log`): the run's
    :func:`heading_run_figures` (``run``), its :func:`stillness_diagnosis` (``stillness``; k of the phase, 1 if
    it has none), :func:`provisioning_figures` of the turn steps (``provisioning``, with ``turn_steps``), and over
    the last 2 s (100 steps): the share of steps in mode "turn", mean V_Y and Ω, and law 2.39's bad limit point
    V_Y = −d Π̄/J of the last Π̄ (``bad_vy``; NaN without a turn step)."""
    import numpy as np

    rows = finite_rows(rows)
    p = mission.phases[0].params
    d = stillness_diagnosis(rows, p["heading"], p["tolerance_deg"], p.get("k", 1.0), mission.vehicle)
    last = rows[-100:]
    bad_vy = -VehicleParams.from_vehicle(mission.vehicle).d * log[-1][3] / log[-1][6] if log else math.nan
    return {"run": heading_run_figures(rows, p["heading"], float(mission.duration), p["tolerance_deg"]),
            "stillness": d, "provisioning": provisioning_figures(log), "turn_steps": len(log),
            "in_turn_last2s": sum(r["mode"] == "turn" for r in last) / len(last),
            "vy_end": float(np.mean([r["vy"] for r in last])), "omega_end": float(np.mean([r["omega"] for r in last])),
            "bad_vy": bad_vy}


# figure sets that watch the run as it flies: name -> a context manager entered around the run, whose value is
# handed to the set's function as its third argument (groundstation/sweep/engine.py, run_task)
FIGURE_RECORDERS = {"heading_diagnose": turn_log}


# name -> (function, main figures for sweep.md: (key, how the worst is taken: "max" | "min" | "abs"))
FIGURE_SETS = {
    "delay_compensation": (delay_compensation, (("t_below_10pct_s", "max"), ("t_below_2pct_s", "max"),
                                                ("tail_mean_J", "max"), ("tail_full_reversals_per_s", "max"),
                                                ("flips_per_s", "max"))),
    "allocation_direction": (allocation_direction, (("flips_per_s", "max"), ("brake_s_per_s", "max"),
                                                    ("energy_end_pct", "max"), ("t_below_2pct_s", "max"),
                                                    ("vx_err_pct", "abs"), ("omega_err_pct", "abs"),
                                                    ("final_error_deg", "abs"), ("rms_tail_deg", "max"),
                                                    ("waypoints_reached", "min"), ("final_dist_m", "max"))),
    "control_goals": (control_goals, (("time_s", "max"), ("rms_deg", "max"), ("worst_deg", "max"),
                                      ("switches", "max"), ("corner_m", "max"), ("home_s", "max"),
                                      ("t_0p1pct_s", "max"), ("omega_end", "max"), ("v_end", "max"))),
    "heading": (heading, (("final_deg", "abs"), ("max_last5_deg", "max"), ("settle_s", "max"),
                          ("switches_per_s", "max"), ("reversals", "max"), ("speed_end", "max"),
                          ("omega_end", "max"), ("band_deg", "max"), ("passes", "min"))),
    "heading_diagnose": (heading_diagnosis, (("run.final_deg", "abs"), ("stillness.holds_truth", "min"),
                                            ("provisioning.v_binds", "max"), ("turn_steps", "max"))),
}


def figure_set(name: str):
    """The function of figure set ``name`` (KeyError names the known ones)."""
    if name not in FIGURE_SETS:
        raise KeyError(f"unknown figure set {name!r} (known: {', '.join(FIGURE_SETS)})")
    return FIGURE_SETS[name][0]


def main_figures(name: str | None) -> tuple:
    return FIGURE_SETS[name][1] if name else ()
