"""Beyond the thesis (its chapter 7): an error-state EKF that fuses each Cricket beacon range directly.

Nominal state (IMU point): theta, v (room), r (room), b_g, b_a (body), and optionally (``nav_accel_states``)
n, a slowly walking horizontal specific-force error fixed in the room (m/s^2, room axes: the part of gravity
a floor or platform that is not level leaves in the sensing plane, g sin(tilt) uphill).  Error state
dx = (dtheta, dvx, dvy, drx, dry, dbg, dbax, dbay[, dnx, dny]), true minus estimate, in feedback configuration
(section 3.3.2.2, Fig. 3.3): after each update the error is injected into the nominal state and reset.
The room-frame error is what body-frame biases cannot follow on a turning vehicle: on the thesis's spinning
platform it turns in body axes at the spin rate.  Its model: v' = B(theta)(F - b_a) - n, n' = white walk.

* Propagation: eq. 3.42 with bias-corrected rates and forces; the coupled error dynamics eq. 3.27
  (velocity error driven by heading error through the resolved specific force) with the bias models
  eq. 3.28-3.29, discretised to second order.
* Ranges: eq. 5.6 with the known height h, from each unit's own position r + B(theta) l_i (lever-arm
  compensation, chapter 7), so two rigid units give heading directly; optional eq. 5.7 cone-angle term.
* Innovation gating on the normalised innovation squared; every measurement at its own time (fusion.py).
* Arithmetic in closed form (every update is scalar): P <- Phi P Phi' + Q; K = P h' / S,
  P <- P - P h' h P / S.  The thesis filters use filterpy; this one is on the replay's hot path.
* Magnetometer heading (eq. 3.43-3.44) and reference position fixes when configured; Cricket position
  fixes and two-unit headings are used only to align when no initial pose is given.
"""
from __future__ import annotations

import math

import numpy as np

from .config import Geometry
from .equations import (cone_angle_ratio, cone_range_slope, cricket_heading, gyro_model_inverse_dc_gain,
                        gyro_model_inverse_noise_gain, heading_step,
                        imu_point_initial_state,
                        magnetometer_aid, mechanization_step, output_at_reference_point, rotate_body_to_room,
                        slant_range, wrap_angle)
from .estimate import NavEstimate

TH, VX, VY, RX, RY, BG, BAX, BAY, NX, NY = range(10)
N_BASE = 8          # states without the room-frame acceleration errors (COV_STATES order)


def phi_varying_indices(n: int) -> np.ndarray:
    """Flat indices (n x n, row-major) of the error transition's entries that change every step, in the order
    step() writes them: (TH,BG), (VX,TH/BG/BAX/BAY), (VY,TH/BG/BAX/BAY), (RX,TH/VX/BAX/BAY), (RY,TH/VY/BAX/BAY),
    and with the room-frame states (n = 10) (VX,NX), (VY,NY), (RX,NX), (RY,NY)."""
    idx = [TH * n + BG,
           VX * n + TH, VX * n + BG, VX * n + BAX, VX * n + BAY,
           VY * n + TH, VY * n + BG, VY * n + BAX, VY * n + BAY,
           RX * n + TH, RX * n + VX, RX * n + BAX, RX * n + BAY,
           RY * n + TH, RY * n + VY, RY * n + BAX, RY * n + BAY]
    if n > N_BASE:
        idx += [VX * n + NX, VY * n + NY, RX * n + NX, RY * n + NY]
    return np.array(idx)


def error_transition(n: int, dt: float, th_mid: float, fmx: float, fmy: float) -> np.ndarray:
    """Phi = I + A dt + A^2 dt^2 / 2 of the error dynamics (eq. 3.27 with the bias models 3.28-3.29, dx = true -
    estimate), over one step ``dt`` with the heading ``th_mid`` and the room-frame specific force (fmx, fmy) at
    the step's middle.  A: dtheta' = -dbg; dv' = J f dtheta - B dba (- dn with the room-frame states);
    dr' = dv.  Second order: dr picks up dv's terms times dt^2/2, dv picks up the gyro bias through dtheta."""
    c = math.cos(th_mid)
    s = math.sin(th_mid)
    h2 = 0.5 * dt * dt
    vals = [-dt,                                                            # TH, BG
            -fmy * dt, fmy * h2, -c * dt, s * dt,                           # VX: TH, BG, BAX, BAY
            fmx * dt, -fmx * h2, -s * dt, -c * dt,                          # VY: TH, BG, BAX, BAY
            -fmy * h2, dt, -c * h2, s * h2,                                 # RX: TH, VX, BAX, BAY
            fmx * h2, dt, -s * h2, -c * h2]                                 # RY: TH, VY, BAX, BAY
    if n > N_BASE:
        vals += [-dt, -dt, -h2, -h2]                                        # VX,NX VY,NY RX,NX RY,NY
    F = np.eye(n)
    F.reshape(n * n)[phi_varying_indices(n)] = vals
    return F


class ErrorCovariance:
    """The EKF's error covariance P (the error state itself is zero between updates: feedback configuration,
    section 3.3.2.2).  Rebound, never modified in place, so a snapshot may keep a reference."""

    __slots__ = ("P",)

    def __init__(self, P: np.ndarray) -> None:
        self.P = P


class RangeEkfChain:
    def __init__(self, cfg: dict, geom: Geometry, initial: dict | None) -> None:
        self.cfg = cfg
        self.geom = geom
        self.t = None
        # the IMU point's state from the centre-of-mass initial conditions
        self.th, self.vx, self.vy, self.x, self.y, om0 = imu_point_initial_state(initial, geom.imu_mount)
        self.bg = 0.0
        self.bax = 0.0
        self.bay = 0.0
        self.nx = 0.0            # room-frame specific-force error (m/s^2), with nav_accel_states
        self.ny = 0.0
        self.n_states = N_BASE + 2 if cfg["nav_accel_states"] else N_BASE
        self.w_prev = om0        # the initial rate until the first gyro sample (issue 15)
        self.rate_n = int(cfg["rate_mean_samples"])
        self.gz_hist = ()        # the last rate_mean_samples gyro samples (rate_mean_samples > 1)
        self.fx_prev = 0.0
        self.fy_prev = 0.0
        self.aligned = initial is not None
        self.mag_count = 0
        self.mag_ref = cfg["mag_reference"]
        P0 = np.asarray(cfg["P0_ekf"], float).copy()
        if not self.aligned:
            P0[TH] = math.pi ** 2
            P0[RX] = P0[RY] = 25.0
        n = self.n_states
        if n > N_BASE:
            sn = float(cfg["nav_accel_sigma0_mps2"])
            P0 = np.concatenate([P0, [sn * sn, sn * sn]])
        kf = ErrorCovariance(np.diag(P0))
        self.kf = kf
        self._F = np.eye(n)
        self._phi_idx = phi_varying_indices(n)
        self._Q = np.zeros((n, n))
        self._H = np.zeros((1, n))
        self.sat = None          # (bias, variance) saved when the gyro hit its limit
        self.nis_log: list[tuple[str, float]] | None = None   # set to a list to record NIS values
        self.gated = 0
        self.fused = 0
        self.rest_end = None     # the INS's first sample time + rest_s (set at the first sample)

    def wants(self, kind: str, unit: int) -> bool:
        cfg = self.cfg
        if kind == "ranges":
            return bool(cfg["cricket_ranges"])
        if kind == "ref_pos":
            return bool(cfg["reference_position"])
        if kind in ("fix", "pair"):
            # only used to align without an initial pose (see fuse); once aligned, a fix would only cost
            # a replay that changes nothing
            return not self.aligned
        return False

    # -- propagation -------------------------------------------------------------------------------
    def step(self, t, dt, ax, ay, gz, saturated, mag) -> None:
        cfg = self.cfg
        w = gz - self.bg
        if self.rate_n > 1:
            self.gz_hist = (self.gz_hist + (gz,))[-self.rate_n:]
        Fx = ax - self.bax
        Fy = ay - self.bay
        if dt is None:
            self.t = t
            self.w_prev = w
            fx, fy = rotate_body_to_room(self.th, Fx, Fy)
            self.fx_prev, self.fy_prev = fx - self.nx, fy - self.ny
            if self.rest_end is None:
                self.rest_end = t + float(cfg["rest_s"])
            self._fuse_mag(mag)
            self._rest_updates()
            return
        th_k = heading_step(self.th, self.w_prev, w, dt)
        fx, fy = rotate_body_to_room(th_k, Fx, Fy)
        fx -= self.nx              # the room-frame error (zero without nav_accel_states)
        fy -= self.ny
        th_mid = 0.5 * (self.th + th_k)
        self.vx, self.vy, self.x, self.y = mechanization_step(
            self.vx, self.vy, self.x, self.y, self.fx_prev, self.fy_prev, fx, fy, dt)
        self.th = th_k
        self.w_prev = w
        fmx = 0.5 * (fx + self.fx_prev)
        fmy = 0.5 * (fy + self.fy_prev)
        self.fx_prev, self.fy_prev = fx, fy
        self.t = t
        # error transition Phi = I + A dt + A^2 dt^2 / 2 of eq. 3.27-3.29 (dx = true - estimate), the entries
        # of error_transition() written in place (this is the per-sample hot path)
        c = math.cos(th_mid)
        s = math.sin(th_mid)
        h2 = 0.5 * dt * dt
        n = self.n_states
        vals = (-dt,
                -fmy * dt, fmy * h2, -c * dt, s * dt,
                fmx * dt, -fmx * h2, -s * dt, -c * dt,
                -fmy * h2, dt, -c * h2, s * h2,
                fmx * h2, dt, -s * h2, -c * h2)
        if n > N_BASE:
            vals += (-dt, -dt, -h2, -h2)
        self._F.reshape(n * n)[self._phi_idx] = vals
        F = self._F
        Q = self._Q
        qg = cfg["gyro_noise_density"]
        if cfg["gyro_compensation"]:
            qg *= (gyro_model_inverse_noise_gain() if cfg["gyro_heading_noise_gain"] == "taps"
                   else gyro_model_inverse_dc_gain() ** 2)
        qbg = cfg["gyro_bias_walk"]
        if cfg["gyro_saturation_guard"]:
            if saturated:
                # pegged gyro: the bias state takes up the unmeasured excess rate for now
                if self.sat is None:
                    self.sat = (self.bg, float(self.kf.P[BG, BG]))
                sg = cfg["gyro_saturation_sigma_radps"]
                qbg += sg * sg
            elif self.sat is not None:
                # back in range: the bias returns to what it was before the gyro saturated
                P = self.kf.P.copy()
                self.w_prev += self.bg - self.sat[0]
                self.bg, var = self.sat
                P[BG, :] = 0.0
                P[:, BG] = 0.0
                P[BG, BG] = var
                self.kf.P = P
                self.sat = None
        Q[TH, TH] = qg * dt
        qa = cfg["accel_noise_density"] * dt
        Q[VX, VX] = Q[VY, VY] = qa
        Q[BG, BG] = qbg * dt
        Q[BAX, BAX] = Q[BAY, BAY] = cfg["accel_bias_walk"] * dt
        if n > N_BASE:
            Q[NX, NX] = Q[NY, NY] = cfg["nav_accel_walk"] * dt
        # P <- Phi P Phi' + Q (the error state itself is zero between updates: feedback configuration)
        self.kf.P = F @ self.kf.P @ F.T + Q
        self._fuse_mag(mag)
        self._rest_updates()

    # -- updates -----------------------------------------------------------------------------------
    def _scalar_update(self, nu: float, r: float, label: str, gate: float | None) -> bool:
        kf = self.kf
        H = self._H
        P = kf.P
        h = H[0]
        S = float(h @ P @ h) + r
        nis = nu * nu / S
        if self.nis_log is not None:
            self.nis_log.append((label, nis))
        if gate is not None and nis > gate * gate:
            self.gated += 1
            return False
        # scalar Kalman update: K = P h' / S, dx = K nu, P <- P - P h' h P / S (the Joseph form's value at
        # the optimal gain, kept symmetric)
        pht = P @ h
        kf.P = P - np.outer(pht, pht / S)
        self._inject((pht * (nu / S)).tolist())
        self.fused += 1
        return True

    def _inject(self, d) -> None:
        """Feedback configuration: add the estimated error ``d`` (order TH..BAY) to the nominal state."""
        self.th += d[TH]
        self.vx += d[VX]
        self.vy += d[VY]
        self.x += d[RX]
        self.y += d[RY]
        self.bg += d[BG]
        self.bax += d[BAX]
        self.bay += d[BAY]
        if len(d) > N_BASE:
            self.nx += d[NX]
            self.ny += d[NY]
        self.w_prev -= d[BG]

    def _rest_updates(self) -> None:
        """While the craft is known to be still (the first ``rest_s`` of the INS; the chain's time ``t``
        before ``rest_end``): the true rate is 0 and the true velocity is 0.  Rate: z = 0 = w - dbg (dx = true -
        estimate, w = gz - b_g the bias-corrected rate), so H has -1 at the gyro bias and the innovation is -w;
        its variance is one compensated sample's white noise as the heading sees it (the density over the
        nominal tick times the DC gain squared of the inverse of eq. 6.2), so N samples average the bias as
        their mean would.  Velocity: z = 0 per room axis, H = 1 at dv."""
        cfg = self.cfg
        if self.rest_end is None or self.t is None or self.t >= self.rest_end:
            return
        H = self._H
        H[0, :] = 0.0
        H[0, BG] = -1.0
        gain = gyro_model_inverse_dc_gain() ** 2 if cfg["gyro_compensation"] else 1.0
        r_w = cfg["gyro_noise_density"] / cfg["nominal_dt_s"] * gain
        self._scalar_update(-self.w_prev, r_w, "rest_rate", None)
        r_v = cfg["rest_velocity_sigma_mps"] ** 2
        for axis in (VX, VY):
            H[0, :] = 0.0
            H[0, axis] = 1.0
            self._scalar_update(-(self.vx if axis == VX else self.vy), r_v, "rest_velocity", None)

    def _heading_update(self, z: float, r: float, label: str, gate) -> None:
        H = self._H
        H[0, :] = 0.0
        H[0, TH] = 1.0
        self._scalar_update(wrap_angle(z - self.th), r, label, gate)

    def _position_update(self, zx: float, zy: float, arm, lag: float, r: float, label: str, gate) -> None:
        H = self._H
        for axis, z in ((0, zx), (1, zy)):
            lx, ly = rotate_body_to_room(self.th, *arm)
            # dp/dtheta of the arm point: B'(theta) l = (-ly, lx) in room axes
            H[0, :] = 0.0
            H[0, RX + axis] = 1.0
            H[0, TH] = -ly if axis == 0 else lx
            pred = (self.x + lx - self.vx * lag) if axis == 0 else (self.y + ly - self.vy * lag)
            self._scalar_update(z - pred, r, label, gate)

    def _fuse_mag(self, mag) -> None:
        self.mag_count, self.mag_ref, z = magnetometer_aid(self.cfg, self.mag_count, self.mag_ref, self.heading, mag)
        if z is not None:
            self._heading_update(z, self.cfg["heading_sigma_rad"] ** 2, "mag", None)

    def _range_updates(self, unit: int, lag: float, pairs) -> None:
        cfg = self.cfg
        geom = self.geom
        arm = geom.units[unit]
        h = geom.beacon_height_m
        r = cfg["range_sigma_m"] ** 2
        gate = cfg["range_gate_sigma"]
        H = self._H
        for b, rho in pairs:
            bx, by = geom.beacons[b]
            th = self.th - self.w_prev * lag
            lx, ly = rotate_body_to_room(th, *arm)
            ux = self.x - self.vx * lag + lx
            uy = self.y - self.vy * lag + ly
            dx = ux - bx
            dy = uy - by
            rng = slant_range(ux, uy, bx, by, h)
            pred = rng
            scale = 1.0
            slope = 1.0            # d pred / d rng
            if cfg["cone_angle_model"] and rng > 0.0:
                cone = math.acos(min(1.0, h / rng))
                scale = 1.0 / cone_angle_ratio(cone)
                pred = rng * scale
                slope = scale
                if cfg["cone_angle_jacobian"] and rng > h:
                    slope = cone_range_slope(rng, h, cone, scale)
            gx = slope * dx / rng
            gy = slope * dy / rng
            H[0, :] = 0.0
            H[0, RX] = gx
            H[0, RY] = gy
            H[0, TH] = gx * (-ly) + gy * lx
            self._scalar_update(rho - pred, r, "range", gate)

    def fuse(self, meas, poses=None) -> None:
        """One measurement ``(t_meas, seq, kind, unit, data)`` (``poses``: unused, the thesis chain's pair aid)."""
        t_meas, _seq, kind, unit, data = meas
        cfg = self.cfg
        lag = max(0.0, self.t - t_meas) if self.t is not None else 0.0
        if kind == "ranges":
            if self.aligned:
                self._range_updates(unit, lag, data)
        elif kind == "ref_pos":
            s2 = cfg["reference_sigma_m"] ** 2
            self._position_update(data[0], data[1], (0.0, 0.0), lag, s2, "ref", None)
            self._check_aligned()
        elif not self.aligned and kind == "fix":
            self._position_update(data[0], data[1], self.geom.units[unit], lag, cfg["R2"][0], "fix", None)
            self._check_aligned()
        elif not self.aligned and kind == "pair":
            t0, x0, y0, t1, x1, y1 = data
            z = cricket_heading(x0, y0, x1, y1, self.geom.units[0], self.geom.units[1])
            self._heading_update(z, cfg["R1"], "pair", None)
            self._check_aligned()

    def _check_aligned(self) -> None:
        P = self.kf.P
        if not self.aligned and P[TH, TH] < 0.1 ** 2 and P[RX, RX] < 0.3 ** 2 and P[RY, RY] < 0.3 ** 2:
            self.aligned = True

    # -- outputs -------------------------------------------------------------------------------------
    def snapshot(self):
        return (self.t, self.th, self.vx, self.vy, self.x, self.y, self.bg, self.bax, self.bay,
                self.w_prev, self.fx_prev, self.fy_prev, self.aligned, self.mag_count, self.sat, self.kf.P,
                self.nx, self.ny, self.gz_hist)

    def restore(self, s) -> None:
        (self.t, self.th, self.vx, self.vy, self.x, self.y, self.bg, self.bax, self.bay,
         self.w_prev, self.fx_prev, self.fy_prev, self.aligned, self.mag_count, self.sat, self.kf.P,
         self.nx, self.ny, self.gz_hist) = s

    def rate(self) -> float:
        """The angular-rate output (rad/s): the last bias-corrected gyro sample, or with ``rate_mean_samples``
        n > 1 the mean of the last n samples less the bias.  Ours: the compensated rate (inverse of eq. 6.2)
        carries one sample's noise, 19.5x the variance of the raw gyro's (the sum of its squared taps), most of
        it at high frequency, and a 50 Hz controller that reads one sample of every ~3 aliases all of it; the
        heading integrates every sample regardless.  The mean of n samples lags by (n − 1)/2 samples."""
        if self.rate_n > 1 and self.gz_hist:
            return sum(self.gz_hist) / len(self.gz_hist) - self.bg
        return self.w_prev

    @property
    def nav_accel(self) -> tuple[float, float]:
        """Estimated room-frame specific-force error (m/s^2, room x, y); (0, 0) without nav_accel_states."""
        return self.nx, self.ny

    def heading(self) -> float:
        """The chain's heading (rad)."""
        return self.th

    def pose(self) -> tuple[float, float, float]:
        return self.th, self.x, self.y

    @staticmethod
    def pose_of(s) -> tuple[float, float, float]:
        """pose() of the chain as it was when ``snapshot()`` returned ``s``."""
        return s[1], s[4], s[5]

    def estimate(self) -> NavEstimate:
        P = self.kf.P
        valid = bool(self.aligned and self.t is not None and np.all(np.isfinite(P))
                     and math.isfinite(self.th) and P[RX, RX] < 1.0 and P[RY, RY] < 1.0)
        return output_at_reference_point(self.t if self.t is not None else 0.0, self.th, self.vx, self.vy,
                                         self.x, self.y, self.rate(), self.geom.imu_mount, self.bg,
                                         (self.bax, self.bay), P[:N_BASE, :N_BASE].copy(), valid)
