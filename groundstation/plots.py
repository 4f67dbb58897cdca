"""PNG plots of a run, laid out like the thesis's Figures 6.7–6.12 (matplotlib, Agg backend).

One figure per state variable against time — (a) longitudinal velocity V_X, (b) lateral velocity V_Y,
(c) angular velocity Ω, (d) heading θ — with the real run as a solid blue line and the ideal run dashed red,
as in the thesis; the INS estimate is drawn thin grey for reference.  With the mission given, each panel
shades the settling band about the last phase's reference and marks the first-reach and settling times of
``metrics.json`` (the same functions compute both, :mod:`groundstation.telemetry.metrics`).  Plus the x–y
path (room frame, x right, y *down* so that the thesis's clockwise angles look clockwise; start, end,
waypoints and the beacons in view in the legend) and the commanded vs applied forces.

:func:`thesis_figure` draws one of the thesis's multi-panel figures (6.7–6.12) from several traces on
shared axes, for ``hover-gs reproduce``.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .telemetry.trace import as_trace

# (column, file stem, title, y label) — Figures 6.7-6.12 (a)-(d)
STATE_PLOTS = (
    ("vx", "vx", "Longitudinal velocity ($V_X$)", "$V_X$ (m/s)"),
    ("vy", "vy", "Lateral velocity ($V_Y$)", "$V_Y$ (m/s)"),
    ("omega", "omega", r"Angular velocity ($\Omega$)", r"$\Omega$ (rad/s)"),
    ("theta", "theta", r"Heading ($\theta$)", r"$\theta$ (rad)"),
)
REAL_STYLE = {"color": "tab:blue", "linestyle": "-", "linewidth": 1.2}
IDEAL_STYLE = {"color": "tab:red", "linestyle": "--", "linewidth": 1.4}
EST_STYLE = {"color": "0.55", "linestyle": "-", "linewidth": 0.6, "alpha": 0.8}


def new_figure(figsize: tuple[float, float], nrows: int = 1, *, sharex: bool = False,
               margins: dict | None = None):
    """A figure with its own Agg canvas (no pyplot: no figure manager, nothing to close) and ``nrows``
    stacked axes.  The margins are fixed (``subplots_adjust``) rather than found by ``tight_layout``, which
    draws every text once more to measure it: with six figures per run it was half the plotting time."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    fig.subplots_adjust(**(margins or {}))
    return fig, axes


# Fixed margins (fractions of the figure) for the figure sizes below, checked by eye against the labels.
STATE_MARGINS = {"left": 0.11, "right": 0.98, "bottom": 0.13, "top": 0.91}
FORCE_MARGINS = {"left": 0.10, "right": 0.98, "bottom": 0.10, "top": 0.93, "hspace": 0.08}
PATH_MARGINS = {"left": 0.09, "right": 0.73, "bottom": 0.08, "top": 0.94}


def _col(trace, name):
    if trace is None or not trace.has(name):
        return None
    y = np.asarray(trace.column(name), dtype=float)
    if np.all(np.isnan(y)):
        return None
    if name.endswith("theta"):  # continuous heading, as the thesis plots it (e.g. up to 5 rad in Fig. 6.11d)
        y = y.copy()
        ok = ~np.isnan(y)
        y[ok] = np.unwrap(y[ok])
    return y


def settling_marks(trace, mission) -> dict:
    """var → (reference, band, first-reach time, settling time) of the last phase, from the metrics code (so
    the plot shows exactly what ``metrics.json`` says); {} without a mission."""
    if mission is None:
        return {}
    from .telemetry import metrics

    _i, law, params, t0, t1 = metrics._phases_of(mission, trace)[-1]
    ref = metrics.phase_reference(law, params, mission.vehicle) if law else {}
    bands = dict(metrics.DEFAULT_BANDS, theta=metrics._theta_band(params))
    pm = metrics.phase_metrics(trace, t0, t1, ref, bands)
    return {v: (ref[v], bands[v], pm["first_reach_s"].get(v), pm["settling_time_s"].get(v))
            for v in pm["reference"]}


def _mark(ax, var: str, marks: dict, y) -> None:
    if var not in marks:
        return
    ref, band, first, settle = marks[var]
    if var == "theta" and y is not None and len(y):
        # the reference on the branch the continuous heading ends on
        ref = ref + 2.0 * np.pi * np.round((np.nanmean(y[-max(1, len(y) // 5):]) - ref) / (2.0 * np.pi))
    unit = {"vx": "m/s", "vy": "m/s", "omega": "rad/s", "theta": "rad", "x": "m", "y": "m"}.get(var, "")
    ax.axhspan(ref - band, ref + band, color="tab:green", alpha=0.12, label=f"settling band ±{band:.3g} {unit}")
    if first is not None:
        ax.axvline(first, color="tab:green", linestyle=":", linewidth=1.0, label=f"first inside {first:.2f} s")
    if settle is not None:
        ax.axvline(settle, color="tab:green", linestyle="-.", linewidth=1.0, label=f"settled {settle:.2f} s")


def make_plots(out_dir: str | os.PathLike, trace, ideal_trace=None, room: dict | None = None,
               title: str | None = None, *, dpi: int = 110, mission=None) -> list[Path]:
    """Write vx.png, vy.png, omega.png, theta.png, path.png and forces.png into ``out_dir``; return the paths.

    ``trace``/``ideal_trace``: a :class:`~groundstation.telemetry.trace.TraceRecorder` (or anything
    :func:`~groundstation.telemetry.trace.as_trace` accepts); ``room``: the mission's room dict (beacons);
    ``mission``: shade the settling band and mark the first-reach and settling times, draw the waypoints."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trace = as_trace(trace)
    ideal = as_trace(ideal_trace)
    paths = []
    t = np.asarray(trace.column("t"), dtype=float)
    ti = np.asarray(ideal.column("t"), dtype=float) if ideal is not None and len(ideal) else None
    label = "real" if ideal is not None else "true"
    marks = settling_marks(trace, mission)
    for col, stem, ttl, ylab in STATE_PLOTS:
        fig, (ax,) = new_figure((7.0, 3.6), margins=STATE_MARGINS)
        y = _col(trace, col)
        if y is not None:
            ax.plot(t, y, label=f"{label} autopilot", **REAL_STYLE)
        ye = _col(trace, f"est_{col}")
        if ye is not None:
            ax.plot(t, ye, label="INS estimate", **EST_STYLE)
        if ti is not None:
            yi = _col(ideal, col)
            if yi is not None:
                ax.plot(ti, yi, label="ideal autopilot", **IDEAL_STYLE)
        _mark(ax, col, marks, y)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylab)
        ax.set_title(f"{title}: {ttl}" if title else ttl)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        p = out / f"{stem}.png"
        fig.savefig(p, dpi=dpi)
        paths.append(p)
    paths.append(_path_plot(out / "path.png", trace, ideal, room, title, dpi, waypoints_of(mission)))
    paths.append(_force_plot(out / "forces.png", trace, title, dpi))
    return paths


def waypoints_of(mission) -> list:
    """The (x, y) of every goto waypoint of ``mission`` (m), in order."""
    out = []
    for p in getattr(mission, "phases", None) or []:
        if p.law == "goto":
            for w in p.params.get("waypoints") or []:
                w = list(w.values()) if isinstance(w, dict) else list(w)
                out.append((float(w[0]), float(w[1])))
    return out


def _path_plot(p: Path, trace, ideal, room, title, dpi, waypoints=()) -> Path:
    # Room frame of thesis ch. 2: x, y in the floor plane, z into it, angles clockwise from x.  Plotting x to
    # the right and y downwards keeps the picture's clockwise the thesis's clockwise.
    # wider than tall: the legend sits right of the square axes
    fig, (ax,) = new_figure((8.6, 6.4), margins=PATH_MARGINS)
    for trc, style, lab in ((trace, REAL_STYLE, "true path"), (ideal, IDEAL_STYLE, "ideal path")):
        x, y = _col(trc, "x"), _col(trc, "y")
        ok = None if x is None or y is None else np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        if ok is not None and len(ok):
            ax.plot(x, y, label=lab, **style)
            ax.plot(x[ok[:1]], y[ok[:1]], "o", color=style["color"], markersize=6, label=f"{lab.split()[0]} start")
            ax.plot(x[ok[-1:]], y[ok[-1:]], "s", color=style["color"], markersize=6, label=f"{lab.split()[0]} end")
    ex, ey = _col(trace, "est_x"), _col(trace, "est_y")
    if ex is not None and ey is not None:
        ax.plot(ex, ey, label="INS estimate", **EST_STYLE)
    # Frame the path (the room may be a 40 m hall around a 1 m manoeuvre): its bounding box padded by 20 %
    # and at least 1 m, as a square; only the beacons in view are drawn.
    pts = [a for a in (_col(trace, "x"), _col(trace, "y"), _col(ideal, "x"), _col(ideal, "y"), ex, ey)
           if a is not None]
    if waypoints:
        pts += [np.array([w[0] for w in waypoints]), np.array([w[1] for w in waypoints])]
    xs = np.concatenate([a for a in pts[0::2]]) if pts else np.zeros(1)
    ys = np.concatenate([a for a in pts[1::2]]) if pts else np.zeros(1)
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    if xs.size == 0 or ys.size == 0:
        xs = ys = np.zeros(1)
    cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
    half = max(1.0, 0.6 * max(xs.max() - xs.min(), ys.max() - ys.min()))
    beacons = (room or {}).get("beacons") or []
    if beacons:
        b = np.array([[float(c[0]), float(c[1])] for c in beacons])
        near = (np.abs(b[:, 0] - cx) <= half) & (np.abs(b[:, 1] - cy) <= half)
        if near.any():
            ax.plot(b[near, 0], b[near, 1], "^", color="tab:green", markersize=8,
                    label=f"Cricket beacons ({int(near.sum())} in view)")
    if waypoints:
        w = np.array(waypoints)
        ax.plot(w[:, 0], w[:, 1], "x", color="black", markersize=9, markeredgewidth=2, label="waypoints")
        for i, (wx, wy) in enumerate(waypoints):
            ax.annotate(str(i + 1), (wx, wy), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy + half, cy - half)  # y downwards
    ax.set_xlabel("x (m), room frame")
    ax.set_ylabel("y (m), room frame, increasing downwards")
    ax.set_aspect("equal", adjustable="box")
    head = f"{title}: path" if title else "path"
    ax.set_title(f"{head} (z into the floor: y down, angles clockwise)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    fig.savefig(p, dpi=dpi)
    return p


def _force_plot(p: Path, trace, title, dpi) -> Path:
    t = np.asarray(trace.column("t"), dtype=float)
    fig, axes = new_figure((7.0, 4.8), 2, sharex=True, margins=FORCE_MARGINS)
    for ax, axis in zip(axes, ("x", "y")):
        for col, style, lab in ((f"f{axis}_cmd", {"color": "tab:orange", "linewidth": 1.0}, "commanded"),
                                (f"f{axis}_applied", {"color": "tab:purple", "linewidth": 1.0,
                                                     "linestyle": "--"}, "applied (RLUT)"),
                                (f"f{axis}_true", {"color": "0.4", "linewidth": 0.7}, "true")):
            y = _col(trace, col)
            if y is not None:
                ax.plot(t, y, label=lab, **style)
        ax.set_ylabel(f"$F_{axis.upper()}$ (N)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"{title}: body forces" if title else "body forces")
    fig.savefig(p, dpi=dpi)
    return p


# -- the thesis's figures, several runs on shared axes (hover-gs reproduce) ----------------------------------
PANEL_LETTERS = "abcd"


def thesis_figure(path: str | os.PathLike, title: str, curves, variables=("vx", "vy", "omega"), *,
                  dpi: int = 100) -> Path:
    """One PNG of a thesis figure: a panel per variable, (a) V_X, (b) V_Y, (c) Ω[, (d) θ], stacked, each
    with every curve of ``curves`` = [(label, trace, style dict), ...] on the same axes and units."""
    labels = {c: (ttl, ylab) for c, _s, ttl, ylab in STATE_PLOTS}
    height = 2.3 * len(variables) + 0.6
    fig, axes = new_figure((7.2, height), len(variables), sharex=True,
                           margins={"left": 0.11, "right": 0.98, "bottom": 0.5 / height,
                                    "top": 1.0 - 0.55 / height, "hspace": 0.3})
    for k, (ax, var) in enumerate(zip(axes, variables)):
        for lab, trc, style in curves:
            trc = as_trace(trc)
            y = _col(trc, var)
            if y is not None:
                ax.plot(np.asarray(trc.column("t"), float), y, label=lab, **style)
        ttl, ylab = labels[var]
        ax.set_title(f"({PANEL_LETTERS[k]}) {ttl}", fontsize=9, loc="left")
        ax.set_ylabel(ylab)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    return p
