"""A sweep's files: ``sweep.csv`` (one row per run), ``sweep.md`` (per grid point, median and worst over the seeds
of the main metrics) and ``sweep.png`` (those metrics against the first axis).

A run's row: ``run``, ``point``, each axis's label (a linked axis also gets a column per parameter it sets),
``seed``, ``verdict``, ``error``, then its ``metrics.json`` flattened with dotted keys (``summary.settling_time_s``,
``phases.0.final.vx``, ``figures.flips_per_s``; lists by index).  The settings block's estimator configuration
and per-phase parameters are left out (the axes' columns say what changed; a kept run's ``metrics.json`` has
it all).
"""
from __future__ import annotations

import csv
import io
import math
import statistics
from pathlib import Path

SKIP = ("settings.ins", "settings.phases", "meta.vehicle_statustext")
# The main metrics of sweep.md when no figure set or --metric says otherwise: (key, how the worst is taken)
MAIN = (("summary.settling_time_s", "max"), ("summary.final_error_deg.theta", "abs"),
        ("summary.steady_rms_error.vx", "max"), ("summary.steady_rms_error.vy", "max"),
        ("summary.steady_rms_error.omega", "max"), ("summary.steady_rms_error.theta", "max"),
        ("summary.energy_time_to_0p1pct_s", "max"), ("summary.law_switches_per_s", "max"))
# keys where None means "never" (a time that did not happen: the worst), not "does not apply"
NEVER_IS_WORST = ("settling_time_s", "time_to", "t_below", "energy_time")


def flatten(d, prefix: str = "") -> dict:
    out = {}
    if isinstance(d, dict):
        items = d.items()
    elif isinstance(d, (list, tuple)):
        items = ((str(i), v) for i, v in enumerate(d))
    else:
        return {prefix: d}
    for k, v in items:
        key = f"{prefix}.{k}" if prefix else str(k)
        if key in SKIP:
            continue
        if isinstance(v, (dict, list, tuple)) and v:
            out.update(flatten(v, key))
        elif isinstance(v, (dict, list, tuple)):
            continue
        else:
            out[key] = v
    return out


def run_row(result: dict, axes) -> dict:
    row = {"run": result["run"], "point": result["point"]}
    for a in axes:
        row[a.name] = result["labels"][a.name]
    for a in axes:
        if a.linked:
            for k in sorted({k for s in a.settings for k in s}):
                row[k] = result["settings"].get(k)
    row.update(seed=result["seed"], verdict=result["verdict"], error=result["error"] or "")
    row.update(flatten(result["metrics"]))
    return row


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(rows: list[dict]) -> str:
    cols: dict = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, None)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(cols))
    for r in rows:
        w.writerow([_cell(r.get(k)) for k in cols])
    return buf.getvalue()


def main_metrics(rows: list[dict], figures: str | None = None, chosen: list[str] | None = None) -> list[tuple]:
    """(key, worst rule) of the metrics sweep.md shows: ``chosen`` (``--metric``), else the figure set's and
    the generic :data:`MAIN` ones that some run has."""
    from .figures import main_figures

    present = {k for r in rows for k in r}
    if chosen:
        out = []
        for k in chosen:
            rule = "abs" if ("final" in k or "error_deg" in k) else "max"
            out.append((k, rule))
        return out
    fig = [(f"figures.{k}", rule) for k, rule in main_figures(figures)]
    return [(k, rule) for k, rule in (*fig, *MAIN) if k in present]


def _never_is_worst(key: str) -> bool:
    return any(s in key for s in NEVER_IS_WORST)


def aggregate(values: list, key: str, rule: str):
    """(median, worst) of one metric over a point's seeds; None values count as "never" (inf) for times and
    are left out otherwise; (None, None) when nothing is left."""
    vals = []
    for v in values:
        if v is None or v == "":
            if _never_is_worst(key):
                vals.append(math.inf)
            continue
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, (int, float)):
            vals.append(float(v))
    if not vals:
        return None, None
    med = statistics.median(vals)
    if rule == "abs":
        worst = max(vals, key=abs)
    elif rule == "min":
        worst = min(vals)
    else:
        worst = max(vals)
    return med, worst


def fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def point_table(rows: list[dict], axes, metrics: list[tuple]) -> list[dict]:
    """Per grid point: its labels, runs, verdicts and (median, worst) of each metric."""
    by: dict[int, list] = {}
    for r in rows:
        by.setdefault(r["point"], []).append(r)
    out = []
    for p in sorted(by):
        rs = by[p]
        entry = {"point": p, "labels": {a.name: rs[0][a.name] for a in axes}, "runs": len(rs),
                 "clean": sum(1 for r in rs if r["verdict"] == "clean"),
                 "errors": sum(1 for r in rs if r["verdict"] == "error"), "stats": {}}
        for key, rule in metrics:
            entry["stats"][key] = aggregate([r.get(key) for r in rs], key, rule)
        out.append(entry)
    return out


def markdown(title: str, header_lines: list[str], table: list[dict], axes, metrics: list[tuple]) -> str:
    lines = [f"# {title}", ""]
    lines += [f"{h}  " for h in header_lines]
    lines += ["", "Each metric: median / worst over the seeds (worst: the largest; |x| for signed errors; the fewest "
              "for counts of goals reached; \"never\" for a time that did not happen).", ""]
    heads = [a.name for a in axes] + ["runs", "clean"] + [k for k, _ in metrics]
    lines.append("| " + " | ".join(heads) + " |")
    lines.append("|" + "---|" * len(heads))
    for e in table:
        cells = [fmt(e["labels"][a.name]) for a in axes] + [str(e["runs"]), str(e["clean"])]
        for k, _ in metrics:
            med, worst = e["stats"][k]
            cells.append("—" if med is None else f"{fmt(med)} / {fmt(worst)}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(path: Path, table: list[dict], axes, metrics: list[tuple], title: str) -> Path | None:
    """Up to four main metrics against the first axis: the median over the seeds as a line (one per
    combination of the other axes), the worst as markers."""
    metrics = [m for m in metrics if any(not math.isnan(_finite(e["stats"][m[0]][i])) for e in table
                                         for i in (0, 1))][:4]
    if not metrics:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = axes[0] if axes else None
    xs = list(first.labels) if first is not None else [0]
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
    fig, axs = plt.subplots(len(metrics), 1, figsize=(7, 2.6 * len(metrics)), squeeze=False)
    groups: dict = {}        # the other axes' values (as text: a value may be a list) -> (their labels, entries)
    for e in table:
        rest = tuple((a.name, e["labels"][a.name]) for a in axes[1:])
        groups.setdefault(repr(rest), (rest, []))[1].append(e)
    for ax, (key, _rule) in zip(axs[:, 0], metrics):
        for rest, es in groups.values():
            pos = [xs.index(e["labels"][first.name]) if first is not None else 0 for e in es]
            x = [xs[i] for i in pos] if numeric else pos
            med = [_finite(e["stats"][key][0]) for e in es]
            worst = [_finite(e["stats"][key][1]) for e in es]
            label = ", ".join(f"{n}={fmt(v)}" for n, v in rest) or None
            line, = ax.plot(x, med, marker="o", label=label)
            ax.plot(x, worst, linestyle="none", marker="v", color=line.get_color(), alpha=0.6)
        ax.set_ylabel(key.split(".", 1)[-1], fontsize=8)
        if not numeric:
            ax.set_xticks(range(len(xs)), [fmt(v) for v in xs])
        ax.grid(True, alpha=0.3)
    axs[-1, 0].set_xlabel(first.name if first is not None else "")
    if len(groups) > 1 and len(groups) <= 12:
        axs[0, 0].legend(fontsize=7)
    axs[0, 0].set_title(f"{title}: median (line), worst (triangles) over seeds", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _finite(v):
    return math.nan if v is None or (isinstance(v, float) and math.isinf(v)) else v
