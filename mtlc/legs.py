"""A first plan for a sub-task that must reach several regions: one leg per region.

A sub-task such as `eventually [0, 25 s] in P1 and eventually [0, 25 s] in P2 and eventually
[0, 25 s] in P3 and always not in O` is a tour: its MILP must choose the order of the visits
and their times at once, and its LP relaxation spreads every visit thin over the window, so
a solver can run its whole time limit without a plan. Composition, the paper's own method,
finds one quickly: visit the regions one after the other, each leg a sub-task of its own
with a share of the window (proportional to the straight distance it covers), the same
`always` conjuncts, and the rest of the hand-off rules. The legs' plan, end to end, is a
plan of the tour (each visit falls in its window, every `always` conjunct holds on every
leg), and the tour's MILP is then solved from it as a MIP start: an incumbent from the
first second, and the optimum over every order and timing is still the MILP's to prove
(docs/composition.md, "A tour from legs").

A *sequence*, `eventually [0, 10 s] (in P1 and eventually [0, 10 s] (in P2 and ...))`, has its
order written: its legs follow it, each visit within its interval after the one before.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from mtlc.milp import and_all, conjuncts, state_only
from mtlc.model import F, Formula, Op, SubTask

MAX_PERMUTED = 4  # up to this many visits every order is weighed, beyond it the nearest next


@dataclasses.dataclass(frozen=True)
class Visit:
    """A top-level `eventually [lo, hi] in region` of the tour."""

    region: str
    lo: int
    hi: int


def tour(task: SubTask) -> tuple[list[Visit], list[Formula]] | None:
    """The tour's visits and its `always` conjuncts over the whole window, or None when the
    sub-task is not a tour: fewer than two visits, or a conjunct of another kind."""
    N = task.horizon
    visits, always = [], []
    for g in conjuncts(task.formula):
        a = g.args[0] if g.args else None
        if g.op is Op.EVENTUALLY and a.op is Op.IN and a.vehicle is None:
            visits.append(Visit(a.region, g.lo, N if g.hi is None else min(g.hi, N)))
        elif g.op is Op.ALWAYS and g.lo == 0 and (g.hi is None or g.hi >= N) and state_only(a):
            always.append(a)
        else:
            return None
    return (visits, always) if len(visits) >= 2 else None


def sequence(task: SubTask) -> tuple[list[Visit], list[Formula]] | None:
    """A sequence of visits, `eventually [a1, b1] (in P1 and eventually [a2, b2] (in P2 and
    ...))`, and the `always` conjuncts beside it over the whole window; each visit's
    ``lo``, ``hi`` are steps after the one before (the first: after the start). None when
    the sub-task is not one: fewer than two visits, or another kind of conjunct."""
    N = task.horizon
    visits, always = None, []
    for g in conjuncts(task.formula):
        chain = _chain(g) if visits is None else None
        if chain is not None:
            visits = chain
        elif g.op is Op.ALWAYS and g.lo == 0 and (g.hi is None or g.hi >= N) and state_only(g.args[0]):
            always.append(g.args[0])
        else:
            return None
    return (visits, always) if visits is not None and len(visits) >= 2 else None


def _chain(g: Formula) -> list[Visit] | None:
    out = []
    while g.op is Op.EVENTUALLY and g.hi is not None:
        a = g.args[0]
        if a.op is Op.IN and a.vehicle is None:
            return out + [Visit(a.region, g.lo, g.hi)]
        parts = conjuncts(a)
        here = [p for p in parts if p.op is Op.IN and p.vehicle is None]
        later = [p for p in parts if p.op is Op.EVENTUALLY]
        if len(parts) != 2 or len(here) != 1 or len(later) != 1:
            return None
        out.append(Visit(here[0].region, g.lo, g.hi))
        g = later[0]
    return None


def legs(task: SubTask, start: np.ndarray, centre) -> list[SubTask] | None:
    """The tour's legs from position ``start`` (``centre(region)``: a point of it), in the
    order of least straight length, each with its share of the window; None when no order
    puts every visit inside its window. A sequence (:func:`sequence`) has its own order:
    :func:`_sequence_legs`."""
    found = tour(task)
    if found is None:
        ordered = sequence(task)
        return None if ordered is None else _sequence_legs(task, start, centre, *ordered)
    visits, always = found
    N = task.horizon
    points = {v.region: np.asarray(centre(v.region), float) for v in visits}
    orders = (itertools.permutations(visits) if len(visits) <= MAX_PERMUTED
              else [_nearest_next(visits, start, points)])
    best = None
    for order in orders:
        stops = [start] + [points[v.region] for v in order]
        lengths = [float(np.linalg.norm(b - a)) + 1e-9 for a, b in zip(stops, stops[1:])]
        shares = _shares(lengths, N)
        if shares is None:
            continue
        ends = np.cumsum(shares)
        if any(not (v.lo <= end and end - shares[j] <= v.hi) for j, (v, end)
               in enumerate(zip(order, ends))):
            continue  # a visit's leg lies outside its window
        if best is None or sum(lengths) < best[0]:
            best = (sum(lengths), order, shares)
    if best is None:
        return None
    _, order, shares = best
    out, begin = [], 0
    for j, (v, T) in enumerate(zip(order, shares)):
        out.append(_leg(task, j, v.region, max(v.lo - begin, 0), min(v.hi - begin, T), T,
                        always, j + 1 == len(order)))
        begin += T
    return out


def _leg(task: SubTask, j: int, region: str, lo: int, hi: int, T: int, always: list,
         final: bool) -> SubTask:
    """Leg ``j`` of ``task``: ``T`` steps, reaching ``region`` within [lo, hi], keeping the
    ``always`` conjuncts; the last one keeps the task's `end`."""
    parts = [F(Op.EVENTUALLY, F(Op.IN, region=region), lo=lo, hi=hi)]
    parts += [F(Op.ALWAYS, a, lo=0, hi=None) for a in always]
    return dataclasses.replace(task, name=f"{task.name}#{j + 1}", formula=and_all(parts),
                               horizon=T, end=task.end if final else None)


def _sequence_legs(task: SubTask, start, centre, visits: list[Visit],
                   always: list[Formula]) -> list[SubTask] | None:
    """A sequence's legs, one per visit in its order: leg j ends in its region at its last
    step, its length (its share of the window by straight length) kept within the visit's
    [lo, hi] after the one before; the last leg has the rest of the window, its visit
    anywhere in [lo, hi]. End to end they are a plan of the sequence: each visit falls in
    its window after the one before, every `always` conjunct holds on every leg. None when
    no such lengths fit the window."""
    N = task.horizon
    stops = [np.asarray(start, float)] + [np.asarray(centre(v.region), float) for v in visits]
    lengths = [float(np.linalg.norm(b - a)) + 1e-9 for a, b in zip(stops, stops[1:])]
    shares = _shares(lengths, N)
    if shares is None:
        return None
    steps = [min(max(T, v.lo, 1), v.hi) for T, v in zip(shares[:-1], visits[:-1])]
    rest, last = N - sum(steps), visits[-1]
    if any(T < max(v.lo, 1) for T, v in zip(steps, visits)) or rest < max(last.lo, 1):
        return None
    out = []
    for j, (v, T) in enumerate(zip(visits, steps + [rest])):
        final = j + 1 == len(visits)
        lo, hi = (last.lo, min(last.hi, rest)) if final else (T, T)
        out.append(_leg(task, j, v.region, lo, hi, T, always, final))
    return out


def _shares(lengths: list[float], N: int) -> list[int] | None:
    """Steps per leg, proportional to its length, each at least one, summing to N."""
    if N < len(lengths):
        return None
    total = sum(lengths)
    shares = [max(1, int(round(N * d / total))) for d in lengths[:-1]]
    last = N - sum(shares)
    return shares + [last] if last >= 1 else None


def _nearest_next(visits, start, points) -> list[Visit]:
    left, here, order = list(visits), start, []
    while left:
        v = min(left, key=lambda v: float(np.linalg.norm(points[v.region] - here)))
        left.remove(v)
        order.append(v)
        here = points[v.region]
    return order
