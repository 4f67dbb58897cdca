"""What a control law is, as data: its parameters (default, unit, check, one-line doc) and the link's law ids.

:class:`Param` is one mission parameter of a law; :class:`Variant` a named parameter set of one law (the
heading law's four); :class:`LawSpec` one law of the mission files — its name, one-line doc, equations, the
parameters, the cross-parameter check, the factory and the HOVER_LAW ids it reports on the link.  The table of
specs is :data:`groundstation.control.registry.LAWS`; validation, the mission docs' parameter table and
:class:`LawId` follow from it (this module has no law in it, so every law module can import :class:`LawId`).

``HOVER_LAW`` is the link's enum (value, name, description); ``links/dialect/hovercraft.xml`` carries the same
entries (the dialect is generated code there; a test checks the XML against this table).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable

HOVER_LAW = (
    (0, "NONE", "No law (actuators idle)."),
    (1, "ZERO_VELOCITY", "Zero velocity, eq. 2.16."),
    (2, "CONSTANT_PX", "Constant forward momentum, eq. 2.24 / 2.29."),
    (3, "CONSTANT_PX_REVERSE", "Constant reverse momentum, eq. 2.30."),
    (4, "CONSTANT_PI", "Constant angular momentum, eq. 2.39."),
    (5, "HEADING", "Hybrid heading stabilisation, section 2.3.3."),
    (6, "GOTO", "Waypoint navigation, section 2.3.1."),
    (7, "MANUAL", "Pilot in the loop (MANUAL_CONTROL)."),
)

LawId = IntEnum("LawId", [(name, value) for value, name, _ in HOVER_LAW], module=__name__)
LawId.__doc__ = "The HOVER_LAW enum of the link (table ``HOVER_LAW``; the dialect XML is checked against it)."

REQUIRED = object()
"""Default of a parameter that must be given."""

KINDS = ("pos", "nonneg", "float", "str", "waypoints")


class LawParamError(ValueError):
    """A law parameter is wrong: ``field`` names it (or the law), ``reason`` says why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


@dataclass(frozen=True)
class Param:
    """One parameter: ``kind`` "pos" (number > 0), "nonneg" (≥ 0), "float" (finite), "str" (one of
    ``choices``) or "waypoints"; ``default`` the value, :data:`REQUIRED`, or None (optional: the law or its
    check derives it, ``default_doc`` says how); ``below``: the value must be < this; ``unit`` as written in
    the docs ("" for none)."""

    name: str
    kind: str
    default: object
    unit: str
    doc: str
    below: float | None = None
    choices: tuple = ()
    default_doc: str = ""

    def __post_init__(self) -> None:
        assert self.kind in KINDS, self.kind

    def check(self, v, where: str | None = None):
        """The value normalised (numbers as float), or :class:`LawParamError` naming the field."""
        f = where or self.name
        if self.kind == "str":
            if not isinstance(v, str):
                raise LawParamError(f, f"must be a string, got {type(v).__name__} {v!r}")
            if self.choices and v not in self.choices:
                raise LawParamError(f, f"must be one of {', '.join(self.choices)}, got {v!r}")
            return v
        if self.kind == "waypoints":
            return _waypoints(f, v)
        x = _number(f, v, self.kind)
        if self.below is not None and not x < self.below:
            raise LawParamError(f, f"must be < {self.below:g}, got {x:g}")
        return x

    def check_doc(self) -> str:
        """The check in words, for the docs."""
        base = {"pos": "> 0", "nonneg": "≥ 0", "float": "finite", "str": "", "waypoints": ""}[self.kind]
        if self.choices:
            base = " \\| ".join(f'`"{c}"`' for c in self.choices)
        if self.below is not None:
            base += f", < {self.below:g}"
        return base

    def default_text(self) -> str:
        if self.default is REQUIRED:
            return "required"
        if self.default is None:
            return self.default_doc or "none"
        if isinstance(self.default, str):
            return f'`"{self.default}"`'
        return f"{self.default:g}"


@dataclass(frozen=True)
class Variant:
    """A named parameter set of a law (chosen by its ``variant`` parameter) with its own factory."""

    name: str
    doc: str
    params: tuple
    factory: Callable


@dataclass(frozen=True)
class LawSpec:
    """One law of the mission files.  ``factory(vehicle, **params)`` builds it from the normalised parameters
    (for a law with ``variants``, the variant's factory, without ``variant``); ``check(out, given, p,
    warnings)`` does what one parameter cannot check alone (the stability conditions of ch. 2, derived
    values); ``link_ids`` are the HOVER_LAW values it reports."""

    name: str
    doc: str
    equations: str
    params: tuple
    link_ids: tuple
    factory: Callable | None = None
    check: Callable | None = None
    variants: tuple = field(default=())

    def variant(self, name: str) -> Variant:
        return next(v for v in self.variants if v.name == name)

    def params_of(self, variant: str | None = None) -> tuple:
        """This law's parameters (with ``variant``'s own after the common ones)."""
        return self.params + (self.variant(variant).params if variant is not None else ())

    def all_names(self) -> tuple:
        names = [q.name for q in self.params]
        for v in self.variants:
            names += [q.name for q in v.params if q.name not in names]
        return tuple(names)

    def defaults(self, variant: str | None = None) -> dict:
        """{name: default} of the parameters that have a value as default."""
        return {q.name: q.default for q in self.params_of(variant)
                if q.default is not None and q.default is not REQUIRED}


def _number(field: str, v, kind: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise LawParamError(field, f"must be a number, got {type(v).__name__} {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise LawParamError(field, f"must be finite, got {v!r}")
    if kind == "pos" and not v > 0:
        raise LawParamError(field, f"must be > 0, got {v:g}")
    if kind == "nonneg" and v < 0:
        raise LawParamError(field, f"must be >= 0, got {v:g}")
    return v


def _waypoints(field: str, v) -> list:
    if not isinstance(v, (list, tuple)) or not v:
        raise LawParamError(field, "must be a non-empty list of [x, y] or [x, y, heading] (m, m, rad)")
    out = []
    for i, w in enumerate(v):
        if not isinstance(w, (list, tuple)) or len(w) not in (2, 3):
            raise LawParamError(f"{field}[{i}]", f"must be [x, y] or [x, y, heading], got {w!r}")
        out.append([_number(f"{field}[{i}][{j}]", c, "float") for j, c in enumerate(w)])
    return out
