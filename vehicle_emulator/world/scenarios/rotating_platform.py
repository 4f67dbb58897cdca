"""The thesis's rotating platform (section 6.2.1), replacing the hovercraft dynamics for the INS bench.

Geometry (section 6.2.1.1, 6.2.1.2, 6.2.1.4): the spin axis stands at the room point ``center`` (default
the origin); the IMU sits on an aluminium beam ``radius_m`` = 12 in (0.3048 m) from the axis with its X
axis tangential and its Y axis pointing radially inward, so its heading is the beam angle + 90 deg and it
senses the tangential (X) and centripetal (Y) accelerations.  The two Cricket units sit on the same beam
8 in apart: unit 0 adjacent to the IMU (at the IMU point) and unit 1 8 in further in (4 in from the axis),
i.e. at IMU-frame (0, 0) and (0, 0.2032) m (``cricket_units_imu_frame`` overrides).  The platform's
4096-position optical encoder is a reference position aid: a ``CricketReport`` with ``unit_id=255``, no
ranges and ``fix`` = the IMU point from the quantised encoder angle, once per ``encoder_period_s`` (1 s).

Mounting errors (beyond the thesis; drawn per run from the mission seed, off unless a sigma or a value is
given): the IMU case sits on the beam turned by a yaw ``imu_mount_yaw_deg`` (drawn N(0,
``imu_mount_yaw_sigma_deg``) when absent; 0.5 deg is typical of a boxed IMU screwed to a beam without an
alignment fixture, ``PLATFORM_MOUNT_TYPICAL``) and its sensing point lies ``radius_error_m`` off the nominal
radius (drawn N(0, ``radius_error_sigma_m``); 2 mm typical: the accelerometers' place inside the
2.5 x 3.5 in case is not known better than that).  The sensors (IMU, Cricket) see the
physical geometry; ``truth_state`` and the encoder aid report the reference the thesis scored against, the
encoder angle with the nominal radius and heading beam + 90 deg.

Rate profiles (angular velocity, clockwise positive as everywhere):
``constant``  rate_dps throughout (already spinning at t = 0);
``square``    rate_dps + square_amplitude_dps x (+1 for the first half of each square_period_s, -1 for
              the second), edges ramped over ``transition_s`` (the 6.2.1.3 worst-case test: 3 s one way,
              abrupt stop, 3 s the other, i.e. square_period_s = 6);
``sine``      rate_dps + sine_amplitude_dps sin(2 pi sine_freq_hz t) (the frequency sweeps of 6.2.1.3).
"""
from __future__ import annotations

import math

from links.mavlink_constants import REFERENCE_UNIT_ID

from ...devices.interfaces import CricketReport
from ..room import Room
from ..vehicle_truth import VehicleSpecError, VehicleTruth
from ..emulated_world import PHYSICS_DT, EmulatedWorld

PLATFORM_ENCODER_UNIT_ID = REFERENCE_UNIT_ID   # the encoder is the reference position aid
SCENARIO_KEYS = {"kind", "rate_dps", "profile", "square_amplitude_dps", "square_period_s", "transition_s",
                 "sine_amplitude_dps", "sine_freq_hz", "radius_m", "duration_s", "center",
                 "cricket_units_imu_frame", "encoder_period_s", "encoder_counts", "initial_angle_deg",
                 "imu_mount_yaw_deg", "imu_mount_yaw_sigma_deg", "radius_error_m", "radius_error_sigma_m",
                 "axis_tilt_deg", "axis_tilt_azimuth_deg", "axis_tilt_sigma_deg",
                 "ripple_frac", "ripple_per_rev", "ripple_phase_deg"}
PLATFORM_MOUNT_TYPICAL = {"imu_mount_yaw_sigma_deg": 0.5, "radius_error_sigma_m": 0.002}
G0 = 9.80665
SEED_PLATFORM = 15          # the world's seed stream for the mounting errors (world.py uses 0..5)


def _num(sc: dict, key: str, default: float, lo: float = -math.inf, hi: float = math.inf) -> float:
    v = sc.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise VehicleSpecError(f"scenario.{key}: must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def tilt_specific_force(tilt: float, azimuth: float) -> tuple[float, float]:
    """In-plane specific force (m/s^2, room axes) that gravity leaves on the platform plane when the spin
    axis leans ``tilt`` rad from the vertical, the plane's uphill direction at ``azimuth`` rad (clockwise
    from room x).  A resting accelerometer reads -g (z down), so on a plane tilted by ``tilt`` its in-plane
    axes read g sin(tilt) along the uphill direction.  The direction is fixed in the room, so in the spinning
    IMU's axes it turns at the spin rate and the body-frame accelerometer biases cannot absorb it."""
    f = G0 * math.sin(tilt)
    return f * math.cos(azimuth), f * math.sin(azimuth)


class RateProfile:
    """Platform angular velocity omega(t) and its derivative (rad/s, rad/s^2), t from the scenario start."""

    def __init__(self, sc: dict) -> None:
        self.kind = sc.get("profile", "constant")
        if self.kind not in ("constant", "square", "sine"):
            raise VehicleSpecError(f"scenario.profile: must be constant, square or sine, got {self.kind!r}")
        self.base = math.radians(_num(sc, "rate_dps", -115.0, -2000.0, 2000.0))
        self.amp = self.period = self.tr = self.freq = 0.0
        # speed ripple (section 6.2.1.2: "small variations in the motor speed"), n per revolution of the
        # mean rate; phase in degrees
        self.ripple = _num(sc, "ripple_frac", 0.0, 0.0, 0.5)
        self.ripple_n = _num(sc, "ripple_per_rev", 1.0, 0.0, 1000.0)
        self.ripple_phase = math.radians(_num(sc, "ripple_phase_deg", 0.0))
        if self.kind == "square":
            self.amp = math.radians(_num(sc, "square_amplitude_dps", 115.0, 0.0, 2000.0))
            self.period = _num(sc, "square_period_s", 6.0, 0.01, 1e6)
            self.tr = _num(sc, "transition_s", 0.1, 0.0, self.period / 2.0)
        elif self.kind == "sine":
            self.amp = math.radians(_num(sc, "sine_amplitude_dps", 30.0, 0.0, 2000.0))
            self.freq = _num(sc, "sine_freq_hz", 5.0, 0.0, 1000.0)

    def _square(self, t: float) -> tuple[float, float]:
        """Unit square wave with linear edges of width tr centred on t = P/2 and t = P (value, slope)."""
        p, tr = self.period, self.tr
        tau = t % p
        half = 0.5 * tr
        if tr > 0.0:
            if abs(tau - 0.5 * p) < half:                     # falling edge
                return -(tau - 0.5 * p) / half, -1.0 / half
            if tau > p - half:                                 # rising edge, first half
                return (tau - p) / half, 1.0 / half
            if tau < half:                                     # rising edge, second half
                return tau / half, 1.0 / half
        return (1.0, 0.0) if tau < 0.5 * p else (-1.0, 0.0)

    def rate(self, t: float) -> tuple[float, float]:
        w, dw = self._rate(t)
        if self.ripple:
            return w + self.ripple_of(t), dw + self.ripple_rate_of(t)
        return w, dw

    def ripple_frequency(self) -> float:
        """Angular frequency of the speed ripple (rad/s): ``ripple_per_rev`` times the mean spin rate."""
        return self.ripple_n * abs(self.base)

    def ripple_of(self, t: float) -> float:
        """Speed ripple (rad/s): base x ripple_frac x sin(n |base| t + phase)."""
        return self.base * self.ripple * math.sin(self.ripple_frequency() * t + self.ripple_phase)

    def ripple_rate_of(self, t: float) -> float:
        """Time derivative of :meth:`ripple_of` (rad/s^2): the ripple's tangential angular acceleration."""
        f = self.ripple_frequency()
        return self.base * self.ripple * f * math.cos(f * t + self.ripple_phase)

    def _rate(self, t: float) -> tuple[float, float]:
        if self.kind == "constant":
            return self.base, 0.0
        if self.kind == "square":
            s, ds = self._square(t)
            if t < 0.5 * self.tr:                              # start already at +amplitude
                s, ds = 1.0, 0.0
            return self.base + self.amp * s, self.amp * ds
        w = 2.0 * math.pi * self.freq
        return self.base + self.amp * math.sin(w * t), self.amp * w * math.cos(w * t)


class PlatformEncoderDevice:
    """The platform's optical encoder as a position aid (``CricketDevice`` interface, unit 255)."""

    def __init__(self, world: "RotatingPlatformWorld") -> None:
        self._world = world
        self.unit_id = PLATFORM_ENCODER_UNIT_ID

    def start(self, clock, on_report) -> None:
        self._world.encoder_callback = on_report

    def stop(self) -> None:
        self._world.encoder_callback = None


class RotatingPlatformWorld(EmulatedWorld):
    def __init__(self, clock, truth: VehicleTruth, room: Room, scenario: dict, seed: int) -> None:
        for k in scenario:
            if k not in SCENARIO_KEYS:
                raise VehicleSpecError(f"scenario: unknown key {k!r}")
        self.profile = RateProfile(scenario)
        self.radius = _num(scenario, "radius_m", 0.3048, 0.0, 10.0)
        if "duration_s" in scenario:
            _num(scenario, "duration_s", 1.0, 0.0, 1e7)
        center = scenario.get("center", [0.0, 0.0])
        if not (isinstance(center, (list, tuple)) and len(center) == 2):
            raise VehicleSpecError("scenario.center: must be [x, y]")
        self.cx, self.cy = float(center[0]), float(center[1])
        units = scenario.get("cricket_units_imu_frame", [[0.0, 0.0], [0.0, 0.2032]])
        if not (isinstance(units, list) and all(isinstance(u, (list, tuple)) and len(u) == 2 for u in units)):
            raise VehicleSpecError("scenario.cricket_units_imu_frame: must be a list of [x, y]")
        self.encoder_period = _num(scenario, "encoder_period_s", 1.0, 1e-3, 1e6)
        counts = scenario.get("encoder_counts", 4096)
        if not isinstance(counts, int) or counts <= 0:
            raise VehicleSpecError("scenario.encoder_counts: must be a positive integer")
        self.encoder_counts = counts
        w0 = self.profile.rate(0.0)[0]
        super().__init__(clock, truth, room, seed, imu_mount=(0.0, 0.0), cricket_units=units, initial_rate=w0)
        self.beam = math.radians(_num(scenario, "initial_angle_deg", 0.0))   # beam angle, clockwise from x
        rng = self._rngs[SEED_PLATFORM]
        yaw_sigma = _num(scenario, "imu_mount_yaw_sigma_deg", 0.0, 0.0, 10.0)
        dr_sigma = _num(scenario, "radius_error_sigma_m", 0.0, 0.0, 0.1)
        z_yaw, z_dr = (float(v) for v in rng.standard_normal(2))
        self.mount_yaw = math.radians(_num(scenario, "imu_mount_yaw_deg", yaw_sigma * z_yaw, -45.0, 45.0))
        self.radius_error = _num(scenario, "radius_error_m", dr_sigma * z_dr, -0.1, 0.1)
        # spin-axis tilt: magnitude axis_tilt_deg, or sigma x |z| for two N(0, 1) room-axis components z;
        # uphill azimuth axis_tilt_azimuth_deg, or the direction of z (uniform)
        tilt_sigma = _num(scenario, "axis_tilt_sigma_deg", 0.0, 0.0, 10.0)
        z_tx, z_ty = (float(v) for v in rng.standard_normal(2))
        tilt = math.radians(_num(scenario, "axis_tilt_deg", tilt_sigma * math.hypot(z_tx, z_ty), 0.0, 10.0))
        az = math.radians(_num(scenario, "axis_tilt_azimuth_deg", math.degrees(math.atan2(z_ty, z_tx))))
        self.axis_tilt, self.axis_tilt_azimuth = tilt, az
        self.tilt_fx, self.tilt_fy = tilt_specific_force(tilt, az)
        if self.radius + self.radius_error < 0.0:
            raise VehicleSpecError("scenario.radius_error_m: radius_m + radius_error_m must be >= 0")
        self.encoder_callback = None
        self.extra_cricket_devices = [PlatformEncoderDevice(self)]
        self._start_grid(PHYSICS_DT)
        self.timers.append(clock.call_every(self.encoder_period, self._on_encoder, start=self.t0 + self.encoder_period))
        self._schedule_common()

    def _beam_after(self, h: float) -> float:
        """Beam angle after ``h`` s by Simpson's rule on the rate profile."""
        t = self.t - self.t0
        r = self.profile.rate
        return self.beam + h / 6.0 * (r(t)[0] + 4.0 * r(t + 0.5 * h)[0] + r(t + h)[0])

    def _integrate_to(self, t: float) -> None:
        while self.t < t:
            h = min(PHYSICS_DT, t - self.t)
            if h < 1e-12:
                self.t = t
                break
            self.beam = self._beam_after(h)
            self.servo.advance(h)
            self.motor.advance(h, self.esc.output)
            self.t += h

    def _motion_at(self, t: float, physical: bool):
        self.catch_up_to_read(t)
        h = t - self.t
        beam = self._beam_after(h) if h > 1e-12 else self.beam
        om, dom = self.profile.rate(t - self.t0)
        R = self.radius + (self.radius_error if physical else 0.0)
        x = self.cx + R * math.cos(beam)
        y = self.cy + R * math.sin(beam)
        th = beam + 0.5 * math.pi                 # X tangential, Y radially inward
        vx, vy, ax, ay = om * R, 0.0, dom * R, om * om * R
        if physical and (self.tilt_fx or self.tilt_fy):   # gravity's in-plane part, fixed in the room
            c, s = math.cos(th), math.sin(th)
            ax += c * self.tilt_fx + s * self.tilt_fy
            ay += -s * self.tilt_fx + c * self.tilt_fy
        d = self.mount_yaw if physical else 0.0
        if d:                                     # the case turned by d on the beam: rotate into its axes
            c, s = math.cos(d), math.sin(d)
            th += d
            vx, vy = c * vx + s * vy, -s * vx + c * vy
            ax, ay = c * ax + s * ay, -s * ax + c * ay
        rpm = self.motor.rpm_after(h) if h > 1e-12 else self.motor.rpm
        return x, y, th, vx, vy, om, dom, ax, ay, rpm

    def kinematics_at(self, t: float):
        """The IMU's physical motion (its true radius and mounting yaw): what the sensors sense."""
        return self._motion_at(t, physical=True)

    def reference_at(self, t: float):
        """The reference the thesis scored against: encoder angle, nominal radius, heading beam + 90 deg."""
        return self._motion_at(t, physical=False)

    def truth_state(self) -> tuple[float, float, float, float, float, float, float, float]:
        x, y, th, vx, vy, om = self.reference_at(self.clock.now())[:6]
        fx, fy = self.truth_force()
        return x, y, th, vx, vy, om, fx, fy

    def _on_encoder(self) -> None:
        t = self.clock.now()
        x, y, th = self.reference_at(t)[:3]
        ang = th - 0.5 * math.pi
        q = 2.0 * math.pi / self.encoder_counts
        ang = math.floor(ang / q) * q
        fx, fy = self.cx + self.radius * math.cos(ang), self.cy + self.radius * math.sin(ang)
        cb = self.encoder_callback
        if cb is not None and not self.closed:
            cb(CricketReport(unit_id=PLATFORM_ENCODER_UNIT_ID, t_meas=t, beacon_ids=(), ranges_m=(),
                             fix=(fx, fy, 0.0), n_used=0))
