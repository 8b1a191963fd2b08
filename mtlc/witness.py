"""Witness cuts: a least effort for each way a required disjunction can hold.

A sub-task that must reach a region at *some* step of a window (`eventually [a, b] in R`),
meet one of several parts (`or`) or end a wait (`until`) has, in the MILP's LP relaxation,
a disjunction `sum item_i >= 1` that any fractional spread satisfies: with 1/N at every
step of an eventually, no position need come near the region, and the effort bound is 0
whatever the distance (stlpy-like reach missions, a fetch in a warehouse aisle). The
encoder keeps the disjuncts (indicators item_i) of each disjunction required at step 0;
here, for each disjunct i, c_i is the LP relaxation's least effort with item_i = 1 (the
disjunct holds), and with witness weights 0 <= w_i <= item_i, sum w_i = 1,

    effort >= sum_i (c_i - tol) w_i

is added. It is valid: a plan in which disjunct i holds costs at least c_i, and in a plan
the weights can sit on disjuncts that hold, where every c_i they average is a bound
(docs/encoding.md, rule 8). A disjunct whose LP is infeasible holds in no plan and gets no
weight. The LP relaxation's bound becomes the least c_i at least.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pulp

from mtlc import lp
from mtlc.config import SearchConfig

# Off only to measure what the cuts do (benchmarks/run.py --parts witness, tests): the
# encoder then writes required disjunctions as `sum items >= 1`, as before them.
CUTS = True


# A disjunction of fewer disjuncts gets no cut: the relaxation spreads over few, branching
# settles them. Set from measurements, not derived (docs/performance.md, session 16): the
# cut's dense row made HiGHS slower on stlpy's SteppingStones (7 disjuncts: 0.90 -> 1.06 s)
# where EitherOr (10 and 13) went 1.46 -> 1.00 s and the rescue's take-offs (17) are
# proven from the witness plan with no MILP search
MIN_DISJUNCTS = 8

# The work the cuts of one MILP may take, in simplex iterations times the LP's rows, WORK
# plus WORK_PER_DISJUNCT for each disjunct (a longer window has more to gain, and its root
# LP is larger: a quadrotor's 30 s window, 5005 iterations over 4862 rows): deterministic,
# unlike seconds, so the MILP that comes out is the same on every machine
WORK = 4_000_000
WORK_PER_DISJUNCT = 300_000


@dataclass
class Cuts:
    """What :func:`add_witness_cuts` did and found: the cuts it added; the cheapest of the
    LPs it solved with a disjunct required, as its values by variable name (a plan for the
    MILP wherever every other row holds with those values, e.g. with no obstacle in the
    way), or None; and a lower bound on the MILP's optimum (the root LP's, or a finished
    set's least c_i), or None."""

    added: int = 0
    plan: dict | None = None
    plan_cost: float | None = None
    bound: float | None = None
    # the plan as a point of the MILP with the cuts, every variable's value by name, when
    # its binaries came out whole (nothing in the way of the disjunct it requires): then
    # it needs no completion by a solver (objectives.solve_from)
    point: dict | None = None
    sets: list = field(default_factory=list)  # per cut added: [(weight, c_i - tol, item)]


def add_witness_cuts(prob: pulp.LpProblem, effort, witnesses: list[list], tolerance: float,
                     threads: int = 1, work: int | None = None) -> Cuts:
    """Add one cut per set of ``witnesses`` (lists of indicators, the disjuncts of one
    disjunction) on the cost expression ``effort`` of ``prob``, each least cost lowered by
    ``tolerance`` (the absolute gap the cost is proven optimal to); returns :class:`Cuts`,
    with the cheapest LP's plan as a point of the MILP when it is one (:attr:`Cuts.point`).
    A set of fewer than MIN_DISJUNCTS disjuncts, or with a disjunct whose c_i is within
    ``tolerance`` of the root LP's bound (the cut would not raise it), adds nothing, and
    ``prob`` is then unchanged.

    The root LP and each c_i (re-solved from the last basis with one bound changed)
    share a budget of ``work`` simplex iterations times the LP's rows (None: WORK plus
    WORK_PER_DISJUNCT per disjunct): a set not finished within it adds nothing (a tour over a long window's quadrotor MILP, 10 000 rows, needs
    ~1000 iterations a disjunct)."""
    out = _add_cuts(prob, effort, witnesses, tolerance, threads, work)
    if out.plan is not None:
        out.point = _point(prob, out)
    return out


def _point(prob: pulp.LpProblem, cuts: Cuts) -> dict | None:
    """The values of every variable of ``prob`` at the cheapest witness LP's optimum, the
    binaries rounded, with each cut's weight on the cheapest disjunct that holds there;
    None when a binary is fractional (the plan then needs its binaries found: a start
    through an obstacle, or a spread over a tour's disjuncts). The LP kept every row of
    the MILP, and a plan in which disjunct i holds costs at least c_i, so the cut rows
    hold too."""
    values = dict(cuts.plan)
    variables = prob.variables()  # (each call walks every row)
    for var in variables:
        if var.cat == pulp.const.LpInteger and var.name in values:
            whole = round(values[var.name])
            if abs(values[var.name] - whole) > SearchConfig.integral:
                return None
            values[var.name] = float(whole)
    for weights in cuts.sets:
        held = [(c, w) for w, c, item in weights if _value(item, values) > 0.5]
        if not held:
            return None
        c, chosen = min(held, key=lambda e: e[0])
        if c > cuts.plan_cost + SearchConfig.integral:
            return None
        for w, _, _ in weights:
            values[w.name] = 1.0 if w is chosen else 0.0
    if any(var.name not in values for var in variables):
        return None
    return values


def _value(item, values: dict) -> float:
    e = _expression(item)
    return float(e.constant) + sum(c * values[v.name] for v, c in e.items())


def _add_cuts(prob: pulp.LpProblem, effort, witnesses: list[list], tolerance: float,
              threads: int = 1, work: int | None = None) -> Cuts:
    """The cuts of :func:`add_witness_cuts`, and the cheapest plan of their LPs."""
    witnesses = [items for items in witnesses if len(items) >= MIN_DISJUNCTS]
    out = Cuts()
    if not witnesses:
        return out
    if work is None:
        work = WORK + WORK_PER_DISJUNCT * sum(len(items) for items in witnesses)
    iterations = max(1, work // max(1, len(prob.constraints)))
    # per set, weights 0 <= w_i <= item_i summing to 1, as in the cut, so that fixing
    # w_i = 1 (a column bound) asks for item_i = 1
    exprs = [[_expression(item) for item in items] for items in witnesses]
    h, index = lp.relaxation(prob, threads, iterations)
    status, root = lp.outcome(h)
    if status != lp.OPTIMAL:
        return out  # infeasible, or past the budget: the MILP's search has the last word
    out.bound = root
    names = [None] * h.getNumCol()
    for name, j in index.items():
        names[j] = name
    used = h.getInfo().simplex_iteration_count
    at_root = h.getSolution().col_value
    columns = []
    for es in exprs:
        first = h.getNumCol()
        h.addCols(len(es), [0.0] * len(es), [0.0] * len(es), [1.0] * len(es), 0, [], [], [])
        for i, e in enumerate(es):
            coefs = {index[v.name]: -c for v, c in e.items() if c}
            h.addRow(-lp.INF, float(e.constant), len(coefs) + 1, [first + i, *coefs],
                     [1.0, *coefs.values()])
        h.addRow(1.0, 1.0, len(es), list(range(first, first + len(es))), [1.0] * len(es))
        columns.append(first)
    for s, items in enumerate(witnesses):
        def weight(i):
            return float(exprs[s][i].constant) + sum(c * at_root[index[v.name]]
                                                     for v, c in exprs[s][i].items())
        # the disjunct the relaxation leans on most first, the later of two (an eventually's
        # last steps are its cheapest when waiting is free): when it costs no more than the
        # root's bound, the cut cannot raise that bound, and the rest are not solved
        order = sorted(range(len(items)), key=lambda i: (-round(weight(i), 9), -i))
        least: dict = {}
        for i in order:
            if used >= iterations:
                return out
            j = columns[s] + i
            h.setOptionValue("simplex_iteration_limit", iterations - used)
            h.changeColBounds(j, 1.0, 1.0)
            h.run()
            used += h.getInfo().simplex_iteration_count
            status, value = lp.outcome(h)
            h.changeColBounds(j, 0.0, 1.0)
            if status not in (lp.OPTIMAL, lp.INFEASIBLE):
                return out  # the budget ran out: this set and the rest add nothing
            least[i] = value if status == lp.OPTIMAL else float("inf")
            if status == lp.OPTIMAL and (out.plan_cost is None or value < out.plan_cost):
                values = h.getSolution().col_value
                out.plan = {n: values[j] for j, n in enumerate(names) if n is not None}
                out.plan_cost = value
            if least[i] - tolerance <= root:
                break
        else:
            held = [c for c in least.values() if c != float("inf")]
            if held:  # (with none, no disjunct can hold: the MILP is infeasible)
                out.bound = max(out.bound, min(held))
            weights = []
            for i, c in sorted(least.items()):
                if c == float("inf"):
                    continue  # this disjunct holds in no plan
                w = pulp.LpVariable(f"witness{s}_{i}", 0, 1)
                prob += w <= items[i], f"witness{s}_{i}"
                weights.append((w, c - tolerance, items[i]))
            prob += pulp.lpSum(w for w, _, _ in weights) == 1, f"witness{s}"
            prob += (effort >= pulp.lpSum(c * w for w, c, _ in weights if c > 0),
                     f"witness{s}_cut")
            out.sets.append(weights)
            out.added += 1
    return out


def _expression(item) -> pulp.LpAffineExpression:
    return item if isinstance(item, pulp.LpAffineExpression) else pulp.LpAffineExpression(item)
