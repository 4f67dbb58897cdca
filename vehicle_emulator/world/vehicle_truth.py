"""The emulated vehicle's *truth*: the vehicle file (``missions/vehicles/*.toml``) plus a mission's overrides.

The ground station reads the same file as its *belief*; the emulator reads every key, including the
truth-only ones (servo pulse polynomial, motor, lift, dissipation, sensor noise), and then applies the
mission's ``[vehicle]`` table (``spec["vehicle_overrides"]``): a nested table whose sections and keys are
those of the vehicle file (``{"body": {"mass_kg": 2.7}}``, ``{"dissipation": {"preset": "lab"}}``), also
accepted wrapped in ``{"truth": {...}}``.  A ``file`` key (another vehicle file, resolved by the mission
loader) is ignored here.  Unknown sections or keys are refused with one clear line
(:class:`VehicleSpecError`), so a typo cannot silently fall back to a default.

Keys absent from a vehicle file take the defaults below, which are the HoverDemon values written in
``missions/vehicles/hoverdemon.toml`` (docs/vehicle.md lists them all).
"""
from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

MISSIONS_DIR = Path(__file__).resolve().parents[2] / "missions"
DEFAULT_VEHICLE_FILE = MISSIONS_DIR / "vehicles" / "hoverdemon.toml"


class VehicleSpecError(ValueError):
    """A bad vehicle file, override, room or spec value: ``str()`` is one line naming what and where (control
    characters of keys or values from the file escaped)."""

    def __init__(self, message: str) -> None:
        text = str(message)
        if not text.isprintable():
            text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
        super().__init__(text)


# --------------------------------------------------------------------------------------------------
# Defaults of every key the emulator reads (section -> key -> value).  The HoverDemon file carries the
# same values; a key in the file or an override replaces the default.
DEFAULTS: dict[str, dict] = {
    "body": {"mass_kg": 2.6, "lever_arm_m": 0.32, "inertia_kgm2": 0.096},
    "actuators": {
        "servo_period_s": 0.020, "servo_pulse_min_us": 1000.0, "servo_pulse_max_us": 2000.0,
        "servo_pulse_center_us": 1500.0, "esc_period_s": 0.020, "esc_brake_s": 0.150,
        "thrust_rpm_max": 12000.0, "encoder_cpr": 100,
        # truth only: servo slew rate (deg/s) of the rudder linkage; 0 = instantaneous
        "servo_slew_dps": 600.0,
    },
    "rudder": {
        "angle_min_deg": -32.5, "angle_max_deg": 32.5,
        "regression_slope": -1.40, "regression_offset_deg": 0.566,
        "pulse_poly_deg": [8.5, -1.0, 26.0, 0.6],
    },
    "thrust": {
        "c2_N_per_krpm2": 0.0153, "rudder_loss": 0.25,
        "reverse_ratio_poly": [9.734e-4, -3.277e-2, 3.833e-1, -1.099],
        "reverse_ratio_valid_krpm": [4.5, 12.0],
    },
    "motor": {
        # truth only: Speed 400 on the 3x7 propeller (section 4.2.1)
        "rpm_no_load": 19200.0, "time_constant_s": 0.10, "brake_time_constant_s": 0.04,
        "throttle_deadband": 0.04, "battery_nominal_v": 7.2, "battery_sag_per_min": 0.0,
    },
    "lift": {
        # truth only: skirt inflation lag and the friction of a craft sitting on the ground
        "time_constant_s": 0.30, "ground_friction_mu": 0.5, "ground_friction_radius_m": 0.25,
    },
    "dissipation": {
        "preset": "none",
        "drag_x_forward_Ns_per_m": None, "drag_x_reverse_Ns_per_m": None, "drag_y_Ns_per_m": None,
        "drag_quadratic_Ns2_per_m2": None,
        "rot_viscous_Nms": None, "rot_quadratic_Nms2": None, "rot_coulomb_Nm": None,
    },
    "calibration": {"rudder_table": "", "thrust_table": "", "fits": "", "force_step_N": 0.025,
                    "force_max_N": 2.0, "dead_zone_N": 0.05},
    "imu": {
        "period_s": 0.0065536, "accel_range_mps2": 16.671, "gyro_range_radps": 5.2360, "mount": [0.0, 0.0],
        # truth only (section 5.4.1, 6.1.1 INS block, 6.2.1.3)
        "read_delay_s": 0.002,
        "gyro_dynamics": "eq6.2", "gyro_delay_samples": 2,
        "gyro_white_radps": 0.0087, "gyro_bias_sigma_radps": 0.0175, "gyro_bias_rw_radps_per_rts": 2.0e-4,
        "accel_white_mps2": 0.02, "accel_bias_sigma_mps2": 0.025, "accel_bias_rw_mps2_per_rts": 5.0e-4,
        "mag_horizontal_gauss": 0.20, "mag_vertical_gauss": 0.48, "mag_north_deg": 0.0,
        "mag_white_gauss": 0.0025, "mag_motor_interference_gauss": [0.0, 0.0],
        # truth only: per-unit deterministic errors (sensors/imu_errors.py cites the datasheet figures)
        "deterministic_errors": False, "gyro_scale_sigma": 0.002, "accel_scale_sigma": 0.002,
        "gyro_misalign_sigma_deg": 0.1, "accel_misalign_sigma_deg": 0.1,
        "gyro_g_sensitivity_sigma_dps_per_g": 0.2,
    },
    "cricket": {
        "units": [[0.1016, 0.0], [-0.1016, 0.0]], "slot_s": 0.100,
        # truth only (section 5.5)
        "range_noise_m": 0.005, "cone_cutoff_deg": 45.0, "max_range_m": 9.144,
        "chirp_delay_s": 0.002, "report_delay_s": 0.005, "reply_loss_prob": 0.0,
        "cone_compensation": True, "firmware": "umd-slots",
    },
}
TOP_LEVEL_KEYS = {"name"}

# Dissipation presets (docs/vehicle.md).  "none" is the thesis's ideal model.  "lab" reproduces the
# experimental shortfalls of section 6.2.2 in the full real chain (hover-gs sim, real fidelity): law 2.39
# commanded at 3 rad/s (Table 6.4 gains) settles near 1.75 rad/s (6.2.2.4), law 2.30 at -0.76 m/s (Table 6.3)
# keeps a steady-state error (6.2.2.3); forward drag stays small (6.2.2.2 agreed with the ideal model).
DISSIPATION_PRESETS: dict[str, dict[str, float]] = {
    "none": {"drag_x_forward_Ns_per_m": 0.0, "drag_x_reverse_Ns_per_m": 0.0, "drag_y_Ns_per_m": 0.0,
             "drag_quadratic_Ns2_per_m2": 0.0, "rot_viscous_Nms": 0.0, "rot_quadratic_Nms2": 0.0,
             "rot_coulomb_Nm": 0.0},
    "lab": {"drag_x_forward_Ns_per_m": 0.03, "drag_x_reverse_Ns_per_m": 0.35, "drag_y_Ns_per_m": 0.30,
            "drag_quadratic_Ns2_per_m2": 0.0, "rot_viscous_Nms": 0.01, "rot_quadratic_Nms2": 0.024,
            "rot_coulomb_Nm": 0.004},
}


@dataclass(frozen=True)
class Dissipation:
    """Translational drag (body axes, at the centre of mass) and rotational friction; all zero = ideal."""

    drag_x_forward: float = 0.0      # N/(m/s) for V_X > 0
    drag_x_reverse: float = 0.0      # N/(m/s) for V_X < 0 (the bluff stern and duct: section 6.2.2.3)
    drag_y: float = 0.0              # N/(m/s)
    drag_quadratic: float = 0.0      # N/(m/s)^2 on each axis
    rot_viscous: float = 0.0         # N m/(rad/s)
    rot_quadratic: float = 0.0       # N m/(rad/s)^2
    rot_coulomb: float = 0.0         # N m (smoothed over 0.05 rad/s)

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) != 0.0 for f in fields(self))


@dataclass(frozen=True)
class VehicleTruth:
    """Everything the emulator needs, in SI units (angles in radians unless a name says deg)."""

    name: str
    mass: float
    lever_arm: float
    inertia: float
    # actuators
    servo_period: float
    servo_pulse_min_us: float
    servo_pulse_max_us: float
    servo_pulse_center_us: float
    servo_slew: float                      # rad/s (0 = instantaneous)
    esc_period: float
    esc_brake: float
    rpm_max: float
    encoder_cpr: int
    # rudder
    rudder_min: float
    rudder_max: float
    regression_slope: float
    regression_offset: float               # rad
    pulse_poly_deg: tuple[float, ...]
    # thrust
    c2: float
    rudder_loss: float
    reverse_ratio_poly: tuple[float, ...]
    reverse_ratio_valid_krpm: tuple[float, float]
    # motor
    rpm_no_load: float
    motor_tau: float
    brake_tau: float
    throttle_deadband: float
    battery_sag_per_min: float
    # lift
    lift_tau: float
    ground_mu: float
    ground_radius: float
    dissipation: Dissipation
    # sections kept as dicts for the sensor models
    imu: dict = field(default_factory=dict)
    cricket: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)


def deep_merge(base: dict, over: dict, where: str = "") -> dict:
    """Return ``base`` updated recursively by ``over`` (neither is modified)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v, f"{where}{k}.")
        else:
            out[k] = copy.deepcopy(v)
    return out


def _check_known(table: dict, where: str) -> None:
    for section, value in table.items():
        if section in TOP_LEVEL_KEYS:
            continue
        if section not in DEFAULTS:
            raise VehicleSpecError(f"{where}: unknown section [{section}] (known: {', '.join(sorted(DEFAULTS))})")
        if not isinstance(value, dict):
            raise VehicleSpecError(f"{where}: [{section}] must be a table, got {value!r}")
        for key in value:
            if key not in DEFAULTS[section]:
                raise VehicleSpecError(f"{where}: unknown key {section}.{key} "
                                       f"(known in [{section}]: {', '.join(sorted(DEFAULTS[section]))})")


def normalise_overrides(overrides: dict | None) -> dict:
    """The override table to merge: ``truth`` unwrapped, ``file`` dropped."""
    if not overrides:
        return {}
    if not isinstance(overrides, dict):
        raise VehicleSpecError(f"vehicle_overrides: must be a table, got {type(overrides).__name__}")
    out = {k: v for k, v in overrides.items() if k not in ("file", "truth")}
    truth = overrides.get("truth")
    if truth is not None:
        if not isinstance(truth, dict):
            raise VehicleSpecError("vehicle_overrides.truth: must be a table")
        out = deep_merge(truth, out)
    return out


def read_toml_file(path: str | Path, kind: str = "vehicle") -> dict:
    """A vehicle (or room, ``kind``) TOML file as a dict; a missing file or bad TOML is a VehicleSpecError."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise VehicleSpecError(f"{p}: {kind} file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise VehicleSpecError(f"{p}: {e}") from None
    except UnicodeDecodeError as e:     # a binary or Latin-1 file: TOML is UTF-8
        raise VehicleSpecError(f"{p}: not a UTF-8 text file (byte 0x{e.object[e.start]:02x} at offset "
                               f"{e.start}); TOML files are UTF-8") from None
    except RecursionError:              # tomllib recurses once per nesting level
        raise VehicleSpecError(f"{p}: TOML nested too deeply to read") from None
    except OSError as e:
        raise VehicleSpecError(f"{p}: cannot read {kind} file: {e.strerror or e}") from None


def read_vehicle_file(path: str | Path) -> dict:
    return read_toml_file(path, "vehicle")


def _num(tab: dict, section: str, key: str, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    v = tab[section][key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise VehicleSpecError(f"{where}: {section}.{key} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise VehicleSpecError(f"{where}: {section}.{key} must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise VehicleSpecError(f"{where}: {section}.{key} must be >= 0, got {v!r}")
    return float(v)


def _dissipation(tab: dict, where: str) -> Dissipation:
    d = tab["dissipation"]
    preset = d.get("preset", "none")
    if not isinstance(preset, str) or preset not in DISSIPATION_PRESETS:
        raise VehicleSpecError(
            f"{where}: dissipation.preset {preset!r} unknown (known: {', '.join(DISSIPATION_PRESETS)})")
    vals = dict(DISSIPATION_PRESETS[preset])
    for k, v in d.items():
        if k == "preset" or v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise VehicleSpecError(f"{where}: dissipation.{k} must be a number >= 0, got {v!r}")
        vals[k] = float(v)
    return Dissipation(
        drag_x_forward=vals["drag_x_forward_Ns_per_m"], drag_x_reverse=vals["drag_x_reverse_Ns_per_m"],
        drag_y=vals["drag_y_Ns_per_m"], drag_quadratic=vals["drag_quadratic_Ns2_per_m2"],
        rot_viscous=vals["rot_viscous_Nms"], rot_quadratic=vals["rot_quadratic_Nms2"],
        rot_coulomb=vals["rot_coulomb_Nm"])


def load_vehicle_truth(vehicle_file: str | Path | None = None, overrides: dict | None = None) -> VehicleTruth:
    """Read the vehicle file, apply the mission's truth overrides, validate, return the truth."""
    path = Path(vehicle_file) if vehicle_file else DEFAULT_VEHICLE_FILE
    file_tab = read_vehicle_file(path)
    where = str(path)
    # the file may carry keys for other readers (the ground station's); overrides are checked strictly
    over = normalise_overrides(overrides)
    _check_known(over, "vehicle_overrides")
    for section in DEFAULTS:   # a known section of the file must be a table (`body = false` replaced it)
        if section in file_tab and not isinstance(file_tab[section], dict):
            raise VehicleSpecError(f"{where}: [{section}] must be a table, got {type(file_tab[section]).__name__}")
    tab = deep_merge(deep_merge(DEFAULTS, file_tab), over)
    if over:
        where = f"{path} + vehicle_overrides"

    pos = lambda s, k: _num(tab, s, k, where, positive=True)  # noqa: E731
    nonneg = lambda s, k: _num(tab, s, k, where, nonneg=True)  # noqa: E731
    anyn = lambda s, k: _num(tab, s, k, where)  # noqa: E731

    poly = tab["rudder"]["pulse_poly_deg"]
    rpoly = tab["thrust"]["reverse_ratio_poly"]
    valid = tab["thrust"]["reverse_ratio_valid_krpm"]
    for name, seq, n in (("rudder.pulse_poly_deg", poly, None), ("thrust.reverse_ratio_poly", rpoly, None),
                         ("thrust.reverse_ratio_valid_krpm", valid, 2)):
        if not isinstance(seq, list) or not seq or not all(isinstance(c, (int, float)) for c in seq) or (
                n is not None and len(seq) != n):
            raise VehicleSpecError(f"{where}: {name} must be a list of numbers, got {seq!r}")
    if not 0 < valid[0] < valid[1]:
        raise VehicleSpecError(f"{where}: thrust.reverse_ratio_valid_krpm must be increasing and > 0")
    rmin, rmax = anyn("rudder", "angle_min_deg"), anyn("rudder", "angle_max_deg")
    if not rmin < rmax:
        raise VehicleSpecError(f"{where}: rudder.angle_min_deg must be below angle_max_deg")
    if anyn("rudder", "regression_slope") == 0:
        raise VehicleSpecError(f"{where}: rudder.regression_slope must be nonzero")
    pmin, pmax = pos("actuators", "servo_pulse_min_us"), pos("actuators", "servo_pulse_max_us")
    if not pmin < pos("actuators", "servo_pulse_center_us") < pmax:
        raise VehicleSpecError(f"{where}: actuators.servo_pulse_center_us must lie between min and max")
    db = nonneg("motor", "throttle_deadband")
    if db >= 0.5:
        raise VehicleSpecError(f"{where}: motor.throttle_deadband must be < 0.5, got {db}")
    if pos("motor", "rpm_no_load") <= pos("actuators", "thrust_rpm_max"):
        raise VehicleSpecError(f"{where}: motor.rpm_no_load must exceed actuators.thrust_rpm_max")
    cpr = tab["actuators"]["encoder_cpr"]
    if not isinstance(cpr, int) or cpr <= 0:
        raise VehicleSpecError(f"{where}: actuators.encoder_cpr must be a positive integer, got {cpr!r}")

    if not isinstance(tab["imu"]["deterministic_errors"], bool):
        raise VehicleSpecError(f"{where}: imu.deterministic_errors must be true or false, "
                               f"got {tab['imu']['deterministic_errors']!r}")
    for k in ("gyro_scale_sigma", "accel_scale_sigma", "gyro_misalign_sigma_deg", "accel_misalign_sigma_deg",
              "gyro_g_sensitivity_sigma_dps_per_g"):
        nonneg("imu", k)

    return VehicleTruth(
        name=str(tab.get("name", path.stem)),
        mass=pos("body", "mass_kg"), lever_arm=pos("body", "lever_arm_m"), inertia=pos("body", "inertia_kgm2"),
        servo_period=pos("actuators", "servo_period_s"), servo_pulse_min_us=pmin, servo_pulse_max_us=pmax,
        servo_pulse_center_us=float(tab["actuators"]["servo_pulse_center_us"]),
        servo_slew=math.radians(nonneg("actuators", "servo_slew_dps")),
        esc_period=pos("actuators", "esc_period_s"), esc_brake=nonneg("actuators", "esc_brake_s"),
        rpm_max=pos("actuators", "thrust_rpm_max"), encoder_cpr=cpr,
        rudder_min=math.radians(rmin), rudder_max=math.radians(rmax),
        regression_slope=float(tab["rudder"]["regression_slope"]),
        regression_offset=math.radians(anyn("rudder", "regression_offset_deg")),
        pulse_poly_deg=tuple(float(c) for c in poly),
        c2=pos("thrust", "c2_N_per_krpm2"), rudder_loss=nonneg("thrust", "rudder_loss"),
        reverse_ratio_poly=tuple(float(c) for c in rpoly),
        reverse_ratio_valid_krpm=(float(valid[0]), float(valid[1])),
        rpm_no_load=pos("motor", "rpm_no_load"), motor_tau=pos("motor", "time_constant_s"),
        brake_tau=pos("motor", "brake_time_constant_s"), throttle_deadband=db,
        battery_sag_per_min=nonneg("motor", "battery_sag_per_min"),
        lift_tau=pos("lift", "time_constant_s"), ground_mu=nonneg("lift", "ground_friction_mu"),
        ground_radius=nonneg("lift", "ground_friction_radius_m"),
        dissipation=_dissipation(tab, where),
        imu=dict(tab["imu"]), cricket=dict(tab["cricket"]), raw=tab,
    )
