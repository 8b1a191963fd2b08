"""The checked mission: names resolved, units converted to SI, intervals in steps.

This is what every stage after the checker works on. Formulas become :class:`Formula`
nodes with an :class:`Op` enum (one node class, so the encoder's dispatch table and the
monitor's evaluator are both a dict keyed by ``Op``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from mtlc.errors import Source, Span
from mtlc.geometry import Polytope

if TYPE_CHECKING:
    from mtlc.dynamics import QuadrotorParams
    from mtlc.geo import Origin


class Op(str, Enum):
    TRUE = "true"
    FALSE = "false"
    IN = "in"
    NOT = "not"
    AND = "and"
    OR = "or"
    IMPLIES = "implies"
    NEXT = "next"
    EVENTUALLY = "eventually"
    ALWAYS = "always"
    UNTIL = "until"


TEMPORAL = (Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL)


@dataclass(frozen=True, eq=False)
class Formula:
    """An MTL formula node. Temporal nodes quantify over steps ``[lo, hi]`` relative to the
    step they are evaluated at; ``hi is None`` means "to the end of the sub-task's window"."""

    op: Op
    args: tuple["Formula", ...] = ()
    region: str | None = None
    vehicle: str | None = None  # for IN: another vehicle's membership; None = this vehicle
    lo: int = 0
    hi: int | None = None
    span: Span | None = field(default=None, compare=False)

    def to_json(self) -> dict:
        if self.op is Op.IN:
            d = {"op": "in", "region": self.region}
            if self.vehicle is not None:
                d["vehicle"] = self.vehicle
            return d
        d: dict = {"op": self.op.value, "args": [a.to_json() for a in self.args]}
        if self.op in TEMPORAL:
            d["interval"] = [self.lo, self.hi]
        return d

    @staticmethod
    def from_json(d: dict) -> "Formula":
        """The inverse of :meth:`to_json` (a result file's ``tree``)."""
        op = Op(d["op"])
        if op is Op.IN:
            return Formula(op, region=d["region"], vehicle=d.get("vehicle"))
        lo, hi = d.get("interval", [0, None])
        return Formula(op, tuple(Formula.from_json(a) for a in d.get("args", [])), lo=lo, hi=hi)

    def walk(self):
        yield self
        for a in self.args:
            yield from a.walk()

    def horizon(self) -> int:
        """Steps after the evaluation step that the formula looks at (bounded parts only)."""
        inner = max((a.horizon() for a in self.args), default=0)
        if self.op is Op.NEXT:
            return 1 + inner
        if self.op in TEMPORAL:
            return (self.hi if self.hi is not None else self.lo) + inner
        return inner


def F(op: Op, *args: Formula, **kw) -> Formula:
    return Formula(op, tuple(args), **kw)


@dataclass(frozen=True)
class Settings:
    horizon: int = 30  # steps; the default window for sub-tasks without a bounded operator
    solver: str | None = None  # None: mtlc.solver.default_solver() (race, or CBC on one core)
    time_limit: float = 60.0
    gap: float = 0.0
    threads: int = 1
    big_m: float | None = None  # None: computed per halfspace (fast) or 1000 (paper)
    epsilon: float = 1e-3  # metres: how far outside a region "not in" must be
    encoding: str = "fast"
    min_separation: float = 0.0
    weights: tuple[float, ...] | None = None
    objective: str = "effort"  # effort | robustness (docs/encoding.md, "Robustness")
    clearance: float | None = None  # metres: effort subject to robustness >= clearance
    # between samples: `safe` (the path between consecutive samples avoids every obstacle,
    # docs/encoding.md) or `samples` (only the samples do: the paper's semantics)
    segments: str = "safe"


@dataclass(frozen=True)
class ModeSpec:
    """One mode of a vehicle's hybrid model: its affine dynamics and where they are honest.

    ``phases`` are state constraint sets ``G x <= h`` the trajectory moves through in order
    (one phase for every mode but grasp: descend, then climb). ``du_lo``/``du_hi`` bound the
    input deviation from trim.
    """

    name: str
    kind: str
    dynamics: "object"  # mtlc.dynamics.AffineModel
    phases: tuple[tuple[np.ndarray, np.ndarray], ...]
    du_lo: np.ndarray
    du_hi: np.ndarray
    limits: dict  # human-readable limits, for docs and reports


@dataclass(frozen=True)
class Automaton:
    """The hybrid transition graph: allowed switches and the guard each switch requires."""

    name: str
    modes: tuple[str, ...]
    edges: frozenset[tuple[str, str]]
    guards: dict  # (src, dst) -> (G, h) on the state at the switch
    initial_ground: tuple[str, ...]  # modes a vehicle may start in when it rests on the ground
    initial_air: tuple[str, ...]  # ... and when it starts airborne
    final: dict = field(default_factory=dict)  # mode -> (G, h) if ending the mission there

    def successors(self, mode: str) -> list[str]:
        return sorted(b for a, b in self.edges if a == mode)


@dataclass(frozen=True)
class SubTask:
    name: str
    mode: str
    formula: Formula
    text: str  # the formula as written
    horizon: int  # steps; the sub-task's window is [start, start + horizon]
    end: Formula | None = None  # extra condition on the hand-off state
    weights: tuple[float, ...] | None = None
    span: Span | None = None
    objective: str | None = None  # None: the mission's setting
    clearance: float | None = None


@dataclass(frozen=True)
class Vehicle:
    name: str
    kind: str  # quadrotor | double_integrator | linear
    modes: dict  # name -> ModeSpec
    automaton: Automaton
    x0: np.ndarray
    on_ground: bool
    tasks: tuple[SubTask, ...]
    span: Span | None = None
    physics: QuadrotorParams | None = None  # a quadrotor's: what a simulation flies
    start_span: Span | None = None  # where its `start` (or a linear model's `state`) is written

    @property
    def position(self) -> tuple[int, ...]:
        return next(iter(self.modes.values())).dynamics.position


@dataclass(frozen=True)
class Mission:
    name: str
    dt: float
    workspace_lo: np.ndarray
    workspace_hi: np.ndarray
    regions: dict  # name -> Region
    obstacles: tuple[str, ...]
    exclusive: tuple[str, ...]
    vehicles: tuple[Vehicle, ...]  # in priority order, highest first
    settings: Settings
    source: Source | None = None
    origin: Origin | None = None  # the local frame's geodetic origin, if declared

    @property
    def dim(self) -> int:
        return len(self.workspace_lo)

    @property
    def workspace(self) -> Polytope:
        return Polytope.box(self.workspace_lo, self.workspace_hi)
