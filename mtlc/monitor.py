"""An independent monitor: MTL semantics evaluated directly on a discrete trajectory.

It shares no code with :mod:`mtlc.encode`. Given positions over a sub-task's window it
returns the boolean verdict and the space robustness (metres) of a formula, by the
finite-window semantics of docs/encoding.md:

* a temporal operator evaluated at step t with interval [a, b] ranges over
  tau in [t + a, min(t + b, N)] (b = inf means N), where N is the window's last step;
* eventually over an empty range is false, always over an empty range is true;
* ``l until[a,b] r`` holds at t iff some j in that range has r at j and l at every
  step of [t, j - 1] (the paper's until: l need not hold at j itself);
* ``next f`` at the last step is false.

Robustness of ``in R`` is max over R's convex pieces of min over the piece's halfspaces of
(b_i - a_i . p) with unit-norm a_i: positive inside, negative outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mtlc.model import Formula, Op

TOL = 1e-5  # metres: a point this close outside a region still counts as inside


@dataclass(frozen=True)
class Verdict:
    holds: bool
    robustness: float


class Trace:
    """Positions of one vehicle over a window (row k = step k), plus other vehicles' positions
    over the same steps, and the regions by name (each a list of (A, b) convex pieces)."""

    def __init__(self, positions, regions: dict, others: dict | None = None):
        self.p = np.asarray(positions, float)
        self.N = len(self.p) - 1
        self.regions = {name: [(np.asarray(A, float), np.asarray(b, float)) for A, b in pieces]
                        for name, pieces in regions.items()}
        self.others = {k: np.asarray(v, float) for k, v in (others or {}).items()}
        self._margins: dict = {}  # (region, vehicle, step) -> margin

    def margin(self, region: str, p) -> float:
        best = -math.inf
        for A, b in self.regions[region]:
            m = float((b - A @ p).min()) if len(b) else math.inf
            best = max(best, m)
        return best

    def margin_at(self, region: str, vehicle: str | None, t: int) -> float:
        """The margin of region at step t for this trace's vehicle (None) or another one;
        temporal operators nest, so each is computed once."""
        key = (region, vehicle, t)
        m = self._margins.get(key)
        if m is None:
            p = self.p[t] if vehicle is None else self.others[vehicle][t]
            m = self._margins[key] = self.margin(region, p)
        return m


def regions_of(mission) -> dict:
    """The mission's regions as plain (A, b) lists, the only thing the monitor reads of them."""
    return {name: [(p.A, p.b) for p in r.pieces] for name, r in mission.regions.items()}


def _range(t: int, f: Formula, N: int) -> range:
    hi = N if f.hi is None else min(t + f.hi, N)
    return range(t + f.lo, hi + 1)


def holds(f: Formula, tr: Trace, t: int = 0) -> bool:
    """Boolean satisfaction of ``f`` at step ``t``."""
    op = f.op
    if op is Op.TRUE:
        return True
    if op is Op.FALSE:
        return False
    if op is Op.IN:
        return tr.margin_at(f.region, f.vehicle, t) >= -TOL
    if op is Op.NOT:
        return not holds(f.args[0], tr, t)
    if op is Op.AND:
        return all(holds(a, tr, t) for a in f.args)
    if op is Op.OR:
        return any(holds(a, tr, t) for a in f.args)
    if op is Op.IMPLIES:
        return (not holds(f.args[0], tr, t)) or holds(f.args[1], tr, t)
    if op is Op.NEXT:
        return t + 1 <= tr.N and holds(f.args[0], tr, t + 1)
    if op is Op.EVENTUALLY:
        return any(holds(f.args[0], tr, k) for k in _range(t, f, tr.N))
    if op is Op.ALWAYS:
        return all(holds(f.args[0], tr, k) for k in _range(t, f, tr.N))
    if op is Op.UNTIL:
        left, right = f.args
        r = _range(t, f, tr.N)
        if not r or not all(holds(left, tr, l) for l in range(t, r.start)):
            return False
        for j in r:  # left holds on [t, j - 1] here
            if holds(right, tr, j):
                return True
            if not holds(left, tr, j):
                return False
        return False
    raise ValueError(f"unknown operator {op}")


def robustness(f: Formula, tr: Trace, t: int = 0) -> float:
    """Space robustness of ``f`` at step ``t`` (metres; +inf / -inf for true / false)."""
    op = f.op
    if op is Op.TRUE:
        return math.inf
    if op is Op.FALSE:
        return -math.inf
    if op is Op.IN:
        return tr.margin_at(f.region, f.vehicle, t)
    if op is Op.NOT:
        return -robustness(f.args[0], tr, t)
    if op is Op.AND:
        return min(robustness(a, tr, t) for a in f.args)
    if op is Op.OR:
        return max(robustness(a, tr, t) for a in f.args)
    if op is Op.IMPLIES:
        return max(-robustness(f.args[0], tr, t), robustness(f.args[1], tr, t))
    if op is Op.NEXT:
        return robustness(f.args[0], tr, t + 1) if t + 1 <= tr.N else -math.inf
    if op is Op.EVENTUALLY:
        return max((robustness(f.args[0], tr, k) for k in _range(t, f, tr.N)), default=-math.inf)
    if op is Op.ALWAYS:
        return min((robustness(f.args[0], tr, k) for k in _range(t, f, tr.N)), default=math.inf)
    if op is Op.UNTIL:
        left, right = f.args
        r = _range(t, f, tr.N)
        if not r:
            return -math.inf
        prefix = min((robustness(left, tr, l) for l in range(t, r.start)), default=math.inf)
        best = -math.inf
        for j in r:  # prefix: the least robustness of left on [t, j - 1]
            best = max(best, min(robustness(right, tr, j), prefix))
            prefix = min(prefix, robustness(left, tr, j))
        return best
    raise ValueError(f"unknown operator {op}")


def evaluate(f: Formula, tr: Trace, t: int = 0) -> Verdict:
    return Verdict(holds(f, tr, t), robustness(f, tr, t))
