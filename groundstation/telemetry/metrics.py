"""Figures of merit of a run (``metrics.json``, issue 7).

All on the *true* state columns of a trace (``x .. omega``), per mission phase:

* reference of each variable from the phase's law (:func:`phase_reference`);
* settling time per variable (:func:`settling_time`): from the phase start to the first controller step
  after which the variable stays inside its band about the reference (:data:`DEFAULT_BANDS`; the heading's
  is the larger of 3 deg and the law's pointing tolerance) at every later step of the phase; ``None`` if
  the phase ends outside.  A slow final approach counts: a heading that first comes within the band at
  3 s, leaves it and creeps back at 19.8 s settles at 19.8 s.  The θ plot shades the band and marks both
  times (:mod:`groundstation.plots`);
* first-reach time per variable: first sample inside the band;
* steady state: over the last :data:`STEADY_FRACTION` of the phase, the mean, the mean error and the rms
  error about the reference (rms about the mean where the law sets no reference);
* energy: the Lyapunov function of eq. 2.14 (kinetic energy) along the run, only for missions flown by law
  2.16 alone (``zero_velocity``), the one law it is a Lyapunov function of (elsewhere it means nothing);
* settings: every setting that changes the result (:func:`run_settings`: fidelity, seed, link, delay
  compensation, estimator and its noise model, the allocator's direction rule and where it came from, the
  truth overrides, the initial state);
* law switches per second (changes of phase, law or hybrid mode between controller steps);
* link statistics passed through from the runner (endpoint health) or computed from a tlog.

With an ideal twin, the same metrics for it and the rms difference real − ideal per variable.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ..control.allocation import effective_direction
from ..control.laws import lyapunov_2_14
from ..control.state import VehicleParams
from ..geometry import wrap_angle
from .trace import STATE, as_trace

# Settling bands (absolute): velocities m/s, angular velocity rad/s, heading rad, position m.
DEFAULT_BANDS = {"vx": 0.05, "vy": 0.05, "omega": 0.1, "theta": math.radians(3.0), "x": 0.10, "y": 0.10}
STEADY_FRACTION = 0.3
ENERGY_FRACTION = 1e-3   # "below 0.1 % of its start" (control acceptance for law 2.16)


# -- small pure functions (eq. 2.14 is control/laws.py's lyapunov_2_14, the wrap geometry.py's) -------------
def error_about(var: str, y, ref: float):
    """y − ref, wrapped to (−π, π] for the heading."""
    e = np.asarray(y, dtype=float) - ref
    return wrap_angle(e) if var == "theta" else e


def settling_time(t, err, band: float) -> float | None:
    """Time from ``t[0]`` after which |err| ≤ band holds to the last sample; 0 if it always holds; ``None``
    if the last sample is outside the band (or there are no samples)."""
    t = np.asarray(t, dtype=float)
    inside = np.abs(np.asarray(err, dtype=float)) <= band
    if len(t) == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    if len(outside) == 0:
        return 0.0
    return float(t[outside[-1] + 1] - t[0])


def first_reach_time(t, err, band: float) -> float | None:
    """Time from ``t[0]`` of the first sample with |err| ≤ band; ``None`` if none."""
    t = np.asarray(t, dtype=float)
    idx = np.flatnonzero(np.abs(np.asarray(err, dtype=float)) <= band)
    return float(t[idx[0]] - t[0]) if len(idx) else None


def count_switches(*labels) -> int:
    """Number of steps where any of the label sequences changes value."""
    n = min((len(lab) for lab in labels), default=0)
    if n < 2:
        return 0
    changed = np.zeros(n - 1, dtype=bool)
    for lab in labels:
        a = np.asarray(lab, dtype=object)[:n]
        changed |= a[1:] != a[:-1]
    return int(changed.sum())


def phase_reference(law: str, params: dict, vehicle: dict) -> dict:
    """The equilibrium each law drives the true state to (None: the law sets no reference for it).

    ``zero_velocity`` (2.16) and ``stop`` (ours): V = 0; ``constant_px`` (2.24/2.29/2.30): V_X = P̄_X/m, V_Y = Ω = 0;
    ``constant_pi`` (2.39): Ω = Π̄/J at the good limit point (0, 0, Π̄); ``heading`` (§2.3.3): θ = θ̄ and
    rest; ``goto`` (§2.3.1): the last waypoint (and its heading if given) and rest; ``manual``, ``idle``: none."""
    body = vehicle.get("body", {})
    m, J = float(body.get("mass_kg", 2.6)), float(body.get("inertia_kgm2", 0.096))
    rest = {"vx": 0.0, "vy": 0.0, "omega": 0.0}
    if law in ("zero_velocity", "stop"):
        return rest
    if law == "constant_px":
        vx = params.get("vx")
        if vx is None and params.get("px") is not None:
            vx = float(params["px"]) / m
        return {"vx": None if vx is None else float(vx), "vy": 0.0, "omega": 0.0}
    if law == "constant_pi":
        om = params.get("omega")
        if om is None and params.get("pi") is not None:
            om = float(params["pi"]) / J
        return {"vx": 0.0, "vy": 0.0, "omega": None if om is None else float(om)}
    if law == "heading":
        h = params.get("heading")
        return {**rest, "theta": None if h is None else float(h)}
    if law == "goto":
        wps = params.get("waypoints") or []
        if wps:
            last = wps[-1]
            last = list(last.values()) if isinstance(last, dict) else list(last)
            ref = {**rest, "x": float(last[0]), "y": float(last[1])}
            if len(last) > 2 and last[2] is not None:
                ref["theta"] = float(last[2])
            return ref
        return rest
    return {}


def _theta_band(params: dict) -> float:
    tol = params.get("tolerance_deg")
    base = DEFAULT_BANDS["theta"]
    return max(base, math.radians(float(tol))) if tol is not None else base


def _clean(v):
    if v is None:
        return None
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return None if math.isnan(v) else float(format(v, ".10g"))
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


# -- per phase -----------------------------------------------------------------------------------------------
BOUNDARY_EPS_S = 1e-4   # a step's time read back from a tlog is µs-rounded: boundaries are this wide


def phase_metrics(trace, t0: float, t1: float, reference: dict, bands: dict) -> dict:
    """Metrics of the samples with t0 ≤ t < t1 (the last phase includes t1); a sample within
    ``BOUNDARY_EPS_S`` of a boundary belongs to the phase that starts there (a replayed tlog's times carry
    µs rounding: the step at exactly t1 reads back as t1 - 1 µs)."""
    t = trace.column("t")
    sel = (t >= t0 - BOUNDARY_EPS_S) & ((t < t1 - BOUNDARY_EPS_S) | (t1 + BOUNDARY_EPS_S >= t[-1] if len(t) else False))
    ts = t[sel]
    out = {"t_start": t0, "t_end": t1, "samples": int(sel.sum()), "reference": {}, "settling_time_s": {},
           "first_reach_s": {}, "final": {}, "steady_mean_error": {}, "steady_rms_error": {}}
    if len(ts) == 0:
        return out
    n_steady = max(1, int(math.ceil(STEADY_FRACTION * len(ts))))
    for var in STATE:
        if not trace.has(var):
            continue
        y = trace.column(var)[sel]
        ok = ~np.isnan(y)
        if not ok.any():
            continue
        y, t_ok = y[ok], ts[ok]
        if var == "theta":
            y = np.unwrap(y)
        ys = y[-n_steady:]
        out["final"][var] = float(np.mean(ys))
        ref = reference.get(var)
        if ref is None:
            if var not in ("x", "y", "theta"):
                out["steady_rms_error"][var] = float(np.std(ys))
            continue
        out["reference"][var] = ref
        e = error_about(var, y, ref)
        band = bands[var]
        st = settling_time(t_ok, e, band)
        out["settling_time_s"][var] = None if st is None else st + float(t_ok[0] - t0)
        fr = first_reach_time(t_ok, e, band)
        out["first_reach_s"][var] = None if fr is None else fr + float(t_ok[0] - t0)
        es = e[-n_steady:]
        out["steady_mean_error"][var] = float(np.mean(es))
        out["steady_rms_error"][var] = float(np.sqrt(np.mean(es * es)))
    if "theta" in out["steady_mean_error"]:
        out["final_error_deg"] = {"theta": abs(math.degrees(out["steady_mean_error"]["theta"]))}
    return out


def leg_metrics(trace, t0: float, t1: float, waypoints, tolerance_m: float) -> list[dict]:
    """Per leg of a waypoint phase (goto, §2.3.1), on the true position: leg i runs from the end of leg i − 1
    (the phase start for the first) to the first sample within ``tolerance_m`` of waypoint i.  Each leg:
    ``target`` [x, y], ``reached`` (bool), ``t_reached_s`` (mission time, None if not reached), ``time_s``
    (its duration; None if not reached), ``distance_m`` (path length flown during it, to the phase end if not
    reached), ``closest_m`` (closest approach during it).  Legs after one not reached are not listed."""
    t = trace.column("t")
    sel = (t >= t0) & (t <= t1)
    t, x, y = t[sel], trace.column("x")[sel], trace.column("y")[sel]
    ok = ~(np.isnan(x) | np.isnan(y))
    t, x, y = t[ok], x[ok], y[ok]
    step = np.concatenate([[0.0], np.hypot(np.diff(x), np.diff(y))])
    path = np.cumsum(step)
    legs, i0, t_start = [], 0, float(t0)
    for w in waypoints:
        w = list(w.values()) if isinstance(w, dict) else list(w)
        if i0 >= len(t):
            break
        d = np.hypot(x[i0:] - float(w[0]), y[i0:] - float(w[1]))
        hit = np.flatnonzero(d <= tolerance_m)
        leg = {"target": [float(w[0]), float(w[1])], "closest_m": float(d.min())}
        if len(hit):
            j = i0 + int(hit[0])
            leg.update(reached=True, t_reached_s=float(t[j]), time_s=float(t[j]) - t_start,
                       distance_m=float(path[j] - path[i0]))
            legs.append(leg)
            i0, t_start = j, float(t[j])
        else:
            leg.update(reached=False, t_reached_s=None, time_s=None, distance_m=float(path[-1] - path[i0]))
            legs.append(leg)
            break
    return legs


def energy_metrics(trace, vehicle: dict) -> dict:
    p = VehicleParams.from_vehicle(vehicle)
    t = trace.column("t")
    vx, vy, omega = (np.asarray(trace.column(k), dtype=float) for k in ("vx", "vy", "omega"))
    V = lyapunov_2_14(p.m * vx, p.m * vy, p.J * omega, p)   # eq. 2.14 on the columns
    ok = ~np.isnan(V)
    if not ok.any():
        return {}
    t, V = t[ok], V[ok]
    out = {"initial_J": float(V[0]), "final_J": float(V[-1]), "peak_J": float(V.max()),
           "increase_steps": int(np.sum(np.diff(V) > 1e-12 * max(V[0], 1e-12)))}
    if V[0] > 0:
        below = np.flatnonzero(V <= ENERGY_FRACTION * V[0])
        out["time_to_0p1pct_s"] = float(t[below[0]] - t[0]) if len(below) else None
    return out


def switch_metrics(trace) -> dict:
    t = trace.column("t")
    labels = [trace.column(c) for c in ("phase", "law", "mode", "law_id") if trace.has(c)]
    n = count_switches(*labels) if labels else 0
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    out = {"law_switches": n, "law_switches_per_s": (n / span) if span > 0 else 0.0}
    if trace.has("mode"):
        out["mode_switches"] = count_switches(trace.column("mode"))
    return out


def _phases_of(mission, trace) -> list[tuple[int, str, dict, float, float]]:
    t = trace.column("t")
    if mission is None:
        return [(0, "", {}, float(t[0]) if len(t) else 0.0, float(t[-1]) if len(t) else 0.0)]
    wins = mission.phase_windows()
    return [(i, p.law, p.params, w[0], w[1]) for i, (p, w) in enumerate(zip(mission.phases, wins))]


def compute(recorder, mission=None, ideal=None, *, bands: dict | None = None) -> dict:
    """Metrics of a run (and of its ideal twin if given) as a JSON-ready dict."""
    trace = as_trace(recorder)
    ideal = as_trace(ideal)
    vehicle = mission.vehicle if mission is not None else {}
    out = {"mission": getattr(mission, "name", None), "samples": len(trace)}
    if mission is not None:
        out["settings"] = run_settings(mission)
    out.update(_run_metrics(trace, mission, vehicle, bands))
    link = dict(getattr(recorder, "link", {}) or {})
    if link:
        out["link"] = link
    meta = dict(getattr(recorder, "meta", {}) or {})
    if meta:
        out["meta"] = meta
    if ideal is not None and len(ideal):
        out["ideal"] = _run_metrics(ideal, mission, vehicle, bands)
        out["real_vs_ideal_rms"] = real_vs_ideal_rms(trace, ideal)
    out["summary"] = summarise(out)
    if out["phases"]:
        out["final"] = dict(out["phases"][-1]["final"])   # the last phase's steady values (console, summary line)
    return _clean(out)


def _run_metrics(trace, mission, vehicle, bands) -> dict:
    if len(trace) == 0:
        return {"phases": [], "switches": {"law_switches": 0, "law_switches_per_s": 0.0}}
    phases = []
    for i, law, params, t0, t1 in _phases_of(mission, trace):
        b = dict(DEFAULT_BANDS, theta=_theta_band(params), **(bands or {}))
        ref = phase_reference(law, params, vehicle) if law else {}
        pm = phase_metrics(trace, t0, t1, ref, b)
        pm.update(index=i, law=law)
        if law == "goto" and trace.has("x"):
            pm["legs"] = leg_metrics(trace, t0, t1, params.get("waypoints") or [], float(params.get("tolerance_m", 0.1)))
        phases.append(pm)
    out = {"phases": phases, "switches": switch_metrics(trace)}
    if energy_applies(mission):
        out["energy"] = energy_metrics(trace, vehicle)
    return out


def energy_applies(mission) -> bool:
    """Whether eq. 2.14's V is this mission's Lyapunov function: every phase flown by law 2.16 (or no
    mission to tell)."""
    if mission is None:
        return True
    return bool(mission.phases) and all(p.law == "zero_velocity" for p in mission.phases)


def run_settings(mission) -> dict:
    """Every setting of ``mission`` that changes its result, as recorded in ``metrics.json``: fidelity,
    seed, duration, link profile, delay compensation, the estimator with its full configuration (the noise
    model among it), the allocator's thrust-direction rule with its source (the mission's
    ``[control].allocation_direction``, the ``HOVER_GS_ALLOC_DIRECTION`` environment variable or the vehicle
    file's ``[allocation]``), the truth overrides of the emulated vehicle, the initial state and each phase's
    law parameters."""
    # here, not at the top: groundstation.ins loads the Kalman filters (filterpy), which replay and report
    # (metrics of a finished run) need none of
    from ..ins.config import merged_config

    control = dict(getattr(mission, "control", {}) or {})
    kind = control.get("estimator", "thesis")
    ins = merged_config(control.get("ins"), kind)
    direction, source = effective_direction(mission.vehicle, control.get("allocation_direction"))
    return {
        "fidelity": mission.fidelity, "seed": mission.seed, "duration_s": mission.duration,
        "link_profile": mission.link_profile or "none",
        "delay_compensation": bool(control.get("delay_compensation", False)),
        "estimator": kind,
        "ins_noise_model": ins["noise_model"],
        "ins_heading_noise_model": ins["heading_noise_model"] or ins["noise_model"],
        "ins": {k: (list(v) if isinstance(v, tuple) else v) for k, v in ins.items()},
        "allocation_direction": direction, "allocation_direction_source": source,
        "vehicle_overrides": dict(getattr(mission, "vehicle_overrides", {}) or {}),
        "vehicle_belief": dict(getattr(mission, "vehicle_belief", {}) or {}),
        "initial": dict(mission.initial),
        "phases": [{"law": p.law, "until": p.until, "params": dict(p.params)} for p in mission.phases],
    }


def real_vs_ideal_rms(trace, ideal) -> dict:
    """rms over the common time span of (real − ideal) per state variable, ideal interpolated onto the real
    controller steps (heading unwrapped before, difference wrapped after)."""
    t, ti = trace.column("t"), ideal.column("t")
    out = {}
    if len(t) == 0 or len(ti) < 2:
        return out
    sel = (t >= ti[0]) & (t <= ti[-1])
    for var in STATE:
        if not (trace.has(var) and ideal.has(var)):
            continue
        yi = ideal.column(var)
        y = trace.column(var)[sel]
        if var == "theta":
            yi = np.unwrap(yi)
        d = y - np.interp(t[sel], ti, yi)
        if var == "theta":
            d = wrap_angle(d)
        d = d[~np.isnan(d)]
        if len(d):
            out[var] = float(np.sqrt(np.mean(d * d)))
    return out


def summarise(metrics: dict) -> dict:
    """Flat figures of the *last* phase, the keys a mission's ``[thesis.expect]`` table may name:
    ``settling_time_s`` (the slowest of vx, vy, omega, theta), ``settling_time_s.<var>``,
    ``first_reach_s.<var>``, ``final.<var>``, ``reference.<var>``, ``steady_rms_error.<var>``,
    ``final_error_deg.theta``,
    ``settling_delay_vs_ideal_s.<var>``, ``energy_time_to_0p1pct_s``, ``law_switches_per_s``."""
    s: dict = {}
    phases = metrics.get("phases") or []
    if phases:
        last = phases[-1]
        for key in ("settling_time_s", "first_reach_s", "final", "reference", "steady_rms_error",
                    "steady_mean_error", "final_error_deg"):
            for var, v in (last.get(key) or {}).items():
                s[f"{key}.{var}"] = v
        st = [last["settling_time_s"].get(v) for v in ("vx", "vy", "omega", "theta")
              if v in last.get("settling_time_s", {})]
        if st:
            s["settling_time_s"] = None if any(x is None for x in st) else max(st)
        ideal = metrics.get("ideal")
        if ideal and ideal.get("phases"):
            il = ideal["phases"][-1]
            for var, v in (last.get("settling_time_s") or {}).items():
                vi = (il.get("settling_time_s") or {}).get(var)
                s[f"ideal.settling_time_s.{var}"] = vi
                s[f"settling_delay_vs_ideal_s.{var}"] = None if v is None or vi is None else v - vi
            ist = [(il.get("settling_time_s") or {}).get(v) for v in ("vx", "vy", "omega", "theta")
                   if v in (il.get("settling_time_s") or {})]
            if ist:
                s["ideal.settling_time_s"] = None if any(x is None for x in ist) else max(ist)
            for var, v in (il.get("final") or {}).items():
                s[f"ideal.final.{var}"] = v
            for var, v in (il.get("first_reach_s") or {}).items():
                s[f"ideal.first_reach_s.{var}"] = v
            if "final_error_deg" in il:
                s["ideal.final_error_deg.theta"] = il["final_error_deg"]["theta"]
    e = metrics.get("energy") or {}
    if "time_to_0p1pct_s" in e:
        s["energy_time_to_0p1pct_s"] = e["time_to_0p1pct_s"]
    sw = metrics.get("switches") or {}
    if "law_switches_per_s" in sw:
        s["law_switches_per_s"] = sw["law_switches_per_s"]
    return s


def write_metrics(path: str | os.PathLike, metrics: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metrics, indent=2, sort_keys=False, allow_nan=False) + "\n")
    return path
