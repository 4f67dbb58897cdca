"""The agent's parameters as one declarative table (ArduPilot's AP_Param idea).

Each row names a MAVLink parameter, the configuration key it mirrors (``section.key`` of the agent's TOML
file, docs/raspberry-pi.md), its kind, default, range, units, whether it is read-only over MAVLink, whether it
may change only while disarmed, and what it does.  The same rows

* give the configuration dataclasses their defaults (``vehicle_emulator.agent.config``),
* validate the TOML configuration and the embedded spec's overrides (:func:`validate_config`),
* validate every PARAM_SET (:meth:`ParamStore.set`): a value out of range, NaN, of the wrong kind, read-only,
  or safety-critical while armed is refused — PARAM_VALUE then answers with the unchanged value and the agent
  says why in a STATUSTEXT,
* print ``hover-vehicle --list-params`` and the table in docs/raspberry-pi.md (:func:`format_table`).

Encoding on the wire: every parameter travels as MAV_PARAM_TYPE_REAL32, its value in the float field; the
table's ``kind`` (int, bool, float) is checked on every set, and the integers here are far below 2^24, so a
float carries them exactly.  Why not INT32: the clients disagree on how an INT32 travels for a
MAV_AUTOPILOT_GENERIC vehicle — MAVSDK decodes byte-wise for every autopilot but ArduPilot, MAVProxy decodes
byte-wise only for PX4 and reads the float otherwise, QGroundControl follows the firmware type — so an INT32
reads right in one of them and as 3.57e-43 in another.  REAL32 reads the same in all three (byte-wise and
C-cast encodings coincide for a float; AUTOPILOT_VERSION advertises PARAM_ENCODE_BYTEWISE, the protocol's
default).  A PARAM_SET that declares an integer type is read byte-wise, as the protocol says
(:func:`decode_param_set`).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any, Callable

from links.mavlink_constants import GCS_SYSID

MAV_PARAM_TYPE_REAL32 = 9


class ParamError(ValueError):
    """A value the table refuses; the message says why (one line)."""


@dataclass(frozen=True)
class ParamDef:
    name: str            # MAVLink param_id, at most 16 characters
    config: str          # "section.key" (or a top-level key) of the agent configuration
    kind: str            # "int", "bool" (0/1) or "float"; every kind travels as REAL32
    default: Any
    min: float
    max: float
    units: str
    description: str
    read_only: bool = False
    disarmed_only: bool = False   # safety-critical: changes only while disarmed

    @property
    def mav_type(self) -> int:
        """On the wire every parameter is REAL32 (module docstring)."""
        return MAV_PARAM_TYPE_REAL32


P = ParamDef
PARAMS: tuple[ParamDef, ...] = (
    P("SYSID_THISMAV", "sysid", "int", 1, 1, 254, "", "this vehicle's MAVLink system id", read_only=True),
    P("GCS_SYSID", "gcs_sysid", "int", GCS_SYSID, 1, 255, "",
      "system id of the ground stations allowed to take control", disarmed_only=True),
    P("IMU_DECIM", "agent.imu_decimation", "int", 1, 1, 100, "samples",
      "send every n-th IMU sample as HIGHRES_IMU (downlink rate, thesis Fig. 5.4)"),
    P("FS_TIMEOUT", "agent.failsafe_timeout_s", "float", 0.300, 0.05, 5.0, "s",
      "no valid command for this long: thrust cut, rudder centred (failsafe)", disarmed_only=True),
    P("FS_LIFT_DELAY", "agent.lift_off_delay_s", "float", 1.0, 0.0, 30.0, "s",
      "lift fan off this long after the failsafe started", disarmed_only=True),
    P("FS_DISARM", "agent.failsafe_disarm_s", "float", 5.0, 0.5, 120.0, "s",
      "a failsafe this long disarms the vehicle and ends the control session", disarmed_only=True),
    P("FS_RESUME", "agent.failsafe_resume", "bool", True, 0, 1, "",
      "after a shorter failsafe: 1 = outputs follow the next valid command, 0 = hold until the ground "
      "station sets AUTO again (ArduPilot's GCS-failsafe behaviour)", disarmed_only=True),
    P("HB_PERIOD", "agent.heartbeat_period_s", "float", 1.0, 0.1, 10.0, "s",
      "HEARTBEAT, HOVER_LINK_STATUS, SYS_STATUS, SYSTEM_TIME and HOVER_CONTROL_SESSION period", read_only=True),
    P("STAT_PERIOD", "agent.status_period_s", "float", 0.100, 0.01, 10.0, "s",
      "HOVER_ACTUATOR_STATUS period", read_only=True),
    P("TRUTH_PERIOD", "agent.truth_period_s", "float", 0.020, 0.001, 1.0, "s",
      "HOVER_SIM_TRUTH period (emulated backend only)", read_only=True),
    P("CTRL_PERIOD", "agent.control_period_s", "float", 0.020, 0.005, 0.1, "s",
      "RPM regulator and RC input period (the servo/ESC frame)", read_only=True),
    P("SERVO_MIN", "actuators.servo_pulse_min_us", "float", 1000.0, 500.0, 2500.0, "us",
      "rudder servo pulse at full left", read_only=True),
    P("SERVO_MAX", "actuators.servo_pulse_max_us", "float", 2000.0, 500.0, 2500.0, "us",
      "rudder servo pulse at full right", read_only=True),
    P("SERVO_TRIM", "actuators.servo_pulse_center_us", "float", 1500.0, 500.0, 2500.0, "us",
      "rudder servo pulse at centre (the safe value)", read_only=True),
    P("RPM_MAX", "actuators.thrust_rpm_max", "float", 12000.0, 1000.0, 30000.0, "rpm",
      "largest thrust-fan speed a command may ask (either direction)", read_only=True),
    P("ESC_BRAKE", "actuators.esc_brake_s", "float", 0.150, 0.0, 2.0, "s",
      "reverse-to-forward brake of the ESC (thesis 4.2.2)", read_only=True),
    P("ENC_CPR", "actuators.encoder_cpr", "int", 100, 1, 100000, "counts/rev",
      "thrust-fan encoder counts per revolution", read_only=True),
    P("RPM_KP", "rpm.kp", "float", 2.0e-5, 0.0, 1.0e-3, "1/rpm",
      "RPM regulator proportional gain (throttle per rpm of error)", disarmed_only=True),
    P("RPM_KI", "rpm.ki", "float", 2.0e-4, 0.0, 1.0e-2, "1/(rpm s)",
      "RPM regulator integral gain", disarmed_only=True),
    P("RPM_FF_ON", "rpm.feedforward", "bool", True, 0, 1, "",
      "1 = throttle feed-forward from the set-point", disarmed_only=True),
    P("RPM_FF_FULL", "rpm.ff_rpm_at_full", "float", 12000.0, 1000.0, 30000.0, "rpm",
      "loaded fan speed at full throttle (feed-forward)", disarmed_only=True),
    P("RPM_FF_NOLOAD", "rpm.ff_rpm_no_load", "float", 19200.0, 0.0, 60000.0, "rpm",
      "no-load speed (thesis 4.2.1); 0 = linear throttle-to-RPM map", disarmed_only=True),
    P("RPM_FF_DB", "rpm.ff_deadband", "float", 0.0, 0.0, 0.5, "throttle",
      "ESC dead band, fraction of full throttle", disarmed_only=True),
)
del P
BY_NAME: dict[str, ParamDef] = {p.name: p for p in PARAMS}
BY_CONFIG: dict[str, ParamDef] = {p.config: p for p in PARAMS}
assert all(len(p.name) <= 16 for p in PARAMS)


def default(config_key: str) -> Any:
    """The table's default for a configuration key (the dataclasses' field defaults come from here)."""
    return BY_CONFIG[config_key].default


def check_value(p: ParamDef, value: Any) -> Any:
    """``value`` as the parameter's kind, or :class:`ParamError` saying why not."""
    if isinstance(value, bool):
        if p.kind != "bool":
            raise ParamError(f"expected {'an integer' if p.kind == 'int' else 'a number'}, got {value!r}")
        return value
    if not isinstance(value, (int, float)):
        raise ParamError(f"expected {'true or false' if p.kind == 'bool' else 'a number'}, got {value!r}")
    if not math.isfinite(value):
        raise ParamError(f"must be a finite number, got {value!r}")
    if p.kind in ("int", "bool"):
        if value != int(value):
            raise ParamError(f"must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
    if not p.min <= value <= p.max:
        raise ParamError(f"must be within {p.min:g}..{p.max:g}{' ' + p.units if p.units else ''}, got {value:g}")
    return bool(value) if p.kind == "bool" else value


def _get(cfg, key: str):
    obj = cfg
    *path, last = key.split(".")
    for part in path:
        obj = getattr(obj, part)
    return obj, last


def config_value(cfg, p: ParamDef) -> Any:
    obj, last = _get(cfg, p.config)
    return getattr(obj, last)


def validate_config(cfg, where: str, error: Callable[[str], Exception]) -> None:
    """Every tabled configuration value within its row's kind and range (raises ``error(message)``)."""
    for p in PARAMS:
        try:
            check_value(p, config_value(cfg, p))
        except ParamError as exc:
            raise error(f"{where}: {p.config}: {exc}") from None


INT_TYPES = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}   # MAV_PARAM_TYPE_UINT8 .. INT32


def encode_param_value(p: ParamDef, value: Any) -> float:
    """The float that carries ``value`` in PARAM_VALUE (REAL32 for every parameter)."""
    return float(value)


def decode_param_set(p: ParamDef, param_value: float, param_type: int = MAV_PARAM_TYPE_REAL32) -> float:
    """The value a PARAM_SET asks for: the float itself for REAL32; for an integer ``param_type`` the integer
    whose bytes fill the float field (the protocol's byte-wise encoding) — unless those bytes are out of the
    row's range while the float is an integer within it: then the sender C-cast (ArduPilot's convention) and
    the float is meant.  A byte-wise small integer is a denormal float (|x| < 1.2e-38), which nobody C-casts,
    so the two readings never both fit."""
    fmt = INT_TYPES.get(int(param_type))
    if fmt is None:
        return param_value
    raw = struct.pack("<f", param_value)
    as_int = struct.unpack(fmt, raw[:struct.calcsize(fmt)])[0]
    if p.min <= as_int <= p.max:
        return as_int
    return param_value


class ParamStore:
    """The live parameters of one agent over its configuration object.

    ``on_change``: name -> callable(value) run after a value is stored (e.g. the failsafe's new timeout).
    ``armed``: () -> bool, for the disarmed-only rows."""

    def __init__(self, cfg, *, on_change: dict[str, Callable[[Any], None]] | None = None,
                 armed: Callable[[], bool] = lambda: False) -> None:
        self.cfg = cfg
        self.on_change = dict(on_change or {})
        self.armed = armed
        self.names = [p.name for p in PARAMS]
        self.refused = 0

    def __contains__(self, name: str) -> bool:
        return name in BY_NAME

    def get(self, name: str) -> Any:
        return config_value(self.cfg, BY_NAME[name])

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: Any) -> None:
        """Store ``value`` or raise :class:`ParamError` (the value unchanged)."""
        p = BY_NAME[name]
        try:
            if p.read_only:
                raise ParamError("read-only")
            if p.disarmed_only and self.armed():
                raise ParamError("changes only while disarmed")
            v = check_value(p, value)
        except ParamError:
            self.refused += 1
            raise
        obj, last = _get(self.cfg, p.config)
        setattr(obj, last, v)
        fn = self.on_change.get(name)
        if fn is not None:
            fn(v)


def format_table() -> str:
    """The table as text (``hover-vehicle --list-params``)."""
    rows = [("name", "kind", "default", "min", "max", "units", "access", "config key", "description")]
    for p in PARAMS:
        access = "read-only" if p.read_only else ("disarmed" if p.disarmed_only else "any time")
        rows.append((p.name, p.kind, f"{p.default:g}", f"{p.min:g}",
                     f"{p.max:g}", p.units or "-", access, p.config, p.description))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    lines = []
    for r in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])
    return "\n".join(lines)


def markdown_table() -> str:
    """The table for docs/raspberry-pi.md (a test checks the doc holds it)."""
    out = ["| name | kind | default | range | units | changes | config key | what it does |",
           "|---|---|---|---|---|---|---|---|"]
    for p in PARAMS:
        access = "read-only" if p.read_only else ("while disarmed" if p.disarmed_only else "any time")
        out.append(f"| `{p.name}` | {p.kind} | {p.default:g} | "
                   f"{p.min:g}..{p.max:g} | {p.units or '-'} | {access} | `{p.config}` | {p.description} |")
    return "\n".join(out)
