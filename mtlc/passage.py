"""Passage cuts: when every plan must pass one cell of the free space (a wall's window),
the step at which it first passes is narrowed to the steps a cheap plan can pass at.

A crossing's LP relaxation flies through the wall with fractional labels, so branch and
bound enumerates crossing times one label at a time, and a long window has many
(docs/performance.md, session 19). Here, for a cell P of an obstacle's free space that no
label walk from the start to the end of the window avoids (the transition rows of
docs/encoding.md rule 4 forbid every way round), every plan of the MILP has a *first*
step at which P's label is 1, and the plans split by that step. For each step i, LB_i is
the LP relaxation's least effort with P's label 0 before i and 1 at i: a bound on every
plan that first passes at i. Given a threshold U, the plans cheaper than U first pass at
a step with LB_i < U, so

    y_P(t) = 0 for t before the first such step,   sum_{t <= the last such step} y_P(t) >= 1

remove no plan cheaper than U. :func:`solve_narrowed` solves the MILP with them at a
first U a little above the least LB_i; its optimum is the MILP's when it costs no more
than U, and otherwise it is a plan, whose cost is then the threshold of a second solve.
Exact either way (tests/test_passage.py compares optima with and without).
"""

from __future__ import annotations

import dataclasses
from contextlib import contextmanager
from dataclasses import dataclass

import pulp

from mtlc import lp
from mtlc.solver import SolveResult, Solver, Status, cost_tolerance, restore, snapshot

# Off only to measure what the narrowing does (benchmarks, tests)
CUTS = True

# The LPs of one MILP's sweep may take this many simplex iterations times the LP's rows
# (deterministic, as the witness cuts' budget, so the MILP solved is the same on every
# machine); a sweep not finished within it narrows nothing
WORK = 40_000_000


@dataclass(frozen=True)
class Passage:
    """The cell ``cell`` of group ``group`` of the free space around ``region``, which
    every plan passes: its label at each step that has one, in step order (a PuLP
    variable, or 1 where the cell is the only one the vehicle can be in)."""

    region: str
    group: int
    cell: int
    labels: tuple  # ((step, label), ...)


def passages(enc) -> list[Passage]:
    """The cells of the free-space labels of the encoder ``enc`` that every label walk
    passes (module docstring). A walk over the steps with labels keeps to the transition
    rows between consecutive steps (cells no step can join are never consecutive labels);
    across a step without labels it may change to any cell. A cell no walk from the first
    labelled step to the last avoids is a passage. Groups of single faces (pillars, which
    share their labels and need one or more) have none."""
    groups: dict = {}
    for (name, g, t), (cells, labels) in enc._labels.items():
        groups.setdefault((name, g), {})[t] = (cells, labels)
    found = []
    for (name, g), by_step in groups.items():
        steps = sorted(by_step)
        cells = by_step[steps[0]][0]
        if len(cells) < 3 or all(len(C.b) == 1 for C in cells):
            continue
        for c in range(len(cells)):
            if c in by_step[steps[0]][1]:
                continue  # a cell it may start in: passed first at the start, no narrowing
            labels = tuple((t, by_step[t][1][c]) for t in steps if c in by_step[t][1])
            if labels and _avoided_by_none(enc, cells, by_step, steps, c):
                found.append(Passage(name, g, c, labels))
    return found


def _avoided_by_none(enc, cells, by_step: dict, steps: list, c: int) -> bool:
    reach = set(by_step[steps[0]][1]) - {c}
    for prev, t in zip(steps, steps[1:]):
        options = set(by_step[t][1]) - {c}
        if t == prev + 1 and 0 <= prev < len(enc.steps) and enc.steps[prev] is not None:
            reach = {j for j in options if any(
                not enc.memo.cells_apart(cells[i], cells[j], enc.steps[prev], enc.bounds,
                                         enc.m_out_lo) for i in reach)}
        else:
            reach = options
        if not reach:
            return True
    return False


@dataclass
class Sweep:
    """One passage's bounds: ``labels`` (the PuLP variables of its label, in step order,
    up to the first step the cell is certain) and ``bounds[i]``, the least effort of a
    plan that first passes at ``labels[i]`` (inf: none can)."""

    labels: list
    bounds: list
    root: float  # the relaxation's own bound

    def first_steps(self, threshold: float) -> tuple[int, int] | None:
        """The first and last index with a bound below ``threshold``, None if none."""
        inside = [i for i, b in enumerate(self.bounds) if b < threshold]
        return (inside[0], inside[-1]) if inside else None

    def pruned_bound(self, threshold: float) -> float:
        """The least bound of the first steps :meth:`first_steps` leaves out."""
        span = self.first_steps(threshold)
        out = [b for i, b in enumerate(self.bounds) if span is None or not span[0] <= i <= span[1]]
        return min(out, default=float("inf"))


def sweep(prob: pulp.LpProblem, passage: Passage, threads: int = 1,
          work: int = WORK) -> Sweep | None:
    """The bounds of :class:`Sweep` for ``passage``, from ``prob``'s LP relaxation, each
    re-solved from the last basis with two bounds changed; None when the relaxation or a
    bound did not finish within ``work``."""
    labels = []
    for _, y in passage.labels:
        labels.append(y if isinstance(y, pulp.LpVariable) else None)
        if labels[-1] is None:
            break  # certain here: no plan first passes later
    iterations = max(1, work // max(1, len(prob.constraints)))
    h, index = lp.relaxation(prob, threads, iterations)
    status, root = lp.outcome(h)
    if status != lp.OPTIMAL:
        return None
    used = h.getInfo().simplex_iteration_count
    bounds = []
    for i, y in enumerate(labels):
        h.setOptionValue("simplex_iteration_limit", max(1, iterations - used))
        if y is not None:
            j = index[y.name]
            h.changeColBounds(j, 1.0, 1.0)
        h.run()  # (at a certain step: the plans that pass no earlier)
        used += h.getInfo().simplex_iteration_count
        status, value = lp.outcome(h)
        if status not in (lp.OPTIMAL, lp.INFEASIBLE) or used >= iterations:
            return None
        bounds.append(value if status == lp.OPTIMAL else float("inf"))
        if y is not None:
            h.changeColBounds(j, 0.0, 0.0)  # later steps are not the first
    return Sweep(labels, bounds, root)


@contextmanager
def narrowed(prob: pulp.LpProblem, sweeps: list, threshold: float):
    """``prob`` with each sweep's first passage kept to the steps whose bound is below
    ``threshold``; everything put back afterwards."""
    saved, rows = [], []
    try:
        for n, s in enumerate(sweeps):
            span = s.first_steps(threshold)
            if span is None:
                continue
            lo, hi = span
            for y in s.labels[:lo]:
                saved.append((y, y.upBound))
                y.upBound = 0
            if s.labels[hi] is not None:  # (certain at the last step: no row needed)
                name = f"passage{n}"
                prob += pulp.lpSum(s.labels[:hi + 1]) >= 1, name
                rows.append(name)
        yield
    finally:
        for y, up in saved:
            y.upBound = up
        for name in rows:
            del prob.constraints[name]


def solve_narrowed(milp, solver: Solver) -> SolveResult | None:
    """``milp`` (a sub-task's effort MILP) solved with its passages narrowed (module
    docstring), or None when it has no passage to narrow, or the sweeps do not lift the
    relaxation's bound (the caller then solves it as it is). The result is the MILP's:
    optimal only when proven for it, its bound one for it."""
    prob = milp.prob
    if milp.binaries < solver.config.passage_binaries:
        return None
    found = passages(milp.encoder)
    if not found:
        return None
    tolerance = cost_tolerance(prob, solver.config.input_resolution) or 0.0
    threads = solver.settings.threads or 1
    sweeps = [s for s in (sweep(prob, p, threads) for p in found) if s is not None]
    if not sweeps:
        return None
    least = max(min(s.bounds) for s in sweeps)
    if least == float("inf") or least <= sweeps[0].root + tolerance:
        return None  # (infeasible: the MILP's search says so, with its diagnosis)
    threshold = least + max(solver.config.passage_guess * abs(least), tolerance)
    total = solver.time_limit
    with narrowed(prob, sweeps, threshold):
        first = solver.solve(prob)
    pruned = min(s.pruned_bound(threshold) for s in sweeps)
    if first.status is Status.OPTIMAL and first.objective <= threshold:
        return first
    if first.status not in (Status.OPTIMAL, Status.INFEASIBLE):
        bound = None if first.bound is None else min(first.bound, pruned)
        return dataclasses.replace(first, bound=bound)
    # the guess was too low: a plan above it (its cost the next threshold), or none
    left = None if total is None else max(total - first.seconds, min(total, 1.0))
    run = solver if left is None else solver.limited(left)
    if first.status is Status.INFEASIBLE:
        res = run.solve(prob)
        return dataclasses.replace(res, seconds=res.seconds + first.seconds)
    kept, cost = snapshot(prob), first.objective
    with narrowed(prob, sweeps, cost):
        res = run.solve(prob)
    seconds = res.seconds + first.seconds
    if res.status.has_solution and res.objective <= cost:
        return dataclasses.replace(res, seconds=seconds)
    restore(prob, kept)
    proven = res.status in (Status.OPTIMAL, Status.INFEASIBLE)
    bound = cost if proven else min(res.bound if res.bound is not None else -float("inf"),
                                     min(s.pruned_bound(cost) for s in sweeps))
    return SolveResult(Status.OPTIMAL if proven else Status.FEASIBLE, cost, seconds,
                       first.solver, bound if bound != -float("inf") else None)
