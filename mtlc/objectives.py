"""A sub-task's objective as a strategy: how its MILP is built and searched for a plan.

``Effort`` (the paper's sum |u|) and ``Clearance`` (least effort with every atom a fixed
margin clear) are one MILP each. ``Robustness`` maximizes rho, then spends what is left of
the sub-task's time on the least effort at that rho (:mod:`mtlc.robustness`). Each has
``model(problem)``, the MILP that stands for the sub-task (what ``mtlc export`` writes), and
``solve(problem, solver, milp=None) -> Outcome``; the solver is the only thing they call,
so a test can hand them a fake one.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pulp

from mtlc import passage
from mtlc.config import Budget
from mtlc.errors import UsageError
from mtlc.model import Settings, SubTask
from mtlc.problem import PLAIN, Margin, SubtaskMILP, SubtaskProblem
from mtlc.solver import (SolveResult, Solver, Status, below, complete_start, cost_tolerance,
                         make_solver, plan_pins, restore, snapshot)


@dataclass
class Outcome:
    """What an objective's search found: the MILP whose variables hold the plan (when
    ``result`` has one), and for robustness the rho found and the states of the plan that
    reached it (before the least-effort stage), with whether that rho is proven optimal."""

    milp: SubtaskMILP
    result: SolveResult
    rho: float | None = None
    robust_states: np.ndarray | None = None
    rho_optimal: bool = False


class Effort:
    kind = "effort"
    margin = None  # what the hand-off into this sub-task must keep (none beyond epsilon)

    def model(self, problem: SubtaskProblem) -> SubtaskMILP:
        return problem.build(PLAIN)

    def solve(self, problem: SubtaskProblem, solver: Solver,
              milp: SubtaskMILP | None = None) -> Outcome:
        milp = milp or self.model(problem)
        if milp.crosses:
            solver = solver.crossing()
        if milp.start is not None:
            return Outcome(milp, solve_from(milp, solver, milp.start, milp.start_bound,
                                             point=milp.start_point))
        t0 = time.perf_counter()
        res = stay(problem, milp, solver)
        if res is None and passage.CUTS:
            res = passage.solve_narrowed(milp, solver)
        if res is None:  # (the seconds of what did not answer count too)
            tried = time.perf_counter() - t0
            res = solver.solve(milp.prob)
            res = dataclasses.replace(res, seconds=res.seconds + tried)
        return Outcome(milp, res)


def stay(problem: SubtaskProblem, milp: SubtaskMILP, solver: Solver) -> SolveResult | None:
    """``milp`` (an effort MILP) solved by staying where the sub-task starts, or None. When
    the start is at rest in its mode (no input deviation keeps it there), staying put is
    a plan of no effort, so an optimal one, wherever it is a point of the MILP: the monitor
    first asks whether it keeps the formula and the obstacles (cheap, and a crossing's
    eventually fails it), then HiGHS completes its binaries with the states and inputs
    pinned, which decides it for the MILP itself (the separation, the hand-off, `end`).
    A wait whose MILP is large gains most: the rescue's q2/D with every deadline x3 (120
    steps, 16,886 rows) took CBC 5.5 s to prove its plan of no effort."""
    from mtlc import monitor
    from mtlc.accept import measure

    t0 = time.perf_counter()
    model = problem.vehicle.modes[problem.task.mode].dynamics
    x0 = np.asarray(problem.x0, float)
    rest = np.zeros(model.m)
    if x0.shape != (model.n,) or not np.allclose(model.step(x0, rest), x0, rtol=0.0, atol=1e-9):
        return None
    states = np.repeat(x0[None, :], milp.N + 1, axis=0)
    verdict, rho = measure(problem, states, monitor.regions_of(problem.mission))
    if not verdict.holds or rho < 0.0:
        return None
    pins = plan_pins(milp.x, milp.du, states, np.zeros((milp.N, model.m)))
    cost = complete_start(milp.prob, pins, make_solver(
        "highs", time_limit=60.0, threads=solver.settings.threads))
    if cost is None or cost > (cost_tolerance(milp.prob, solver.config.input_resolution) or 0.0):
        return None  # (the caller's solve then sets every variable again)
    return SolveResult(Status.OPTIMAL, cost, time.perf_counter() - t0, "highs", bound=0.0)


def solve_from(milp: SubtaskMILP, solver: Solver, start, bound: float | None = None,
               left: float | None = None, point: dict | None = None,
               warm: bool = True) -> SolveResult:
    """``milp`` solved from the plan ``start`` (states, inputs) as a MIP start, completed
    by HiGHS (solver.complete_start); ``left``: seconds for the solve after it (None: the
    solver's limit). When the completed start costs no more than ``bound`` (a lower bound
    on the optimum) plus the cost's tolerance, it is optimal and no solver runs; when the
    solver ends with nothing better, the start is the plan (feasible: it keeps every row),
    with the solver's bound. A start that is no point of the MILP is dropped. ``point``:
    the start as every variable's value, when it is known to be a point of the MILP (the
    witness LP's plan with whole binaries, mtlc.witness.Cuts.point): no completion then."""
    t0 = time.perf_counter()
    if point is not None:
        for var in milp.prob.variables():
            var.varValue = point[var.name]
        cost = float(pulp.value(milp.prob.objective))
    else:
        pins = plan_pins(milp.x, milp.du, *start)
        cost = complete_start(milp.prob, pins, make_solver(
            "highs", time_limit=60.0, threads=solver.settings.threads))
    completing = time.perf_counter() - t0
    if left is not None:
        left = max(left - completing, min(left, 1.0))
    run = solver if left is None else solver.limited(left)
    if cost is None:  # no point of this MILP: solve it from nothing
        res = run.solve(milp.prob)
        return dataclasses.replace(res, seconds=res.seconds + completing)
    tolerance = cost_tolerance(milp.prob, solver.config.input_resolution) or 0.0
    if bound is not None and cost <= bound + tolerance:
        return SolveResult(Status.OPTIMAL, cost, completing, "highs", bound=min(bound, cost))
    values = snapshot(milp.prob)
    res = run.solve(milp.prob, warm_start=warm, **below(run, cost, tolerance))
    if not res.status.has_solution or res.objective > cost:
        restore(milp.prob, values)  # (an optimum above the start is one to tolerance)
        status = Status.OPTIMAL if res.status is Status.OPTIMAL else Status.FEASIBLE
        bound = None if res.bound is None else min(res.bound, cost)
        res = dataclasses.replace(res, status=status, objective=cost, bound=bound)
    return dataclasses.replace(res, seconds=res.seconds + completing)


class Clearance(Effort):
    kind = "clearance"

    def __init__(self, clearance: float):
        self.clearance = self.margin = clearance

    def model(self, problem: SubtaskProblem) -> SubtaskMILP:
        return problem.build(Margin(clearance=self.clearance))

    def solve(self, problem, solver, milp=None) -> Outcome:
        milp = milp or self.model(problem)
        res = (solver.solve(milp.prob) if milp.start is None
               else solve_from(milp, solver, milp.start, milp.start_bound,
                               point=milp.start_point))
        if res.status.has_solution:
            res = settle(solver, milp.prob, res)
        return Outcome(milp, res)


class Robustness(Effort):
    kind = "robustness"

    def __init__(self, epsilon: float):
        self.margin = epsilon  # the next sub-task's start must already be rho >= epsilon

    def model(self, problem: SubtaskProblem) -> SubtaskMILP:
        return problem.build(Margin(robust=True))

    def solve(self, problem, solver, milp=None) -> Outcome:
        from mtlc.robustness import least_effort, maximize_robustness

        milp, res = maximize_robustness(problem, solver, Budget.of(solver.time_limit), milp)
        if not res.status.has_solution:
            return Outcome(milp, res)
        rho = float(milp.rho.value())
        states = milp.states()
        optimal = res.status is Status.OPTIMAL
        return Outcome(milp, least_effort(milp, rho, res, solver), rho, states, optimal)


def objective_for(task: SubTask, settings: Settings, encoding: str) -> Effort:
    """The task's own objective or clearance, else the mission's."""
    clearance = task.clearance if task.clearance is not None else settings.clearance
    kind = task.objective or ("effort" if clearance is not None else settings.objective)
    if (kind == "robustness" or clearance is not None) and encoding == "paper":
        raise UsageError("the robustness objective and clearances need the fast encoding",
                         hint="drop `--encoding paper` (the fast encoding is exact)")
    if kind == "robustness":
        return Robustness(settings.epsilon)
    if clearance is not None:
        return Clearance(clearance)
    return Effort()


# ------------------------------------------------------------ plans held in the variables
def settle(solver: Solver, prob: pulp.LpProblem, res: SolveResult | None) -> SolveResult:
    """Re-solve ``prob`` as an LP with its integer variables fixed at their rounded values,
    and keep that plan: the one whose rho and clearance the monitor checks.

    A MILP solver accepts an integer within its integrality tolerance (1e-6 for CBC and
    HiGHS) of a whole number, and a big-M of M metres turns that into up to M * 1e-6 of
    slack: q2/DG under HiGHS ended 1.4e-6 m short of the rho it reported. With the choices
    fixed, the plan meets every constraint to the LP's feasibility tolerance. A plan whose
    integers are already whole (to the config's ``integral``, CBC's usual answer) is kept as
    it is, without the LP.
    ``res``: the MILP run whose plan is settled (its status is kept, the time added), or
    None to fix the values the variables hold. If the LP finds no solution, the MILP's
    values stay and the LP's status is returned for ``res=None``."""
    fixed = [(var, var.lowBound, var.upBound) for var in prob.variables()
             if var.cat == pulp.const.LpInteger]
    integral = solver.config.integral
    if res is not None and all(var.varValue is not None and
                               abs(var.varValue - round(var.varValue)) <= integral
                               for var, _, _ in fixed):
        return res  # whole numbers already: nothing to settle
    before = snapshot(prob)
    for var, _, _ in fixed:
        var.lowBound = var.upBound = round(var.varValue)
    try:
        lp = solver.solve(prob)
    finally:
        for var, lo, hi in fixed:
            var.lowBound, var.upBound = lo, hi
    if not lp.status.has_solution:
        restore(prob, before)
    if res is None:
        return lp
    objective = lp.objective if lp.status.has_solution else res.objective
    return SolveResult(res.status, objective, res.seconds + lp.seconds, res.solver, res.bound)
