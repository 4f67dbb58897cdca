"""What the INS hands to the control laws: one :class:`NavEstimate` per query (made by
``equations.output_at_reference_point`` and ``equations.extrapolate``)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
