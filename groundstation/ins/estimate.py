"""What the INS hands to the control laws: one :class:`NavEstimate` per query, and the two ways one is made
from the chains' IMU-point state: at the reference point (the lever arm) and carried a few ms forward."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .equations import rotate_body_to_room, wrap_angle

# Order of the rows/columns of NavEstimate.cov, for every estimator kind.
COV_STATES = ("theta", "vx_inertial", "vy_inertial", "x", "y", "gyro_bias", "accel_bias_x", "accel_bias_y")


@dataclass(frozen=True)
class NavEstimate:
    """Navigation state at vehicle time ``t`` (s), of the vehicle's reference point (centre of mass).

    x, y (m, room frame), theta (rad, in (-pi, pi], from room x toward room y), vx, vy (m/s, body axes),
    omega (rad/s, bias-corrected, compensated when gyro compensation is on), vx_inertial, vy_inertial
    (m/s, room frame), gyro_bias (rad/s), accel_bias (m/s^2, body X, Y), cov (8x8, order COV_STATES),
    valid (aligned and not diverged).
    """

    t: float
    x: float
    y: float
    theta: float
    vx: float
    vy: float
    omega: float
    vx_inertial: float
    vy_inertial: float
    gyro_bias: float
    accel_bias: tuple
    cov: np.ndarray = field(repr=False)
    valid: bool


def output_at_reference_point(t, theta, vxi, vyi, x, y, omega, mount, gyro_bias, accel_bias, cov, valid):
    """NavEstimate of the centre of mass from the IMU point's state (lever arm ``mount``, body m)."""
    mx, my = rotate_body_to_room(theta, mount[0], mount[1])
    xc = x - mx
    yc = y - my
    # v_cm = v_imu - omega x (B mount), 2-D cross product omega x (a, b) = omega (-b, a)
    vxc = vxi + omega * my
    vyc = vyi - omega * mx
    c = math.cos(theta)
    s = math.sin(theta)
    return NavEstimate(t=t, x=xc, y=yc, theta=wrap_angle(theta), vx=c * vxc + s * vyc,
                       vy=-s * vxc + c * vyc, omega=omega, vx_inertial=vxc, vy_inertial=vyc,
                       gyro_bias=gyro_bias, accel_bias=accel_bias, cov=cov, valid=valid)


def extrapolate(e: NavEstimate, t: float, ax: float, ay: float, mount) -> NavEstimate:
    """Carry ``e`` forward to ``t`` with its rate, velocity and the latest specific force (a few ms)."""
    d = t - e.t
    theta = e.theta + e.omega * d
    fx, fy = rotate_body_to_room(e.theta, ax - e.accel_bias[0], ay - e.accel_bias[1])
    vxi = e.vx_inertial + fx * d
    vyi = e.vy_inertial + fy * d
    x = e.x + e.vx_inertial * d + 0.5 * fx * d * d
    y = e.y + e.vy_inertial * d + 0.5 * fy * d * d
    c, s = math.cos(theta), math.sin(theta)
    return NavEstimate(t=t, x=x, y=y, theta=wrap_angle(theta), vx=c * vxi + s * vyi, vy=-s * vxi + c * vyi,
                       omega=e.omega, vx_inertial=vxi, vy_inertial=vyi, gyro_bias=e.gyro_bias,
                       accel_bias=e.accel_bias, cov=e.cov, valid=e.valid)
