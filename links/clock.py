"""One clock abstraction for lockstep and realtime runs.

Every timed thing in the project (physics steps, IMU ticks, Cricket slots, ESC/servo updates, link
deliveries, controller steps, failsafe timeouts) is an event on a :class:`Clock`.  Components only ever
call ``now()``, ``call_at()``, ``call_later()``, ``call_every()`` and ``call_soon_threadsafe()``; they do not
know whether they run on the virtual clock (lockstep: the runner jumps from event to event, faster than
real time, exactly repeatable) or on the wall clock (realtime: the loop sleeps until the next event or until
a watched file descriptor is ready (``add_reader``/``add_writer``), and I/O threads hand data in with
``call_soon_threadsafe``).

Times are seconds as floats.  The wall clock reads ``time.monotonic()``, which on Linux is the
system-wide CLOCK_MONOTONIC, so two processes on one host share it (one-way link delays are exact).

Events at the same instant run in the order they were scheduled (FIFO), which makes lockstep runs
deterministic.
"""
from __future__ import annotations

import heapq
import itertools
import math
import os
import queue
import select
import threading
import time
import weakref
from typing import Callable, Protocol


class Timer:
    """Handle of a scheduled event; ``cancel()`` stops it (and, for a periodic timer, all later ones)."""

    __slots__ = ("when", "fn", "args", "period", "cancelled", "first", "k")

    def __init__(self, when: float, fn: Callable, args: tuple, period: float | None) -> None:
        self.when = when
        self.fn = fn
        self.args = args
        self.period = period
        self.cancelled = False
        self.first = when       # a periodic timer's k-th call is at first + k * period (drift-free)
        self.k = 0

    def cancel(self) -> None:
        self.cancelled = True


class Clock(Protocol):
    def now(self) -> float: ...
    def call_at(self, when: float, fn: Callable, *args) -> Timer: ...
    def call_later(self, delay: float, fn: Callable, *args) -> Timer: ...
    def call_every(self, period: float, fn: Callable, *args, start: float | None = None) -> Timer: ...
    def call_soon_threadsafe(self, fn: Callable, *args) -> None: ...
    def run_until(self, t_end: float) -> None: ...
    def stop(self) -> None: ...


class _EventLoop:
    """Shared heap of timers; subclasses decide how time advances between events."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Timer]] = []
        self._seq = itertools.count()
        self._stopped = False
        # True while ``run_until`` dispatches events: a reader can tell an event at the present instant (events
        # of that instant may still be due) from a look after the run has stopped there (none are)
        self.running = False

    # -- scheduling -------------------------------------------------------------------------------
    def call_at(self, when: float, fn: Callable, *args) -> Timer:
        timer = Timer(float(when), fn, args, None)
        self._push(timer)
        return timer

    def call_later(self, delay: float, fn: Callable, *args) -> Timer:
        return self.call_at(self.now() + max(0.0, float(delay)), fn, *args)

    def call_every(self, period: float, fn: Callable, *args, start: float | None = None) -> Timer:
        """Call ``fn(*args)`` at ``start``, ``start + period``, ... (drift-free: k-th call at start + k*period)."""
        if period <= 0:
            raise ValueError(f"period must be positive, got {period}")
        first = self.now() if start is None else float(start)
        timer = Timer(first, fn, args, float(period))
        self._push(timer)
        return timer

    def _push(self, timer: Timer) -> None:
        heapq.heappush(self._heap, (timer.when, next(self._seq), timer))

    def _fire(self, timer: Timer) -> None:
        timer.fn(*timer.args)
        if timer.period is not None and not timer.cancelled:
            k = timer.k + 1
            timer.k = k
            timer.when = when = timer.first + k * timer.period
            heapq.heappush(self._heap, (when, next(self._seq), timer))

    def next_event_time(self) -> float | None:
        while self._heap and self._heap[0][2].cancelled:
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None

    def stop(self) -> None:
        self._stopped = True

    @property
    def stopped(self) -> bool:
        return self._stopped


class VirtualClock(_EventLoop):
    """Lockstep clock: ``run_until`` jumps from event to event; nothing sleeps."""

    def __init__(self, start: float = 0.0) -> None:
        super().__init__()
        self._now = float(start)
        self._pending: list[tuple[Callable, tuple]] = []
        self._lock = threading.Lock()

    def now(self) -> float:
        return self._now

    def call_soon_threadsafe(self, fn: Callable, *args) -> None:
        with self._lock:
            self._pending.append((fn, args))

    def _drain_pending(self) -> None:
        if self._pending:
            with self._lock:
                pending, self._pending = self._pending, []
            for fn, args in pending:
                self.call_at(self._now, fn, *args)

    def run_until(self, t_end: float) -> None:
        self._stopped = False
        self.running = True
        try:
            while not self._stopped:
                self._drain_pending()
                t = self.next_event_time()
                if t is None or t > t_end:
                    break
                _, _, timer = heapq.heappop(self._heap)
                if t > self._now:
                    self._now = t
                self._fire(timer)
        finally:
            self.running = False
        if not self._stopped and t_end > self._now:
            self._now = float(t_end)


_WAKE = object()  # put in the inbox by stop() to wake the loop


def _close_fds(*fds: int) -> None:
    for fd in fds:
        try:
            os.close(fd)
        except OSError:
            pass


class WallClock(_EventLoop):
    """Realtime clock: the loop sleeps until the next event; I/O threads wake it with ``call_soon_threadsafe``.

    The inbox is a ``queue.SimpleQueue`` (C implementation): handing bytes in from an I/O thread costs one put.
    File-descriptor transports (serial, UDP) can instead register with :meth:`add_reader`: the loop then sleeps
    in ``select`` on their descriptors and reads them itself, one wake-up per arrival and no thread hand-off;
    other threads wake it through a self-pipe.
    """

    def __init__(self) -> None:
        super().__init__()
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._loop_thread: int | None = None
        self._readers: dict[int, Callable[[], None]] = {}
        self._writers: dict[int, Callable[[], None]] = {}
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        weakref.finalize(self, _close_fds, self._wake_r, self._wake_w)
        self._selecting = False

    def now(self) -> float:
        return time.monotonic()

    def call_at(self, when: float, fn: Callable, *args) -> Timer:
        if self._loop_thread is not None and threading.get_ident() != self._loop_thread:
            raise RuntimeError("call_at from a foreign thread; use call_soon_threadsafe")
        return super().call_at(when, fn, *args)

    def call_soon_threadsafe(self, fn: Callable, *args) -> None:
        self._inbox.put((fn, args))
        if self._selecting:
            self._wake()

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"\0")
        except OSError:  # the pipe is full: the loop is awake anyway
            pass

    def stop(self) -> None:
        self._stopped = True
        self._inbox.put(_WAKE)
        self._wake()

    # -- file descriptors read on the loop thread -----------------------------------------------------------
    def add_reader(self, fd: int, callback: Callable[[], None]) -> None:
        """Call ``callback()`` on the loop whenever ``fd`` is readable (until :meth:`remove_reader`)."""
        self._readers[fd] = callback
        if self._loop_thread is not None and threading.get_ident() != self._loop_thread:
            self._inbox.put(_WAKE)  # the loop may be blocked on its inbox, not yet watching descriptors
        if self._selecting:
            self._wake()

    def remove_reader(self, fd: int) -> None:
        """Stop watching ``fd``; safe from any thread, before the descriptor is closed."""
        if self._readers.pop(fd, None) is not None and self._selecting:
            self._wake()

    def add_writer(self, fd: int, callback: Callable[[], None]) -> None:
        """Call ``callback()`` on the loop whenever ``fd`` can take more bytes (until :meth:`remove_writer`)."""
        self._writers[fd] = callback
        if self._selecting:
            self._wake()

    def remove_writer(self, fd: int) -> None:
        self._writers.pop(fd, None)

    def _select(self, timeout: float | None) -> None:
        fds = [self._wake_r, *self._readers]
        wfds = list(self._writers)
        self._selecting = True
        try:
            if not self._inbox.empty():
                return
            try:
                ready, writable, _ = select.select(fds, wfds, [], timeout)
            except (OSError, ValueError):  # a descriptor was closed under us: forget the dead ones
                for table in (self._readers, self._writers):
                    for fd in list(table):
                        try:
                            os.fstat(fd)
                        except OSError:
                            table.pop(fd, None)
                return
        finally:
            self._selecting = False
        for fd in writable:
            callback = self._writers.get(fd)
            if callback is not None:
                callback()
        for fd in ready:
            if fd == self._wake_r:
                try:
                    while os.read(self._wake_r, 4096):
                        pass
                except OSError:
                    pass
                continue
            callback = self._readers.get(fd)
            if callback is not None:
                callback()

    def run_until(self, t_end: float) -> None:
        """Run events until the wall clock reaches ``t_end`` (``float('inf')`` = until ``stop()``)."""
        self._loop_thread = threading.get_ident()
        self._stopped = False
        self.running = True
        inbox = self._inbox
        monotonic = time.monotonic
        try:
            while not self._stopped:
                while True:  # everything handed in so far, in order
                    try:
                        item = inbox.get_nowait()
                    except queue.Empty:
                        break
                    if item is not _WAKE:
                        item[0](*item[1])
                    if self._stopped:
                        return
                now = monotonic()
                if now >= t_end:
                    return
                t = self.next_event_time()
                if t is not None and t <= now:
                    _, _, timer = heapq.heappop(self._heap)
                    self._fire(timer)
                    continue
                wake = t_end if t is None else min(t, t_end)
                if self._readers or self._writers:
                    self._select(None if wake == math.inf else max(0.0, wake - monotonic()))
                    continue
                try:
                    if wake == math.inf:
                        item = inbox.get()
                    else:
                        item = inbox.get(timeout=max(0.0, wake - monotonic()))
                except queue.Empty:
                    continue
                if item is not _WAKE:
                    item[0](*item[1])
        finally:
            self._loop_thread = None
            self.running = False
