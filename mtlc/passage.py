"""A crossing's first passage: when every plan must pass one cell of the free space (a
wall's window), the step at which it first passes is narrowed to the steps a cheap plan
can pass at.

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
than the least bound left out, and otherwise it is a plan, whose cost is then the
threshold of a second solve. Exact either way (docs/encoding.md, "A crossing's first
passage"; tests/test_passage.py compares optima with and without).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pulp

from mtlc import lp
from mtlc.config import SearchConfig
from mtlc.solver import (SolveResult, Solver, Status, below, complete_start, cost_tolerance,
                         make_solver, plan_pins, restore, snapshot, usable_cores)

# Off only to measure what the narrowing does (benchmarks, tests)
CUTS = True

# The LPs of one MILP's sweep may take this many simplex iterations times the LP's rows
# (deterministic, as the witness cuts' budget, so the MILP solved is the same on every
# machine); a sweep not finished within it narrows nothing
WORK = 150_000_000

# A passage with this many labels has its steps swept on two cores side by side (_bounds):
# a long window's sweep is most of its sub-task's time, while the other core waits for its
# plan; a short one's would gain less than copying its LPs costs
SPLIT = 64

# ... in blocks of this many steps to each copy of its LPs: each block's first LP starts from
# the basis of a step a block away, the rest from the one before
BLOCK = 16


@dataclass(frozen=True)
class Passage:
    """The cell ``cell`` of group ``group`` of the free space around ``region``, which
    every plan passes: its label at each step that has one, in step order (a PuLP
    variable, or 1 where the cell is the only one the vehicle can be in)."""

    region: str
    group: int
    cells: tuple  # one cell, or the windows of one wall: every plan passes one of them
    labels: tuple  # ((step, label), ...) in step order, a label per cell at each step
    cell_of: tuple  # the cell of each label

    @property
    def steps(self) -> int:
        """How many steps have a label of the passage."""
        return len({t for t, _ in self.labels})


def passages(enc) -> list[Passage]:
    """The cells of the free-space labels of the encoder ``enc`` that every label walk
    passes (module docstring), or, for a wall with several windows, the set of them: no
    walk avoids all, and a plan's first passage is its first step in any of them. A walk
    over the steps with labels keeps to the transition rows between consecutive steps
    (cells no step can join are never consecutive labels),
    and, safe between samples, to cells that meet; across a step without labels it may
    change to any cell. A cell no walk from the first labelled step to the last avoids
    is a passage (where the window must end on the other side: a crossing whose next
    sub-task starts there, or with an `end` condition). Groups of single faces (pillars, which
    share their labels and need one or more) have none."""
    groups: dict = {}
    for (name, g, t), (cells, labels) in enc._labels.items():
        groups.setdefault((name, g), {})[t] = (cells, labels)
    found, ends = [], []
    for (name, g), by_step in groups.items():
        steps = sorted(by_step)
        cells = by_step[steps[0]][0]
        if len(cells) < 3 or all(len(C.b) == 1 for C in cells):
            continue
        first, last = set(by_step[steps[0]][1]), set(by_step[steps[-1]][1])
        mine = []
        for c in range(len(cells)):
            if c in first:
                continue  # a cell it may start in: passed first at the start, no narrowing
            labels, cell_of = _labels_of(by_step, steps, {c})
            if labels and _avoided_by_none(enc, cells, by_step, steps, {c}):
                # a cell it may end in (the far side of the wall) is passed later than the
                # window and bounds less: kept only if there is no other
                (ends if c in last else mine).append(Passage(name, g, (c,), labels, cell_of))
        # Several windows: none is passed by every plan, but every plan passes one of
        # them (the cells it neither starts nor may end in). The far side alone bounds
        # nothing the relaxation does not, and leaves the crossing to branch and bound.
        windows = set(range(len(cells))) - first - last
        if not mine and len(windows) > 1:
            labels, cell_of = _labels_of(by_step, steps, windows)
            if labels and _avoided_by_none(enc, cells, by_step, steps, windows):
                mine.append(Passage(name, g, tuple(sorted(windows)), labels, cell_of))
        found += mine
    return found or ends


def _labels_of(by_step: dict, steps: list, cells: set) -> tuple[tuple, tuple]:
    """((step, label), ...) of ``cells`` in step order (by cell within a step), and the
    cell of each."""
    found = [((t, labels[c]), c) for t in steps for c in sorted(cells)
             if c in (labels := by_step[t][1])]
    return tuple(e for e, _ in found), tuple(c for _, c in found)


def _avoided_by_none(enc, cells, by_step: dict, steps: list, passed: set) -> bool:
    """Whether no label walk from the first labelled step to the last keeps out of the
    cells ``passed``."""
    reach = set(by_step[steps[0]][1]) - passed
    for prev, t in zip(steps, steps[1:]):
        options = set(by_step[t][1]) - passed
        if t == prev + 1:
            reach = {j for j in options if any(_joinable(enc, cells, i, j, prev) for i in reach)}
        else:
            reach = options  # no labels between: any cell may follow
        if not reach:
            return True
    return False


def _joinable(enc, cells, i: int, j: int, k: int) -> bool:
    """Whether labels i at step k and j at k + 1 can both be 1: not when no step joins
    the two cells (the transition rows), nor, when the steps are safe between samples,
    when the cells do not meet (the segment from p(k) lies in cell i, and ends in j)."""
    if i == j:
        return True
    known = 0 <= k < len(enc.steps) and enc.steps[k] is not None
    if known and enc.memo.cells_apart(cells[i], cells[j], enc.steps[k], enc.bounds,
                                      enc.m_out_lo):
        return False
    return enc.chord is None or not enc.memo.disjoint(cells[i], cells[j], enc.bounds, 0.0, 0.0)


@dataclass
class Sweep:
    """One passage's bounds: ``labels`` (the PuLP variables of its labels, in step order,
    up to the first step the passage is certain) and ``bounds[i]``, the least effort of a
    plan that first passes at ``labels[i]`` (inf: none can). For several windows, a step
    has a label per window; the labels sum to one at a step, so "0 before ``labels[i]``"
    is "0 at every earlier step" once ``labels[i]`` is 1."""

    labels: list
    bounds: list
    root: float  # the relaxation's own bound
    whole: list  # per bound, whether every part's binaries came out whole there
    steps: int = 0  # how many steps the labels span
    windows: int = 1  # how many cells the passage has

    def first_steps(self, threshold: float) -> tuple[int, int] | None:
        """The first and last index with a bound below ``threshold``, None if none."""
        inside = [i for i, b in enumerate(self.bounds) if b < threshold]
        return (inside[0], inside[-1]) if inside else None

    def pruned_bound(self, threshold: float) -> float:
        """The least bound of the first steps :meth:`first_steps` leaves out."""
        span = self.first_steps(threshold)
        out = [b for i, b in enumerate(self.bounds) if span is None or not span[0] <= i <= span[1]]
        return min(out, default=float("inf"))


@dataclass(frozen=True)
class Drift:
    """A passage that a plan may first pass at ``labels[at]`` for a bound within the cost's
    tolerance of the relaxation's own, ``root``: no step is worth narrowing away, but the
    path of the parts' LPs there (or of the whole LP) may be a plan, then an optimal one (a
    crossing whose optimum is a drift through the window, below what the solvers tell
    apart)."""

    labels: list
    at: int
    root: float
    values: dict  # the parts' LPs there: each variable's value by name (states, inputs)


def parts_of(milp) -> tuple[dict, int]:
    """Each state and input variable of ``milp`` by its independent part, and how many
    parts: the parts of its dynamics (:func:`mtlc.milp.dynamics_axes`), joined where a row
    of states and inputs alone ties them (a horizontal speed limit |vx| + |vy| ties a
    quadrotor's x and y axes, and left out it let the x and y parts of q1/FH1 reach the
    window two steps before the whole LP can). Every other variable (the labels, the
    formula's indicators) is shared."""
    part_of: dict = {}
    for p, (states, inputs) in enumerate(milp.axes):
        for row in milp.x:
            for i in states:
                if isinstance(row[i], pulp.LpVariable):
                    part_of[row[i].name] = p
        for row in milp.du:
            for j in inputs:
                for var in row[j].keys():
                    part_of[var.name] = p
    parent = list(range(max(1, len(milp.axes))))

    def root(a):
        while parent[a] != a:
            a = parent[a]
        return a

    for c in milp.prob.constraints.values():
        touched = set()
        for var, _ in c.items():
            if var.name not in part_of:
                break  # a row with shared variables is left out of the parts it spans
            touched.add(root(part_of[var.name]))
        else:
            first, *rest = touched or {0}
            for q in rest:
                parent[q] = first
    roots = sorted({root(p) for p in range(len(parent))})
    renumber = {r: i for i, r in enumerate(roots)}
    return {name: renumber[root(p)] for name, p in part_of.items()}, len(roots)


def sweep(milp, found: list, threads: int = 1, work: int = WORK,
          tolerance: float = 0.0, share: float = 1.0) -> list:
    """A :class:`Sweep` for each passage of ``found``, or, for one that narrows nothing
    worth its solve, a :class:`Drift` when a plan may first pass at some step at a bound
    within ``tolerance`` of the relaxation's own, and None when its LPs did not finish
    within ``work`` or a bound is below the root bound over ``share`` (the sweep stops at
    the first such step). Each
    bound is the sum over the parts of ``milp``'s dynamics (:func:`parts_of`) of their LP
    relaxations' least cost, re-solved from the last basis with the labels' bounds changed:
    a part keeps only the rows within it and the shared ones, with its own copy of the
    labels, so the sum bounds the whole relaxation from below (a quadrotor's horizontal
    and vertical parts: the whole LP's bounds on the rescue's crossings in half its time).
    All None when the cost does not split."""
    prob = milp.prob
    part_of, count = parts_of(milp)
    iterations = max(1, work // max(1, len(prob.constraints)))
    parts = lp.relaxation_parts(prob, part_of, count, threads, iterations)
    if parts is None:
        return [None] * len(found)
    root = 0.0
    for h, _ in parts:
        status, value = lp.outcome(h)
        if status != lp.OPTIMAL:
            return [None] * len(found)
        root += value
    used = [h.getInfo().simplex_iteration_count for h, _ in parts]
    integer = [v.name for v in prob.variables() if v.cat == pulp.const.LpInteger]
    binaries = [[index[n] for n in integer if n in index] for _, index in parts]
    out = []
    for passage in found:
        labels = []
        for _, y in passage.labels:
            labels.append(y if isinstance(y, pulp.LpVariable) else None)
            if labels[-1] is None:
                break  # certain here (its cell the only one there): none first passes later
        columns = [np.array([index[y.name] for y in labels if y is not None], np.int32)
                   for _, index in parts]
        cells = list(passage.cell_of[:len(labels)])
        found_bounds = _bounds(parts, columns, labels, cells, used, iterations, binaries,
                               max(root + tolerance,
                                   root / mine if (mine := _share(passage, share)) > 0
                                   else float("inf")),
                               split=len(labels) >= SPLIT and usable_cores() > 1)
        if isinstance(found_bounds, tuple):
            out.append(Sweep(labels, found_bounds[0], root, found_bounds[1], passage.steps,
                             len(passage.cells)))
        elif found_bounds is not None and found_bounds[1] <= root + tolerance:
            out.append(Drift(labels, found_bounds[0], root, found_bounds[2]))
        else:
            out.append(None)
        for (h, _), cols in zip(parts, columns):  # as they were, for the next passage
            h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), np.ones(len(cols)))
    return out


def _share(passage: Passage, share: float) -> float:
    """The share of :func:`sweep` for ``passage``: none for several windows, whose
    relaxation flies between them and through the wall for less than any first passage:
    however close its root is to the least bound, branch and bound has every window's
    crossing times to enumerate (docs/encoding.md, "Several windows")."""
    return 1.0 if len(passage.cells) > 1 else share


def _bounds(parts, columns: list, labels: list, cells: list, used: list, iterations: int,
            binaries: list, useless: float, split: bool = False):
    """(bounds, whole) of :func:`sweep` for one passage's ``labels`` (their columns in each
    part: ``columns``); [step, bound, values] for the first step found whose bound is at
    most ``useless``, with every variable's value in the parts' LPs there; None when the
    LPs run out of their iterations. ``split``: the steps are taken in blocks (:data:`BLOCK`
    steps, or a window's), every other block on a copy of the parts' LPs in a thread of
    its own (HiGHS lets go of the GIL while it solves; a long window's later steps cost
    more, so halves would not be even), each copy within ``iterations``; the answer is the
    one taking them one after another gives."""
    n = len(labels)
    known = n if labels[-1] is not None else n - 1  # (the certain last step has no column)
    # the middle step first: a passage that cannot pay (a bound at most `useless`) is
    # usually so in the middle of its window, which the sweep in step order reaches late
    # (q1/CF with every deadline x3 ran out of its LPs' budget, 3 s, before it got there)
    # Several windows: one window's steps after another, so that each LP is re-solved
    # from the basis of the one a step before it in the same window, not from a path
    # through the other window
    order = sorted(range(n), key=lambda i: (cells[i], i))
    windows = sorted(set(cells))
    middle = order[n // 2] if len(windows) > 1 else n // 2
    steps = [middle, *(i for i in order if i != middle)]
    sweep = _Steps(steps, known, iterations, binaries, useless)
    if not split:
        sweep.run(parts, columns, used, range(n))
        return sweep.answer()
    # in blocks of steps; several windows: a window's steps one block (each LP warm from
    # the step before it in the same window, as in one run)
    block = [windows.index(cells[i]) if len(windows) > 1 else k // BLOCK
             for k, i in enumerate(steps)]
    mine = [k for k in range(n) if block[k] % 2 == 0]
    theirs = [k for k in range(n) if block[k] % 2 == 1]
    copy, copy_used = [(_copy(h), index) for h, index in parts], list(used)
    failed: list = []

    def second() -> None:
        try:
            sweep.run(copy, columns, copy_used, theirs)
        except BaseException as e:  # noqa: BLE001 - raised again below, in the caller's thread
            failed.append(e)
            sweep.stop_all()

    worker = threading.Thread(target=second, name="mtlc-sweep", daemon=True)
    worker.start()
    try:
        sweep.run(parts, columns, used, mine)
    except BaseException:
        sweep.stop_all()  # (the copy's run stops at its next step)
        raise
    finally:
        worker.join()
    if failed:  # (its steps were never taken: no answer without them)
        raise failed[0]
    for p, u in enumerate(copy_used):
        used[p] = max(used[p], u)
    return sweep.answer()


class _Steps:
    """The steps of one passage's sweep (:func:`_bounds`), in the order ``steps``, taken by
    one or two runs over positions in that order: each run takes its positions in order and
    stops at the first whose bound is at most ``useless`` or where its LPs run out of
    iterations, and at any position past the earliest such one found by either, so every
    position before that one is taken, as one run in order would."""

    def __init__(self, steps: list, known: int, iterations: int, binaries: list,
                 useless: float):
        self.steps, self.known, self.iterations = steps, known, iterations
        self.binaries, self.useless = binaries, useless
        self.bounds = [float("inf")] * len(steps)
        self.whole = [False] * len(steps)
        self.lock = threading.Lock()
        self.end = (len(steps), None)  # the earliest position that ends the sweep, and how

    def answer(self):
        """(bounds, whole), [step, bound, values] or None, as :func:`_bounds` returns."""
        position, how = self.end
        if position == len(self.steps):
            return self.bounds, self.whole
        return None if how == "out" else how

    def stop_all(self) -> None:
        """Make every run stop at its next step (one of them failed)."""
        self._stop(-1, "out")

    def _stop(self, position: int, how) -> None:
        with self.lock:
            if position < self.end[0]:
                self.end = (position, how)

    def run(self, parts, columns: list, used: list, positions) -> None:
        """Take the steps at ``positions`` (in order) on the LPs ``parts``, counting their
        iterations in ``used``."""
        known = self.known
        for position in positions:
            if position > self.end[0]:
                return
            i = self.steps[position]
            # first at step i: the labels before it 0, its own 1 (at a certain step: the
            # plans that pass no earlier), the later ones free
            lower, upper = np.zeros(known), np.ones(known)
            upper[:min(i, known)] = 0.0
            if i < known:
                lower[i] = 1.0
            total, integral = 0.0, True
            for p, (h, _) in enumerate(parts):
                h.changeColsBounds(known, columns[p], lower, upper)
                h.setOptionValue("simplex_iteration_limit", max(1, self.iterations - used[p]))
                h.run()
                used[p] += h.getInfo().simplex_iteration_count
                status, value = lp.outcome(h)
                if status == lp.OTHER and used[p] < self.iterations:
                    # not the budget: HiGHS lost its way from the last basis (q2/GH2 with
                    # every deadline x3 ended "unknown" after 42 iterations); once more
                    # from none
                    h.clearSolver()
                    h.run()
                    used[p] += h.getInfo().simplex_iteration_count
                    status, value = lp.outcome(h)
                if status not in (lp.OPTIMAL, lp.INFEASIBLE) or used[p] >= self.iterations:
                    self._stop(position, "out")
                    return
                if status == lp.INFEASIBLE:
                    total = float("inf")
                    break
                if integral:
                    values = h.getSolution().col_value
                    integral = all(abs(values[j] - round(values[j])) <= SearchConfig.integral
                                   for j in self.binaries[p])
                total += value
            if total <= self.useless:
                values = {}
                for h, index in parts:  # (a shared variable's is the last part's: unused)
                    col = h.getSolution().col_value
                    values.update((name, col[j]) for name, j in index.items())
                self._stop(position, [i, total, values])
                return
            self.bounds[i], self.whole[i] = total, integral and total != float("inf")


def _copy(h):
    """A second HiGHS instance holding ``h``'s LP, its bounds and its basis, with the same
    options."""
    import highspy

    other = highspy.Highs()
    for name in ("output_flag", "threads", "solver"):
        other.setOptionValue(name, h.getOptionValue(name)[1])  # ((status, value))
    other.passModel(h.getLp())
    other.setBasis(h.getBasis())
    return other


@contextmanager
def narrowed(prob: pulp.LpProblem, sweeps: list, threshold: float, floor: bool = False):
    """``prob`` with each sweep's first passage kept to the steps whose bound is below
    ``threshold``, and with ``floor``, its cost at least the least bound of a step kept;
    everything put back afterwards. The floor is the sweep's bound made the solver's: the
    narrowed MILP's relaxation spreads the first passage over the steps kept and flies
    through the wall for less than the least bound, so a solver not told it goes on
    proving what the sweep has already shown (where the optimum lies within the cost's
    tolerance of that bound, as long crossings' do)."""
    saved, rows = [], []
    try:
        least = max((min((b for b in s.bounds if b < threshold), default=-float("inf"))
                     for s in sweeps), default=-float("inf"))
        if floor and least > -float("inf"):  # (every plan kept costs at least that)
            prob += prob.objective >= least, "passage_floor"
            rows.append("passage_floor")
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
    optimal only when proven for it, its bound one for it; its seconds count the sweeps.

    Where the least bound's LP has whole binaries in every part, the whole LP is solved
    there once: a plan within the cost's tolerance of that bound is optimal (every plan
    costs at least the least bound), and no solver runs."""
    t0 = time.perf_counter()
    prob = milp.prob
    found = passages(milp.encoder)
    if not found:
        return None
    tolerance = cost_tolerance(prob, solver.config.input_resolution) or 0.0
    threads = solver.settings.threads or 1
    swept = sweep(milp, found, threads, tolerance=tolerance,
                  share=solver.config.passage_root_share)
    sweeps = [s for s in swept if isinstance(s, Sweep)]
    if not sweeps:
        drift = next((s for s in swept if isinstance(s, Drift)), None)
        cost = None if drift is None else _drift_plan(milp, drift, threads)
        if cost is not None and cost <= drift.root + tolerance:
            # every plan costs at least the root's bound: optimal to the tolerance
            return SolveResult(Status.OPTIMAL, cost, time.perf_counter() - t0, "highs",
                               bound=drift.root)
        return None
    binding = max(sweeps, key=lambda s: min(s.bounds))
    least = min(binding.bounds)
    if least == float("inf") or least <= binding.root + tolerance:
        return None  # (infeasible: the MILP's search says so, with its diagnosis)
    at = binding.bounds.index(least)
    if binding.whole[at] and _plan_at(prob, binding, at, least + tolerance, threads):
        return SolveResult(Status.OPTIMAL, float(pulp.value(prob.objective)),
                           time.perf_counter() - t0, "highs", bound=least)
    cfg = solver.config
    guess = cfg.passage_guess_long if binding.steps >= cfg.passage_long else cfg.passage_guess
    # Several windows: the least bound is the solver's floor. Through one window it only
    # slows CBC, whose narrowed relaxation there is not what keeps the proof (an optimum
    # well above the least bound); docs/encoding.md, "Several windows"
    floor = binding.windows > 1
    threshold = least + max(guess * abs(least), tolerance)
    total = solver.time_limit
    swept = time.perf_counter() - t0

    def within(used: float) -> Solver:
        return solver if total is None else solver.limited(max(total - used, min(total, 1.0)))

    with narrowed(prob, sweeps, threshold, floor):
        first = within(swept).solve(prob)
    spent = swept + first.seconds
    pruned = min(s.pruned_bound(threshold) for s in sweeps)  # (at least the threshold)
    if first.status is Status.OPTIMAL and first.objective <= pruned + tolerance:
        # every plan left out costs at least its first step's bound
        return dataclasses.replace(first, seconds=spent)
    if first.status not in (Status.OPTIMAL, Status.INFEASIBLE):
        bound = None if first.bound is None else min(first.bound, pruned)
        return dataclasses.replace(first, seconds=spent, bound=bound)
    # the guess was too low: a plan above it (its cost the next threshold), or none
    if first.status is Status.INFEASIBLE:
        res = within(spent).solve(prob)
        return dataclasses.replace(res, seconds=res.seconds + spent)
    kept, cost = (snapshot(prob), prob.status, prob.sol_status), first.objective
    with narrowed(prob, sweeps, cost, floor):
        res = within(spent).solve(prob, **below(solver, cost, tolerance))
    spent += res.seconds
    if res.status.has_solution and res.objective <= cost:
        return dataclasses.replace(res, seconds=spent)
    restore(prob, kept[0])  # (a run that ends without a better plan leaves junk)
    prob.status, prob.sol_status = kept[1:]
    if res.status in (Status.OPTIMAL, Status.INFEASIBLE):
        return SolveResult(Status.OPTIMAL, cost, spent, first.solver, bound=cost)
    bounds = [b for b in (res.bound, min(s.pruned_bound(cost) for s in sweeps))
              if b is not None]
    return SolveResult(Status.FEASIBLE, cost, spent, first.solver,
                       bound=min(bounds) if bounds else None)


def _lp_at(prob: pulp.LpProblem, labels: list, at: int, threads: int):
    """The whole LP relaxation of ``prob`` with the passage first at ``labels[at]``:
    (its value, every column's value, the column of each variable by name), or None
    when it has no optimum."""
    h, index = lp.relaxation(prob, threads)
    for y in labels[:at]:
        h.changeColBounds(index[y.name], 0.0, 0.0)
    if labels[at] is not None:
        h.changeColBounds(index[labels[at].name], 1.0, 1.0)
    h.run()
    status, value = lp.outcome(h)
    if status != lp.OPTIMAL:
        return None
    return value, h.getSolution().col_value, index


def _drift_plan(milp, drift: Drift, threads: int) -> float | None:
    """The cost of the drift's path completed into a plan of the MILP (its variables then
    hold it): the parts' LPs' path, or where those do not fit together the whole LP's at
    the same step; None when neither is a point of the MILP."""
    cost = _completed(milp, drift.values, threads)
    if cost is None:
        whole = _lp_at(milp.prob, drift.labels, drift.at, threads)
        if whole is not None:
            cost = _completed(milp, {name: whole[1][j] for name, j in whole[2].items()},
                              threads)
    return cost


def _completed(milp, values: dict, threads: int) -> float | None:
    """The cost of the plan whose states and inputs take ``values`` (by variable name: an
    LP's with the passage first at some step), its binaries and slacks completed by HiGHS
    (the MILP's variables then hold it), or None when that path is no point of the MILP
    (it cuts through the wall where the LP's labels are fractional)."""
    def value(e) -> float:
        if isinstance(e, pulp.LpVariable):
            return values[e.name]
        if isinstance(e, pulp.LpAffineExpression):
            return e.constant + sum(c * values[v.name] for v, c in e.items())
        return float(e)

    try:
        states = [[value(e) for e in row] for row in milp.x]
        inputs = [[value(e) for e in row] for row in milp.du]
    except KeyError:  # a state or input the LP had no column for: no path to complete
        return None
    return complete_start(milp.prob, plan_pins(milp.x, milp.du, states, inputs),
                          make_solver("highs", time_limit=60.0, threads=threads))


def _plan_at(prob: pulp.LpProblem, s: Sweep, at: int, most: float, threads: int) -> bool:
    """Whether the whole LP relaxation of ``prob`` with the passage first at ``s.labels[at]``
    is a plan costing at most ``most`` (its binaries whole); if so, ``prob``'s variables
    hold it (the binaries rounded)."""
    found = _lp_at(prob, s.labels, at, threads)
    if found is None or found[0] > most:
        return False
    _, values, index = found
    variables = prob.variables()
    for var in variables:
        v = values[index[var.name]]
        if var.cat == pulp.const.LpInteger and abs(v - round(v)) > SearchConfig.integral:
            return False
    for var in variables:
        v = values[index[var.name]]
        var.varValue = float(round(v)) if var.cat == pulp.const.LpInteger else v
    prob.status, prob.sol_status = pulp.LpStatusOptimal, pulp.LpSolutionOptimal
    return True
