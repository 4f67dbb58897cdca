"""The INS equations against hand-computed steps and independent computations."""
import math

import numpy as np
import pytest

from groundstation.ins import make_estimator, params
from groundstation.ins.equations import (cone_angle_ratio, cricket_heading, gyro_model_inverse_noise_gain,
                                         gyro_model_inverse_step, heading_step, magnetometer_heading,
                                         mechanization_step,
                                         velocity_noise_input, velocity_transition, wrap_angle)
from synthetic import SYN_CFG, ROOM, VEHICLE


def test_mechanization_step_by_hand():
    th = heading_step(0.1, 0.5, 0.7, 0.01)
    vx, vy, x, y = mechanization_step(1.0, 2.0, 3.0, 4.0, 0.2, -0.4, 0.6, 0.0, 0.01)
    assert th == pytest.approx(0.1 + 0.005 * 1.2)
    assert vx == pytest.approx(1.004)
    assert vy == pytest.approx(1.998)
    assert x == pytest.approx(3.0 + 0.01 + 1e-4 / 6 * 1.0)
    assert y == pytest.approx(4.0 + 0.02 + 1e-4 / 6 * -0.8)


def test_mechanization_is_exact_for_linear_force():
    # f(t) = a + b t: v = v0 + a t + b t^2/2, r = r0 + v0 t + a t^2/2 + b t^3/6, eq. 3.42 is exact
    a, b, dt = 0.3, -1.7, 0.0065536
    v, r = 0.2, -0.1
    for k in range(200):
        t0, t1 = k * dt, (k + 1) * dt
        v, _, r, _ = mechanization_step(v, 0, r, 0, a + b * t0, 0, a + b * t1, 0, dt)
    T = 200 * dt
    assert v == pytest.approx(0.2 + a * T + b * T * T / 2, abs=1e-12)
    assert r == pytest.approx(-0.1 + 0.2 * T + a * T * T / 2 + b * T ** 3 / 6, abs=1e-12)


def test_phi2_is_the_exact_discretisation_of_eq_3_32():
    th, dt = 0.7, 0.0065536
    c, s = math.cos(th), math.sin(th)
    A = np.zeros((6, 6))
    A[0, 4], A[0, 5], A[1, 4], A[1, 5] = c, -s, s, c
    A[2, 0] = A[3, 1] = 1.0
    expm = np.eye(6)
    term = np.eye(6)
    for k in range(1, 12):   # series of exp(A dt)
        term = term @ A * dt / k
        expm = expm + term
    assert np.allclose(np.array(velocity_transition(th, dt)), expm, atol=1e-15)
    G = np.array(velocity_noise_input(th))
    assert np.allclose(G[:2, :2] @ G[:2, :2].T, np.eye(2))   # a rotation
    assert np.allclose(G[4:, 2:], np.eye(2))


@pytest.mark.parametrize("noise_model", ["thesis", "sampled"])
def test_heading_filter_one_step_by_hand(noise_model):
    """Two IMU samples, one magnetometer heading: Phi1 P Phi1' + Q1, then K = P H' / (H P H' + R1).

    Q1 of eq. 5.4 per step as printed ("thesis"), or read as one gyro sample's variance ("sampled":
    the heading gains Q1[0] dt^2, the bias the random-walk density times dt)."""
    ref = (0.3, 0.0)
    est = make_estimator("thesis", VEHICLE, ROOM, {"mag_heading": True, "mag_reference": ref,
                                                   **SYN_CFG, "reference_position": False,
                                                   "noise_model": noise_model, "gyro_bias_walk": 3e-5},
                         initial={"x": 0, "y": 0, "theta": 0.0})
    dt = params.IMU_TICK_S
    if noise_model == "thesis":
        Q = np.diag(params.Q1_DIAG)
    else:
        Q = np.diag([params.Q1_DIAG[0] * dt * dt, 3e-5 * dt])
    z_true = 0.05                    # the magnetometer says 0.05 rad
    m = (ref[0] * math.cos(z_true), -ref[0] * math.sin(z_true), 0.0)
    w = 0.2
    est.on_imu(0.0, (0, 0, -9.8), (0, 0, w), None)
    est.on_imu(dt, (0, 0, -9.8), (0, 0, w), m)
    # hand computation
    P = np.diag(params.P1_0_DIAG)
    Phi = np.array([[1, dt], [0, 1]])
    P = Phi @ P @ Phi.T + Q
    theta_ins = w * dt
    dz = theta_ins - z_true          # eq. 3.34
    K = P[:, 0] / (P[0, 0] + params.R1)
    x = K * dz
    P = P - np.outer(K, P[0, :])
    kf1 = est.chain.kf1
    assert np.allclose(kf1.x, x, rtol=1e-12)
    assert np.allclose(kf1.P, P, rtol=1e-9)
    e = est.estimate()
    assert e.theta == pytest.approx(theta_ins - x[0])
    assert e.gyro_bias == pytest.approx(x[1])
    assert e.omega == pytest.approx(w - x[1])


def test_position_filter_update_by_hand():
    est = make_estimator("thesis", VEHICLE, ROOM, {**SYN_CFG, "cricket_heading": False},
                         initial={"x": 1.0, "y": 2.0, "theta": 0.0})
    dt = params.IMU_TICK_S
    est.on_imu(0.0, (0, 0, -9.8), (0, 0, 0), None)
    est.on_imu(dt, (0, 0, -9.8), (0, 0, 0), None)
    est.on_cricket_fix(255, dt, 1.02, 1.99, 0.0)
    e = est.estimate()
    P = np.diag(params.P2_0_DIAG)
    Phi = np.array(velocity_transition(0.0, dt))
    G = np.array(velocity_noise_input(0.0))
    P = Phi @ P @ Phi.T + G @ np.diag(params.Q2_DIAG) @ G.T
    H = np.zeros((2, 6)); H[0, 2] = H[1, 3] = 1
    R = np.eye(2) * params.R2_DIAG[0]
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    dx = K @ np.array([1.0 - 1.02, 2.0 - 1.99])
    assert e.x == pytest.approx(1.0 - dx[2], abs=1e-12)
    assert e.y == pytest.approx(2.0 - dx[3], abs=1e-12)
    assert e.vx_inertial == pytest.approx(-dx[0], abs=1e-12)


@pytest.mark.parametrize("noise_model", ["thesis", "sampled"])
def test_velocity_filter_covariance_two_steps_by_hand(noise_model):
    """P2 after two steps at heading 0.4 rad: Phi2 P Phi2' + G2 Q2 G2', Q2 per step (eq. 5.5 as printed)
    or from the accelerometer sample variance (Q2[i] dt^2) and the bias-walk density."""
    th0 = 0.4
    est = make_estimator("thesis", VEHICLE, ROOM, {**SYN_CFG, "cricket_heading": False, "cricket_position": False,
                                                   "reference_position": False, "noise_model": noise_model,
                                                   "accel_bias_walk": 2e-5},
                         initial={"x": 0.0, "y": 0.0, "theta": th0})
    dt = params.IMU_TICK_S
    for k in range(3):
        est.on_imu(k * dt, (0, 0, -9.8), (0, 0, 0), None)
    q = params.Q2_DIAG
    if noise_model == "thesis":
        Qw = np.diag(q)
    else:
        Qw = np.diag([q[0] * dt * dt, q[1] * dt * dt, 2e-5 * dt, 2e-5 * dt])
    P = np.diag(params.P2_0_DIAG)
    Phi = np.array(velocity_transition(th0, dt))
    G = np.array(velocity_noise_input(th0))
    for _ in range(2):
        P = Phi @ P @ Phi.T + G @ Qw @ G.T
    assert np.allclose(est.chain.kf2.P, P, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("theta", [-3.0, -1.2, -0.3, 0.0, 0.4, 1.5, 2.9])
def test_magnetometer_heading_eq_3_43_3_44(theta):
    bx, by = 0.21, -0.08
    c, s = math.cos(theta), math.sin(theta)
    mx, my = c * bx + s * by, -s * bx + c * by     # B(theta)^T b
    assert magnetometer_heading(mx, my, bx, by) == pytest.approx(theta, abs=1e-7)


def test_cricket_heading_from_two_fixes():
    la, lb = (0.0, 0.0), (0.0, 0.2032)
    th = 0.8
    # unit b is at B(th) lb from unit a
    bx, by = -math.sin(th) * 0.2032, math.cos(th) * 0.2032
    assert cricket_heading(1.0, 1.0, 1.0 + bx, 1.0 + by, la, lb) == pytest.approx(th)


def test_inverse_gyro_model_undoes_eq_6_2():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(500)
    y = np.zeros_like(u)
    for n in range(len(u)):   # eq. 6.2 as a difference equation
        y[n] = 0.9805 * (y[n - 1] if n else 0) - 0.2898 * (y[n - 2] if n > 1 else 0) + 0.3236 * u[n]
    rec = [gyro_model_inverse_step(y[n], y[n - 1], y[n - 2]) for n in range(2, len(u))]
    assert np.allclose(rec, u[2:], atol=1e-12)
    assert gyro_model_inverse_noise_gain() == pytest.approx(
        (1 + 0.9805 ** 2 + 0.2898 ** 2) / 0.3236 ** 2)


@pytest.mark.parametrize("deg, ratio", [(0, 1.0), (10, 0.99935), (20, 0.99657), (30, 0.99127), (35, 0.98788)])
def test_cone_angle_ratio_table_5_2(deg, ratio):
    assert cone_angle_ratio(math.radians(deg)) == pytest.approx(ratio, abs=2e-4)


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
