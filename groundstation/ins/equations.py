"""The thesis's INS equations, one function each (Kulis 2006, ch. 3 and section 5.4-5.5, 6.2.1).

Plain floats: these run once or more per IMU sample.  Frames (thesis ch. 2): body X nose, Y starboard,
Z down; room x, y on the floor, z down; heading theta from room x toward room y (clockwise seen from above).
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import rotate_body_to_room, wrap_angle  # noqa: F401  (B(theta) of eq. 3.6 and the wrap: shared)
from . import params
from .estimate import NavEstimate


def heading_step(theta: float, w_prev: float, w_now: float, dt: float) -> float:
    """Eq. 3.42, the heading: theta(t_k) = theta(t_k-1) + dt (w(t_k-1) + w(t_k)) / 2, the line-segment integral
    of the Z gyro rate ``w`` (rad/s) over one step ``dt`` (s)."""
    return theta + 0.5 * dt * (w_now + w_prev)


def mechanization_step(vx: float, vy: float, x: float, y: float,
                       fx_prev: float, fy_prev: float, fx_now: float, fy_now: float,
                       dt: float) -> tuple[float, float, float, float]:
    """Eq. 3.42, velocity and position: line-segment integrals of the specific force over one step ``dt``.

    ``f`` is the specific force already resolved in the room frame, f = B(theta) F (the caller resolves F at the
    step's two ends with the headings of :func:`heading_step`).  Returns (vx, vy, x, y) at t_k.
    """
    h = 0.5 * dt
    vx_k = vx + h * (fx_now + fx_prev)
    vy_k = vy + h * (fy_now + fy_prev)
    c = dt * dt / 6.0
    x_k = x + vx * dt + c * (fx_now + 2.0 * fx_prev)
    y_k = y + vy * dt + c * (fy_now + 2.0 * fy_prev)
    return vx_k, vy_k, x_k, y_k


# flat indices (6x6, row-major) of Phi2's entries that vary with theta and dt: (2,0), (3,1), rows 0-3 x cols 4-5
_PHI2_VARYING = np.array([12, 19, 4, 5, 10, 11, 16, 17, 22, 23])


def velocity_transition(theta: float, dt: float, out=None) -> list[list[float]]:
    """Phi2(t_k, t_k-1) of section 5.4.5 (from eq. 3.32): c1 = dt, c2 = dt^2/2, at theta(t_k-1).

    State order (dvx, dvy, drx, dry, bax, bay).  With ``out`` (a 6x6 array holding Phi2's constant
    entries, e.g. an earlier Phi2) the varying entries are written into it and ``out`` is returned."""
    c = math.cos(theta)
    s = math.sin(theta)
    c1 = dt
    c2 = 0.5 * dt * dt
    if out is not None:
        out.reshape(36)[_PHI2_VARYING] = (c1, c1, c1 * c, -c1 * s, c1 * s, c1 * c, c2 * c, -c2 * s, c2 * s, c2 * c)
        return out
    return [
        [1.0, 0.0, 0.0, 0.0, c1 * c, -c1 * s],
        [0.0, 1.0, 0.0, 0.0, c1 * s, c1 * c],
        [c1, 0.0, 1.0, 0.0, c2 * c, -c2 * s],
        [0.0, c1, 0.0, 1.0, c2 * s, c2 * c],
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    ]


def velocity_noise_input(theta: float) -> list[list[float]]:
    """G2(t_k-1) of section 5.4.5 (and eq. 3.32): accel noise rotated into the room frame, bias walks."""
    c = math.cos(theta)
    s = math.sin(theta)
    return [
        [c, -s, 0.0, 0.0],
        [s, c, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]


def magnetometer_heading(mx: float, my: float, bx: float, by: float) -> float | None:
    """Eq. 3.43-3.44: heading from the measured field (body X, Y) and the known field (room x, y).

    |z| = arccos<u_meas, u_ref>, sign from the z component of u_meas x u_ref.  None if either
    horizontal projection vanishes.
    """
    nm = math.hypot(mx, my)
    nb = math.hypot(bx, by)
    if nm < 1e-12 or nb < 1e-12:
        return None
    ux, uy = mx / nm, my / nm
    rx, ry = bx / nb, by / nb
    dot = max(-1.0, min(1.0, ux * rx + uy * ry))
    mag = abs(math.acos(dot))
    cross_z = ux * ry - uy * rx
    return mag if cross_z >= 0.0 else -mag


def magnetometer_aid(cfg: dict, count: int, ref, heading_of, mag) -> tuple[int, tuple | None, float | None]:
    """One IMU sample's magnetometer aiding, the part both estimators share: every ``mag_every``-th sample
    (counted in ``count``), the heading measurement of eq. 3.43-3.44 against the known field ``ref``.  With no
    known field yet, the first used sample sets it: that sample's field turned into the room by the current
    heading ``heading_of()`` (rad; called only then), as the thesis aligned the magnetometer to the encoder
    before testing (section 6.2.1.4).

    Returns (count, ref, z): the updated counter and field, and the heading measurement (rad) or None."""
    if mag is None or not cfg["mag_heading"]:
        return count, ref, None
    count += 1
    if count % max(1, int(cfg["mag_every"])):
        return count, ref, None
    if ref is None:
        return count, rotate_body_to_room(heading_of(), mag[0], mag[1]), None
    return count, ref, magnetometer_heading(mag[0], mag[1], ref[0], ref[1])


def cricket_heading(ax: float, ay: float, bx: float, by: float,
                    la: tuple[float, float], lb: tuple[float, float]) -> float:
    """Heading from the line through two Cricket units' fixes (section 6.2.1.2).

    (ax, ay), (bx, by): room positions of units a and b; la, lb: their body offsets.  The room
    direction of a - b is B(theta) (la - lb), so theta = angle(a - b) - angle(la - lb)."""
    return wrap_angle(math.atan2(ay - by, ax - bx) - math.atan2(la[1] - lb[1], la[0] - lb[0]))


def gyro_model_inverse_step(y_now: float, y_prev: float, y_prev2: float) -> float:
    """Inverse of the gyro model eq. 6.2: u(n) = (y(n) - 0.9805 y(n-1) + 0.2898 y(n-2)) / 0.3236.

    Eq. 6.2 has its zeros at the origin, so its inverse is this causal FIR (Table 6.5, 6.6)."""
    return (y_now + params.GYRO_MODEL_A1 * y_prev + params.GYRO_MODEL_A2 * y_prev2) / params.GYRO_MODEL_B0


def gyro_model_inverse_noise_gain() -> float:
    """Variance gain of the inverse of eq. 6.2 on white gyro noise: sum of its squared FIR taps."""
    b = params.GYRO_MODEL_B0
    return (1.0 + params.GYRO_MODEL_A1 ** 2 + params.GYRO_MODEL_A2 ** 2) / (b * b)


def gyro_model_inverse_dc_gain() -> float:
    """DC gain of the inverse of eq. 6.2: (1 - 0.9805 + 0.2898) / 0.3236 = 0.956, the sum of its FIR taps.

    What the heading sees of white gyro noise: the heading integrates the rate, so over many samples the FIR's
    noise enters it with this gain (variance gain its square, 0.914), not with the sum of the squared taps of
    :func:`gyro_model_inverse_noise_gain` (19.5, 4.4x in sigma), which is what one compensated rate sample
    carries."""
    return (1.0 + params.GYRO_MODEL_A1 + params.GYRO_MODEL_A2) / params.GYRO_MODEL_B0


def cone_angle_ratio(cone: float) -> float:
    """Eq. 5.7: e(theta) = r / rho, true over measured range, cone angle in radians."""
    return (params.CONE_E2 * cone + params.CONE_E1) * cone + params.CONE_E0


def cone_range_slope(r: float, h: float, cone: float, scale: float) -> float:
    """d rho / d r of the range a unit reports, rho = r / e(theta) with eq. 5.7's e and the cone angle
    theta = acos(h / r) (``cone``; ``scale`` = 1 / e(theta)): scale - r scale^2 e'(theta) dtheta/dr, with
    e'(theta) = 2 e2 theta + e1 and dtheta/dr = h / (r^2 sqrt(1 - (h / r)^2)) (r > h)."""
    de = 2.0 * params.CONE_E2 * cone + params.CONE_E1
    dcone = h / (r * r * math.sqrt(1.0 - (h / r) ** 2))
    return scale - r * scale * scale * de * dcone


def slant_range(ux: float, uy: float, bx: float, by: float, h: float) -> float:
    """Eq. 5.6 without the error term: range from a unit at (ux, uy) to a beacon at (bx, by) h above."""
    dx = ux - bx
    dy = uy - by
    return math.sqrt(dx * dx + dy * dy + h * h)


def heading_process_noise(q_gyro: float, q_bias: float, dt: float, model: str,
                          bias_walk_density: float) -> tuple[float, float]:
    """Q1 of eq. 5.4 for one step of ``dt`` s: (heading, gyro bias) variances added by Phi1 / G1 = I.

    ``model`` "thesis": the printed per-6.5536 ms-step values, scaled by dt / 6.5536 ms.
    ``model`` "sampled": ``q_gyro`` is the variance of one gyro sample ((rad/s)^2, measured at rest,
    section 5.4.5), so the heading integrated over dt gains q_gyro dt^2; the bias walks with
    ``bias_walk_density`` ((rad/s)^2/s)."""
    if model == "thesis":
        scale = dt / params.IMU_TICK_S
        return q_gyro * scale, q_bias * scale
    return q_gyro * dt * dt, bias_walk_density * dt


def velocity_process_noise(q_accel: float, q_bias: float, dt: float, model: str,
                           bias_walk_density: float) -> tuple[float, float]:
    """One axis of Q2 of eq. 5.5 for one step of ``dt`` s: (velocity, accelerometer bias) variances.

    "thesis": per 6.5536 ms step as printed, scaled by dt / 6.5536 ms; "sampled": ``q_accel`` is the
    variance of one accelerometer sample ((m/s^2)^2), so velocity gains q_accel dt^2 per step, and the
    bias walks with ``bias_walk_density`` ((m/s^2)^2/s)."""
    if model == "thesis":
        scale = dt / params.IMU_TICK_S
        return q_accel * scale, q_bias * scale
    return q_accel * dt * dt, bias_walk_density * dt


def cricket_heading_variance(r_fix: float, la: tuple[float, float], lb: tuple[float, float]) -> float:
    """Variance (rad^2) of the heading of the line through two Cricket fixes (section 6.2.1.2).

    Each fix has variance ``r_fix`` (m^2) per axis (R2 of eq. 5.5); the difference of the two has 2 r_fix
    across the baseline |la - lb|, so the small-angle heading variance is 2 r_fix / |la - lb|^2."""
    base2 = (la[0] - lb[0]) ** 2 + (la[1] - lb[1]) ** 2
    return 2.0 * r_fix / base2


# -- the chains' IMU-point state from the reference point's, and back -----------------------------------------
def imu_point_initial_state(initial: dict | None, mount) -> tuple[float, float, float, float, float, float]:
    """The IMU point's (theta, vx, vy, x, y, omega) in the room frame from the centre of mass's initial state
    (a mission's ``[initial]``: x, y, theta, body vx, vy, omega; missing keys 0): the inverse of
    :func:`output_at_reference_point` (lever arm ``mount``, body m; v_imu = v_cm + omega x (B mount))."""
    ini = initial or {}
    th0 = float(ini.get("theta", 0.0))
    mx, my = rotate_body_to_room(th0, *mount)
    vxi, vyi = rotate_body_to_room(th0, float(ini.get("vx", 0.0)), float(ini.get("vy", 0.0)))
    om0 = float(ini.get("omega", 0.0))
    return (th0, vxi - om0 * my, vyi + om0 * mx, float(ini.get("x", 0.0)) + mx, float(ini.get("y", 0.0)) + my,
            om0)


# -- the chains' IMU-point state as the estimate of the reference point --------------------------------------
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
