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


def _turn_fast(name="turn_fast"):
    return load_mission(find_mission(name))


def _predicted(geom, unit, b, th):
    """Eq. 5.6 with eq. 5.7's cone term: the range a unit at the origin pose (heading ``th``) measures."""
    lx, ly = geom.units[unit]
    c, s = math.cos(th), math.sin(th)
    bx, by = geom.beacons[b]
    r = slant_range(c * lx - s * ly, s * lx + c * ly, bx, by, geom.beacon_height_m)
    return r / cone_angle_ratio(math.acos(geom.beacon_height_m / r))


def _range_row(geom, unit, b, exact=False):
    """(dρ/dθ, dρ/dx, dρ/dy) of unit ``unit``'s range to beacon ``b`` at the origin pose, by finite differences:
    of eq. 5.6 times the cone term of eq. 5.7 held at its value there (``exact`` False: as the EKF linearises it),
    or of :func:`_predicted` itself, the cone term moving with the unit (``exact``: the range's true
    sensitivity)."""
    lx, ly = geom.units[unit]
    bx, by = geom.beacons[b]
    h = geom.beacon_height_m
    p0 = _predicted(geom, unit, b, 0.0)
    scale = p0 / slant_range(lx, ly, bx, by, h)
    eps = 1e-7

    def rho(th, dx, dy):
        c, s = math.cos(th), math.sin(th)
        ux, uy = c * lx - s * ly + dx, s * lx + c * ly + dy
        r = slant_range(ux, uy, bx, by, h)
        return r / cone_angle_ratio(math.acos(h / r)) if exact else r * scale

    return [(rho(eps, 0.0, 0.0) - p0) / eps, (rho(0.0, eps, 0.0) - p0) / eps, (rho(0.0, 0.0, eps) - p0) / eps]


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
                H.append(_range_row(geom, unit, b))
                res.append(r - _predicted(geom, unit, b, 0.0))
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


# -- the heading's information on the thesis's hardware (branch turn9; docs/control.md, "Sixth round (branch
# turn9)"): the EKF's own heading variance on a still craft, the still phase and then the hold's gyro bias walk,
# against a batch computed here from the range geometry, and its steady state against the Kalman-Bucy closed form.
WIDE = "turn_fast_wide"      # turn_fast with the units at +-0.30 m, truth and belief ([vehicle.belief.cricket])


def _heard(geom, unit):
    """The beacons unit ``unit`` hears at the origin pose (the emulator's 45 deg cone: horizontal distance <= h)."""
    lx, ly = geom.units[unit]
    h = geom.beacon_height_m
    return [b for b, (bx, by) in enumerate(geom.beacons) if math.hypot(bx - lx, by - ly) <= h]


def _schedule(vehicle, t_end):
    """(chirp time, unit) of the vehicle's Cricket TDMA: unit k chirps chirp_delay_s into slot k of each cycle."""
    cr = vehicle["cricket"]
    n, slot, chirp = len(cr["units"]), cr["slot_s"], cr["chirp_delay_s"]
    return sorted((k * slot + chirp + c * n * slot, k) for k in range(n) for c in range(int(t_end / (n * slot)) + 1)
                  if k * slot + chirp + c * n * slot < t_end)


def _still_ekf(cfg, t_end, mission="turn_fast"):
    """turn_fast's EKF (``cfg``: its [control.ins] as changed) on a craft still at the origin for ``t_end`` s: a
    gyro that reads its bias, every unit's ranges to the beacons it hears at the Cricket schedule (noise-free: the
    variance does not depend on the data).  Returns the estimator, the ticks and [(tick, unit)] of the ranges (each
    fused at the first IMU sample at or after its chirp, as fusion.py does)."""
    m = _turn_fast(mission)
    est = make_estimator("range_ekf", m.vehicle, m.room, cfg, initial=dict(m.initial))
    geom = est.geom
    heard = [_heard(geom, u) for u in range(len(geom.units))]
    chirps = _schedule(m.vehicle, t_end)
    n = int(t_end / TICK)
    fused, ci = [], 0
    for i in range(n):
        est.on_imu(i * TICK, (0.0, 0.0, -9.81), (0.0, 0.0, 0.004))
        while ci < len(chirps) and chirps[ci][0] <= (i + 1) * TICK and i + 1 < n:
            tc, unit = chirps[ci]
            est.on_cricket_ranges(unit, tc, heard[unit], [_predicted(geom, unit, b, 0.0) for b in heard[unit]])
            fused.append((i + 1, unit))
            ci += 1
    return est, n, fused, heard


def _batch_heading_variance(cfg, geom, n, fused, heard, exact=False):
    """Independent of the EKF: the information matrix of (θ_0..θ_n-1, b_0..b_n-1, x, y) over every IMU tick —
    the prior P0_ekf, the gyro's process θ_i = θ_i-1 - b_i-1 dt + white (gyro_noise_density times the inverse of
    eq. 6.2's DC gain squared) and b_i = b_i-1 + walk (gyro_bias_walk), the still phase's zero-rate measurement
    of b_i (rest_s), and each range as a row on (θ_i, x, y) from the geometry (:func:`_range_row`, ``exact``:
    with the cone term's derivative) — and the marginal variance of the last heading, solved sparse."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    from groundstation.ins.equations import gyro_model_inverse_dc_gain

    dc2 = gyro_model_inverse_dc_gain() ** 2
    qg, qb = cfg["gyro_noise_density"] * dc2 * TICK, cfg["gyro_bias_walk"] * TICK
    r_rate = cfg["gyro_noise_density"] / TICK * dc2
    r_rng = cfg["range_sigma_m"] ** 2
    P0 = cfg["P0_ekf"]
    TH0, B0, X, Y = 0, n, 2 * n, 2 * n + 1
    rows, cols, vals = [], [], []

    def factor(idx, coef, var):          # adds coef' coef / var on the indices idx
        for a, ca in zip(idx, coef):
            for b, cb in zip(idx, coef):
                rows.append(a)
                cols.append(b)
                vals.append(ca * cb / var)

    factor([TH0], [1.0], P0[0])
    factor([B0], [1.0], P0[5])
    factor([X], [1.0], P0[3])
    factor([Y], [1.0], P0[4])
    for i in range(1, n):
        factor([TH0 + i, TH0 + i - 1, B0 + i - 1], [1.0, -1.0, TICK], qg)
        factor([B0 + i, B0 + i - 1], [1.0, -1.0], qb)
    for i in range(n):
        if i * TICK < cfg["rest_s"]:
            factor([B0 + i], [1.0], r_rate)
    for i, unit in fused:
        for b in heard[unit]:
            factor([TH0 + i, X, Y], _range_row(geom, unit, b, exact), r_rng)
    A = coo_matrix((vals, (rows, cols)), shape=(2 * n + 2, 2 * n + 2)).tocsc()
    e = np.zeros(2 * n + 2)
    e[TH0 + n - 1] = 1.0
    return float(spsolve(A, e)[TH0 + n - 1])


@pytest.mark.parametrize("units,exact", [(None, False), (WIDE, False), (None, True)],
                         ids=["thesis_baseline", "wide_baseline", "thesis_baseline_exact_jacobian"])
def test_heading_variance_after_the_still_phase_and_a_hold_is_the_batch_information(units, exact):
    """turn_fast's EKF, 1.5 s still phase then 8.5 s more at rest (the hold's length, its gyro bias walking): its
    heading variance equals the batch information's marginal computed here from the same schedule and geometry,
    within 1 %: with the EKF's linearisation of the ranges (eq. 5.7's cone term held), with
    missions/turn_fast_wide.toml's units (its [vehicle.belief.cricket]; smaller by more than the baseline ratio
    0.60 / 0.2032 m), and with the cone term's derivative (``cone_angle_jacobian``) against the ranges' exact
    sensitivity, which carries more information than the held term's (a smaller variance)."""
    m = _turn_fast(units or "turn_fast")
    cfg = dict(m.control["ins"])
    if exact:
        cfg["cone_angle_jacobian"] = True
    est, n, fused, heard = _still_ekf(cfg, 10.0, units or "turn_fast")
    want = [(0.30, 0.0), (-0.30, 0.0)] if units else [(0.1016, 0.0), (-0.1016, 0.0)]
    assert [tuple(u) for u in est.geom.units] == want
    full = dict(est.cfg)
    batch = _batch_heading_variance(full, est.geom, n, fused, heard, exact)
    ekf = float(est.estimate().cov[0, 0])
    assert ekf == pytest.approx(batch, rel=0.01)
    base = _still_ekf(dict(m.control["ins"]), 10.0)[0]
    base_var = float(base.estimate().cov[0, 0])
    if units is None and not exact:
        # the thesis's 0.2 m baseline: after 10 s the heading is still known to no better than ~0.4 deg
        assert math.degrees(math.sqrt(batch)) > 0.4
    elif exact:
        held = _batch_heading_variance(full, est.geom, n, fused, heard, False)
        assert batch < 0.97 * held and ekf < 0.97 * base_var
    else:
        assert math.sqrt(ekf) < math.sqrt(base_var) * 0.2032 / 0.60 * 1.5


def _kalman_bucy_heading_sigma(cfg, geom, vehicle, heard):
    """Steady-state heading σ (rad) of θ' = -b + white (q_g), b' = walk (q_b), heading information I (rad^-2 s^-1)
    from the ranges: the algebraic Riccati equation's P_θθ = sqrt(R q_g + 2 R sqrt(q_b R)), R = 1 / I, with I the
    ranges' dρ/dθ² / σ² over one TDMA cycle divided by its length (the position's cross-information with the
    heading is zero at the origin: the units are symmetric about the centre of mass)."""
    from groundstation.ins.equations import gyro_model_inverse_dc_gain

    cr = vehicle["cricket"]
    cycle = len(cr["units"]) * cr["slot_s"]
    info = sum(_range_row(geom, u, b)[0] ** 2 for u in range(len(geom.units)) for b in heard[u])
    R = cycle * cfg["range_sigma_m"] ** 2 / info
    qg = cfg["gyro_noise_density"] * gyro_model_inverse_dc_gain() ** 2
    qb = cfg["gyro_bias_walk"]
    return math.sqrt(math.sqrt(R * qg + 2.0 * R * math.sqrt(qb * R)))


@pytest.mark.parametrize("units", [None, WIDE], ids=["thesis_baseline", "wide_baseline"])
def test_steady_state_heading_sigma_is_the_kalman_bucy_bound(units):
    """After 90 s still at the origin the EKF's heading σ is the steady state of the gyro's bias walk against the
    ranges' heading information (:func:`_kalman_bucy_heading_sigma`), within 2 %: on the thesis's baseline about
    0.5 deg, the turn goal's 0.5 deg rms itself; on the 0.60 m one under half of it (σ ∝ baseline^-3/4 where the
    bias walk dominates)."""
    m = _turn_fast(units or "turn_fast")
    cfg = dict(m.control["ins"])
    est, _n, _fused, heard = _still_ekf(cfg, 90.0, units or "turn_fast")
    bound = _kalman_bucy_heading_sigma(est.cfg, est.geom, m.vehicle, heard)
    sigma = math.sqrt(float(est.estimate().cov[0, 0]))
    assert sigma == pytest.approx(bound, rel=0.02)
    if units is None:
        assert 0.45 < math.degrees(bound) < 0.55
    else:
        assert math.degrees(bound) < 0.5 / 2
