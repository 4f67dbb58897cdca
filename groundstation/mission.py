"""Mission files: schema, loader and the errors a user sees (issue 7; documented in ``docs/missions.md``).

A mission is a TOML file (read with :mod:`tomllib`)::

    name = "zero_velocity"          # required, str
    duration = 20.0                 # required, s, > 0
    fidelity = "real"               # "ideal" | "real" (default "real")
    seed = 0                        # int >= 0 (default 0)
    [initial]                       # required: x, y (m), theta (rad), vx, vy (m/s, body), omega (rad/s)
    [vehicle]                       # optional: file = "vehicles/hoverdemon.toml"; other tables = truth overrides
    [vehicle.belief]                # optional: tables overriding the file's for the ground station's belief
    [room]                          # optional: file = "rooms/lab.toml" or the keys of missions/rooms/lab.toml
    [room.origin]                   # optional: lat_deg, lon_deg, alt_m, x_heading_deg (default 0, 0, 0, 0)
    [link]                          # optional: profile = "<links.profiles name>"
    [control]                       # optional: delay_compensation, estimator, ins
    [thesis]                        # optional: the thesis's figures for this experiment (report.md)
    [[phase]]                       # one or more, in order: law, its parameters, until = <s> | "end"
    [phase.real]                    # optional: parameters that replace the phase's own at real fidelity

:func:`load_mission` turns a file into a :class:`Mission` or raises :class:`~groundstation.errors.MissionError`
(one line: file, field, reason) for any bad input: TOML syntax, unknown or missing keys, wrong types, values out
of range, and (through the control registry) unknown laws, bad law parameters and violated stability conditions
of thesis ch. 2.

Per-fidelity parameters: a ``[phase.real]`` table under a ``[[phase]]`` holds law parameters that replace the
phase's own when the run is at real fidelity (the thesis's simulator parameters stay the phase's own, for the
ideal model; see docs/missions.md).  Both sets are validated at load; :attr:`Mission.phases` is the set of the
mission's ``fidelity``, and ``dataclasses.replace(mission, fidelity=...)`` (``--fidelity``) switches to the
other set.  Missions without a ``[phase.real]`` load exactly as before.
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import groundstation

from .errors import MissionError, UserError, one_line

FIDELITIES = ("ideal", "real")
ESTIMATORS = ("thesis", "range_ekf")
DEFAULT_VEHICLE = "vehicles/hoverdemon.toml"
DEFAULT_ROOM = "rooms/lab.toml"
INITIAL_KEYS = ("x", "y", "theta", "vx", "vy", "omega")
TOP_KEYS = {"name", "description", "duration", "fidelity", "seed", "initial", "vehicle", "room", "link",
            "control", "thesis", "phase"}
CONTROL_KEYS = {"delay_compensation", "estimator", "ins", "allocation_direction"}
ALLOCATION_DIRECTIONS = ("best", "hysteresis", "scaled")   # control/allocation.py DIRECTIONS
LINK_KEYS = {"profile"}
# Sub-folders of missions/ that hold data, not missions.
_DATA_DIRS = {"vehicles", "rooms", "calibration"}
# Per-fidelity parameter tables inside a [[phase]] (only "real": the phase's own parameters are the ideal ones).
PHASE_FIDELITY_KEYS = ("real",)
# The default demo duplicates this mission (issue 7: the §6.1.6 second scenario); --all skips it.
DEFAULT_ALIAS_OF = "heading_rest_smooth"


@dataclass(frozen=True)
class Phase:
    """One ``[[phase]]``: ``law`` with its normalised ``params`` (from the control registry), active until
    mission time ``until`` (s) or ``"end"``; ``warnings`` are the registry's non-fatal remarks (e.g. a k2 below
    P̄x/d in law 2.24, Table 6.2)."""

    law: str
    params: dict
    until: float | str
    index: int = 0
    warnings: tuple = ()
    overridden: tuple = ()         # parameter names a [phase.real] table replaced (real-fidelity set only)


@dataclass
class Mission:
    name: str
    duration: float
    fidelity: str
    seed: int
    initial: dict
    vehicle: dict                  # the parsed vehicle file: the ground station's belief
    vehicle_path: Path
    vehicle_overrides: dict        # the mission's [vehicle] tables but `file` and `belief`: the emulator's truth
    room: dict                     # the beacon layout (keys of missions/rooms/lab.toml)
    link_profile: str | None
    control: dict                  # delay_compensation (bool), estimator (str), ins (dict | None)
    phases: list
    thesis: dict
    path: Path
    description: str = ""
    room_path: Path | None = None
    warnings: list = field(default_factory=list)
    # {"ideal": [...], "real": [...]} when some phase has a [phase.real] table, else empty
    phase_sets: dict = field(default_factory=dict)
    # [room] origin: where the room is on Earth (ROOM_ORIGIN_KEYS; defaults filled in) for GLOBAL_POSITION_INT
    room_origin: dict = field(default_factory=lambda: dict(ROOM_ORIGIN_DEFAULTS))
    # [vehicle.belief]: the tables that replaced the file's keys in ``vehicle`` (already merged there)
    vehicle_belief: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        # ``phases`` follows ``fidelity``: dataclasses.replace(m, fidelity=f) hands over the other fidelity's
        # set object, which is swapped for f's; phases set explicitly (not one of the sets) are kept.
        if self.phase_sets and any(self.phases is ps for ps in self.phase_sets.values()):
            self.phases = self.phase_sets.get(self.fidelity, self.phase_sets["ideal"])

    def phase_windows(self) -> list[tuple[float, float]]:
        """(start, end) mission times of each phase, "end" resolved to the duration."""
        out, t0 = [], 0.0
        for p in self.phases:
            t1 = self.duration if p.until == "end" else min(float(p.until), self.duration)
            out.append((t0, t1))
            t0 = t1
        return out

    def phase_index_at(self, t: float) -> int:
        for i, (_, t1) in enumerate(self.phase_windows()):
            if t < t1:
                return i
        return len(self.phases) - 1


# -- locating missions -------------------------------------------------------------------------------------
def missions_dir() -> Path:
    """``$HOVER_MISSIONS`` or the ``missions/`` folder beside the ``groundstation`` package."""
    env = os.environ.get("HOVER_MISSIONS")
    if env:
        return Path(env)
    return Path(groundstation.__file__).resolve().parents[1] / "missions"


def list_missions(include_default: bool = False) -> list[Path]:
    """The shipped mission files (sorted by name).  ``default.toml`` duplicates
    :data:`DEFAULT_ALIAS_OF` and is left out unless ``include_default``."""
    d = missions_dir()
    paths = sorted(p for p in d.glob("*.toml") if p.is_file())
    if not include_default:
        paths = [p for p in paths if p.stem != "default"]
    return paths


def find_mission(name_or_path: str | os.PathLike) -> Path:
    """A mission file given as a path, or a bare name looked up in :func:`missions_dir`."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    d = missions_dir()
    for cand in (d / p, d / f"{p}.toml"):
        if cand.is_file() and cand.parent.name not in _DATA_DIRS:
            return cand
    names = ", ".join(q.stem for q in list_missions(include_default=True)) or "none"
    raise UserError(f"{name_or_path}: no such mission file or shipped mission (shipped: {names})")


# -- small typed readers -------------------------------------------------------------------------------------
class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, field_: str | None, reason: str):
        raise MissionError(self.path, None if field_ is None else one_line(field_), one_line(reason))

    def number(self, table: dict, key: str, where: str, *, required=True, default=None,
               lo=None, hi=None, lo_open=False) -> float | None:
        f = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.fail(f, "missing (a number)")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f, f"must be a number, got {_kind(v)} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(f, f"must be finite, got {v}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            self.fail(f, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            self.fail(f, f"must be <= {hi:g}, got {v:g}")
        return v

    def string(self, table: dict, key: str, where: str, *, required=True, default=None, choices=None):
        f = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                self.fail(f, "missing (a string)")
            return default
        v = table[key]
        if not isinstance(v, str):
            self.fail(f, f"must be a string, got {_kind(v)} {v!r}")
        if choices is not None and v not in choices:
            self.fail(f, f"must be one of {', '.join(map(repr, choices))}, got {v!r}")
        return v

    def table(self, doc: dict, key: str, where: str = "", *, required=False) -> dict | None:
        f = f"{where}.{key}" if where else key
        if key not in doc:
            if required:
                self.fail(f, "missing table")
            return None
        v = doc[key]
        if not isinstance(v, dict):
            self.fail(f, f"must be a table, got {_kind(v)}")
        return v

    def no_extra(self, table: dict, allowed, where: str) -> None:
        for k in table:
            if k not in allowed:
                f = f"{where}.{k}" if where else k
                self.fail(f, f"unknown key (expected one of: {', '.join(sorted(allowed))})")


def _kind(v: Any) -> str:
    return {bool: "boolean", int: "integer", float: "number", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def _read_toml(path: Path, reader: _Reader | None = None, field_: str | None = None) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(path, field_, f"TOML syntax error: {exc}") from None
    except UnicodeDecodeError as exc:   # a binary or Latin-1 file: TOML is UTF-8
        raise MissionError(path, field_, f"not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at offset "
                                         f"{exc.start}); TOML files are UTF-8") from None
    except RecursionError:              # tomllib recurses once per nesting level of arrays and tables
        raise MissionError(path, field_, "TOML nested too deeply to read") from None
    except OSError as exc:
        if reader is not None:
            reader.fail(field_, f"cannot read {path}: {exc.strerror or exc}")
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _resolve_data_file(mission_path: Path, rel: str) -> Path | None:
    """A data file named in a mission: relative to the mission file, then to :func:`missions_dir`."""
    p = Path(rel)
    if p.is_absolute():
        return p if p.is_file() else None
    for base in (mission_path.parent, missions_dir()):
        cand = (base / p)
        if cand.is_file():
            return cand.resolve()
    return None


# -- the loader ---------------------------------------------------------------------------------------------
def load_mission(path: str | os.PathLike) -> Mission:
    """Read and validate a mission file.  Raises :class:`MissionError` (file, field, reason) on bad input."""
    path = Path(path)
    return mission_from_doc(_read_toml(path), path)


def read_mission_doc(path: str | os.PathLike) -> dict:
    """A mission file's TOML document as read (syntax errors as :class:`MissionError`), not yet validated."""
    return _read_toml(Path(path))


def mission_from_doc(doc: dict, path: str | os.PathLike) -> Mission:
    """Validate a mission document as :func:`load_mission` does a file; ``path`` is the file it stands for
    (errors name it; data files named in it are found beside it).  ``hover-gs sweep`` changes a mission's
    document and loads each grid point through here."""
    path = Path(path)
    r = _Reader(path)
    if not isinstance(doc, dict):
        r.fail(None, "not a table of mission keys")
    r.no_extra(doc, TOP_KEYS, "")

    name = r.string(doc, "name", "")
    _check_name(r, name)
    description = r.string(doc, "description", "", required=False, default="")
    duration = r.number(doc, "duration", "", lo=0.0, lo_open=True, hi=3600.0)
    fidelity = r.string(doc, "fidelity", "", required=False, default="real", choices=FIDELITIES)
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        r.fail("seed", f"must be an integer, got {_kind(seed)} {seed!r}")
    if seed < 0:
        r.fail("seed", f"must be >= 0, got {seed}")

    initial = _load_initial(r, doc)
    vehicle, vehicle_path, overrides, belief = _load_vehicle(r, doc, path)
    room, room_path = _load_room(r, doc, path)
    room_origin = _load_room_origin(r, doc.get("room") if isinstance(doc.get("room"), dict) else None)
    link_profile = _load_link(r, doc)
    control = _load_control(r, doc)
    thesis = _load_thesis(r, doc)
    phases, real_phases = _load_phases(r, doc, vehicle, duration)
    phase_sets = {"ideal": phases, "real": real_phases} if real_phases is not None else {}
    chosen = phase_sets.get(fidelity, phases)
    warnings = [f"phase[{p.index}]: {w}" for p in chosen for w in p.warnings]
    return Mission(
        name=name, duration=duration, fidelity=fidelity, seed=int(seed), initial=initial, vehicle=vehicle,
        vehicle_path=vehicle_path, vehicle_overrides=overrides, room=room, link_profile=link_profile,
        control=control, phases=chosen, thesis=thesis, path=path, description=description,
        room_path=room_path, warnings=warnings, phase_sets=phase_sets, room_origin=room_origin,
        vehicle_belief=belief,
    )


def _check_name(r: _Reader, name: str) -> None:
    """A mission's name names its output folder (``runs/<date-time>-<name>``, ``--out DIR/<name>``): one plain
    folder name, never a path that could lead out of the chosen folder."""
    if not name.strip():
        r.fail("name", "must not be empty")
    bad = sorted({c for c in name if c in "/\\" or ord(c) < 32 or ord(c) == 127})
    if bad:
        shown = ", ".join(repr(c) for c in bad)
        r.fail("name", f"must be a plain folder name (no path separators or control characters), has {shown}")
    if name.strip(".") == "" or name.startswith(".") or ".." in name:
        r.fail("name", f"must be a plain folder name, not {name!r} (no leading dot, no '..')")
    if len(name.encode()) > 200:
        r.fail("name", "too long for a folder name (at most 200 bytes)")


def _load_initial(r: _Reader, doc: dict) -> dict:
    t = r.table(doc, "initial", required=True)
    r.no_extra(t, INITIAL_KEYS, "initial")
    limits = {"x": 100.0, "y": 100.0, "theta": 100.0, "vx": 10.0, "vy": 10.0, "omega": 50.0}
    return {k: r.number(t, k, "initial", lo=-limits[k], hi=limits[k]) for k in INITIAL_KEYS}


BODY_KEYS = ("mass_kg", "lever_arm_m", "inertia_kgm2")


def _load_vehicle(r: _Reader, doc: dict, path: Path) -> tuple[dict, Path, dict, dict]:
    """The vehicle file (the ground station's belief, with ``[vehicle.belief]`` merged in), its path, the
    emulator's truth overrides (the other ``[vehicle.SEC]`` tables) and the belief's own tables."""
    t = r.table(doc, "vehicle") or {}
    rel = r.string(t, "file", "vehicle", required=False, default=DEFAULT_VEHICLE)
    vpath = _resolve_data_file(path, rel)
    if vpath is None:
        r.fail("vehicle.file", f"no such vehicle file {rel!r} (looked beside the mission and in {missions_dir()})")
    vehicle = _read_toml(vpath, r, "vehicle.file")
    for sec in ("body",):
        if not isinstance(vehicle.get(sec), dict):
            r.fail("vehicle.file", f"{vpath} has no [{sec}] table")
    body = vehicle["body"]
    for key in BODY_KEYS:
        v = body.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            r.fail("vehicle.file", f"{vpath}: body.{key} must be a positive number")
    overrides: dict = {}
    for sec, val in t.items():
        if sec in ("file", "belief"):
            continue
        where = f"vehicle.{sec}"
        if not isinstance(val, dict):
            r.fail(where, f"must be a table of truth overrides (e.g. [vehicle.{sec}]), got {_kind(val)}")
        _check_vehicle_table(r, where, sec, val, vehicle.get(sec))
        overrides[sec] = dict(val)
    belief = _load_vehicle_belief(r, t.get("belief"), vehicle, vpath)
    for sec, val in belief.items():
        vehicle[sec] = {**vehicle[sec], **val}
    return vehicle, vpath, overrides, belief


def _check_vehicle_table(r: _Reader, where: str, sec: str, val: dict, base) -> None:
    """One ``[vehicle.SEC]`` table against the file's ``[SEC]``: a key the file has keeps its kind (integer and
    number mix), numbers are finite, and the rigid body's numbers are positive, as the file's must be."""
    if sec == "body":
        for key in BODY_KEYS:
            v = val.get(key)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and not (0 < v < math.inf):
                r.fail(f"{where}.{key}", f"must be a positive number, got {v!r}")
    if not isinstance(base, dict):
        return
    for k, v in val.items():
        if k in base and _kind(base[k]) != _kind(v) and not (
                _kind(base[k]) in ("integer", "number") and _kind(v) in ("integer", "number")):
            r.fail(f"{where}.{k}", f"must be {_kind(base[k])} like the vehicle file's, got {_kind(v)}")
        if _kind(v) in ("integer", "number") and not math.isfinite(float(v)):
            r.fail(f"{where}.{k}", "must be finite")


def _load_vehicle_belief(r: _Reader, t, vehicle: dict, vpath: Path) -> dict:
    """``[vehicle.belief.SEC]``: keys of the vehicle file that the ground station believes otherwise (a craft
    built differently from the file, e.g. its Cricket units moved; or a belief error to study).  Only keys the
    file has: the ground station reads nothing else; the truth is the file with the other tables."""
    if t is None:
        return {}
    if not isinstance(t, dict):
        r.fail("vehicle.belief", f"must be a table of tables (e.g. [vehicle.belief.cricket]), got {_kind(t)}")
    out: dict = {}
    for sec, val in t.items():
        where = f"vehicle.belief.{sec}"
        base = vehicle.get(sec)
        if not isinstance(base, dict):
            known = ", ".join(k for k, v in vehicle.items() if isinstance(v, dict))
            r.fail(where, f"{vpath.name} has no [{sec}] table (it has: {known})")
        if not isinstance(val, dict):
            r.fail(where, f"must be a table (e.g. [{where}]), got {_kind(val)}")
        for k in val:
            if k not in base:
                r.fail(f"{where}.{k}", f"{vpath.name} has no {sec}.{k} (it has: {', '.join(base)})")
        _check_vehicle_table(r, where, sec, val, base)
        out[sec] = dict(val)
    return out


ROOM_NUMBER_KEYS = {"beacon_height_m": (0.0, 50.0), "temperature_c": (-40.0, 60.0),
                    "relative_humidity": (0.0, 1.0)}


# [room] origin (its own table beside `file` or the layout keys; not part of the beacon layout the emulator reads):
# latitude, longitude (degrees), altitude above mean sea level (m) of the room frame's origin and the true heading
# of the room's x axis (degrees clockwise from north).  Default: 0, 0, 0, 0 (groundstation/telemetry/
# room_origin.py DEFAULT_ROOM_ORIGIN).
ROOM_ORIGIN_KEYS = {"lat_deg": (-90.0, 90.0), "lon_deg": (-180.0, 180.0), "alt_m": (-1000.0, 10000.0),
                    "x_heading_deg": (-360.0, 360.0)}
ROOM_ORIGIN_DEFAULTS = {k: 0.0 for k in ROOM_ORIGIN_KEYS}


def _load_room_origin(r: _Reader, t: dict | None) -> dict:
    """The ``[room] origin`` table, checked key by key, with the defaults for missing keys."""
    o = r.table(t, "origin", "room") if t is not None else None
    if o is None:
        return dict(ROOM_ORIGIN_DEFAULTS)
    r.no_extra(o, ROOM_ORIGIN_KEYS, "room.origin")
    return {k: r.number(o, k, "room.origin", required=False, default=ROOM_ORIGIN_DEFAULTS[k], lo=lo, hi=hi)
            for k, (lo, hi) in ROOM_ORIGIN_KEYS.items()}


def _load_room(r: _Reader, doc: dict, path: Path) -> tuple[dict, Path | None]:
    t = r.table(doc, "room")
    if t is not None and "origin" in t:
        t = {k: v for k, v in t.items() if k != "origin"} or None
    room_path = None
    if t is None or "file" in t:
        rel = DEFAULT_ROOM if t is None else r.string(t, "file", "room")
        if t is not None and len(t) > 1:
            r.fail("room", "give either `file` or the layout keys, not both")
        room_path = _resolve_data_file(path, rel)
        if room_path is None:
            r.fail("room.file", f"no such room file {rel!r}")
        t = _read_toml(room_path, r, "room.file")
        where = "room.file"
    else:
        where = "room"
    _check_room(r, t, where if room_path is None else "room.file", room_path)
    return dict(t), room_path


def _check_room(r: _Reader, t: dict, where: str, room_path: Path | None) -> None:
    prefix = f"{room_path}: " if room_path else ""

    def fail(key, reason):
        r.fail(where if room_path else f"{where}.{key}", prefix + (f"{key}: {reason}" if room_path else reason))

    beacons = t.get("beacons")
    if not isinstance(beacons, list) or len(beacons) < 3:
        fail("beacons", "must be an array of at least 3 [x, y] beacon positions (m)")
    for i, b in enumerate(beacons):
        if (not isinstance(b, list) or len(b) not in (2, 3)
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in b)):
            fail("beacons", f"entry {i} must be [x, y] numbers (m), got {b!r}")
    for key, (lo, hi) in ROOM_NUMBER_KEYS.items():
        if key in t:
            v = t[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
                fail(key, f"must be a number in [{lo:g}, {hi:g}], got {v!r}")
    if "beacon_height_m" in t and not t["beacon_height_m"] > 0:
        fail("beacon_height_m", "must be > 0")


def _load_link(r: _Reader, doc: dict) -> str | None:
    from links import profiles

    t = r.table(doc, "link")
    if t is None:
        return None
    r.no_extra(t, LINK_KEYS, "link")
    name = r.string(t, "profile", "link", required=False)
    if name is None or name == "none":
        return name
    try:
        profiles.get_profile(name)
    except KeyError as exc:      # its message names the profile and lists the known ones
        r.fail("link.profile", exc.args[0])
    return name


def _load_control(r: _Reader, doc: dict) -> dict:
    t = r.table(doc, "control") or {}
    r.no_extra(t, CONTROL_KEYS, "control")
    dc = t.get("delay_compensation", False)
    if not isinstance(dc, bool):
        r.fail("control.delay_compensation", f"must be true or false, got {_kind(dc)} {dc!r}")
    est = r.string(t, "estimator", "control", required=False, default="thesis", choices=ESTIMATORS)
    ins = t.get("ins")
    if ins is not None and not isinstance(ins, dict):
        r.fail("control.ins", f"must be a table of estimator settings, got {_kind(ins)}")
    if ins:                                     # unknown keys and wrong values here, not mid-flight
        from .ins.config import InsConfigError, merged_config

        try:
            merged_config(ins, est)
        except InsConfigError as exc:
            r.fail(f"control.ins.{exc.key}" if exc.key else "control.ins", exc.reason)
    rule = r.string(t, "allocation_direction", "control", required=False, default=None,
                    choices=ALLOCATION_DIRECTIONS)
    return {"delay_compensation": dc, "estimator": est, "ins": dict(ins) if ins else None,
            "allocation_direction": rule}


def _load_thesis(r: _Reader, doc: dict) -> dict:
    t = r.table(doc, "thesis") or {}

    def check(v, where):
        if isinstance(v, dict):
            for k, x in v.items():
                check(x, f"{where}.{k}")
        elif isinstance(v, list):
            for i, x in enumerate(v):
                check(x, f"{where}[{i}]")
        elif isinstance(v, bool) or not isinstance(v, (int, float, str)):
            r.fail(where, f"must be a number or a string, got {_kind(v)}")
        elif isinstance(v, float) and not math.isfinite(v):
            r.fail(where, "must be finite")

    check(t, "thesis")
    return dict(t)


def _load_phases(r: _Reader, doc: dict, vehicle: dict, duration: float) -> tuple[list[Phase], list[Phase] | None]:
    """The phases as written, and (when some phase has a ``[phase.real]`` table) the real-fidelity set."""
    if "phase" not in doc:
        r.fail("phase", "missing: at least one [[phase]] table with `law` and `until`")
    raw = doc["phase"]
    if not isinstance(raw, list) or not raw or not all(isinstance(p, dict) for p in raw):
        r.fail("phase", "must be an array of tables ([[phase]]), at least one")
    validate, law_names, law_error = _registry()
    phases: list[Phase] = []
    real_phases: list[Phase] = []
    any_real = False
    t_prev = 0.0
    for i, p in enumerate(raw):
        where = f"phase[{i}]"
        law = r.string(p, "law", where)
        if law not in law_names:
            r.fail(f"{where}.law", f"unknown law {law!r} (known: {', '.join(law_names)})")
        if "until" not in p:
            r.fail(f"{where}.until", 'missing (a time in s, or "end")')
        until = p["until"]
        last = i == len(raw) - 1
        if until == "end":
            if not last:
                r.fail(f"{where}.until", '"end" is only allowed on the last phase')
        elif isinstance(until, bool) or not isinstance(until, (int, float)):
            r.fail(f"{where}.until", f'must be a time in s or "end", got {_kind(until)} {until!r}')
        else:
            until = float(until)
            if not (t_prev < until <= duration):
                r.fail(f"{where}.until", f"must be in ({t_prev:g}, {duration:g}] s (after the previous phase, "
                       f"within the duration), got {until:g}")
            if last and until < duration:
                r.fail(f"{where}.until", f'the last phase must run to the end: use "end" or {duration:g}')
            t_prev = until
        params = {k: v for k, v in p.items() if k not in ("law", "until", *PHASE_FIDELITY_KEYS)}
        norm, warnings = _validated(r, validate, law_error, law, params, vehicle, where)
        phases.append(Phase(law=law, params=norm, until=until, index=i, warnings=warnings))
        real = p.get("real")
        if real is None:
            real_phases.append(phases[-1])
            continue
        if not isinstance(real, dict):
            r.fail(f"{where}.real", f"must be a table of the law's parameters at real fidelity ([phase.real]), "
                                    f"got {_kind(real)}")
        for k in real:
            if k in ("law", "until", *PHASE_FIDELITY_KEYS):
                r.fail(f"{where}.real.{k}", "only the law's parameters can differ at real fidelity")
        if not real:
            r.fail(f"{where}.real", "empty: give the parameters that differ at real fidelity, or drop the table")
        any_real = True
        rnorm, rwarnings = _validated(r, validate, law_error, law, {**params, **real}, vehicle, f"{where}.real")
        real_phases.append(Phase(law=law, params=rnorm, until=until, index=i, warnings=rwarnings,
                                 overridden=tuple(real)))
    return phases, (real_phases if any_real else None)


# Bound of a law parameter's magnitude.  The laws' forces (gain x state error, thesis ch. 2) go up the log and
# the forward links in MAVLink float fields (float32, at most 3.4e38): with gains within 1e12 and the errors of a
# hovercraft in a room they stay many orders below that (a gain of 1e38 overflowed HOVER_CONTROL's fields).
LAW_PARAM_LIMIT = 1e12


def _check_magnitudes(r: _Reader, params: dict, where: str) -> None:
    def check(v, f):
        if isinstance(v, dict):
            for k, x in v.items():
                check(x, f"{f}.{k}")
        elif isinstance(v, list):
            for i, x in enumerate(v):
                check(x, f"{f}[{i}]")
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v) or abs(v) > LAW_PARAM_LIMIT:
                r.fail(f, f"must be a finite number within +-{LAW_PARAM_LIMIT:g} (the law's forces go into MAVLink "
                          f"float fields), got {v!r}")

    for k, v in params.items():
        check(v, f"{where}.{k}")


def _validated(r: _Reader, validate, law_error, law: str, params: dict, vehicle: dict, where: str):
    """The registry's normalised parameters and warnings, or the registry's complaint as a MissionError."""
    _check_magnitudes(r, params, where)
    try:
        norm = validate(law, params, vehicle)
    except law_error as exc:
        fld = getattr(exc, "field", None)
        reason = getattr(exc, "reason", None) or str(exc)
        r.fail(f"{where}.{fld}" if fld else where, reason)
    norm = dict(norm)
    warnings = tuple(norm.pop("warnings", ()) or ())
    return norm, warnings


def _registry():
    """(validate_law_params, LAW_NAMES, LawParamError) from the control registry."""
    from .control import registry

    return registry.validate_law_params, tuple(registry.LAW_NAMES), registry.LawParamError
