"""A whole sweep: validate the grid, run it (here, in worker processes or on a cluster), write its files."""
from __future__ import annotations

import datetime as _dt
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from . import grid as g


@dataclass
class Sweep:
    """What to run: a mission (its file and document), the axes, the seeds, a figure set, and the main metrics
    of ``sweep.md`` (empty: the defaults)."""

    mission_path: Path
    doc: dict
    axes: list
    seeds: list | None = None          # None: the mission's own seed
    figures: str | None = None
    metrics: list = field(default_factory=list)
    name: str | None = None
    description: str = ""
    more: list = field(default_factory=list)   # further (path, doc) missions: the grid runs on each

    @property
    def missions(self) -> list:
        return [(self.mission_path, self.doc), *self.more]


def sweep_for_mission(mission: str, sets: list[str], seeds: str | None, figures: str | None = None) -> Sweep:
    """A :class:`Sweep` from ``hover-gs sweep MISSION --set ... --seeds ...``."""
    from ..mission import find_mission, read_mission_doc

    path = find_mission(mission)
    doc = read_mission_doc(path)
    axes = [g.parse_set(s) for s in sets]
    return Sweep(path, doc, axes, g.parse_seeds(seeds) if seeds is not None else None, figures)


def prepared(sweep: Sweep):
    """(points, tasks, missions): the grid validated, nothing run or written yet."""
    if sweep.figures:
        from .figures import FIGURE_SETS

        if sweep.figures not in FIGURE_SETS:
            raise g.GridError(f"figures: unknown figure set {sweep.figures!r} (known: {', '.join(FIGURE_SETS)})")
    for path, doc in sweep.missions:
        for a in sweep.axes:
            for s in a.settings:
                for name in s:
                    try:
                        g.targets(name, doc)      # a name that sets nothing: its own one-line error
                    except g.GridError as exc:
                        where = f" (in {path})" if sweep.more else ""
                        raise g.GridError(f"--set {exc}{where}") from None
    seeds = sweep.seeds
    if seeds is None:
        seed = sweep.doc.get("seed", 0)
        seeds = [seed if isinstance(seed, int) and not isinstance(seed, bool) else 0]
    return g.validated_tasks(sweep.missions, sweep.axes, seeds, figures=sweep.figures)


def shown_axes(sweep: Sweep, missions: dict) -> list:
    """The axes of the CSV and the table: a ``mission`` axis first when the grid runs on several missions."""
    if not sweep.more:
        return list(sweep.axes)
    names = tuple(dict.fromkeys(m.name for m in missions.values()))
    return [g.Axis("mission", tuple({} for _ in names), names), *sweep.axes]


def default_out(sweep: Sweep, mission_name: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-sweep-{sweep.name or mission_name}"


def run_sweep(sweep: Sweep, *, out: str | None = None, workers: int | None = None, cluster: str | None = None,
              keep_runs: bool = False, quiet: bool = False, plots: bool = True,
              connect_timeout_s: float = 10.0) -> dict:
    """Validate, run and write a sweep.  Returns {"out", "results", "rows", "wall_s", "workers"}."""
    from . import output
    from .engine import run_tasks
    from .progress import progress_bar

    pts, tasks, missions = prepared(sweep)
    mission_name = next(iter(missions.values())).name
    out_dir = Path(out) if out else default_out(sweep, mission_name)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: exists and is not a folder")
    if cluster:
        from .cluster import check_address

        check_address(cluster, connect_timeout_s)
    workers = max(1, int(workers if workers is not None else (os.cpu_count() or 1)))
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out_dir}: cannot create the output folder: {exc.strerror}", exit_code=1) from None
    if keep_runs:
        for t in tasks:
            t.out = str((out_dir / "runs" / f"p{t.point:03d}-seed{t.seed}").resolve())
    bar = None if quiet else progress_bar(f"sweep {sweep.name or mission_name}", len(tasks))
    wall0 = time.perf_counter()
    try:
        results = run_tasks(tasks, workers=workers, cluster=cluster, connect_timeout_s=connect_timeout_s,
                            on_done=(lambda r: bar.advance(r)) if bar is not None else None)
    finally:
        if bar is not None:
            bar.stop()
    wall = time.perf_counter() - wall0
    axes = shown_axes(sweep, missions)
    rows = [output.run_row(r, axes) for r in results]
    from ..telemetry.files import write_atomic

    write_atomic(out_dir / "sweep.csv", output.csv_text(rows))
    metrics = output.main_metrics(rows, sweep.figures, sweep.metrics or None)
    table = output.point_table(rows, axes, metrics)
    engine = f"Dask cluster {cluster}" if cluster else f"{workers} worker process{'es' if workers > 1 else ''}"
    names = ", ".join(f"`{n}`" for n in dict.fromkeys(m.name for m in missions.values()))
    head = [f"Mission{'s' if sweep.more else ''}: {names}",
            f"Grid: {' x '.join(f'{a.name} ({len(a.labels)})' for a in axes) or 'the mission as it is'}; "
            f"seeds {g.format_seeds(sorted({t.seed for t in tasks}))}; {len(tasks)} runs",
            f"Ran on {engine} in {wall:.1f} s wall"]
    if sweep.description:
        head.insert(0, sweep.description)
    failed = [r for r in results if r["verdict"] == "error"]
    if failed:
        head.append(f"{len(failed)} run(s) failed: see the `error` column of sweep.csv")
    title = f"Sweep: {sweep.name or mission_name}"
    write_atomic(out_dir / "sweep.md", output.markdown(title, head, table, axes, metrics))
    if plots:
        output.plot(out_dir / "sweep.png", table, axes, metrics, title)
    return {"out": out_dir, "results": results, "rows": rows, "wall_s": wall, "workers": workers,
            "failed": failed, "table": table, "metrics": metrics}


def say(text: str) -> None:
    print(text, file=sys.stdout, flush=True)
