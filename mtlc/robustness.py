"""The robustness objective's search (docs/encoding.md, "Robustness"), as a chain of stages.

A *test* at level l is the sub-task's MILP rebuilt with rho >= l, which reachability
(reach.free_space_reach) shrinks to the cells and steps a plan that robust can use, and
which the solver maximizes rho in for a round. Its outcome is exact either way: a plan
proven there is optimal over all plans; "no plan" makes l a ceiling.

1. :class:`Descent`: the probe at the bound r̄ on rho (less ``probe_slack``) first; often r̄
   (how deep the goal can be entered) is the optimum and the probe finds and proves it.
   Each level no plan reaches (ruled out while building, or proven by the solver) is
   followed by a test ``descent`` of the way from epsilon up to it: the MILPs high up are
   small and their LP bound sits at the ceiling, so the solver settles them quickly. A
   test with neither a plan nor a proof in its time is *held*, and the search goes to the
   bottom, the MILP at rho >= epsilon, where plans are easiest to find.
2. :class:`Rounds`: a plan whose rho reaches the bound r̄ (to ``bound_reached``) is
   optimal, whatever its run proved: no plan is more robust. Any other plan not proven
   optimal is followed by a climb (the MILP rebuilt with
   that rho as a lower bound, smaller again, with the search that found it); a round that
   finds no better plan by one twice as long with the other search; with no plan at all,
   the held test gets half the time left, once.
3. :func:`finish`: the best plan back in its MILP's variables, settled (integers whole).
4. :func:`least_effort`: among plans as robust, one with little effort, in what is left of
   the sub-task's time.

Every constant is a field of :class:`mtlc.config.SearchConfig`; every solve goes through
``solver.solve`` and every build through ``problem.build``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mtlc.config import Budget, SearchConfig
from mtlc.objectives import restore, settle, snapshot
from mtlc.problem import Margin, SubtaskMILP, SubtaskProblem
from mtlc.solver import SolveResult, Solver, Status


@dataclass
class Best:
    milp: SubtaskMILP
    result: SolveResult
    rho: float
    values: dict  # its variables' values: later runs on the same MILP may overwrite them


@dataclass
class Search:
    """What the stages share: the problem, the solver and its config, the budget, every
    MILP built (with its level), and where the search stands."""

    problem: SubtaskProblem
    solver: Solver
    budget: Budget
    bottom: SubtaskMILP | None = None  # the MILP at rho >= epsilon, once built
    built: dict = field(default_factory=dict)  # id -> MILP
    current: SubtaskMILP | None = None  # the MILP of the last run
    result: SolveResult | None = None  # the last run's result
    search: str = "robustness"  # the last run's search
    limit: float = 0.0  # the last run's time
    held: SubtaskMILP | None = None  # a test with neither a plan nor a proof in its time
    ceiling: float | None = None  # the lowest level proven to have no plan
    top: float | None = None  # no plan is more robust (the problem's bound r̄)
    best: Best | None = None

    @property
    def config(self) -> SearchConfig:
        return self.solver.config

    @property
    def epsilon(self) -> float:
        return self.problem.mission.settings.epsilon

    def at(self, level: float | None, give_up: bool = False) -> SubtaskMILP:
        """The sub-task's MILP at rho >= level (None: epsilon), rho at most the ceiling. The
        MILP at epsilon without a ceiling is built once (it may come built)."""
        if level is None and self.ceiling is None:
            self.bottom = self.bottom or self.problem.build(Margin(robust=True))
            m = self.bottom
        else:
            m = self.problem.build(Margin(robust=True, rho_lo=level, rho_hi=self.ceiling),
                                   give_up=give_up)
        self.built[id(m)] = m
        return m

    def level_of(self, m: SubtaskMILP) -> float:
        return self.epsilon if m.level is None else m.level

    def run(self, m: SubtaskMILP, search: str, limit: float) -> SolveResult:
        """Solve ``m`` for at most ``limit`` of what is left; the result becomes current."""
        self.current, self.search, self.limit = m, search, limit
        if self.budget.exhausted:  # (a limit of 0 would be read as none)
            self.result = SolveResult(Status.TIMEOUT, None, 0.0, self.solver.name)
        else:
            self.result = self.solver.solve(m.prob, search=search,
                                            time_limit=min(limit, self.budget.left))
            self.budget.charge(self.result.seconds)
        return self.result


class Descent:
    """Tests from the bound down, while none has a plan (module docstring, stage 1)."""

    def run(self, s: Search) -> Search:
        cfg, eps = s.config, s.epsilon
        top = s.top = s.problem.robustness_bound()  # no plan is more robust
        level = top - cfg.probe_slack if cfg.probe_slack is not None else eps
        search, limit = "robustness", cfg.round_seconds or cfg.probe_seconds
        floor, runs = eps + cfg.descent_floor * (level - eps), 0
        while level > floor and runs < cfg.descent_tests and not s.budget.exhausted:
            m = s.at(level, give_up=True)
            if not m.encoder.infeasible_reasons:  # else: ruled out while building
                r, runs = s.run(m, search, limit), runs + 1
                if r.status.has_solution or r.status is Status.ERROR:
                    return s
                if r.status is Status.TIMEOUT or r.seconds >= cfg.held_fraction * limit:
                    s.held = m  # neither a plan nor a proof in its time: too hard up here
                    break
            # no plan reaches this level: it caps rho, and so the big-M, in every later
            # MILP; the next test is below it
            s.ceiling = level
            level, search = eps + cfg.descent * (level - eps), "proof"
        s.run(s.at(None), "robustness", cfg.round_seconds or s.budget.total)
        return s


class Rounds:
    """Climb from the plan found until a round proves it or the time is up (stage 2)."""

    def run(self, s: Search) -> Search:
        cfg = s.config
        first = cfg.round_seconds or s.budget.total
        held_used = False
        while True:
            res, improved = s.result, self.record(s)
            if self.at_the_bound(s):
                return s
            if res.status is Status.INFEASIBLE and s.best is not None:
                # a rebuilt MILP has a plan (the best one, above its bound): a solver
                # stopped in its presolve says so at a short limit; another round
                res = s.result = SolveResult(Status.TIMEOUT, None, res.seconds, res.solver)
            if (res.status in (Status.OPTIMAL, Status.INFEASIBLE, Status.ERROR)
                    or s.budget.exhausted):
                return s
            current, search, limit = s.current, s.search, s.limit
            if improved and (s.best.rho - cfg.round_slack
                             > s.level_of(current) + cfg.round_slack):
                # a smaller MILP for the next round, with the search that found the plan
                current, limit = s.at(s.best.rho - cfg.round_slack), first
            elif s.best is None and s.held is not None and not held_used:
                # no plan at all yet, from the top or the bottom: half the rest, once, to
                # the held test's MILP, whose plans are the most robust
                current, held_used = s.held, True
                search, limit = "robustness", s.budget.left / 2
            elif s.best is None:  # no plan at all yet: no restarts, the solver's whole
                search, limit = "robustness", s.budget.left  # portfolio for the rest
            else:  # the other search, for twice as long
                search, limit = ("proof" if search == "robustness" else "robustness"), limit * 2
            s.run(current, search, limit)

    @staticmethod
    def at_the_bound(s: Search) -> bool:
        """Whether the best plan's rho reaches the bound r̄, to ``bound_reached``; it is then
        marked optimal. A run that found it at a lower level often cannot tell (q1/CF of
        the rescue: rho 0.4 found in a climb from 0.227, then 27 s of rounds at 0.3999 to
        prove what the bound says)."""
        if s.best is None or s.top is None or s.best.rho < s.top - s.config.bound_reached:
            return False
        if s.best.result.status is not Status.OPTIMAL:
            r = s.best.result
            s.best.result = SolveResult(Status.OPTIMAL, r.objective, r.seconds, r.solver,
                                        r.objective)
        return True

    @staticmethod
    def record(s: Search) -> bool:
        """Keep the last run's plan if it is better (or proven); whether it improved."""
        if not s.result.status.has_solution:
            return False
        rho = float(s.current.rho.value())
        improved = s.best is None or rho > s.best.rho + 1e-6
        if improved or s.result.status is Status.OPTIMAL:
            s.best = Best(s.current, s.result, rho, snapshot(s.current.prob))
        return improved


def finish(s: Search) -> tuple[SubtaskMILP, SolveResult]:
    """The best plan back in its MILP, settled; the result's time is the whole search's and
    the MILP's build time every build's (stage 3). A later round that found nothing leaves
    the plan found standing, with that round's status: not proven optimal."""
    build = sum(m.build_seconds for m in s.built.values())
    spent = s.budget.spent
    if s.best is None:
        s.current.build_seconds = build
        res = s.result
        return s.current, SolveResult(res.status, res.objective, spent, res.solver, res.bound)
    chosen = s.best.milp
    restore(chosen.prob, s.best.values)
    chosen.build_seconds = build
    settled = settle(s.solver, chosen.prob, s.best.result)
    spent += settled.seconds - s.best.result.seconds
    return chosen, SolveResult(settled.status, settled.objective, spent, settled.solver,
                               settled.bound)


def maximize_robustness(problem: SubtaskProblem, solver: Solver, budget: Budget,
                        bottom: SubtaskMILP | None = None) -> tuple[SubtaskMILP, SolveResult]:
    """Maximize rho (stages 1-3); returns the MILP whose variables hold the best plan and
    the result: OPTIMAL when the round that found it proved it. ``bottom``: the MILP at
    rho >= epsilon if already built."""
    s = Search(problem, solver, budget, bottom)
    for stage in (Descent(), Rounds()):
        s = stage.run(s)
    return finish(s)


def least_effort(milp: SubtaskMILP, rho: float, res: SolveResult, solver: Solver) -> SolveResult:
    """Among plans as robust as the one found, one with little effort (stage 4). With rho
    held at the value found, first an LP over the plan's own discrete choices (its binaries
    fixed), then, with time left of the sub-task's ``subtask_seconds`` (the search's solves
    and builds, that LP and a solver's ``overrun`` counted), the MILP over all of them with
    the "proof" search; the plan with less effort wins. The result's status is the
    search's: whether rho is optimal. The least effort at the rho found over all plans is
    `--clearance rho`."""
    cfg = solver.config
    prob = milp.prob
    prob += milp.rho >= rho - cfg.robustness_floor, "robustness_floor"
    prob.setObjective(milp.effort)
    spent = res.seconds
    best = snapshot(prob)
    lp = settle(solver, prob, None)
    spent += lp.seconds
    if lp.status.has_solution:
        best = snapshot(prob)
    effort = lp.objective if lp.status.has_solution else None
    budget = min(cfg.subtask_seconds - spent - milp.build_seconds - cfg.overrun,
                 cfg.effort_stage_seconds)
    if solver.time_limit:
        budget = min(budget, solver.time_limit)
    if effort is not None and effort <= 1e-9:  # no effort at all: nothing to improve
        mip = SolveResult(Status.OPTIMAL, effort, 0.0, lp.solver, effort)
    elif budget < cfg.effort_stage_min_seconds:
        mip = SolveResult(Status.TIMEOUT, None, 0.0, lp.solver)
    else:
        mip = solver.solve(prob, search="proof", time_limit=budget)
        if mip.status.has_solution:
            mip = settle(solver, prob, mip)
    spent += mip.seconds
    if mip.status.has_solution and (effort is None or mip.objective <= effort):
        best, effort = snapshot(prob), mip.objective
    restore(prob, best)  # a run that ends without a better plan leaves junk
    if effort is None:
        effort = float(milp.effort.value())
    effort = max(effort, 0.0)  # a sum of magnitudes: below 0 only by the LP's tolerance
    return SolveResult(res.status, effort, spent, res.solver,
                       effort if res.status is Status.OPTIMAL and mip.status is Status.OPTIMAL
                       else None)
