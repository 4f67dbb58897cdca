"""Cricket positions from ranges taken at different times: windowed, motion-compensated multilateration.

MIT's stock Cricket firmware (thesis §5.5.6) has each beacon chirp on its own, about once a second, so a
moving listener's ranges "occur at listener locations that are spaced 0.3 m apart" at 1 m/s, and "the only
way to achieve accurate position estimates while moving is to supplement the range measurements with
information about the listener's motion".  That is what this does for the thesis's filters, which take
positions (eq. 3.38), not ranges:

1. Every range of a unit is kept for ``cricket_window_s`` with where the INS's own track puts that unit when
   it was taken (the IMU point of the mechanization, which the thesis's feedforward filters never reset, plus
   the unit's lever arm turned by the corrected heading): a track without the aids' jumps.
2. At a new range (time ``t_ref``) every range of the window is brought to ``t_ref``: with the INS
   displacement d_i of the unit from ``t_i`` to ``t_ref`` (the track's, less the filter's current velocity
   error estimate times t_ref - t_i), the range rho_i = |p(t_i) - b_i| (eq. 5.6, known
   height h) is the range from p(t_ref) to a beacon moved by d_i.  The fix p(t_ref) is the least-squares
   solution of those range equations, Gauss-Newton from the INS's p(t_ref) (:func:`multilaterate`), with the
   eq. 5.7 cone-angle error in the range model when ``cone_angle_model`` is on.
   The INS's own displacement error over the window (its velocity error, a few cm/s, times up to 2.5 s) is
   solved for too: the unit's position at t_i is taken as p(t_ref) - d_i + w (t_ref - t_i) with an unknown
   drift rate w (prior N(0, ``cricket_window_drift_sigma_mps``^2) per axis), four unknowns from the window.
3. Quality and rejection rule: at least ``cricket_window_min_ranges`` ranges from at least
   ``cricket_window_min_beacons`` different beacons; the horizontal dilution of precision (sqrt of the trace
   of the position block of (J'J)^-1, in range sigmas) at most ``cricket_window_max_hdop``; the rms range
   residual at most ``cricket_window_max_residual_m``.  If the residual is too large, the range with the largest residual
   is dropped once and the rest solved again.  A fix that passes goes to the filters as an ordinary Cricket
   fix of that unit at ``t_ref`` (their innovation gate still applies); each outcome is counted in
   :attr:`WindowedMultilateration.stats`.

The window is used for a unit while it sends no fixes of its own (``cricket_window = "auto"``, for the
thesis's slot firmware a fix arrives with every slot, so it stays off), always (true) or never (false).
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .equations import cone_angle_ratio, rotate_body_to_room, slant_range

MAX_ITERATIONS = 10
STEP_TOLERANCE_M = 1e-4


def predicted_range(ux: float, uy: float, bx: float, by: float, h: float, cone_model: bool) -> tuple[float, float]:
    """(rho, d rho / d r): eq. 5.6's slant range from (ux, uy) to a beacon h above (bx, by), lengthened by the
    eq. 5.7 cone-angle error (rho = r / e(theta), theta = acos(h / r)) when ``cone_model``; the derivative
    with respect to r (the cone term's own derivative included numerically)."""
    r = slant_range(ux, uy, bx, by, h)
    if not cone_model or r <= h:
        return r, 1.0
    dr = 1e-6
    rho = r / cone_angle_ratio(math.acos(h / r))
    rho2 = (r + dr) / cone_angle_ratio(math.acos(h / (r + dr)))
    return rho, (rho2 - rho) / dr


def multilaterate(beacons, ranges, h: float, guess: tuple[float, float], cone_model: bool, ages=None,
                  range_sigma_m: float = 0.01, drift_sigma_mps: float = 0.1):
    """Least-squares (x, y) from ranges to beacons h above (eq. 5.6, no error term), Gauss-Newton from
    ``guess``.  With ``ages`` (t_ref - t_i per range) it also solves for w, the INS's displacement-rate error
    over the window: the unit was at p + w * age_i relative to where the INS displacement puts it, with a
    prior w ~ N(0, drift_sigma_mps^2) per axis against ranges of ``range_sigma_m``.

    Returns (x, y, range residuals, hdop, w) or None (no convergence, degenerate geometry); hdop is
    sqrt(trace) of the position block of (J'J)^-1 in units of the range sigma."""
    x, y = float(guess[0]), float(guess[1])
    wx = wy = 0.0
    n = len(ranges)
    drift = ages is not None
    m = 4 if drift else 2
    J = np.zeros((n + (2 if drift else 0), m))
    res = np.zeros(n + (2 if drift else 0))
    if drift:
        k = range_sigma_m / drift_sigma_mps
        J[n, 2] = J[n + 1, 3] = k
    for _ in range(2 * MAX_ITERATIONS):
        for i, ((bx, by), rho) in enumerate(zip(beacons, ranges)):
            a = ages[i] if drift else 0.0
            ux, uy = x + wx * a, y + wy * a
            pred, dpdr = predicted_range(ux, uy, bx, by, h, cone_model)
            r = slant_range(ux, uy, bx, by, h)
            J[i, 0] = dpdr * (ux - bx) / r
            J[i, 1] = dpdr * (uy - by) / r
            if drift:
                J[i, 2] = J[i, 0] * a
                J[i, 3] = J[i, 1] * a
            res[i] = rho - pred
        if drift:
            res[n], res[n + 1] = -k * wx, -k * wy
        JtJ = J.T @ J
        if not np.linalg.cond(JtJ) < 1e10:
            return None
        step = np.linalg.solve(JtJ, J.T @ res)
        x += float(step[0])
        y += float(step[1])
        if drift:
            wx += float(step[2])
            wy += float(step[3])
        if math.hypot(step[0], step[1]) < STEP_TOLERANCE_M:
            break
    else:
        return None
    out = np.empty(n)
    for i, ((bx, by), rho) in enumerate(zip(beacons, ranges)):
        a = ages[i] if drift else 0.0
        out[i] = rho - predicted_range(x + wx * a, y + wy * a, bx, by, h, cone_model)[0]
    cov = np.linalg.inv(JtJ)
    hdop = math.sqrt(max(0.0, float(cov[0, 0] + cov[1, 1])))
    return x, y, out, hdop, (wx, wy)


class WindowedMultilateration:
    """Per unit: a window of (t, beacon, range, unit position then) and the fixes solved from it."""

    def __init__(self, cfg: dict, geom) -> None:
        self.cfg = cfg
        self.geom = geom
        self._windows: dict[int, deque] = {}
        self._last_own_fix: dict[int, float] = {}
        self.fixes: deque = deque(maxlen=100000)   # (unit, t_ref, x, y, n_ranges, rms residual, hdop)
        self.stats = {"window_ranges": 0, "window_no_pose": 0, "window_attempts": 0, "window_fixes": 0,
                      "window_too_few_ranges": 0, "window_no_solution": 0, "window_bad_geometry": 0,
                      "window_bad_residual": 0, "window_outliers_dropped": 0}

    def own_fix(self, unit: int, t: float) -> None:
        """The unit sent a fix of its own (slot firmware): in "auto" mode the window stays off for it."""
        self._last_own_fix[unit] = max(t, self._last_own_fix.get(unit, -math.inf))

    def active(self, unit: int, t: float) -> bool:
        """Solve fixes for ``unit`` now?  "auto": once its window has been filling for a whole span without
        one fix of the unit's own (the slot firmware sends one with every slot's ranges)."""
        mode = self.cfg["cricket_window"]
        if mode != "auto":
            return bool(mode)
        self._last_own_fix.setdefault(unit, t)      # the first range: wait a whole window from here
        return t - self._last_own_fix[unit] > self.cfg["cricket_window_s"]

    def unit_position(self, pose, unit: int) -> tuple[float, float]:
        th, x, y = pose
        lx, ly = rotate_body_to_room(th, *self.geom.units[unit])
        return x + lx, y + ly

    def add(self, unit: int, t: float, pairs, track, pose=None, dv=(0.0, 0.0),
            solve: bool = True) -> tuple[float, float] | None:
        """Ranges ((beacon, rho), ...) of ``unit`` measured at ``t``; returns the new fix (x, y) at ``t`` or None.

        What the INS says at ``t`` (the fusion's history gives it; newer than the last IMU sample: that
        sample's): ``track``, its smooth track (theta, x, y) of the IMU point, or None; ``pose``, the estimate's
        pose there (the solver's first guess; default the track); ``dv``, its velocity error estimate (m/s,
        room axes).  ``solve`` false only fills the window."""
        if track is None:
            self.stats["window_no_pose"] += len(pairs)
            return None
        p_t = self.unit_position(track, unit)
        win = self._windows.setdefault(unit, deque())
        for b, rho in pairs:
            win.append((t, int(b), float(rho), p_t))
            self.stats["window_ranges"] += 1
        t_new = max(e[0] for e in win)
        while win and win[0][0] < t_new - self.cfg["cricket_window_s"]:
            win.popleft()
        if not solve or t < t_new:
            return None     # a late range joins the window; fixes are solved at the newest range
        return self._solve(unit, t, p_t, list(win), self.unit_position(pose or track, unit), dv)

    def _solve(self, unit: int, t_ref: float, p_ref, entries, guess, dv):
        """``p_ref``: the track's unit position at ``t_ref``; ``guess``: the estimate's; ``dv``: the INS's
        velocity error estimate (its displacements are corrected by dv times the age)."""
        cfg = self.cfg
        st = self.stats
        st["window_attempts"] += 1
        need_b, need_n = cfg["cricket_window_min_beacons"], cfg["cricket_window_min_ranges"]
        if len({e[1] for e in entries}) < need_b or len(entries) < need_n:
            st["window_too_few_ranges"] += 1
            return None
        h = self.geom.beacon_height_m
        cone = bool(cfg["cone_angle_model"])
        sigma = cfg["cricket_window_range_sigma_m"]
        dropped = False
        while True:
            beacons, ages = [], []
            for t_i, b, _rho, p_i in entries:
                bx, by = self.geom.beacons[b]
                a = t_ref - t_i
                beacons.append((bx + p_ref[0] - p_i[0] - dv[0] * a, by + p_ref[1] - p_i[1] - dv[1] * a))
                ages.append(a)
            sol = multilaterate(beacons, [e[2] for e in entries], h, guess, cone, ages=ages, range_sigma_m=sigma,
                                drift_sigma_mps=cfg["cricket_window_drift_sigma_mps"])
            if sol is None:
                st["window_no_solution"] += 1
                return None
            x, y, res, hdop, _w = sol
            if hdop > cfg["cricket_window_max_hdop"]:
                st["window_bad_geometry"] += 1
                return None
            rms = math.sqrt(float(np.mean(res * res)))
            if rms <= cfg["cricket_window_max_residual_m"]:
                break
            worst = int(np.argmax(np.abs(res)))
            rest = entries[:worst] + entries[worst + 1:]
            if dropped or len({e[1] for e in rest}) < need_b or len(rest) < need_n:
                st["window_bad_residual"] += 1
                return None
            entries = rest
            dropped = True
            st["window_outliers_dropped"] += 1
        st["window_fixes"] += 1
        self.fixes.append((unit, t_ref, x, y, len(entries), rms, hdop))
        return x, y
