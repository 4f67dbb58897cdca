"""Rebuild a run's trace and link statistics from its ``telemetry.tlog`` (``hover-gs replay``).

One trace row per ground-station HOVER_CONTROL record (one per controller step, sysid 255):

* ``t`` — the record's ``time_usec`` less the mission start: the clock time of the GS's
  ``"hover-gs mission NAME"`` STATUSTEXT when the log has one, else one controller period before the first
  HOVER_CONTROL (the autopilot's first step comes one period after the start);
* truth ``x .. omega`` — HOVER_SIM_TRUTH (either link) interpolated at the step's time (heading unwrapped);
  NaN when the log carries no truth (a run against real hardware);
* ``est_*`` — the GS's latest (sysid 255, or component 191 as ``--forward`` sends them) ATTITUDE (``yaw`` → est_theta, ``yawspeed`` → est_omega) and LOCAL_POSITION_NED
  (``x, y``; ``vx, vy`` are room-frame and are turned into body velocities with the estimated heading,
  V = Bᵀ ṙ of eq. 2.5) before the step; NaN when the log has none;
* ``fx_cmd .. fy_applied``, ``phase`` and ``law_id`` from HOVER_CONTROL; ``law`` the mission phase's law
  (or the HOVER_LAW name without a mission); ``rudder_pulse_us``/``thrust_rpm`` from the latest
  HOVER_ACTUATOR_CMD.

Record timestamps may carry an epoch offset (``TlogWriter(time_offset_s=...)``); it is measured from the first
HOVER_CONTROL (record time − time_usec) and removed, so all times are on the run's clock.
"""
from __future__ import annotations

import math
import os
from collections import Counter, defaultdict

import numpy as np

from links.mavlink_constants import ESTIMATOR_COMPID, GCS_SYSID
from links.mavlink_dialect import dialect

from .tlog import parse_mission_text, read_tlog
from .trace import TraceRecorder

CONTROL_PERIOD_S = 0.020


def law_names_by_id() -> dict[int, str]:
    """HOVER_LAW enum values → law names of the mission schema (``HOVER_LAW_CONSTANT_PX_REVERSE`` →
    ``constant_px``)."""
    enum = dialect().enums["HOVER_LAW"]
    out = {}
    for value, entry in enum.items():
        name = getattr(entry, "name", "")
        if not name.startswith("HOVER_LAW_") or name.endswith("ENUM_END"):
            continue
        n = name[len("HOVER_LAW_"):].lower()
        out[int(value)] = "constant_px" if n == "constant_px_reverse" else n
    return out


class TlogReplay:
    """Everything :func:`replay_tlog` found: the trace, the link statistics and the mission name."""

    def __init__(self, trace: TraceRecorder, link: dict, mission_name: str | None, t0: float, info: dict):
        self.trace, self.link, self.mission_name, self.t0, self.info = trace, link, mission_name, t0, info


def replay_tlog(path: str | os.PathLike, mission=None) -> TlogReplay:
    """Read ``path`` and rebuild the trace (see the module doc).  ``mission`` (a loaded Mission) names the
    phases' laws; without it the log's mission STATUSTEXT gives ``mission_name``."""
    names = law_names_by_id()
    truth: list[tuple] = []
    controls: list[dict] = []
    mission_name = None
    t_start_rec = None
    est = {"x": math.nan, "y": math.nan, "theta": math.nan, "vxn": math.nan, "vyn": math.nan, "omega": math.nan}
    cmd = {"rudder_pulse_us": math.nan, "thrust_rpm": math.nan}
    stats = _LinkStats()
    offset = None
    n_records = 0
    for t_rec, link, msg in read_tlog(path):
        n_records += 1
        stats.add(t_rec, link, msg)
        mtype = msg.get_type()
        src = msg.get_srcSystem()
        if mtype == "HOVER_SIM_TRUTH":
            truth.append((msg.time_usec * 1e-6, msg.x, msg.y, msg.theta, msg.vx, msg.vy, msg.omega, msg.fx, msg.fy))
            continue
        estimator = src == GCS_SYSID or msg.get_srcComponent() == ESTIMATOR_COMPID
        if mtype == "ATTITUDE" and estimator:
            est["theta"], est["omega"] = msg.yaw, msg.yawspeed
        elif mtype == "LOCAL_POSITION_NED" and estimator:
            est["x"], est["y"], est["vxn"], est["vyn"] = msg.x, msg.y, msg.vx, msg.vy
        elif src != GCS_SYSID:
            continue
        elif mtype == "STATUSTEXT":
            name = parse_mission_text(msg.text)
            if name and mission_name is None:
                mission_name, t_start_rec = name, t_rec
        elif mtype == "HOVER_ACTUATOR_CMD":
            cmd["rudder_pulse_us"], cmd["thrust_rpm"] = msg.rudder_pulse_us, msg.thrust_rpm
        elif mtype == "HOVER_CONTROL":
            t_clock = msg.time_usec * 1e-6
            if offset is None:
                offset = t_rec - t_clock
            controls.append({"t_clock": t_clock, "law_id": int(msg.law), "phase": int(msg.phase),
                             "fx_cmd": msg.fx_cmd, "fy_cmd": msg.fy_cmd, "fx_applied": msg.fx_applied,
                             "fy_applied": msg.fy_applied, **_est_row(est), **cmd})
    if offset is None:
        offset = 0.0
    if t_start_rec is not None:
        t0 = t_start_rec - offset
    elif controls:
        steps = np.diff([c["t_clock"] for c in controls[:50]])
        period = float(np.median(steps)) if len(steps) else CONTROL_PERIOD_S
        t0 = controls[0]["t_clock"] - period
    else:
        t0 = 0.0
    rec = TraceRecorder()
    tt = cols = None
    if truth:
        arr = np.array(sorted(truth), dtype=float)
        tt, cols = arr[:, 0], arr[:, 1:].copy()
        cols[:, 2] = np.unwrap(cols[:, 2])
    phases = list(getattr(mission, "phases", []) or [])
    for c in controls:
        row = {"t": c["t_clock"] - t0}
        tv = c["t_clock"]
        if tt is not None and tt[0] <= tv <= tt[-1]:
            vals = [float(np.interp(tv, tt, cols[:, k])) for k in range(cols.shape[1])]
        else:
            vals = [math.nan] * 8
        row.update(zip(("x", "y", "theta", "vx", "vy", "omega"), vals[:6]))
        row.update({k: c[k] for k in ("est_x", "est_y", "est_theta", "est_vx", "est_vy", "est_omega",
                                      "fx_cmd", "fy_cmd", "fx_applied", "fy_applied")})
        ph = c["phase"]
        row["law"] = phases[ph].law if ph < len(phases) else names.get(c["law_id"], str(c["law_id"]))
        row.update(phase=ph, law_id=c["law_id"], fx_true=vals[6], fy_true=vals[7],
                   rudder_pulse_us=c["rudder_pulse_us"], thrust_rpm=c["thrust_rpm"])
        rec.append(row)
    link_stats = stats.summary()
    rec.link = {"tlog": link_stats}
    info = {"records": n_records, "controller_steps": len(controls), "truth_samples": len(truth),
            "time_offset_s": offset}
    return TlogReplay(rec, link_stats, mission_name, t0, info)


def _est_row(est: dict) -> dict:
    th = est["theta"]
    vxn, vyn = est["vxn"], est["vyn"]
    if math.isnan(th) or math.isnan(vxn):
        bvx = bvy = math.nan
    else:  # body velocity V = B(theta)^T r_dot (eq. 2.5)
        c, s = math.cos(th), math.sin(th)
        bvx, bvy = c * vxn + s * vyn, -s * vxn + c * vyn
    return {"est_x": est["x"], "est_y": est["y"], "est_theta": th, "est_vx": bvx, "est_vy": bvy,
            "est_omega": est["omega"]}


class _LinkStats:
    """Message and byte counts per direction, MAVLink sequence gaps per source (loss), message rates."""

    def __init__(self) -> None:
        self.t_first = self.t_last = None
        self.by_dir = defaultdict(lambda: {"msgs": 0, "bytes": 0, "lost": 0})
        self.types = defaultdict(Counter)
        self.last_seq: dict = {}

    def add(self, t: float, link: int, msg) -> None:
        self.t_first = t if self.t_first is None else self.t_first
        self.t_last = t
        src = (msg.get_srcSystem(), msg.get_srcComponent(), link)
        d = "uplink" if src[0] == GCS_SYSID else ("truth" if link == 1 else "downlink")
        rec = self.by_dir[d]
        rec["msgs"] += 1
        rec["bytes"] += len(msg.get_msgbuf())
        self.types[d][msg.get_type()] += 1
        seq = msg.get_seq()
        prev = self.last_seq.get(src)
        if prev is not None and d != "uplink":   # the GS's own log interleaves sent and local-only frames
            gap = (seq - prev - 1) % 256
            if gap < 128:
                rec["lost"] += gap
        self.last_seq[src] = seq

    def summary(self) -> dict:
        span = (self.t_last - self.t_first) if self.t_first is not None else 0.0
        out = {"duration_s": span}
        for d, rec in sorted(self.by_dir.items()):
            total = rec["msgs"] + rec["lost"]
            out[d] = {
                **rec,
                "loss_fraction": rec["lost"] / total if total else 0.0,
                "msgs_per_s": rec["msgs"] / span if span > 0 else None,
                "bytes_per_s": rec["bytes"] / span if span > 0 else None,
                "types": dict(sorted(self.types[d].items())),
            }
        return out
