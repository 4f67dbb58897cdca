"""Issue 18, goal 1, fourth round (branch ins7): the raw-range EKF's heading at the end of turn_fast's still
phase is the prior-weighted least-squares heading of the still phase's Cricket ranges, so its error there is
the prior's weight against 60 ranges on a 0.2 m baseline (docs/control.md, "Fourth round, the estimator")."""
import math

import numpy as np
import pytest

from groundstation.ins import make_estimator
from groundstation.ins.equations import cone_angle_ratio, slant_range
from groundstation.mission import find_mission, load_mission

TICK = 0.0065536


def _turn_fast():
    return load_mission(find_mission("turn_fast"))


def _predicted(geom, unit, b, th):
    """Eq. 5.6 with eq. 5.7's cone term: the range a unit at the origin pose (heading ``th``) measures."""
    lx, ly = geom.units[unit]
    c, s = math.cos(th), math.sin(th)
    bx, by = geom.beacons[b]
    r = slant_range(c * lx - s * ly, s * lx + c * ly, bx, by, geom.beacon_height_m)
    return r / cone_angle_ratio(math.acos(geom.beacon_height_m / r))


@pytest.mark.parametrize("seed", [3, 8])
def test_still_heading_is_the_prior_weighted_least_squares_of_the_ranges(seed):
    """1.5 s still at the origin (IMU: a constant gyro bias, no white noise, so the heading moves only by the fusion; ranges of the two units to the four nearest
    beacons, 5 mm noise, one unit every 50 ms) into the EKF with turn_fast's [control.ins]: its heading and
    heading variance at the end equal the batch MAP estimate of (theta, x, y) from the same ranges with the
    prior P0 (linearised at the truth, numpy least squares), computed here independently."""
    m = _turn_fast()
    cfg = dict(m.control["ins"])
    est = make_estimator("range_ekf", m.vehicle, m.room, cfg, initial=dict(m.initial))
    geom = est.geom
    rng = np.random.default_rng(seed)
    near = sorted(range(len(geom.beacons)), key=lambda b: math.hypot(*geom.beacons[b]))[:4]
    H, res = [], []
    n = int(1.5 / TICK)
    for i in range(n):
        t = i * TICK
        est.on_imu(t, (0.0, 0.0, -9.81), (0.0, 0.0, 0.004))
        if i % 8 == 4:                       # every 52 ms, the units in turn
            unit = (i // 8) % 2
            rho = [_predicted(geom, unit, b, 0.0) + 0.005 * rng.standard_normal() for b in near]
            est.on_cricket_ranges(unit, t, near, rho)
            for b, r in zip(near, rho):
                p0 = _predicted(geom, unit, b, 0.0)
                eps = 1e-7
                lx, ly = geom.units[unit]
                bx, by = geom.beacons[b]
                h = geom.beacon_height_m
                dr = [(slant_range(lx + eps, ly, bx, by, h) - slant_range(lx, ly, bx, by, h)) / eps,
                      (slant_range(lx, ly + eps, bx, by, h) - slant_range(lx, ly, bx, by, h)) / eps]
                scale = p0 / slant_range(lx, ly, bx, by, h)
                H.append([(_predicted(geom, unit, b, eps) - p0) / eps, scale * dr[0], scale * dr[1]])
                res.append(r - p0)
    H, res = np.array(H), np.array(res)
    P0 = cfg["P0_ekf"]
    info = H.T @ H / 0.005 ** 2 + np.diag([1.0 / P0[0], 1.0 / P0[3], 1.0 / P0[4]])
    post = np.linalg.inv(info)
    th_map = (post @ (H.T @ res / 0.005 ** 2))[0]
    e = est.estimate()
    assert e.theta == pytest.approx(th_map, abs=math.radians(0.02))
    assert e.cov[0, 0] == pytest.approx(post[0, 0], rel=0.1)
    # the ranges add information: the posterior heading sigma is below the prior's
    assert post[0, 0] < 0.9 * P0[0]
