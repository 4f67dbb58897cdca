"""The range EKF's two room-frame specific-force error states (range_ekf.py, ``nav_accel_states``)."""
import math

import numpy as np
import pytest

from groundstation import bench_ins as bench
from groundstation.ins import make_estimator
from groundstation.ins.config import Geometry, merged_config
from groundstation.ins.equations import rotate_body_to_room
from groundstation.ins.range_ekf import (BAX, BAY, BG, NX, NY, RX, RY, TH, VX, VY, RangeEkfChain,
                                         error_transition)

G0 = 9.80665


def continuous_error_matrix(th, fx, fy, n):
    """A of the error dynamics written out from the model (dx = true - estimate):
    dtheta' = -dbg;  dv' = J f dtheta - B(theta) dba - dn;  dr' = dv;  biases and dn walk."""
    A = np.zeros((n, n))
    c, s = math.cos(th), math.sin(th)
    A[TH, BG] = -1.0
    A[VX, TH], A[VY, TH] = -fy, fx            # d(B F)/dtheta = (-f_y, f_x)
    A[VX, BAX], A[VX, BAY] = -c, s            # -B(theta) dba
    A[VY, BAX], A[VY, BAY] = -s, -c
    A[RX, VX] = A[RY, VY] = 1.0
    if n == 10:
        A[VX, NX] = A[VY, NY] = -1.0
    return A


@pytest.mark.parametrize("n", [8, 10])
def test_transition_is_the_second_order_expansion_of_the_error_model(n):
    dt, th, fx, fy = 0.0065536, 0.7, 0.31, -2.4
    A = continuous_error_matrix(th, fx, fy, n)
    expect = np.eye(n) + A * dt + A @ A * (0.5 * dt * dt)
    got = error_transition(n, dt, th, fx, fy)
    assert np.max(np.abs(got - expect)) < 1e-15
    # hand values of the new entries: velocity and position take -dn dt and -dn dt^2 / 2
    if n == 10:
        assert got[VX, NX] == -dt and got[VY, NY] == -dt
        assert got[RX, NX] == pytest.approx(-0.5 * dt * dt) and got[RY, NY] == pytest.approx(-0.5 * dt * dt)
        assert got[VX, NY] == 0.0 and got[NX, NX] == 1.0
        # the 8 original states are untouched by adding the two
        assert np.array_equal(got[:8, :8], error_transition(8, dt, th, fx, fy))


def chain_10(**over):
    cfg = merged_config({"nav_accel_states": True, "gyro_compensation": False, "mag_heading": False, **over},
                        "range_ekf")
    geom = Geometry((0.0, 0.0), ((0.0, 0.0),), ((0.0, 0.0),), 2.5, math.radians(300.0))
    return RangeEkfChain(cfg, geom, {"x": 0.0, "y": 0.0, "theta": 0.3})


def test_one_step_propagates_mean_and_covariance_as_computed_by_hand():
    ch = chain_10(nav_accel_walk=4e-4, accel_bias_walk=2e-5, gyro_bias_walk=3e-6)
    rng = np.random.default_rng(5)
    L = rng.standard_normal((10, 10)) * 0.05
    ch.kf.P = L @ L.T + np.eye(10) * 1e-3
    P0 = ch.kf.P.copy()
    ch.nx, ch.ny = 0.05, -0.02
    ax, ay, gz, dt = 0.4, -0.1, 0.6, 0.0065536
    ch.step(0.0, None, ax, ay, gz, False, None)
    th0, vx0, vy0, x0, y0 = ch.th, ch.vx, ch.vy, ch.x, ch.y
    fx0, fy0 = ch.fx_prev, ch.fy_prev
    ch.step(dt, dt, ax, ay, gz, False, None)
    # mean: eq. 3.42 with the room-frame error taken off the resolved force
    th1 = th0 + dt * gz
    fx1, fy1 = rotate_body_to_room(th1, ax, ay)
    fx1, fy1 = fx1 - 0.05, fy1 + 0.02
    assert fx0 == pytest.approx(rotate_body_to_room(th0, ax, ay)[0] - 0.05)
    assert ch.vx == pytest.approx(vx0 + 0.5 * dt * (fx0 + fx1), abs=1e-15)
    assert ch.vy == pytest.approx(vy0 + 0.5 * dt * (fy0 + fy1), abs=1e-15)
    assert ch.x == pytest.approx(x0 + vx0 * dt + dt * dt / 6.0 * (fx1 + 2 * fx0), abs=1e-15)
    # covariance: Phi P Phi' + Q with Phi of the model at the step's middle
    F = error_transition(10, dt, 0.5 * (th0 + th1), 0.5 * (fx0 + fx1), 0.5 * (fy0 + fy1))
    cfg = ch.cfg
    Q = np.zeros((10, 10))
    Q[TH, TH] = cfg["gyro_noise_density"] * dt
    Q[VX, VX] = Q[VY, VY] = cfg["accel_noise_density"] * dt
    Q[BG, BG] = 3e-6 * dt
    Q[BAX, BAX] = Q[BAY, BAY] = 2e-5 * dt
    Q[NX, NX] = Q[NY, NY] = 4e-4 * dt
    assert np.max(np.abs(ch.kf.P - (F @ P0 @ F.T + Q))) < 1e-14


def test_estimate_keeps_the_eight_state_covariance_and_state_size_is_fixed():
    ch = chain_10()
    assert ch.kf.P.shape == (10, 10)
    ch.step(0.0, None, 0.0, 0.0, 0.0, False, None)
    assert ch.estimate().cov.shape == (8, 8)
    est = make_estimator("range_ekf", {}, {"beacons": [[0, 0]], "beacon_height_m": 2.5}, {"nav_accel_states": True},
                         initial={"x": 0.0, "y": 0.0, "theta": 0.0})
    from groundstation.errors import UserError

    with pytest.raises(UserError, match="nav_accel_states"):
        est.set_config(nav_accel_states=False)
    est.set_config(nav_accel_walk=1e-4)        # its noise may change at run time
    assert est.cfg["nav_accel_walk"] == 1e-4


def test_ekf_on_a_tilted_spinning_platform_estimates_g_sin_tilt():
    """Case (b) at -115 deg/s, spin axis 1 deg off the vertical toward 30 deg: the room-frame states must
    settle on gravity's in-plane part g sin(1 deg) = 0.171 m/s^2 uphill (to 15 % of it and 10 deg)."""
    tilt, az = 1.0, 30.0
    case = next(c for c in bench.bench_cases(axis_tilt_deg=tilt) if c.case == "b" and c.rate_dps == -115.0)
    case.scenario["axis_tilt_azimuth_deg"] = az
    case.filters = [f for f in case.filters if f[0] == "range_ekf"]
    assert case.filters[0][2]["nav_accel_states"]
    case.duration_s = 25.0
    run = bench.run_case(case, seed=2, link_profile=None)
    nx, ny = run.tracks[0].est.chain.nav_accel
    f = G0 * math.sin(math.radians(tilt))
    assert math.hypot(nx - f * math.cos(math.radians(az)), ny - f * math.sin(math.radians(az))) < 0.15 * f
    assert abs(math.remainder(math.degrees(math.atan2(ny, nx)) - az, 360.0)) < 10.0
