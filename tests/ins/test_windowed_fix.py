"""Windowed, motion-compensated multilateration (groundstation/ins/windowed_fix.py) against an independent
geometry: ranges computed here from a known trajectory (eq. 5.6 with the eq. 5.7 cone-angle error), an INS
history that is the truth plus a drift, and the estimator hook in fusion.py."""
from __future__ import annotations

import math

import pytest

from groundstation.ins import make_estimator
from groundstation.ins.config import geometry_from, merged_config
from groundstation.ins.windowed_fix import WindowedMultilateration, multilaterate

H = 2.7048
BEACONS = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (3.0, -1.0), (3.0, 1.0)]
ROOM = {"beacon_height_m": H, "beacons": [list(b) for b in BEACONS]}
VEHICLE = {"imu": {"mount": [0.0, 0.0]}, "cricket": {"units": [[0.1016, 0.0], [-0.1016, 0.0]]}}


def measured(ux, uy, b):
    """rho = r / e(theta), e = -0.038 theta^2 + 0.0032 theta + 1 (eq. 5.7, theta in rad)."""
    bx, by = BEACONS[b]
    r = math.sqrt((ux - bx) ** 2 + (uy - by) ** 2 + H * H)
    th = math.acos(H / r)
    return r / (-0.038 * th * th + 0.0032 * th + 1.0)


def truth(t):
    """A vehicle driving an arc at 1 m/s, heading along it: (theta, x, y) of the IMU point."""
    w = 0.4
    return (w * t + math.pi / 2, 2.0 * math.cos(w * t) - 1.5, 2.0 * math.sin(w * t) - 0.5)


class History:
    """An INS with a track = truth + drift * t (m/s), its filter believing a velocity error of ``dv``."""

    def __init__(self, drift=(0.0, 0.0), dv=(0.0, 0.0)):
        self.drift, self.dv = drift, dv

    def track_at(self, t):
        th, x, y = truth(t)
        return th, x + self.drift[0] * t, y + self.drift[1] * t


def unit_at(t, unit):
    th, x, y = truth(t)
    ax = VEHICLE["cricket"]["units"][unit][0]
    return x + ax * math.cos(th), y + ax * math.sin(th)


def feed(window, history, times, beacons_of, unit=0, outlier_at=None):
    fixes = []
    for k, t in enumerate(times):
        b = beacons_of(k)
        ux, uy = unit_at(t, unit)
        rho = measured(ux, uy, b) + (0.3 if k == outlier_at else 0.0)
        track = history.track_at(t)
        f = window.add(unit, t, [(b, rho)], track, track, history.dv)
        if f is not None:
            fixes.append((t, f))
    return fixes


def window(**cfg):
    return WindowedMultilateration(merged_config({"cricket_window": True, **cfg}, "thesis"),
                                   geometry_from(VEHICLE, ROOM))


def test_exact_ranges_taken_at_different_places_give_the_true_position():
    times = [0.25 * k for k in range(40)]                 # one range every 0.25 s, a beacon at a time
    w = window()
    fixes = feed(w, History(), times, lambda k: k % 4)
    assert len(fixes) >= 25
    for t, (x, y) in fixes:
        ux, uy = unit_at(t, 0)
        assert math.hypot(x - ux, y - uy) < 1e-3       # the unit moves 0.6 m over a window: compensated


def test_an_ins_drift_rate_is_absorbed():
    """The track drifts at 0.15 m/s (and the filter thinks 0.05 of it): solved as the drift-rate unknown."""
    times = [0.25 * k for k in range(40)]
    fixes = feed(window(), History(drift=(0.15, -0.1), dv=(0.05, 0.0)), times, lambda k: k % 4)
    assert len(fixes) >= 25
    errs = [math.hypot(x - unit_at(t, 0)[0], y - unit_at(t, 0)[1]) for t, (x, y) in fixes]
    assert max(errs) < 0.02


def test_without_motion_compensation_the_same_ranges_are_metres_off():
    """The independent check that the compensation matters: solving the window as if taken at one place."""
    t_ref = 2.25
    times = [t_ref - 0.25 * k for k in range(9)][::-1]
    bs = [k % 4 for k in range(len(times))]
    rhos = [measured(*unit_at(t, 0), b) for t, b in zip(times, bs)]
    sol = multilaterate([BEACONS[b] for b in bs], rhos, H, unit_at(t_ref, 0), True)
    ux, uy = unit_at(t_ref, 0)
    assert sol is None or math.hypot(sol[0] - ux, sol[1] - uy) > 0.1


def test_rejection_rule_outlier_dropped_and_counted_too_few_ranges():
    times = [0.25 * k for k in range(24)]
    w = window()
    fixes = feed(w, History(), times, lambda k: k % 4, outlier_at=12)
    assert w.stats["window_outliers_dropped"] >= 1
    for t, (x, y) in fixes:
        assert math.hypot(x - unit_at(t, 0)[0], y - unit_at(t, 0)[1]) < 0.01
    # two beacons only: never a fix
    w2 = window()
    assert feed(w2, History(), times, lambda k: k % 2) == []
    assert w2.stats["window_too_few_ranges"] == w2.stats["window_attempts"] > 0


def test_estimator_hook_auto_mode():
    """thesis chain, "auto": ranges of a unit that sends fixes of its own are not multilaterated; ranges alone
    are, once a window has filled; range_ekf takes ranges itself."""
    est = make_estimator("thesis", VEHICLE, ROOM, {}, initial={"x": 0.5, "y": 1.5, "theta": math.pi / 2})
    dt = 0.0065536
    for k in range(int(6.0 / dt)):
        t = k * dt
        est.on_imu(t, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
        if k % 38 == 0:       # ~4 ranges a second, one beacon at a time
            b = (k // 38) % 4
            est.on_cricket_ranges(0, t, (b,), (measured(0.5 + 0.1016 * 0.0, 1.5 + 0.1016, b),))
    assert est.window.stats["window_fixes"] > 5
    est2 = make_estimator("thesis", VEHICLE, ROOM, {}, initial={"x": 0.5, "y": 1.5, "theta": math.pi / 2})
    for k in range(int(6.0 / dt)):
        t = k * dt
        est2.on_imu(t, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
        if k % 38 == 0:
            est2.on_cricket_ranges(0, t, (0, 1, 2), tuple(measured(0.5, 1.6016, b) for b in (0, 1, 2)))
            est2.on_cricket_fix(0, t, 0.5, 1.6016, 0.0)
    assert est2.window.stats["window_attempts"] == 0
    ekf = make_estimator("range_ekf", VEHICLE, ROOM, {}, initial={"x": 0.5, "y": 1.5, "theta": math.pi / 2})
    ekf.on_imu(0.0, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
    ekf.on_cricket_ranges(0, 0.001, (0,), (3.0,))
    assert ekf.window.stats["window_ranges"] == 0


def test_bad_window_mode_is_a_user_error():
    from groundstation.errors import UserError

    with pytest.raises(UserError, match="cricket_window"):
        merged_config({"cricket_window": "sometimes"})
