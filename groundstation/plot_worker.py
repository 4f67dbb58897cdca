"""Draw each run's plots in a worker process, off the missions' critical path (issue 16, start-up).

Importing matplotlib costs about 0.7 CPU s and drawing a run's six PNGs about 1 CPU s — as much as the
control loop of a 20 s mission.  A :class:`PlotWorker` hands each finished run's trace to one worker process
(spawned, not forked: the ground station may hold link threads) which imported matplotlib while the first
mission was flying; the next mission flies while the previous one's plots are drawn.  :meth:`finish` waits for
every submitted run and raises the first error, so a command still ends with every plot written.

``start_now=False`` (realtime runs) starts the worker at the first submission instead, after the run: a
process importing matplotlib beside a realtime control loop on a small machine would cost it late steps.
Whatever cannot be sent to a worker (a trace or mission that does not pickle) is drawn in this process.
"""
from __future__ import annotations

import multiprocessing
import pickle
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path


def _warm_up() -> None:
    from . import plots  # noqa: F401  (matplotlib's import, done while the first mission flies)


def _draw(out_dir, trace, ideal, room, title, mission) -> list[Path]:
    from .plots import make_plots

    return make_plots(out_dir, trace, ideal, room, title=title, mission=mission)


class PlotWorker:
    """One worker process drawing :func:`groundstation.plots.make_plots` for each submitted run."""

    def __init__(self, start_now: bool = True) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self._pending: list[Future] = []
        if start_now:
            self._start()

    def _start(self) -> None:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_warm_up)
            self._pending.append(self._pool.submit(int))   # start the process (and its warm-up) now

    def submit(self, out_dir, trace, ideal, room, title, mission) -> None:
        args = (out_dir, trace, ideal, room, title, mission)
        try:
            pickle.dumps(args)
        except (pickle.PicklingError, TypeError, AttributeError):
            _draw(*args)
            return
        self._start()
        self._pending.append(self._pool.submit(_draw, *args))

    def finish(self) -> None:
        """Wait for every submitted run's plots; raise the first error; stop the worker."""
        try:
            for f in self._pending:
                f.result()
        finally:
            self._pending = []
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None
