"""``trace.csv``: one row per controller step (issue 7).

Columns, SI units (the header row names them; :data:`UNITS` says which unit each has):

* ``t`` — mission time of the controller step, s (0 = mission start);
* ``x, y, theta, vx, vy, omega`` — the *true* state (emulator): room-frame position m, heading rad (clockwise
  from room x, thesis ch. 2), body-frame velocities m/s and angular velocity rad/s;
* ``est_x ... est_omega`` — the ground station's estimate of the same (INS), same units;
* ``fx_cmd, fy_cmd`` — body force asked by the law, N; ``fx_applied, fy_applied`` — what the actuators give
  for the allocated command (RLUT), N;
* ``law`` — the mission phase's law name; then whatever else the runner adds (``mode``, ``phase``,
  ``rudder_pulse_us``, ``thrust_rpm``, ``fx_true``, ...).

:class:`TraceRecorder` is the in-memory trace a runner fills and :mod:`~groundstation.telemetry.metrics` and
:mod:`groundstation.plots` read; :class:`TraceWriter` streams rows to CSV; :func:`read_trace` reads one back.
"""
from __future__ import annotations

import csv
import io
from array import array
import math
import os
import re
from pathlib import Path
from typing import Iterable

import numpy as np

from .files import RecordFile

STATE = ("x", "y", "theta", "vx", "vy", "omega")
CORE_COLUMNS = (
    ("t",) + STATE + tuple(f"est_{k}" for k in STATE)
    + ("fx_cmd", "fy_cmd", "fx_applied", "fy_applied", "law")
)
UNITS = {
    "t": "s", "x": "m", "y": "m", "theta": "rad", "vx": "m/s", "vy": "m/s", "omega": "rad/s",
    **{f"est_{k}": u for k, u in {"x": "m", "y": "m", "theta": "rad", "vx": "m/s", "vy": "m/s",
                                    "omega": "rad/s"}.items()},
    "fx_cmd": "N", "fy_cmd": "N", "fx_applied": "N", "fy_applied": "N", "fx_true": "N", "fy_true": "N",
    "rudder_pulse_us": "us", "thrust_rpm": "rpm", "law": "", "mode": "", "phase": "",
}
TEXT_COLUMNS = {"law", "mode"}
# a cell csv.writer would quote (QUOTE_MINIMAL: the delimiter, the quote character, a line break); a joined
# line without any needs none.  An empty single cell is quoted too (a row that would read back as no row).
_NEEDS_QUOTING = re.compile(r'[,"\r\n]|^$')
_CORE_SET = frozenset(CORE_COLUMNS)


def _fmt(v) -> str:
    """A cell's text: '' for None, 1/0 for a bool, an integer as is, a float in 10 significant digits."""
    t = type(v)
    if t is float:                      # the common cell first
        return "nan" if v != v else format(v, ".10g")
    if t is str:
        return v
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "nan" if math.isnan(v) else format(float(v), ".10g")
    return str(v)


class TraceRecorder:
    """In-memory trace: ``append(row)`` with at least :data:`CORE_COLUMNS`; ``column(name)`` as a numpy array.

    ``link`` holds link statistics (e.g. ``{"gs": endpoint.health.snapshot()}``) and ``meta`` anything else the
    runner knows (mission name, fidelity, seed, wall time) — both go to ``metrics.json``."""

    def __init__(self, rows: Iterable[dict] | None = None, *, link: dict | None = None, meta: dict | None = None):
        self.rows: list[dict] = []
        self.columns: list[str] = list(CORE_COLUMNS)
        self.link: dict = dict(link or {})
        self.meta: dict = dict(meta or {})
        self._cache: dict = {}
        for r in rows or ():
            self.append(r)

    def append(self, row: dict) -> None:
        missing = [c for c in CORE_COLUMNS if c not in row]
        if missing:
            raise ValueError(f"trace row lacks columns {missing}")
        for k in row:
            if k not in self.columns:
                self.columns.append(k)
        self.rows.append(dict(row))
        self._cache.clear()

    write = append  # the TraceWriter interface

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> np.ndarray:
        """Numeric column as float array (missing cells NaN); text columns as an object array."""
        if name in self._cache:
            return self._cache[name]
        if name not in self.columns:
            raise KeyError(f"no column {name!r} in trace (have {', '.join(self.columns)})")
        if name in TEXT_COLUMNS:
            arr = np.array([str(r.get(name, "")) for r in self.rows], dtype=object)
        else:
            arr = np.array([_to_float(r.get(name)) for r in self.rows], dtype=float)
        self._cache[name] = arr
        return arr

    def has(self, name: str) -> bool:
        return name in self.columns

    def save(self, path: str | os.PathLike) -> Path:
        with TraceWriter(path, columns=self.columns) as w:
            for r in self.rows:
                w.write(r)
        return Path(path)


def _to_float(v) -> float:
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


class TraceWriter:
    """Streams trace rows to ``path`` as CSV with a header.  The header is :data:`CORE_COLUMNS` followed by
    the extra keys of the first row (or ``columns``); a later row with a key not in the header is an error.

    Each row is one record of a :class:`~groundstation.telemetry.files.RecordFile`: a crashed run's trace ends
    on a whole row, at most 50 ms of wall time before the crash (issue 13)."""

    def __init__(self, path: str | os.PathLike, columns: Iterable[str] | None = None) -> None:
        self.path = Path(path)
        self._f = RecordFile(self.path)
        self._line = io.StringIO()
        self._w = csv.writer(self._line)
        self.columns: list[str] | None = None
        if columns is not None:
            self._header(list(columns))
        self.rows = 0

    def _header(self, cols: list[str]) -> None:
        core = list(CORE_COLUMNS)
        self.columns = core + [c for c in cols if c not in core]
        self._known = frozenset(self.columns)
        self._writerow(self.columns)

    def _writerow(self, cells: list) -> None:
        line = ",".join(cells)
        if _NEEDS_QUOTING.search(line) is None:     # what csv.writer writes for cells it need not quote
            self._f.append((line + "\r\n").encode())
            return
        self._line.seek(0)
        self._line.truncate()
        self._w.writerow(cells)
        self._f.append(self._line.getvalue().encode())

    def write(self, row: dict) -> None:
        if not _CORE_SET.issubset(row):
            missing = [c for c in CORE_COLUMNS if c not in row]
            raise ValueError(f"trace row lacks columns {missing}")
        if self.columns is None:
            self._header(list(row))
        if not self._known.issuperset(row):
            raise ValueError(f"trace row has columns not in the header: {[k for k in row if k not in self._known]}")
        get = row.get
        self._writerow([_fmt(get(c)) for c in self.columns])
        self.rows += 1

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "TraceWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ArrayTrace:
    """A read-only trace from columns of equal length (e.g. the ideal twin's arrays):
    the :class:`TraceRecorder` reading interface (``column``, ``has``, ``columns``, ``len``)."""

    def __init__(self, columns: dict, *, link: dict | None = None, meta: dict | None = None) -> None:
        self._cols = {}
        n = None
        for k, v in columns.items():
            arr = np.asarray(v, dtype=object if k in TEXT_COLUMNS else float)
            if n is not None and len(arr) != n:
                raise ValueError(f"column {k!r} has {len(arr)} values, expected {n}")
            n = len(arr)
            self._cols[k] = arr
        self._n = n or 0
        self.columns = list(self._cols)
        self.link = dict(link or {})
        self.meta = dict(meta or {})

    def __len__(self) -> int:
        return self._n

    def has(self, name: str) -> bool:
        return name in self._cols

    def column(self, name: str) -> np.ndarray:
        if name not in self._cols:
            raise KeyError(f"no column {name!r} in trace (have {', '.join(self.columns)})")
        return self._cols[name]

    @property
    def rows(self) -> list[dict]:
        return [{k: self._cols[k][i] for k in self.columns} for i in range(self._n)]


def as_trace(obj):
    """A trace from a :class:`TraceRecorder`, an :class:`ArrayTrace`, a list of row dicts or a dict of columns."""
    if obj is None or hasattr(obj, "column"):
        return obj
    if isinstance(obj, dict):
        return ArrayTrace(obj)
    if isinstance(obj, (list, tuple)):
        return TraceRecorder(obj)
    raise TypeError(f"cannot read a trace from {type(obj).__name__}")


def write_trace(path: str | os.PathLike, rows) -> Path:
    """Write a trace (row dicts, a :class:`TraceRecorder` or an :class:`ArrayTrace`) to ``path`` as CSV."""
    if isinstance(rows, TraceRecorder):
        return rows.save(path)
    rows = list(getattr(rows, "rows", rows))
    columns = list(CORE_COLUMNS)            # TraceRecorder's columns: the core ones, then others as first seen
    seen = set(columns)
    for r in rows:
        if not _CORE_SET.issubset(r):
            raise ValueError(f"trace row lacks columns {[c for c in CORE_COLUMNS if c not in r]}")
        for k in r:
            if k not in seen:
                seen.add(k)
                columns.append(k)
    with TraceWriter(path, columns=columns) as w:
        for r in rows:
            w.write(r)
    return Path(path)


def read_trace_columns(path: str | os.PathLike, *, link: dict | None = None, meta: dict | None = None) -> ArrayTrace:
    """Read a ``trace.csv`` back as columns (an :class:`ArrayTrace`: numbers as float arrays, ``law``/``mode``
    as text), 8 bytes a number: how a realtime run computes its metrics and plots from the trace it streamed
    instead of keeping every row in memory (issue 13)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None) or []
        cols = [[] if h in TEXT_COLUMNS else array("d") for h in header]
        texts: dict = {}
        for raw in reader:
            if len(raw) != len(header):
                continue   # not a row of this trace
            for h, c, v in zip(header, cols, raw):
                if h in TEXT_COLUMNS:
                    c.append(texts.setdefault(v, v))
                else:
                    c.append(_to_float(v))
    return ArrayTrace({h: (np.array(c, dtype=object) if h in TEXT_COLUMNS else np.frombuffer(c, dtype=float))
                       for h, c in zip(header, cols)}, link=link, meta=meta)


def read_trace(path: str | os.PathLike) -> TraceRecorder:
    """Read a ``trace.csv`` back (numbers as float, ``law``/``mode`` as text)."""
    rec = TraceRecorder()
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        for raw in reader:
            row = {k: (v if k in TEXT_COLUMNS else _to_float(v)) for k, v in raw.items()}
            rec.append(row)
        if reader.fieldnames:
            rec.columns = list(reader.fieldnames)
    return rec
