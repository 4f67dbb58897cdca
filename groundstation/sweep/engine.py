"""Running a sweep's tasks: one task in a process (:func:`run_task`), many in worker processes (:func:`run_tasks`).

Each task is one lockstep run through :func:`groundstation.runs.driver.run_one` — the run ``hover-gs sim``
makes, so its ``metrics.json`` is the one ``sim`` writes — into the task's own folder (``--keep-runs``) or a
temporary one removed afterwards.  A run is deterministic for its mission and seed (lockstep, virtual clock),
so a task gives the same metrics in this process, in any worker process or on a cluster worker; only the
timing entries (:data:`TIMING_KEYS`) differ.

Workers are forked from a forkserver that has imported the flight code once (:data:`PRELOAD`), so a worker
starts in milliseconds and holds no thread or lock of the parent (its progress bar runs a thread).
"""
from __future__ import annotations

import contextlib
import io
import os
import shutil
import tempfile
import time
from pathlib import Path

# metrics.json entries that measure this machine, not the run (left out of determinism comparisons)
TIMING_KEYS = ("wall_time_s", "real_time_factor")
# What a run imports, imported once in the forkserver (a name that is gone is skipped: ImportError is ignored)
PRELOAD = ["groundstation.sweep.engine", "groundstation.sweep.grid", "groundstation.sweep.figures",
           "groundstation.mission", "groundstation.runs.driver", "groundstation.runs.lockstep",
           "groundstation.telemetry.metrics", "groundstation.telemetry.tlog", "groundstation.supervision",
           "groundstation.control.registry", "groundstation.control.ideal", "groundstation.control.allocation",
           "groundstation.control.heading", "groundstation.control.goto", "groundstation.control.manual",
           "groundstation.control.phase", "groundstation.control.stop", "groundstation.ins.fusion",
           "groundstation.ins.range_ekf", "groundstation.ins.thesis_filters", "groundstation.latency.monitor",
           "filterpy.kalman", "links.shaper", "links.profiles", "vehicle_emulator.embedded",
           "vehicle_emulator.world.emulated_world", "vehicle_emulator.devices.emulated"]


def run_task(task) -> dict:
    """Fly one task (a :class:`groundstation.sweep.grid.Task` or its ``__dict__``); returns a plain dict:
    ``run``, ``point``, ``seed``, ``labels``, ``settings``, ``verdict`` (clean | degraded | abandoned | error),
    ``error`` (one line or None), ``metrics`` (metrics.json as a dict; its ``figures`` entry holds the
    figure set's), ``out`` (the kept folder or None), ``output`` (what the run printed)."""
    from ..errors import UserError
    from ..mission import mission_from_doc
    from ..runs.driver import RunOptions, run_one

    t = task if isinstance(task, dict) else dict(task.__dict__)
    res = {k: t.get(k) for k in ("run", "point", "seed", "labels", "settings")}
    res.update(verdict="error", error=None, metrics={}, out=t.get("out"), output="", errput="", pid=os.getpid())
    tmp = None
    buf, ebuf = io.StringIO(), io.StringIO()
    wall0 = time.perf_counter()
    try:
        mission = t["mission"] if t.get("mission") is not None else mission_from_doc(t["doc"], t["path"])
        if t.get("out"):
            out = Path(t["out"])
        else:
            tmp = tempfile.mkdtemp(prefix="hover-sweep-")
            out = Path(tmp) / "run"
        with figure_recorder(t.get("figures")) as record:
            opts = RunOptions(out=str(out), plots=bool(t.get("plots")), quiet=True,
                              row_figures=figure_function(t.get("figures"), record),
                              files=bool(t.get("out")))      # a folder not kept: no trace or tlog written
            if t.get("options") is not None:       # sim: the command's own options (plots, ...)
                opts = t["options"]
            with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(ebuf):
                outcome = run_one(mission, out, opts)
        res.update(verdict=outcome.verdict, metrics=outcome.metrics)
    except UserError as exc:
        res.update(error=" ".join(str(exc).split()), exit_code=exc.exit_code)
    except (OSError, ValueError, RuntimeError) as exc:
        res.update(error=" ".join(f"{type(exc).__name__}: {exc}".split()), exit_code=1)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    res["output"], res["errput"] = buf.getvalue(), ebuf.getvalue()
    res["task_wall_s"] = time.perf_counter() - wall0
    return res


def figure_function(name: str | None, record=None):
    """The function of figure set ``name`` (None: no figures); with ``record`` (what the set's recorder
    gathered while the run flew) as its third argument."""
    if not name:
        return None
    from .figures import figure_set

    fn = figure_set(name)
    if record is None:
        return fn
    return lambda mission, rows: fn(mission, rows, record)


def figure_recorder(name: str | None):
    """The context manager a figure set watches the run with (:data:`~.figures.FIGURE_RECORDERS`; entered
    around the run), or a null one whose value is None."""
    if name:
        from .figures import FIGURE_RECORDERS

        if name in FIGURE_RECORDERS:
            return FIGURE_RECORDERS[name]()
    return contextlib.nullcontext()


def _worker_init() -> None:
    """A worker ignores Ctrl-C (the terminal sends it to the whole process group): the parent stops the pool."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


# One BLAS/OpenMP thread per worker process (as Dask's nannies set): the filters' small matrices gain nothing from
# threads, and N workers x N BLAS threads oversubscribe the cores.  Set for the forkserver before it imports numpy.
SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _context():
    import multiprocessing as mp

    for k, v in SINGLE_THREAD_ENV.items():
        os.environ.setdefault(k, v)       # the forkserver starts with this process's environment
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def run_tasks(tasks, *, workers: int = 1, on_done=None, cluster: str | None = None,
              connect_timeout_s: float = 10.0) -> list[dict]:
    """Run every task; ``on_done(result)`` after each (in completion order).  ``workers`` <= 1 runs them here,
    one after the other; more runs them in that many worker processes; ``cluster`` (an address) on a Dask
    distributed scheduler instead.  Returns the results in task order."""
    tasks = list(tasks)
    done: dict[int, dict] = {}

    def finish(r):
        done[r["run"]] = r
        if on_done is not None:
            on_done(r)

    if cluster:
        from .cluster import run_on_cluster

        run_on_cluster(tasks, cluster, finish, connect_timeout_s=connect_timeout_s)
    elif workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            finish(run_task(t))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ex = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=_context(),
                                 initializer=_worker_init)
        try:
            futures = [ex.submit(run_task, t.__dict__ if not isinstance(t, dict) else t) for t in tasks]
            for f in as_completed(futures):
                finish(f.result())
        except BaseException:        # Ctrl-C (the workers ignore it) or a broken pool: stop the workers now
            for proc in list((getattr(ex, "_processes", None) or {}).values()):
                proc.terminate()
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=True)
    return [done[t["run"] if isinstance(t, dict) else t.run] for t in tasks]


def physical(metrics: dict) -> dict:
    """``metrics`` without the :data:`TIMING_KEYS` at any depth (what must be identical between two runs of a
    task)."""
    return {k: physical(v) if isinstance(v, dict) else v for k, v in metrics.items() if k not in TIMING_KEYS}


def is_timing(key: str) -> bool:
    """Whether a flattened metrics key (sweep.csv's) is a timing entry."""
    return key.split(".")[-1] in TIMING_KEYS


def pool_workers(opts, n_missions: int) -> int:
    """How many worker processes ``hover-gs sim`` flies its missions in: ``--workers`` (default one per
    core) for two or more lockstep missions; 1 (in this process, one after the other) for a realtime run, a
    run against a link, forwarding, a gamepad or signing, which hold ports, devices or keys of this process."""
    if n_missions < 2 or opts.realtime or opts.link_url or opts.forward or opts.gamepad or opts.signing_key_file:
        return 1
    n = opts.workers if opts.workers is not None else (os.cpu_count() or 1)
    return max(1, min(int(n), n_missions))


def run_missions_in_pool(todo, opts, workers: int) -> list:
    """``hover-gs sim``'s missions (``todo``: (mission, output folder) pairs) in ``workers`` processes, each
    run as :func:`groundstation.runs.driver.run_one` makes it; what each printed is printed in mission order,
    the first failure raised as it would have been (a one-line :class:`UserError`)."""
    import dataclasses
    import sys

    from ..errors import UserError
    from ..runs.driver import Outcome
    from .progress import progress_bar

    run_opts = dataclasses.replace(opts, quiet=True)
    tasks = [{"run": i, "point": i, "seed": m.seed, "labels": {}, "settings": {}, "mission": m, "out": str(out),
              "options": run_opts} for i, (m, out) in enumerate(todo)]
    bar = None if opts.quiet else progress_bar("sim", len(tasks))
    shown = {"next": 0}
    done: dict = {}

    def show(r):
        done[r["run"]] = r
        if bar is not None:
            bar.advance(r)
        while shown["next"] in done:
            d = done[shown["next"]]
            sys.stdout.write(d["output"])
            sys.stdout.flush()
            sys.stderr.write(d["errput"])
            shown["next"] += 1

    try:
        results = run_tasks(tasks, workers=workers, on_done=show)
    finally:
        if bar is not None:
            bar.stop()
    for r in results:
        if r["error"] is not None:
            raise UserError(r["error"], exit_code=r.get("exit_code", 1))
    return [Outcome(m, out, r["metrics"], ok=r["verdict"] == "clean", verdict=r["verdict"])
            for (m, out), r in zip(todo, results)]


def study_tasks(jobs, figures: str | None) -> tuple[list, list]:
    """(keys, tasks) of a study script's jobs, nothing run: ``jobs`` are (key, mission name or file, settings,
    seed); each a sweep task (:func:`groundstation.sweep.grid.point_tasks`) with the figure set ``figures``."""
    from ..mission import find_mission, read_mission_doc
    from .grid import point_tasks

    jobs = list(jobs)
    tasks, keys = [], []
    for name in dict.fromkeys(j[1] for j in jobs):
        path = find_mission(name)
        mine = [j for j in jobs if j[1] == name]
        tasks += point_tasks(path, read_mission_doc(path), [(st, sd, {}) for _, _, st, sd in mine], figures=figures)
        keys += [k for k, _, _, _ in mine]
    for i, t in enumerate(tasks):
        t.run = i
    return keys, tasks


def study_figures(jobs, figures: str, workers: int = 1) -> dict:
    """A study script's runs (benchmarks/delay_compensation.py, allocation_direction.py, bench_control.py,
    heading_real_fidelity.py): ``jobs`` are (key, mission name or file, settings, seed); each is flown as a sweep
    task with the figure set ``figures`` (:func:`study_tasks`), in ``workers`` processes.  Returns key -> the
    run's figures plus ``wall_s``; a failed run is a RuntimeError naming its key."""
    keys, tasks = study_tasks(jobs, figures)
    out = {}
    for key, r in zip(keys, run_tasks(tasks, workers=workers)):
        if r["error"]:
            raise RuntimeError(f"{key}: {r['error']}")
        out[key] = dict(r["metrics"]["figures"], wall_s=r["task_wall_s"])
    return out
