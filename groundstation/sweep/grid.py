"""The grid of a sweep: axes, seeds, what each parameter name sets in a mission, and the validated points.

A *parameter name* is one of

* a setting of ``hover-gs sim``'s options: ``link_profile``, ``delay_compensation`` (``on``/``off`` or
  ``true``/``false``), ``alloc_direction`` (or ``allocation_direction``), ``estimator``, ``fidelity``,
  ``duration``;
* a dotted path into the mission file's tables: ``initial.vx``, ``vehicle.motor.time_constant_s`` (a truth override),
  ``control.ins.gyro_compensation``, ``room.origin.lat_deg``, ``link.profile``, ...;
* ``phase[i].NAME`` (or ``phase[i].real.NAME``): a law parameter of one phase;
* a bare law parameter (``k1``, ``omega``, ``tolerance_deg``): set in every phase whose law has it (and in that
  phase's ``[phase.real]`` table when the table sets it too, so that the value holds at both fidelities).

Values on the command line are TOML literals (``1``, ``2.5``, ``true``, ``"x"``, ``[1, 2]``); anything that is
not one is a string (``f2m-f2m-22k``, ``smooth``).  Each grid point's document goes through the mission loader
(:func:`groundstation.mission.mission_from_doc`), the validation a mission file gets, before any run starts.
"""
from __future__ import annotations

import copy
import itertools
import re
import tomllib
from dataclasses import dataclass

from ..errors import UserError

# name -> dotted path in the mission document (the names of `hover-gs sim`'s options)
ALIASES = {
    "link_profile": "link.profile",
    "delay_compensation": "control.delay_compensation",
    "alloc_direction": "control.allocation_direction",
    "allocation_direction": "control.allocation_direction",
    "estimator": "control.estimator",
}
TOP_SCALARS = ("duration", "fidelity", "description")
TABLES = ("initial", "vehicle", "room", "link", "control")
NOT_SETTABLE = {"seed": "give the seeds with --seeds (a spec's `seeds`)", "name": "the mission's name is its own",
                "phase": "name a law parameter (k1) or phase[i].NAME", "thesis": "the thesis's figures are not a setting"}
MAX_RUNS = 100_000
_PHASE = re.compile(r"^phase\[(\d+)\]\.(real\.)?([A-Za-z_][A-Za-z0-9_]*)$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class GridError(UserError):
    """A bad ``--set``/``--seeds``/sweep definition: one line, exit 2."""


@dataclass(frozen=True)
class Axis:
    """One axis of the grid: ``name`` (a parameter name, or a linked group's name), and per value the
    settings it makes (``{parameter name: value}``) and its label (the CSV's cell for ``name``)."""

    name: str
    settings: tuple        # tuple of dicts
    labels: tuple          # tuple of str | number | bool

    @property
    def linked(self) -> bool:
        return any(set(s) != {self.name} for s in self.settings)


@dataclass(frozen=True)
class Point:
    """One grid point: its index, the label of each axis (``{axis: label}``) and the settings it makes."""

    index: int
    labels: dict
    settings: dict


# -- parsing ---------------------------------------------------------------------------------------------------
def parse_value(text: str):
    """A command-line value: a TOML literal, else the text itself as a string."""
    t = text.strip()
    if not t:
        raise GridError("empty value")
    try:
        return tomllib.loads(f"v = {t}")["v"]
    except tomllib.TOMLDecodeError:
        return t


def split_values(text: str) -> list[str]:
    """``"1,2,[3,4]"`` -> ``["1", "2", "[3,4]"]``: commas inside brackets or quotes do not split."""
    out, cur, depth, quote = [], [], 0, None
    for c in text:
        if quote:
            cur.append(c)
            if c == quote:
                quote = None
            continue
        if c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            out.append("".join(cur))
            cur = []
            continue
        cur.append(c)
    out.append("".join(cur))
    return out


def parse_set(text: str) -> Axis:
    """``--set NAME=V1,V2,...`` -> an :class:`Axis` (values as TOML literals or strings)."""
    name, eq, values = text.partition("=")
    name = name.strip()
    if not eq or not name:
        raise GridError(f"--set {text!r}: expected NAME=VALUE[,VALUE...], e.g. k1=1,2,4")
    check_name(name, f"--set {name}")
    vals = []
    for v in split_values(values):
        try:
            vals.append(parse_value(v))
        except GridError as exc:
            raise GridError(f"--set {name}: {exc} in {values!r}") from None
    return make_axis(name, vals, f"--set {name}")


def check_name(name: str, where: str) -> None:
    if not (_NAME.match(name) or _PHASE.match(name)):
        raise GridError(f"{where}: not a parameter name (a law parameter such as k1, a setting such as "
                        f"link_profile, a path such as initial.vx, or phase[i].NAME)")
    head = name.split(".")[0]
    if head in NOT_SETTABLE:
        raise GridError(f"{where}: {NOT_SETTABLE[head]}")


def make_axis(name: str, values: list, where: str) -> Axis:
    if not values:
        raise GridError(f"{where}: no values")
    seen = []
    for v in values:
        if v in seen and type(v) is type(seen[seen.index(v)]):
            raise GridError(f"{where}: value {v!r} given twice")
        seen.append(v)
    return Axis(name, tuple({name: v} for v in values), tuple(values))


def parse_seeds(text: str, where: str = "--seeds") -> list[int]:
    """``"1-10"``, ``"1,2,5"``, ``"1-3,7"`` -> the seeds in order (each an integer >= 0, none twice)."""
    out: list[int] = []
    for part in str(text).split(","):
        p = part.strip()
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)|(\d+)", p)
        if not m:
            raise GridError(f"{where}: {p!r} is not a seed (an integer >= 0) or a range LO-HI, in {text!r}")
        if m.group(3) is not None:
            lo = hi = int(m.group(3))
        else:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise GridError(f"{where}: range {p!r} runs backwards")
        if hi - lo + len(out) >= MAX_RUNS:
            raise GridError(f"{where}: more than {MAX_RUNS} seeds")
        for s in range(lo, hi + 1):
            if s in out:
                raise GridError(f"{where}: seed {s} given twice")
            out.append(s)
    return out


def format_seeds(seeds: list[int]) -> str:
    """The inverse of :func:`parse_seeds`: runs of consecutive seeds as ``LO-HI``."""
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ",".join(parts)


# -- the grid --------------------------------------------------------------------------------------------------
def points(axes: list[Axis]) -> list[Point]:
    """The cartesian product of the axes, in order (the last axis varies fastest)."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise GridError(f"--set {dup}: given twice")
    params = [p for a in axes for p in {k for s in a.settings for k in s}]
    if len(set(params)) != len(params):
        dup = next(n for n in params if params.count(n) > 1)
        raise GridError(f"{dup}: set by two axes")
    n = 1
    for a in axes:
        n *= len(a.settings)
    if n > MAX_RUNS:
        raise GridError(f"the grid has {n} points, more than {MAX_RUNS}")
    out = []
    for i, combo in enumerate(itertools.product(*(range(len(a.settings)) for a in axes))):
        labels, settings = {}, {}
        for a, k in zip(axes, combo):
            labels[a.name] = a.labels[k]
            settings.update(a.settings[k])
        out.append(Point(i, labels, settings))
    return out


def law_parameters() -> dict:
    """{law name: its parameter names} from the laws' specs (groundstation/control/registry.py)."""
    from ..control.registry import LAWS

    return {spec.name: spec.all_names() for spec in LAWS}


def targets(name: str, doc: dict) -> list[tuple]:
    """Where ``name`` goes in the mission document ``doc``: a list of key paths (tuples of keys and phase
    indices).  Raises :class:`GridError` for a name that sets nothing in this mission."""
    name = ALIASES.get(name, name)
    m = _PHASE.match(name)
    phases = doc.get("phase") if isinstance(doc.get("phase"), list) else []
    if m:
        i, real, key = int(m.group(1)), bool(m.group(2)), m.group(3)
        if i >= len(phases):
            raise GridError(f"{name}: the mission has {len(phases)} phase(s), numbered from 0")
        return [("phase", i, "real", key)] if real else _phase_targets(phases, i, key)
    head = name.split(".")[0]
    if head in TOP_SCALARS and "." not in name:
        return [(name,)]
    if head in TABLES:
        if "." not in name:
            raise GridError(f"{name}: a table; name one of its keys ({name}.KEY)")
        return [tuple(name.split("."))]
    if "." in name:
        raise GridError(f"{name}: not a mission key (tables: {', '.join(TABLES)})")
    specs = law_parameters()
    hits = [t for i, p in enumerate(phases) if isinstance(p, dict) and name in specs.get(p.get("law"), {})
            for t in _phase_targets(phases, i, name)]
    if not hits:
        laws = sorted({p.get("law") for p in phases if isinstance(p, dict) and p.get("law") in specs})
        own = "; ".join(f"{law}: {', '.join(specs[law])}" for law in laws) or "none"
        raise GridError(f"{name}: not a setting ({', '.join(ALIASES)}, {', '.join(TOP_SCALARS)}), a path "
                        f"({', '.join(t + '.KEY' for t in TABLES)}) or a parameter of this mission's laws ({own})")
    return hits


def _phase_targets(phases: list, i: int, key: str) -> list[tuple]:
    out = [("phase", i, key)]
    real = phases[i].get("real") if isinstance(phases[i], dict) else None
    if isinstance(real, dict) and key in real:
        out.append(("phase", i, "real", key))
    return out


def _value_for(path: tuple, value):
    if path == ("control", "delay_compensation") and value in ("on", "off"):
        return value == "on"
    return value


def apply(doc: dict, settings: dict) -> dict:
    """A copy of the mission document ``doc`` with ``settings`` (``{parameter name: value}``) applied."""
    out = copy.deepcopy(doc)
    for name, value in settings.items():
        for path in targets(name, doc):
            node = out
            for k in path[:-1]:
                if isinstance(node, list):
                    node = node[k]
                    continue
                nxt = node.get(k)
                if nxt is None:
                    nxt = node[k] = {}
                elif not isinstance(nxt, (dict, list)):
                    raise GridError(f"{name}: {'.'.join(map(str, path[:-1]))} is not a table in the mission")
                node = nxt
            node[path[-1]] = copy.deepcopy(_value_for(path, value))
    return out


@dataclass
class Task:
    """One run: grid point ``point`` at ``seed``; ``doc`` is its mission document (seed set), ``path`` the
    mission file it stands for.  Plain data: it crosses to worker processes and cluster workers."""

    run: int
    point: int
    seed: int
    doc: dict
    path: str
    labels: dict
    settings: dict
    out: str | None = None          # the run's own output folder (--keep-runs), else a temporary one
    figures: str | None = None      # a figure set of groundstation.sweep.figures
    plots: bool = False


def validated_tasks(missions: list, axes: list[Axis], seeds: list[int], *, figures: str | None = None) -> tuple:
    """Every grid point's mission validated (through :func:`groundstation.mission.mission_from_doc`, the
    preflight of the emulated vehicle too), then the tasks point x seed.  ``missions``: (path, document) pairs,
    the grid on each in turn.  Returns (points, tasks, missions by point index).  Nothing runs and nothing is
    written before all of them pass."""
    from ..mission import mission_from_doc
    from ..runs.driver import RunOptions, preflight_vehicle

    grid = points(axes)
    if len(missions) * len(grid) * len(seeds) > MAX_RUNS:
        raise GridError(f"{len(missions) * len(grid)} points x {len(seeds)} seeds is more than {MAX_RUNS} runs")
    pts, docs, loaded, preflown = [], {}, {}, set()
    for path, doc in missions:
        name = doc.get("name") if isinstance(doc, dict) else None
        for q in grid:
            p = Point(len(pts), ({"mission": name, **q.labels} if len(missions) > 1 else dict(q.labels)),
                      dict(q.settings))
            try:
                d = apply(doc, p.settings)
                m = mission_from_doc(d, path)
                key = repr((m.fidelity, sorted(m.vehicle_overrides.items()), str(m.vehicle_path)))
                if key not in preflown:
                    preflight_vehicle(m, RunOptions())
                    preflown.add(key)
            except UserError as exc:
                raise GridError(f"--set {describe(p.settings)}: {exc}") from None
            pts.append(p)
            docs[p.index] = (d, str(path))
            loaded[p.index] = m
    tasks = []
    for p in pts:
        d, path = docs[p.index]
        for s in seeds:
            tasks.append(Task(run=len(tasks), point=p.index, seed=int(s), doc=dict(d, seed=int(s)), path=path,
                              labels=dict(p.labels), settings=dict(p.settings), figures=figures))
    return pts, tasks, loaded


def point_tasks(path, doc: dict, entries, *, figures: str | None = None) -> list[Task]:
    """Tasks for a list of runs rather than a grid (a study script's jobs): ``entries`` are (settings, seed,
    labels) triples; each distinct settings validated once, as :func:`validated_tasks` does."""
    from ..mission import mission_from_doc

    docs, tasks = {}, []
    for settings, seed, labels in entries:
        key = repr(sorted(settings.items()))
        if key not in docs:
            try:
                d = apply(doc, settings)
                mission_from_doc(d, path)
            except UserError as exc:
                raise GridError(f"--set {describe(settings)}: {exc}") from None
            docs[key] = (len(docs), d)
        point, d = docs[key]
        tasks.append(Task(run=len(tasks), point=point, seed=int(seed), doc=dict(d, seed=int(seed)), path=str(path),
                          labels=dict(labels), settings=dict(settings), figures=figures))
    return tasks


def describe(settings: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in settings.items()) or "(the mission as it is)"
