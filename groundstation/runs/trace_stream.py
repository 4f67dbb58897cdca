"""Trace rows as they happen: the autopilot's row sink (issue 13).

Each controller step's row needs the true state at the step's moment, which arrives later on the truth channel
(HOVER_SIM_TRUTH, 50 Hz).  :class:`TruthJoin` holds a row until a truth sample after its moment has arrived,
then gives it the truth interpolated linearly between the two samples around it (heading unwrapped over the
whole truth stream), and keeps only the few samples later rows can still need: memory stays flat however long
the run.  Its figures are those of interpolating the whole recorded truth at the end (``np.unwrap`` and
``np.interp`` over the sorted samples) bit for bit, so a lockstep trace is the same as before it streamed.

:class:`TraceStream` is what a run hands the autopilot as ``row_sink``: the joined rows go to ``trace.csv`` as
they are made (:class:`~groundstation.telemetry.trace.TraceWriter`) and, if asked, into a list (lockstep keeps
them for its metrics and plots; a realtime run reads its columns back from the file at the end).
"""
from __future__ import annotations

import bisect
import math
from collections import deque
from typing import Callable

from ..telemetry.trace import TraceWriter

TRUTH_KEYS = ("x", "y", "theta", "vx", "vy", "omega", "fx_true", "fy_true")
MAX_PENDING_ROWS = 250   # 5 s of controller steps: a truth stream that stalls longer leaves rows without truth
# 10 s of the 50 Hz truth stream: while no row waits (the control loop has stopped stepping, e.g. the link is
# lost while the simulator's truth channel still flows) the samples no longer pile up; a row that arrives more
# than this behind the newest truth goes without truth
MAX_IDLE_TRUTH_SAMPLES = 500
_PERIOD = 2.0 * math.pi


def step_row_dict(r) -> dict:
    """A trace row (dict) of an autopilot ``StepRow``, the true state still unknown (NaN)."""
    return {
        "t": r.t,
        "x": math.nan, "y": math.nan, "theta": math.nan, "vx": math.nan, "vy": math.nan, "omega": math.nan,
        "est_x": r.est_x, "est_y": r.est_y, "est_theta": r.est_theta,
        "est_vx": r.est_vx, "est_vy": r.est_vy, "est_omega": r.est_omega,
        "fx_cmd": r.fx_cmd, "fy_cmd": r.fy_cmd, "fx_applied": r.fx_applied, "fy_applied": r.fy_applied,
        "fx_true": math.nan, "fy_true": math.nan,
        "law": r.law, "mode": r.mode, "phase": r.phase,
        "rudder_pulse_us": r.rudder_pulse_us, "thrust_rpm": r.thrust_rpm,
        "switches": r.switches, "predicted": int(r.predicted),
    }


class TruthJoin:
    """Rows joined with the interpolated truth, emitted in step order through ``emit(row_dict)``.

    Feed ``start(t0)`` (the mission's time origin on the clock), ``step(StepRow)`` and ``truth(sample)`` with
    samples ``(t_vehicle, x, y, theta, vx, vy, omega, fx, fy)`` in any interleaving; ``finish()`` emits what
    is still held.  A step at mission time ``t`` happened at vehicle time ``t0 + t + offset``.
    ``max_idle_truth``: how many samples are kept while no row waits (None: all; the batch form).
    ``expect_truth=False`` (a real vehicle: no truth channel) emits each row at once.  Truth samples that arrive
    older than the newest one are dropped (counted in ``out_of_order``)."""

    def __init__(self, emit: Callable[[dict], None], *, offset: float = 0.0, expect_truth: bool = True,
                 max_pending: int | None = MAX_PENDING_ROWS,
                 max_idle_truth: int | None = MAX_IDLE_TRUTH_SAMPLES) -> None:
        self.emit = emit
        self.offset = float(offset)
        self.expect_truth = expect_truth
        self.max_pending = max_pending
        self.max_idle_truth = max_idle_truth
        self.t0 = 0.0
        self.out_of_order = 0
        self._pending: deque = deque()    # (tv, row dict)
        self._tt: list = []               # truth times still needed, ascending
        self._vals: list = []             # their (x, y, unwrapped theta, vx, vy, omega, fx, fy)
        self._first_t = None
        self._last_theta = None
        self._correction = None           # running sum of np.unwrap's corrections
        self._floor = -math.inf           # no later row happens before this vehicle time

    def start(self, t0: float) -> None:
        self.t0 = float(t0)

    # -- input ------------------------------------------------------------------------------------------
    def truth(self, s) -> None:
        t = float(s[0])
        if self._tt and t < self._tt[-1]:
            self.out_of_order += 1
            return
        if self._first_t is None:
            self._first_t = t
        vals = [float(v) for v in s[1:]]
        vals[2] = self._unwrap(vals[2])
        self._tt.append(t)
        self._vals.append(vals)
        self._drain()
        cap = self.max_idle_truth
        if cap is not None and not self._pending and len(self._tt) > cap:
            del self._tt[:-cap]
            del self._vals[:-cap]

    def step(self, r) -> None:
        d = step_row_dict(r)
        if not self.expect_truth:
            self.emit(d)
            return
        self._pending.append((self.t0 + r.t + self.offset, d))
        self._drain()
        if self.max_pending is not None:
            while len(self._pending) > self.max_pending:   # the truth has stalled: this row goes without
                tv, d = self._pending.popleft()
                self._floor = tv
                self.emit(d)

    def finish(self) -> None:
        """Emit every held row: with truth where a sample at or after its moment exists, NaN otherwise."""
        while self._pending:
            tv, d = self._pending.popleft()
            if self._tt and self._first_t <= tv <= self._tt[-1]:
                self._fill(d, tv)
            self.emit(d)

    # -- the join ---------------------------------------------------------------------------------------
    def _unwrap(self, theta: float) -> float:
        """``np.unwrap`` of the truth heading, one sample at a time (the same operations, so the same bits:
        corrections of the wrapped difference, summed in order).  Plain floats: Python's float ``%`` is
        NumPy's ``np.mod`` for doubles (fmod, then the divisor's sign; a zero takes the divisor's sign)."""
        p = float(theta)
        if self._last_theta is None:
            self._last_theta = p
            return p
        dd = p - self._last_theta
        self._last_theta = p
        ddmod = (dd + math.pi) % _PERIOD - math.pi
        if ddmod == -math.pi and dd > 0:
            ddmod = math.pi
        corr = ddmod - dd
        if abs(dd) < math.pi:
            corr = 0.0
        self._correction = corr if self._correction is None else self._correction + corr
        return p + self._correction

    def _drain(self) -> None:
        """Emit the held rows whose moment a truth sample has passed; forget the samples no row needs."""
        while self._pending and self._tt and self._tt[-1] > self._pending[0][0]:
            tv, d = self._pending.popleft()
            if self._first_t <= tv:
                self._fill(d, tv)
            self._floor = tv
            self.emit(d)
        floor = self._pending[0][0] if self._pending else self._floor
        # keep the last sample at or before `floor` and everything after it
        k = bisect.bisect_right(self._tt, floor) - 1
        if k > 0:
            del self._tt[:k]
            del self._vals[:k]

    def _fill(self, d: dict, tv: float) -> None:
        """The truth at ``tv``: np.interp's bracket (the last sample at or before tv and the next one)."""
        j = bisect.bisect_right(self._tt, tv) - 1
        if j < 0:
            return
        if j + 1 < len(self._tt):
            vals = interp_between(tv, self._tt[j], self._tt[j + 1], self._vals[j], self._vals[j + 1])
        else:
            vals = list(self._vals[j])
        d.update(zip(TRUTH_KEYS, vals))


def interp_between(t: float, t0: float, t1: float, v0, v1) -> list:
    """``np.interp(t, [t0, t1], [a, b])`` for each pair (a, b) of ``v0``, ``v1`` with t0 <= t < t1, in plain
    floats and NumPy's own operations (so the same bits): the left value at t0, else slope (b - a)/(t1 - t0)
    times (t - t0) plus a, retried from the right end if that is NaN."""
    if t == t0:
        return list(v0)
    span = t1 - t0
    u = t - t0
    out = []
    for a, b in zip(v0, v1):
        slope = (b - a) / span
        r = slope * u + a
        if r != r:
            r = slope * (t - t1) + b
            if r != r and a == b:
                r = a
        out.append(r)
    return out


class TraceStream:
    """The autopilot's row sink: joined rows to ``trace.csv`` (``path``) as they happen, and into ``rows`` if
    ``keep_rows``.  ``close()`` emits the held rows and closes the file."""

    def __init__(self, path=None, *, keep_rows: bool = True, expect_truth: bool = True, offset: float = 0.0) -> None:
        self.writer = TraceWriter(path) if path is not None else None
        self.rows: list | None = [] if keep_rows else None
        self.count = 0
        self._join = TruthJoin(self._emit, offset=offset, expect_truth=expect_truth)
        self.start, self.step, self.truth = self._join.start, self._join.step, self._join.truth
        self._closed = False

    def _emit(self, d: dict) -> None:
        self.count += 1
        if self.writer is not None:
            self.writer.write(d)
        if self.rows is not None:
            self.rows.append(d)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._join.finish()
        finally:
            if self.writer is not None:
                self.writer.close()


def attach_truth(rows, truth, t0: float, offset: float = 0.0) -> list[dict]:
    """Trace rows (dicts) of recorded ``StepRow``s with the true state interpolated at each controller step.

    ``truth`` holds (t_vehicle, x, y, theta, vx, vy, omega, fx, fy) samples; a step at mission time ``t``
    happened at vehicle time ``t0 + t + offset``.  Heading is unwrapped before interpolating."""
    out: list[dict] = []
    join = TruthJoin(out.append, offset=offset, expect_truth=bool(truth), max_pending=None, max_idle_truth=None)
    join.start(t0)
    for s in sorted(truth):
        join.truth(s)
    for r in rows:
        join.step(r)
    join.finish()
    return out
