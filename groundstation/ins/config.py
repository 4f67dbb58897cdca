"""Estimator configuration: defaults, overrides, and the vehicle/room geometry it needs.

Every key can also be changed at run time with ``est.set_config(key=value)`` (thesis section 3.3.3.6:
noise parameters adjustable on-the-fly).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import UserError
from . import params

DEFAULTS: dict = {
    # --- common ---
    "gyro_compensation": True,        # inverse of eq. 6.2 on the Z gyro (Table 6.5, 6.6)
    "gyro_limit_radps": None,         # None: the vehicle file's [imu].gyro_range_radps (else 300 deg/s)
    "gyro_delay_samples": None,       # pure gyro delay in ticks (6.2.1.3: two); None: 0 thesis, 2 range_ekf
    "gyro_saturation_guard": True,    # at the limit: heading noise up, bias frozen for that step
    "gyro_saturation_sigma_radps": 1.5,   # rate uncertainty assumed while the gyro is pegged
    "history_s": 0.5,                 # fusion horizon: measurements older than this are dropped
    "nominal_dt_s": params.IMU_TICK_S,
    "mag_heading": False,             # fuse eq. 3.43-3.44 magnetometer heading
    "mag_reference": None,            # (bx, by) room-frame horizontal field; None: align on first sample
    "mag_every": 1,                   # fuse every n-th magnetometer sample
    "reference_position": True,       # fuse HOVER_CRICKET_FIX unit 255 (encoder position of the IMU)
    "reference_sigma_m": math.sqrt(params.R2_DIAG[0]),
    "cricket_position": True,         # fuse Cricket fixes as positions (thesis filter)
    "cricket_position_units": (0,),   # which units' fixes give position (thesis: a single device)
    "cricket_heading": True,          # heading from the line through two units' fixes
    "cricket_heading_mode": "ins_assisted",   # "ins_assisted" (Fig. 6.20) or "raw" (Table 6.7)
    "cricket_pair_window_s": 0.25,    # the two units' fixes must be this close in time
    "cricket_every_s": None,          # use one Cricket cycle per this many seconds (thesis: 1 s); None: all
    "lever_arm": True,                # move each unit's fix to the IMU point with the heading estimate
    # windowed, motion-compensated multilateration of single ranges (MIT's stock timing; windowed_fix.py)
    "cricket_window": "auto",         # "auto": for a unit that sends no fixes of its own; True; False
    "cricket_window_s": 2.5,          # ranges kept (stock beacons chirp every 0.668-1.332 s: ~2 per beacon)
    "cricket_window_min_beacons": 3,  # different beacons a fix needs
    "cricket_window_min_ranges": 6,   # ranges a fix needs (4 unknowns: position and the INS drift rate)
    "cricket_window_max_hdop": 3.0,   # dilution of precision limit of a fix (range sigmas)
    "cricket_window_max_residual_m": 0.03,   # rms range residual limit (one outlier may be dropped)
    "cricket_window_range_sigma_m": 0.01,    # range noise the drift prior is weighed against
    "cricket_window_drift_sigma_mps": 0.2,   # prior sigma of the INS's drift rate over a window
    # --- thesis filters (eq. 5.4, 5.5, P0 of section 5.4.5) ---
    # How Q1, Q2 enter the filters (docs/ins.md): "thesis" adds them per 6.5536 ms step as printed
    # (G1 = I; the filters then follow their aids almost sample by sample, as on the thesis's platform);
    # "sampled" reads the white-noise powers of eq. 5.4/5.5 as what they were measured as, the variance
    # of one gyro / accelerometer sample, so a step adds Q dt^2 to heading / velocity, and the bias
    # random walks are the densities gyro_bias_walk, accel_bias_walk (per second).
    "noise_model": "sampled",
    # the heading filter's own Q1 reading (None: noise_model): the rotating-platform bench's case (c)
    # runs the two heading filters of Table 6.6 with "sampled" (docs/ins.md, "Case (c)")
    "heading_noise_model": None,
    "R1_cricket": None,               # two-unit Cricket heading noise (rad^2); None: 2 R2 / baseline^2
    "aid_gate_sigma": 5.0,            # thesis filters: skip a Cricket aid this many sigma off (None: never)
    "Q1": params.Q1_DIAG,
    "R1": params.R1,
    "P1_0": params.P1_0_DIAG,
    "Q2": params.Q2_DIAG,
    "R2": params.R2_DIAG,
    "P2_0": params.P2_0_DIAG,
    # --- raw-range EKF (continuous-time densities; the thesis's per-step variances times its tick) ---
    "cricket_ranges": True,
    "gyro_noise_density": params.Q1_DIAG[0] * params.IMU_TICK_S,     # rad^2/s
    "gyro_bias_walk": 1e-5,                                            # (rad/s)^2/s
    "accel_noise_density": params.Q2_DIAG[0] * params.IMU_TICK_S,    # (m/s^2)^2 s
    "accel_bias_walk": 1e-5,                                           # (m/s^2)^2/s
    # two room-frame (navigation-frame) specific-force error states: a floor / platform that is not level
    # leaves g sin(tilt) of gravity in the sensing plane, fixed in the room (docs/ins.md, "Room-frame
    # acceleration error"); off by default for the flying vehicle, on in the rotating-platform bench
    "nav_accel_states": False,
    "nav_accel_walk": 1e-5,                                            # (m/s^2)^2/s
    "nav_accel_sigma0_mps2": 0.2,                                      # initial sigma, m/s^2 (~1.2 deg)
    # how the inverse of eq. 6.2 scales the white gyro noise in the heading's process noise: "taps" (the sum of
    # its squared taps, 19.5: one compensated sample's variance, 4.4x in sigma) or "dc" (its DC gain squared,
    # 0.914: what the integrated heading sees)
    "gyro_heading_noise_gain": "taps",
    # the craft is known to be still (on its skirt, held by ground friction until the lift has inflated it)
    # for the first rest_s seconds of the INS: a zero angular-rate and zero-velocity measurement every sample
    # (0: off); the rate's variance is one sample's, gyro_noise_density / nominal_dt_s times the DC gain
    # squared of the inverse of eq. 6.2, the velocity's rest_velocity_sigma_mps^2
    "rest_s": 0.0,
    "rest_velocity_sigma_mps": 0.002,
    # the EKF's angular-rate output: the mean of this many of the last (bias-corrected) gyro samples
    # (1: the last sample); the heading and the filter itself are not changed
    "rate_mean_samples": 1,
    "range_sigma_m": 0.02,
    "range_gate_sigma": 4.0,
    "cone_angle_model": True,         # raw ranges carry the eq. 5.7 cone-angle error: predict it
    # the range's Jacobian with the derivative of the eq. 5.7 cone term too (it grows with the unit's distance
    # from under the beacon: ~6 % of d rho / d position at the origin of the lab room); False: the term held at
    # its value, its derivative left out
    "cone_angle_jacobian": False,
    "heading_sigma_rad": math.sqrt(params.R1),   # magnetometer heading noise in the EKF
    "P0_ekf": (0.05 ** 2, 0.5 ** 2, 0.5 ** 2, 0.1 ** 2, 0.1 ** 2, 0.05 ** 2, 0.2 ** 2, 0.2 ** 2),
}


KIND_DEFAULTS = {"thesis": {"gyro_delay_samples": 0}, "range_ekf": {"gyro_delay_samples": 2}}

# keys whose default is None (or another kind than their values): what a value may be
_NONE_OR_NUMBER = {"gyro_limit_radps", "cricket_every_s", "R1_cricket", "aid_gate_sigma"}
_NONE_OR_COUNT = {"gyro_delay_samples"}
_NONE_OR_PAIR = {"mag_reference"}


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _is_count(v, lo: int) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool) and v >= lo


def _is_list(v) -> bool:
    """A list, tuple or array of values (not a string or a table)."""
    return hasattr(v, "__len__") and hasattr(v, "__iter__") and not isinstance(v, (str, bytes, dict))


def value_problem(key: str, value) -> str | None:
    """What is wrong with ``value`` for the known ``key`` (None: nothing), judged by the kind of its default:
    a flag, a count, a number >= 0, or a list of numbers >= 0 as long as the default's (the diagonal of Q1,
    P0_ekf, ...).  Choices are :func:`merged_config`'s to check."""
    default = DEFAULTS[key]
    if key in _CHOICE_LISTS:
        return None                      # merged_config checks these against their lists
    if value is None and (default is None or key in _NONE_OR_NUMBER):
        return None
    if key in _NONE_OR_PAIR:
        if _is_list(value) and len(value) == 2 and all(_is_number(v) for v in value):
            return None
        return f"must be a pair of numbers [x, y], got {value!r}"
    if key in _NONE_OR_COUNT or (isinstance(default, int) and not isinstance(default, bool)):
        lo = 0 if key in _NONE_OR_COUNT else 1
        if _is_count(value, lo):
            return None
        return f"must be a whole number >= {lo}, got {value!r}"
    if isinstance(default, bool):
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if key == "cricket_position_units":
        if _is_list(value) and len(value) and all(_is_count(v, 0) for v in value):
            return None
        return f"must be a non-empty list of unit numbers (0, 1, ...), got {value!r}"
    if isinstance(default, (list, tuple)):
        n = len(default)
        if _is_list(value) and len(value) == n and all(_is_number(v) and v >= 0 for v in value):
            return None
        return f"must be a list of {n} numbers >= 0, got {value!r}"
    if key in _NONE_OR_NUMBER or isinstance(default, float):
        if _is_number(value) and value >= 0:
            return None
        return f"must be a number >= 0, got {value!r}"
    return None


class InsConfigError(UserError):
    """A bad estimator setting: ``key`` (None: the table as a whole) and ``reason``, one line."""

    def __init__(self, key: str | None, reason: str) -> None:
        super().__init__(f"ins config: {key}: {reason}" if key else f"ins config: {reason}")
        self.key, self.reason = key, reason


_CHOICE_LISTS = {
    "noise_model": ("thesis", "sampled"),
    "heading_noise_model": (None, "thesis", "sampled"),
    "gyro_heading_noise_gain": ("taps", "dc"),
    "cricket_window": ("auto", True, False),
    "cricket_heading_mode": ("raw", "ins_assisted"),
}


def merged_config(config: dict | None, kind: str | None = None) -> dict:
    """:data:`DEFAULTS` with the kind's defaults and ``config``'s overrides, each checked
    (:func:`value_problem`, the choices); :class:`InsConfigError` naming the key otherwise."""
    cfg = dict(DEFAULTS)
    for key, value in KIND_DEFAULTS.get(kind, {}).items():
        if (config or {}).get(key) is None:
            cfg[key] = value
    for key, value in (config or {}).items():
        if key not in DEFAULTS:
            raise InsConfigError(key, f"unknown estimator setting (known: {', '.join(sorted(DEFAULTS))})")
        problem = value_problem(key, value)
        if problem is not None:
            raise InsConfigError(key, problem)
        cfg[key] = value
    for key, choices in _CHOICE_LISTS.items():
        # `in` on a tuple compares with ==, so 1 would pass for True: the kind must match too
        if not any(cfg[key] is c or (type(cfg[key]) is type(c) and cfg[key] == c) for c in choices):
            shown = ", ".join("none" if c is None else repr(c).lower() if isinstance(c, bool) else repr(c)
                              for c in choices)
            raise InsConfigError(key, f"must be one of {shown}, got {cfg[key]!r}")
    return cfg


@dataclass(frozen=True)
class Geometry:
    """Where the sensors are: IMU mount and Cricket units (body, m, from the centre of mass), beacons."""

    imu_mount: tuple[float, float]
    units: tuple[tuple[float, float], ...]       # body offset of each Cricket unit from the IMU
    beacons: tuple[tuple[float, float], ...]
    beacon_height_m: float
    gyro_range_radps: float

    def unit_arm(self, unit_id: int) -> tuple[float, float] | None:
        if 0 <= unit_id < len(self.units):
            return self.units[unit_id]
        return None


def _pair(value, what: str) -> tuple[float, float]:
    try:
        a, b = value
        return float(a), float(b)
    except (TypeError, ValueError):
        raise UserError(f"{what}: expected [x, y], got {value!r}") from None


def geometry_from(vehicle: dict, room: dict | None) -> Geometry:
    """Read [imu].mount, [imu].gyro_range_radps, [cricket].units (vehicle: the ground station's belief, a
    mission's ``[vehicle.belief]`` merged in) and beacons (room)."""
    imu = vehicle.get("imu", {}) if isinstance(vehicle, dict) else {}
    mount = _pair(imu.get("mount", (0.0, 0.0)), "vehicle [imu].mount")
    cricket = vehicle.get("cricket", {}) if isinstance(vehicle, dict) else {}
    units = []
    for i, u in enumerate(cricket.get("units", [])):
        ux, uy = _pair(u, f"vehicle [cricket].units[{i}]")
        units.append((ux - mount[0], uy - mount[1]))
    room = room or {}
    beacons = tuple(_pair(b, f"room beacons[{i}]") for i, b in enumerate(room.get("beacons", [])))
    try:
        h = float(room.get("beacon_height_m", 0.0))
    except (TypeError, ValueError):
        raise UserError(f"room beacon_height_m: expected a number, got {room.get('beacon_height_m')!r}") from None
    gr = float(imu.get("gyro_range_radps", params.GYRO_LIMIT_RADPS))
    return Geometry(mount, tuple(units), beacons, h, gr)
