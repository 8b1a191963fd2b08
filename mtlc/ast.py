"""The mission AST: what the text says, before any name is resolved or unit converted.

Frozen, slotted dataclasses, one per construct. Every node carries the :class:`Span` it
came from; spans do not take part in equality, so a parse -> print -> parse round trip
compares equal (tests/test_roundtrip.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

from mtlc.errors import Span

NO_SPAN = Span(0, 0, 0, 0)


def _span() -> Span:
    return field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


# ---------------------------------------------------------------- values

@dataclass(frozen=True, slots=True)
class Quantity:
    value: float
    unit: str | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Vector:
    items: tuple[float, ...]
    unit: str | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Matrix:
    rows: tuple[tuple[float, ...], ...]
    unit: str | None = None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Ident:
    name: str
    span: Span = _span()


Value = Union[Quantity, Vector, Matrix, Ident]


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    value: Value
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Range:
    lo: float
    hi: float
    span: Span = _span()


# ---------------------------------------------------------------- formulas

@dataclass(frozen=True, slots=True)
class Bound:
    """An interval end point; ``value is None`` means ``inf``."""

    value: float | None
    unit: str | None
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Interval:
    lo: Bound
    hi: Bound
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class TrueF:
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class FalseF:
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class InRegion:
    """``in R`` (the vehicle itself, ``vehicle is None``) or ``q1 in R``."""

    region: str
    vehicle: str | None = None
    span: Span = _span()
    region_span: Span = field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


@dataclass(frozen=True, slots=True)
class Not:
    arg: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class And:
    left: "Formula"
    right: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Or:
    left: "Formula"
    right: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Implies:
    left: "Formula"
    right: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Next:
    arg: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Eventually:
    interval: Interval | None
    arg: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Always:
    interval: Interval | None
    arg: "Formula"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Until:
    interval: Interval | None
    left: "Formula"
    right: "Formula"
    span: Span = _span()


Formula = Union[TrueF, FalseF, InRegion, Not, And, Or, Implies, Next, Eventually, Always, Until]


# ---------------------------------------------------------------- regions

@dataclass(frozen=True, slots=True)
class Box:
    ranges: tuple[Range, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Halfspace:
    """``lhs op rhs`` where each side is a tuple of (coefficient, coordinate or None)."""

    lhs: tuple[tuple[float, str | None], ...]
    op: str
    rhs: tuple[tuple[float, str | None], ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Polytope:
    halfspaces: tuple[Halfspace, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RegionRef:
    name: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Band:
    """``R at altitude [lo, hi]``: region R cut to an altitude band (the paper's R')."""

    base: "RegionExpr"
    altitude: Range
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Union_:
    left: "RegionExpr"
    right: "RegionExpr"
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Difference:
    left: "RegionExpr"
    right: "RegionExpr"
    span: Span = _span()


RegionExpr = Union[Box, Polytope, RegionRef, Band, Union_, Difference]


# ---------------------------------------------------------------- declarations

@dataclass(frozen=True, slots=True)
class MissionName:
    name: str
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Workspace:
    ranges: tuple[Range, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Timestep:
    value: Quantity
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Origin:
    """``origin LAT, LON, ALT``: the geodetic point at the local frame's (0, 0, 0)."""

    lat: Quantity
    lon: Quantity
    alt: Quantity
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class Settings:
    params: tuple[Param, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class RegionDecl:
    name: str
    expr: RegionExpr
    span: Span = _span()
    name_span: Span = field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


@dataclass(frozen=True, slots=True)
class ObstacleDecl:
    names: tuple[Ident, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ExclusiveDecl:
    names: tuple[Ident, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ModeBlock:
    name: str
    params: tuple[Param, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class EdgeDecl:
    source: Ident
    target: Ident
    remove: bool = False
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class GuardDecl:
    source: Ident
    target: Ident
    params: tuple[Param, ...]
    span: Span = _span()


@dataclass(frozen=True, slots=True)
class ModelDecl:
    name: str
    kind: Ident
    params: tuple[Param, ...]
    modes: tuple[ModeBlock, ...]
    edges: tuple[EdgeDecl, ...]
    guards: tuple[GuardDecl, ...]
    span: Span = _span()
    name_span: Span = field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


@dataclass(frozen=True, slots=True)
class TaskDecl:
    name: str
    mode: Ident
    formula: Formula
    end: Formula | None = None
    horizon: Quantity | None = None
    weights: Vector | None = None
    objective: Ident | None = None
    clearance: Quantity | None = None
    span: Span = _span()
    name_span: Span = field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


@dataclass(frozen=True, slots=True)
class VehicleDecl:
    name: str
    model: Ident
    params: tuple[Param, ...]
    tasks: tuple[TaskDecl, ...]
    span: Span = _span()
    name_span: Span = field(default=NO_SPAN, compare=False, kw_only=True, repr=False)


@dataclass(frozen=True, slots=True)
class PriorityDecl:
    names: tuple[Ident, ...]
    span: Span = _span()


Decl = Union[MissionName, Workspace, Timestep, Origin, Settings, RegionDecl, ObstacleDecl,
             ExclusiveDecl, ModelDecl, VehicleDecl, PriorityDecl]


@dataclass(frozen=True, slots=True)
class MissionFile:
    decls: tuple[Decl, ...]
    span: Span = _span()
