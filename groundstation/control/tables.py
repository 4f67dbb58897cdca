"""Scalar look-ups in the calibration tables: ``numpy.interp``'s value for one float, bit for bit, without
building arrays (the allocator runs two or three look-ups per control step; issue 16).

:func:`interp` does what numpy's ``arr_interp`` does for a single abscissa on strictly increasing knots, the
same floating-point operations in the same order: NaN in, NaN out; below the first knot the first value, above
the last the last value; on a knot its value; else ``slope * (x - x_j) + y_j`` with
``slope = (y_j+1 - y_j) / (x_j+1 - x_j)``, and the other end's form where that gives NaN.  ``tests/control/
test_tables.py`` checks it against ``numpy.interp`` (hypothesis).
"""
from __future__ import annotations

from bisect import bisect_right
from typing import Callable, Sequence


def strictly_increasing(xs: Sequence[float]) -> bool:
    return all(a < b for a, b in zip(xs, xs[1:]))


def interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """``numpy.interp(x, xs, ys)`` for one float ``x``; ``xs`` strictly increasing (lists of floats)."""
    return interp_lazy(x, xs, ys.__getitem__)


def interp_lazy(x: float, xs: Sequence[float], y_at: Callable[[int], float]) -> float:
    """:func:`interp` with the ordinates given by ``y_at(k)``, asked only for the knots it uses."""
    if x != x:
        return x
    j = bisect_right(xs, x) - 1
    if j < 0:
        return y_at(0)
    if j >= len(xs) - 1:
        return y_at(len(xs) - 1)
    xj = xs[j]
    yj = y_at(j)
    if xj == x:
        return yj
    yk = y_at(j + 1)
    slope = (yk - yj) / (xs[j + 1] - xj)
    r = slope * (x - xj) + yj
    if r != r:
        r = slope * (x - xs[j + 1]) + yk
        if r != r and yj == yk:
            r = yj
    return r


def first_at_least(n: int, c_at: Callable[[int], float], v: float) -> int:
    """``numpy.searchsorted(c, v)`` (side left) for a non-decreasing sequence ``c`` of length ``n`` given by
    ``c_at(k)``: the first index with c[k] >= v (n if none), asking O(log n) values."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if c_at(mid) < v:
            lo = mid + 1
        else:
            hi = mid
    return lo
