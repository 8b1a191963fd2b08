"""Small linear programs solved by HiGHS in process.

highspy is loaded with PuLP already, where scipy.optimize would cost 0.3-0.7 s to import:
the checks that run before every sub-task's MILP (mtlc.deadlines) use this.
"""

from __future__ import annotations

import numpy as np

OPTIMAL, INFEASIBLE, UNBOUNDED, OTHER = "optimal", "infeasible", "unbounded", "other"
INF = float("inf")  # HiGHS's infinity (kHighsInf) for a missing bound


def minimize(c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, lo=None, hi=None,
             threads: int = 1):
    """min c·x subject to A_ub x <= b_ub, A_eq x = b_eq, lo <= x <= hi (None or ±inf: no
    bound; default x >= 0 as scipy's linprog). Returns (status, value), value None unless
    optimal.

    ``threads``: the count the mission's solver runs use (mtlc's default: 1). HiGHS's thread
    pool is process-wide and made by the first run; a later run that asks for another
    count gets no answer (mtlc.solver.HiGHS), and a pool with worker threads does not
    survive mtlc.race's fork. So this run asks for exactly that count: one thread makes no
    workers, and with more the race is told to start its entrants from a fork server."""
    return minimize_each([c], A_ub, b_ub, A_eq, b_eq, lo, hi, threads)[0]


def minimize_each(costs, A_ub=None, b_ub=None, A_eq=None, b_eq=None, lo=None, hi=None,
                  threads: int = 1) -> list[tuple[str, float | None]]:
    """:func:`minimize` for each cost vector of ``costs`` over the same rows and bounds: one
    HiGHS model, each solve started from the last one's basis."""
    import highspy

    costs = [np.asarray(c, float) for c in costs]
    n = len(costs[0])
    blocks, row_lo, row_hi = [], [], []
    if A_ub is not None and len(A_ub):
        blocks.append(np.asarray(A_ub, float))
        row_lo.append(np.full(len(A_ub), -np.inf)); row_hi.append(np.asarray(b_ub, float))
    if A_eq is not None and len(A_eq):
        blocks.append(np.asarray(A_eq, float))
        row_lo.append(np.asarray(b_eq, float)); row_hi.append(np.asarray(b_eq, float))
    A = np.vstack(blocks) if blocks else np.zeros((0, n))
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = n, len(A)
    lp.col_cost_ = costs[0]
    lp.col_lower_ = np.zeros(n) if lo is None else np.where(np.isfinite(lo), lo, -highspy.kHighsInf)
    lp.col_upper_ = (np.full(n, highspy.kHighsInf) if hi is None
                     else np.where(np.isfinite(hi), hi, highspy.kHighsInf))
    lp.row_lower_ = np.where(np.isfinite(np.concatenate(row_lo or [[]])),
                             np.concatenate(row_lo or [[]]), -highspy.kHighsInf)
    lp.row_upper_ = np.where(np.isfinite(np.concatenate(row_hi or [[]])),
                             np.concatenate(row_hi or [[]]), highspy.kHighsInf)
    cols, rows = np.nonzero(A.T)  # column-wise: by column, then row
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))])
    lp.a_matrix_.index_ = rows
    lp.a_matrix_.value_ = A[rows, cols]
    h = _highs(lp, threads)
    out = [outcome(h)]
    every = np.arange(n, dtype=np.int32)
    for c in costs[1:]:
        h.changeColsCost(n, every, c)
        h.run()
        out.append(outcome(h))
    return out


def _highs(lp, threads: int, iterations: int | None = None):
    """A HiGHS instance holding ``lp``, quiet, with the thread count :func:`minimize`
    explains, and run once (within ``iterations`` simplex iterations, if given)."""
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", max(1, threads))
    if iterations is not None:
        h.setOptionValue("solver", "simplex")
        h.setOptionValue("simplex_iteration_limit", int(iterations))
    h.passModel(lp)
    h.run()
    if threads > 1:
        from mtlc import solver
        solver.highs_ran_here = True
    return h


def outcome(h) -> tuple[str, float | None]:
    """(status, value) of the last run of ``h``, as :func:`minimize` returns them."""
    import highspy

    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kOptimal:
        return OPTIMAL, float(h.getInfo().objective_function_value)
    if status == highspy.HighsModelStatus.kInfeasible:
        return INFEASIBLE, None
    if status in (highspy.HighsModelStatus.kUnbounded,
                  highspy.HighsModelStatus.kUnboundedOrInfeasible):
        return UNBOUNDED, None
    return OTHER, None


def relaxation(prob, threads: int = 1, iterations: int | None = None):
    """The LP relaxation of the PuLP problem ``prob`` (every variable continuous within its
    bounds), solved once by HiGHS in process, by simplex within ``iterations`` if given:
    (the HiGHS instance, to re-solve with other bounds from its basis, and each variable's
    column index by name)."""
    variables = prob.variables()
    cost = {v.name: c for v, c in prob.objective.items()}
    lp = _lp(variables, prob.constraints.values(), cost, float(prob.objective.constant))
    return _highs(lp, threads, iterations), {v.name: j for j, v in enumerate(variables)}


def relaxation_parts(prob, part_of: dict, parts: int, threads: int = 1,
                     iterations: int | None = None):
    """The LP relaxation of ``prob`` split into ``parts`` smaller ones, a lower bound on
    it when summed: ``part_of`` maps a variable's name to its part (absent: shared, copied
    into every part at no cost). Each part keeps its variables and the shared ones, the
    rows with no variable of another part, and the objective's terms on its variables; a
    row over two parts is left out. Returns a list of (HiGHS instance, column index by
    name) per part, each solved once as :func:`relaxation`'s, or None when the objective
    has a term on a shared variable (it could not be split)."""
    cost = {v.name: c for v, c in prob.objective.items() if c}
    if any(name not in part_of for name in cost):
        return None
    columns: list = [[] for _ in range(parts)]
    shared = []
    for v in prob.variables():
        (shared if v.name not in part_of else columns[part_of[v.name]]).append(v)
    rows: list = [[] for _ in range(parts)]
    for c in prob.constraints.values():
        touched = {part_of[v.name] for v, _ in c.items() if v.name in part_of}
        if len(touched) > 1:
            continue
        for p in (touched or range(parts)):
            rows[p].append(c)
    out = []
    for p in range(parts):
        variables = columns[p] + shared
        part_cost = {v.name: cost[v.name] for v in columns[p] if v.name in cost}
        lp = _lp(variables, rows[p], part_cost, float(prob.objective.constant) if p == 0 else 0.0)
        out.append((_highs(lp, threads, iterations), {v.name: j for j, v in enumerate(variables)}))
    return out


def _lp(variables, constraints, cost: dict, offset: float):
    """A HiGHS LP of the PuLP ``variables`` (columns in that order, all continuous),
    ``constraints`` over them and the objective ``cost`` (coefficient by variable name)."""
    import highspy

    inf = highspy.kHighsInf
    index = {v.name: j for j, v in enumerate(variables)}
    n = len(variables)
    starts, rows, values, row_lo, row_hi = [0], [], [], [], []
    for c in constraints:
        for var, coef in c.items():
            if coef:
                rows.append(index[var.name]); values.append(coef)
        starts.append(len(rows))
        lo, hi = c.getLb(), c.getUb()
        row_lo.append(-inf if lo is None else lo)
        row_hi.append(inf if hi is None else hi)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = n, len(row_lo)
    lp.col_cost_ = np.array([cost.get(v.name, 0.0) for v in variables], float)
    lp.col_lower_ = np.array([-inf if v.lowBound is None else v.lowBound for v in variables],
                             float)
    lp.col_upper_ = np.array([inf if v.upBound is None else v.upBound for v in variables],
                             float)
    lp.row_lower_, lp.row_upper_ = np.array(row_lo, float), np.array(row_hi, float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.array(starts, np.int32)
    lp.a_matrix_.index_ = np.array(rows, np.int32)
    lp.a_matrix_.value_ = np.array(values, float)
    lp.offset_ = offset
    return lp
