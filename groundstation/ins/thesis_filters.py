"""The thesis's aided INS, faithfully: eq. 3.42 mechanization and two feedforward error-state Kalman
filters (Kulis 2006, sections 3.3.3 and 5.4.5).

* Heading filter: states (dtheta, b_g), eq. 3.31 with measurement eq. 3.35, discretised as in section
  5.4.5, Q1 and R1 of eq. 5.4, P1(t0) of section 5.4.5.
* Velocity/position filter: states (dvx, dvy, drx, dry, bax, bay), eq. 3.32 with measurement eq. 3.38,
  Phi2 and G2 of section 5.4.5, Q2 and R2 of eq. 5.5, P2(t0).
* Indirect feedforward configuration (section 3.3.3.6, Fig. 3.2): the INS integrates the raw sensor
  data and is never reset; the filters estimate its errors, which are subtracted from its outputs.
  The velocity mechanization resolves the specific force with the heading filter's corrected heading
  (the certainty equivalence of section 3.3.3.6).

filterpy's KalmanFilter does the filter arithmetic with the matrices built here.  Q is given per
6.5536 ms step in the thesis; a different step scales it by dt / 6.5536 ms.
"""
from __future__ import annotations

import math

import numpy as np

from .config import Geometry
from .equations import (cricket_heading, cricket_heading_variance, heading_process_noise, heading_step,
                        imu_point_initial_state,
                        magnetometer_aid, mechanization_step, rotate_body_to_room,
                        velocity_process_noise, velocity_transition, wrap_angle)
from .equations import output_at_reference_point
from .estimate import NavEstimate
from .kalman_filter_class import kalman_filter_class

_H1 = np.array([[1.0, 0.0]])
# flat indices (8x8, row-major, COV_STATES order) of the heading filter's (theta, bg) and the velocity/position
# filter's (vx, vy, x, y, bax, bay) blocks in NavEstimate.cov
_COV1 = np.array([r * 8 + c for r in (0, 5) for c in (0, 5)])
_COV2 = np.array([r * 8 + c for r in (1, 2, 3, 4, 6, 7) for c in (1, 2, 3, 4, 6, 7)])


def small_inverse(S: np.ndarray) -> np.ndarray:
    """Inverse of the 1x1 or 2x2 innovation covariance (filterpy's ``inv`` hook), closed form."""
    if S.shape == (1, 1):
        return np.array([[1.0 / S[0, 0]]])
    a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
    det = a * d - b * c
    return np.array([[d / det, -b / det], [-c / det, a / det]])
_H2 = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])


def heading_filter_predict(x: np.ndarray, P: np.ndarray, dt: float, q_th: float, q_bg: float):
    """Heading filter time update of section 5.4.5: x <- Phi1 x, P <- Phi1 P Phi1' + diag(q_th, q_bg),
    Phi1 = [[1, dt], [0, 1]] (G1 = I), in closed form (new arrays: a snapshot may hold the old ones)."""
    x0, x1 = x.tolist()
    (a, b), (c, d) = P.tolist()
    b2 = b + dt * d
    return (np.array([x0 + dt * x1, x1]),
            np.array([[a + dt * c + dt * b2 + q_th, b2], [c + dt * d, d + q_bg]]))


def heading_measurement_residual(theta_ins: float, z_theta: float, dtheta_pred: float) -> float:
    """Eq. 3.34: dz = theta_ins - z, taken within pi of the predicted error (the INS angle is unwrapped)."""
    return dtheta_pred + wrap_angle(theta_ins - z_theta - dtheta_pred)


class ThesisChain:
    """Mechanization + heading filter + velocity/position filter, stepped by IMU timestamps."""

    def __init__(self, cfg: dict, geom: Geometry, initial: dict | None) -> None:
        self.cfg = cfg
        self.geom = geom
        self.aligned = initial is not None
        # INS (eq. 3.39-3.42) state: the IMU point's, from the centre-of-mass initial conditions
        self.t = None
        th0, self.vx, self.vy, self.x, self.y, om0 = imu_point_initial_state(initial, geom.imu_mount)
        self.th = th0
        # gyro (compensated, not bias-corrected) at t_k-1; before the first sample the mission's initial
        # rate, so the estimate starts from [initial] in all six states (it started at Omega = 0: issue 15)
        self.w_prev = om0
        self.fx_prev = 0.0     # specific force resolved in the room frame at t_k-1
        self.fy_prev = 0.0
        self.th_hat_prev = th0  # corrected heading at t_k-1 (Phi2, G2 are evaluated there)
        self.F_prev = (0.0, 0.0)
        self.mag_count = 0
        self.last_nis = {}
        self.gated = 0           # aids skipped by the innovation gate
        KalmanFilter = kalman_filter_class()
        kf1 = KalmanFilter(dim_x=2, dim_z=1)
        kf1.x = np.zeros(2)
        kf1.P = np.diag(np.asarray(cfg["P1_0"], float))
        kf2 = KalmanFilter(dim_x=6, dim_z=2)
        kf2.x = np.zeros(6)
        kf2.P = np.diag(np.asarray(cfg["P2_0"], float))
        kf1.inv = kf2.inv = small_inverse
        self.kf1 = kf1
        self.kf2 = kf2
        self._F2 = np.eye(6)
        self._Q2 = np.zeros((6, 6))
        self.mag_ref = cfg["mag_reference"]
        self.sat = None          # (bias, variance) saved when the gyro hit its limit
        self.pair_log: list | None = None   # (t1, raw, INS-assisted Cricket heading) when set to a list

    # -- what this chain fuses -----------------------------------------------------------------------
    def wants(self, kind: str, unit: int) -> bool:
        cfg = self.cfg
        if kind == "ref_pos":
            return bool(cfg["reference_position"])
        if kind == "fix":
            return bool(cfg["cricket_position"]) and unit in tuple(cfg["cricket_position_units"])
        if kind == "pair":
            return bool(cfg["cricket_heading"])
        return False

    # -- propagation ---------------------------------------------------------------------------------
    def step(self, t, dt, ax, ay, gz, saturated, mag) -> None:
        cfg = self.cfg
        kf1, kf2 = self.kf1, self.kf2
        if dt is None:  # first sample: nothing to integrate yet
            self.t = t
            self.w_prev = gz
            th_hat = self.th - float(kf1.x[0])
            self.fx_prev, self.fy_prev = rotate_body_to_room(th_hat, ax, ay)
            self.th_hat_prev = th_hat
            self.F_prev = (ax, ay)
            self._fuse_mag(mag)
            return
        model = cfg["noise_model"]
        # heading filter propagation (section 5.4.5): Phi1 = [[1, dt], [0, 1]], G1 = I, Q1
        q_th, q_bg = heading_process_noise(cfg["Q1"][0], cfg["Q1"][1], dt, cfg["heading_noise_model"] or model,
                                           cfg["gyro_bias_walk"])
        if cfg["gyro_saturation_guard"]:
            if saturated:
                # pegged gyro: the bias state takes up the unmeasured excess rate for now
                if self.sat is None:
                    self.sat = (float(kf1.x[1]), float(kf1.P[1, 1]))
                sg = cfg["gyro_saturation_sigma_radps"]
                q_bg += sg * sg * dt
            elif self.sat is not None:
                # back in range: the bias returns to what it was before the gyro saturated
                x = kf1.x.copy()
                P = kf1.P.copy()
                x[1], P[1, 1] = self.sat
                P[0, 1] = P[1, 0] = 0.0
                kf1.x, kf1.P = x, P
                self.sat = None
        kf1.x, kf1.P = heading_filter_predict(kf1.x, kf1.P, dt, q_th, q_bg)
        # mechanization, eq. 3.42 (the INS heading integrates the gyro as measured)
        th_prev_hat = self.th_hat_prev
        th_k = heading_step(self.th, self.w_prev, gz, dt)
        th_hat = th_k - float(kf1.x[0])
        fx, fy = rotate_body_to_room(th_hat, ax, ay)
        self.vx, self.vy, self.x, self.y = mechanization_step(
            self.vx, self.vy, self.x, self.y, self.fx_prev, self.fy_prev, fx, fy, dt)
        self.th = th_k
        self.w_prev = gz
        self.fx_prev, self.fy_prev = fx, fy
        self.F_prev = (ax, ay)
        self.th_hat_prev = th_hat
        self.t = t
        # velocity/position filter propagation with Phi2, G2 at theta(t_k-1)
        F2 = self._F2
        velocity_transition(th_prev_hat, dt, out=F2)
        q2 = cfg["Q2"]
        qa_x, qb_x = velocity_process_noise(q2[0], q2[2], dt, model, cfg["accel_bias_walk"])
        qa_y, qb_y = velocity_process_noise(q2[1], q2[3], dt, model, cfg["accel_bias_walk"])
        Q2 = self._Q2
        # G2 diag(Q2) G2^T: the accel block rotated into the room frame by G2's (cos, -sin; sin, cos), the
        # bias walks on the diagonal (G2 of section 5.4.5, velocity_noise_input)
        c = math.cos(th_prev_hat)
        s_ = math.sin(th_prev_hat)
        Q2[0, 0] = c * c * qa_x + s_ * s_ * qa_y
        Q2[0, 1] = Q2[1, 0] = c * s_ * (qa_x - qa_y)
        Q2[1, 1] = s_ * s_ * qa_x + c * c * qa_y
        Q2[4, 4] = qb_x
        Q2[5, 5] = qb_y
        kf2.x = F2 @ kf2.x
        kf2.P = F2 @ kf2.P @ F2.T + Q2
        self._fuse_mag(mag)

    # -- aiding --------------------------------------------------------------------------------------
    def _heading_update(self, z_theta: float, r: float, gate: float | None = None) -> bool:
        kf1 = self.kf1
        dz = heading_measurement_residual(self.th, z_theta, float(kf1.x[0]))
        S = float(kf1.P[0, 0]) + r
        nis = (dz - float(kf1.x[0])) ** 2 / S
        self.last_nis["heading"] = nis
        if gate is not None and nis > gate * gate:
            self.gated += 1
            return False
        kf1.update(np.array([dz]), R=np.array([[r]]), H=_H1)
        return True

    def _fuse_mag(self, mag) -> None:
        self.mag_count, self.mag_ref, z = magnetometer_aid(self.cfg, self.mag_count, self.mag_ref, self.heading, mag)
        if z is not None:
            self._heading_update(z, self.cfg["R1"])

    def _position_update(self, zx: float, zy: float, lag: float, r, gate: float | None = None) -> bool:
        kf2 = self.kf2
        # INS position at the measurement time (lag = t_k - t_meas >= 0, less than one IMU tick)
        px = self.x - self.vx * lag
        py = self.y - self.vy * lag
        dz = np.array([px - zx, py - zy])
        if gate is not None:
            # normalised innovation squared of eq. 3.38's residual, 2 degrees of freedom
            P = kf2.P
            x2 = kf2.x
            nx, ny = dz[0] - x2[2], dz[1] - x2[3]
            a, b, d = P[2, 2] + r[0], P[2, 3], P[3, 3] + r[1]
            nis = (d * nx * nx - 2.0 * b * nx * ny + a * ny * ny) / (a * d - b * b)
            self.last_nis["position"] = nis
            if nis > gate * gate:
                self.gated += 1
                return False
        kf2.update(dz, R=np.array([[r[0], 0.0], [0.0, r[1]]]), H=_H2)
        return True

    def fuse(self, meas, poses=None) -> None:
        """One measurement ``(t_meas, seq, kind, unit, data)``; for a Cricket pair ``poses`` holds the INS poses
        (theta, x, y of the IMU point, or None) at its two fixes' times (the fusion's history gives them)."""
        t_meas, _seq, kind, unit, data = meas
        cfg = self.cfg
        lag = max(0.0, self.t - t_meas) if self.t is not None else 0.0
        if kind == "ref_pos":
            s2 = cfg["reference_sigma_m"] ** 2
            self._position_update(data[0], data[1], lag, (s2, s2))
        elif kind == "fix":
            zx, zy = data[:2]
            if cfg["lever_arm"]:
                lx, ly = rotate_body_to_room(self.heading(), *self.geom.units[unit])
                zx, zy = zx - lx, zy - ly
            self._position_update(zx, zy, lag, cfg["R2"], aid_gate(cfg, data, 2))
        elif kind == "pair":
            t0, x0, y0, t1, x1, y1 = data[:6]
            la, lb = self.geom.units[0], self.geom.units[1]
            z_raw = cricket_heading(x0, y0, x1, y1, la, lb)
            ax0, ay0 = ins_assisted_first_fix(poses[0], poses[1], x0, y0, la)
            z_ass = cricket_heading(ax0, ay0, x1, y1, la, lb)
            if self.pair_log is not None:
                self.pair_log.append((t1, z_raw, z_ass))
            r = cfg["R1_cricket"]
            if r is None:
                r2 = cfg["R2"]
                r = cricket_heading_variance(0.5 * (r2[0] + r2[1]), la, lb)
            z = z_ass if cfg["cricket_heading_mode"] == "ins_assisted" else z_raw
            self._heading_update(z, r, aid_gate(cfg, data, 6))

    # -- outputs -------------------------------------------------------------------------------------
    def heading(self) -> float:
        return self.th - float(self.kf1.x[0])

    def snapshot(self):
        # filterpy rebinds x and P on every predict/update, so keeping the references is a snapshot
        return (self.t, self.th, self.vx, self.vy, self.x, self.y, self.w_prev, self.fx_prev, self.fy_prev,
                self.th_hat_prev, self.F_prev, self.mag_count, self.sat,
                self.kf1.x, self.kf1.P, self.kf2.x, self.kf2.P)

    def restore(self, s) -> None:
        (self.t, self.th, self.vx, self.vy, self.x, self.y, self.w_prev, self.fx_prev, self.fy_prev,
         self.th_hat_prev, self.F_prev, self.mag_count, self.sat,
         self.kf1.x, self.kf1.P, self.kf2.x, self.kf2.P) = s

    def pose(self) -> tuple[float, float, float]:
        x2 = self.kf2.x
        return self.th - float(self.kf1.x[0]), self.x - float(x2[2]), self.y - float(x2[3])

    def track(self) -> tuple[float, float, float]:
        """The INS's own track of the IMU point: corrected heading, uncorrected (never reset) position; smooth
        in time, unlike pose(), which jumps at every aid (windowed_fix.py takes displacements from it)."""
        return self.th - float(self.kf1.x[0]), self.x, self.y

    @staticmethod
    def track_of(s) -> tuple[float, float, float]:
        """track() of the chain as it was when ``snapshot()`` returned ``s``."""
        return s[1] - float(s[13][0]), s[4], s[5]

    def velocity_error(self) -> tuple[float, float]:
        """The filter's estimate of the INS's room-frame velocity error (INS minus true), m/s."""
        return float(self.kf2.x[0]), float(self.kf2.x[1])

    @staticmethod
    def pose_of(s) -> tuple[float, float, float]:
        """pose() of the chain as it was when ``snapshot()`` returned ``s``."""
        x2 = s[15]
        return s[1] - float(s[13][0]), s[4] - float(x2[2]), s[5] - float(x2[3])

    def estimate(self) -> NavEstimate:
        x1, P1 = self.kf1.x, self.kf1.P
        x2, P2 = self.kf2.x, self.kf2.P
        theta = self.th - float(x1[0])
        bg = float(x1[1])
        omega = self.w_prev - bg
        vx = self.vx - float(x2[0])
        vy = self.vy - float(x2[1])
        x = self.x - float(x2[2])
        y = self.y - float(x2[3])
        cov = np.zeros(64)
        # COV_STATES order: theta, vx, vy, x, y, bg, bax, bay
        cov[_COV1] = P1.ravel()
        cov[_COV2] = P2.ravel()
        cov = cov.reshape(8, 8)
        valid = bool(np.isfinite(cov).all() and math.isfinite(theta) and math.isfinite(x) and self.t is not None)
        return output_at_reference_point(self.t if self.t is not None else 0.0, theta, vx, vy, x, y, omega,
                                         self.geom.imu_mount, bg, (float(x2[4]), float(x2[5])), cov, valid)


def aid_gate(cfg: dict, data: tuple, flag_at: int) -> float | None:
    """The innovation gate of an aid: ``aid_gate_sigma``, unless the measurement carries a false flag at
    ``flag_at`` (a fix of the multilateration window, which applied its own rule: fusion.py)."""
    if len(data) > flag_at and not data[flag_at]:
        return None
    return cfg["aid_gate_sigma"]


def ins_assisted_first_fix(p0, p1, x0: float, y0: float, arm: tuple[float, float]) -> tuple[float, float]:
    """Fig. 6.20: move the first unit's fix (x0, y0) from its time t0 to the second unit's time t1 with the INS.

    ``p0``, ``p1``: the INS poses (theta, x, y of the IMU point) at t0 and t1, None where the history has none.
    The unit's point moves by the INS's displacement of that point between t0 and t1 (IMU position
    plus the lever arm turned by the INS heading)."""
    if p0 is None or p1 is None:
        return x0, y0
    a0x, a0y = rotate_body_to_room(p0[0], *arm)
    a1x, a1y = rotate_body_to_room(p1[0], *arm)
    return x0 + (p1[1] + a1x) - (p0[1] + a0x), y0 + (p1[2] + a1y) - (p0[2] + a0y)
