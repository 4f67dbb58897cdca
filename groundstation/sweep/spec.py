"""Sweep definitions: a TOML file (``missions/sweeps/NAME.toml``) that names a mission, its grid and seeds, for
``hover-gs sweep missions/sweeps/NAME.toml`` (or ``--spec FILE``, or the bare ``NAME``)::

    name = "delay_compensation"          # optional: names the output folder and sweep.md (default: the file's)
    description = "..."                  # optional: the first line of sweep.md
    mission = "zero_velocity"            # required: a mission file beside this one or a shipped mission name,
                                         # an array of them, or "*" (every shipped mission, as sim --all)
    seeds = "1-3"                        # optional: "1-10" / "1,3,5", an integer or an array of integers
    figures = "delay_compensation"       # optional: a study figure set (groundstation/sweep/figures.py)
    metrics = ["figures.t_below_2pct_s"] # optional: the columns of sweep.md (sweep.csv keys)

    [fixed]                              # optional: settings of every run (parameter names as for --set)
    link_profile = "f2m-f2m-22k"

    [set]                                # the axes, in order (the last varies fastest); each an array of
    delay_compensation = [false, true]   # values, or of tables: a linked axis whose every entry sets several
    gains = [{k1 = 1, k2 = 2.5}, {k1 = 4, k2 = 10}]   # parameters together ("label" names an entry)
    start = [{label = "rest", initial = {vx = 0.0, vy = 0.0, omega = 0.0}}]   # nested tables: dotted names

Every error is one line, ``FILE: FIELD: reason`` (exit 2); the grid it makes is then validated point by point
through the mission loader like a ``--set`` grid.
"""
from __future__ import annotations

import os
import tomllib
from pathlib import Path

from . import grid as g
from .run import Sweep

SPEC_KEYS = {"name", "description", "mission", "seeds", "figures", "metrics", "fixed", "set"}
SWEEPS_DIR = "sweeps"


def sweeps_dir() -> Path:
    from ..mission import missions_dir

    return missions_dir() / SWEEPS_DIR


def find_spec(name_or_path: str | os.PathLike) -> Path | None:
    """A sweep definition given as a path, or a bare name in ``missions/sweeps/``; None if neither."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    for cand in (sweeps_dir() / p, sweeps_dir() / f"{p}.toml"):
        if cand.is_file():
            return cand
    return None


def is_spec(arg: str) -> bool:
    """Whether ``hover-gs sweep ARG`` names a sweep definition (a TOML file with ``mission`` and no
    ``[[phase]]``, or a name found only in ``missions/sweeps/``) rather than a mission."""
    p = Path(arg)
    if p.is_file():
        try:
            with open(p, "rb") as fh:
                doc = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError, RecursionError):
            return False          # the mission loader gives the error
        return "mission" in doc and "phase" not in doc
    from ..errors import UserError
    from ..mission import find_mission

    try:
        find_mission(arg)
        return False
    except UserError:
        return find_spec(arg) is not None


class _Fail:
    def __init__(self, path: Path) -> None:
        self.path = path

    def __call__(self, field: str | None, reason: str):
        where = f"{self.path}: {field}: " if field else f"{self.path}: "
        raise g.GridError(" ".join((where + reason).split()))


def _flat(table: dict, prefix: str = "") -> dict:
    """``{"initial": {"vx": 1}}`` -> ``{"initial.vx": 1}`` (``label`` stays a key of its own)."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and v:
            out.update(_flat(v, key))
        else:
            out[key] = v
    return out


def load_spec(path: str | os.PathLike, *, extra_sets: list[str] = (), seeds: str | None = None) -> Sweep:
    """Read and check a sweep definition (``extra_sets``: more ``--set`` axes; ``seeds``: ``--seeds``, which
    replaces the file's)."""
    from ..errors import UserError
    from ..mission import _kind, find_mission, read_mission_doc

    found = find_spec(path)
    if found is None:
        raise g.GridError(f"{path}: no such sweep definition (a file, or a name in {sweeps_dir()})")
    path = found
    fail = _Fail(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        fail(None, f"TOML syntax error: {exc}")
    except UnicodeDecodeError:
        fail(None, "not a UTF-8 text file; TOML files are UTF-8")
    except RecursionError:
        fail(None, "TOML nested too deeply to read")
    except OSError as exc:
        fail(None, f"cannot read: {exc.strerror or exc}")
    for k in doc:
        if k not in SPEC_KEYS:
            fail(k, f"unknown key (expected one of: {', '.join(sorted(SPEC_KEYS))})")

    def string(key, required=False):
        v = doc.get(key)
        if v is None:
            if required:
                fail(key, "missing (a string)")
            return None
        if not isinstance(v, str) or not v.strip():
            fail(key, f"must be a non-empty string, got {_kind(v)} {v!r}")
        return v

    name = string("name") or path.stem
    if any(c in name for c in "/\\") or name.startswith(".") or not name.isprintable() or len(name) > 100:
        fail("name", f"must be a plain folder name, got {name!r}")
    description = string("description") or ""
    refs = doc.get("mission")
    if refs == "*":          # every shipped mission, as `hover-gs sim --all` flies them
        from ..mission import list_missions

        refs = [str(p) for p in list_missions()]
    elif isinstance(refs, str) or refs is None:
        refs = [string("mission", required=True)]
    elif not (isinstance(refs, list) and refs and all(isinstance(r, str) and r.strip() for r in refs)):
        fail("mission", f'must be a mission (file or shipped name), an array of them or "*", got {_kind(refs)}')
    if len(set(refs)) != len(refs):
        fail("mission", "names a mission twice")
    mission_docs = []
    for ref in refs:
        beside = path.parent / ref
        try:
            mission_path = beside if beside.is_file() else find_mission(ref)
        except UserError as exc:
            fail("mission", str(exc))
        mission_docs.append((mission_path, read_mission_doc(mission_path)))

    figures = string("figures")
    if figures is not None:
        from .figures import FIGURE_SETS

        if figures not in FIGURE_SETS:
            fail("figures", f"unknown figure set {figures!r} (known: {', '.join(FIGURE_SETS)})")
    metrics = doc.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) and m for m in metrics):
        fail("metrics", "must be an array of sweep.csv keys (strings)")

    seed_list = None
    raw = doc.get("seeds")
    try:
        if seeds is not None:
            seed_list = g.parse_seeds(seeds)
        elif raw is not None:
            if isinstance(raw, str):
                seed_list = g.parse_seeds(raw, "seeds")
            elif isinstance(raw, int) and not isinstance(raw, bool):
                seed_list = g.parse_seeds(str(raw), "seeds") if raw >= 0 else fail("seeds", f"must be >= 0, got {raw}")
            elif isinstance(raw, list) and raw and all(isinstance(s, int) and not isinstance(s, bool) for s in raw):
                if any(s < 0 for s in raw):
                    fail("seeds", f"must be integers >= 0, got {raw}")
                seed_list = g.parse_seeds(",".join(map(str, raw)), "seeds")
            else:
                fail("seeds", f'must be a string like "1-10", an integer or an array of integers, got {_kind(raw)}')
    except g.GridError as exc:
        if seeds is not None:
            raise
        fail(None, str(exc))

    fixed = doc.get("fixed", {})
    if not isinstance(fixed, dict):
        fail("fixed", f"must be a table of settings, got {_kind(fixed)}")
    fixed = _flat(fixed)
    docs = []
    for mission_path, mission_doc in mission_docs:
        try:
            for k in fixed:
                g.check_name(k, f"fixed.{k}")
                g.targets(k, mission_doc)
            docs.append((mission_path, g.apply(mission_doc, fixed)))
        except g.GridError as exc:
            fail("fixed", f"{exc}{f' (in {mission_path})' if len(mission_docs) > 1 else ''}")

    sets = doc.get("set", {})
    if not isinstance(sets, dict):
        fail("set", f"must be a table of axes, got {_kind(sets)}")
    axes = [_axis(fail, k, v, [d for _, d in docs]) for k, v in sets.items()]
    axes += [g.parse_set(s) for s in extra_sets]
    (first_path, first_doc), more = docs[0], docs[1:]
    return Sweep(first_path, first_doc, axes, seed_list, figures, list(metrics), name, description, more)


def _axis(fail, key: str, values, mission_docs: list) -> g.Axis:
    where = f"set.{key}"
    if not isinstance(values, list) or not values:
        fail(where, "must be a non-empty array of values (or of tables for parameters set together)")
    try:
        if not all(isinstance(v, dict) for v in values):
            if any(isinstance(v, dict) for v in values):
                fail(where, "mixes tables and plain values")
            g.check_name(key, where)
            for d in mission_docs:
                g.targets(key, d)
            return g.make_axis(key, values, where)
        settings, labels = [], []
        keys = None
        for i, entry in enumerate(values):
            flat = _flat(entry)
            label = flat.pop("label", None)
            if not flat:
                fail(f"{where}[{i}]", "sets nothing")
            if keys is None:
                keys = set(flat)
            elif set(flat) != keys:
                fail(f"{where}[{i}]", f"must set the same parameters as the first entry ({', '.join(sorted(keys))})")
            for k in flat:
                g.check_name(k, f"{where}[{i}].{k}")
                for d in mission_docs:
                    g.targets(k, d)
            if label is None:
                label = " ".join(f"{k}={v}" for k, v in flat.items())
            elif not isinstance(label, (str, int, float)) or isinstance(label, bool):
                fail(f"{where}[{i}].label", "must be a string or a number")
            if label in labels:
                fail(f"{where}[{i}].label", f"{label!r} given twice")
            settings.append(flat)
            labels.append(label)
        return g.Axis(key, tuple(settings), tuple(labels))
    except g.GridError as exc:
        msg = str(exc)
        if msg.startswith(str(fail.path)):
            raise
        fail(None, msg)
