"""Why a sub-task has no plan, in the user's terms (STYLE: explain failures).

:func:`explain` names the vehicle, the sub-task and the part that cannot be met, by solving
relaxations of the sub-task's problem (:meth:`mtlc.problem.SubtaskProblem.relaxed`): without
its hand-off and the other vehicles, without its formula, without one conjunct at a time.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pulp

from mtlc import monitor
from mtlc.conflicts import start_broken
from mtlc.deadlines import LANDING, deadline_hint, tour_reason
from mtlc.errors import NoPlanError, SolverError
from mtlc.formula_text import part_str, part_text
from mtlc.legs import sequence, tour
from mtlc.milp import conjuncts, step0_obligation, union_regions
from mtlc.model import Formula, Op
from mtlc.problem import PLAIN, Handoff, Margin, SubtaskMILP, SubtaskProblem
from mtlc.solver import SOLVERS, SolveResult, Solver, Status


def explain(problem: SubtaskProblem, solver: Solver, res: SolveResult, plan,
            confirmed: SolveResult | None = None) -> NoPlanError:
    """The error for a sub-task whose search ended with ``res`` and no plan; ``plan``: the
    partial plan so far (kept in the error for the JSON); ``confirmed``: the second
    solver's agreeing verdict, if one was asked."""
    v, task, mission = problem.vehicle, problem.task, problem.mission
    what = f"is infeasible ({_who(res, confirmed)})" if res.status is Status.INFEASIBLE else (
        "found no solution within the time limit" if res.status is Status.TIMEOUT
        else f"failed ({res.status.value})")
    reason, hint = None, None
    if res.status is Status.INFEASIBLE:
        reason, hint = culprit(problem, solver)
    msg = f"{v.name}/{task.name} ({task.mode}) {what}"
    if reason:
        msg += f": {reason}"
    if res.status is Status.TIMEOUT:
        hint = "raise `time_limit` or shorten the sub-task's horizon"
        if tour(task) is not None:  # (its legs found no plan either, or it would have one)
            hint = ("it must reach several regions in one window, a search over every order "
                    "and timing: write one sub-task per region, in the order you want, or "
                    "raise `time_limit`")
        elif sequence(task) is not None:
            hint = ("it must reach several regions in turn in one window, a search over "
                    "every timing: write one sub-task per region, or raise `time_limit`")
    return NoPlanError(msg, task.span, hint, partial=plan, source=mission.source)


def start_violation(problem: SubtaskProblem, plan) -> NoPlanError | None:
    """The error for a first sub-task whose given start already breaks what its formula
    asks of step 0 (e.g. a start inside a region the formula forbids), found without a
    solver (:func:`mtlc.conflicts.start_broken`); None when the start is fine."""
    v, task = problem.vehicle, problem.task
    pos = problem.x0[list(v.modes[task.mode].dynamics.position)]
    d = start_broken(problem.mission, v, task, pos, problem.formula,
                     {n: traj[:1] for n, traj in problem.others.items()})
    if d is None:
        return None
    return NoPlanError(d.message, d.span, d.hint, partial=plan, source=problem.mission.source)


# Who is asked to confirm a solver's "infeasible": the two other solvers, raced, the first
# entrant the one a race runs alone on one core or beside busier vehicles. SCIP first: it
# proves infeasibility where CBC, the one asked before, ran its whole limit without
# deciding (a patrol that must recur faster than it can fly: docs/performance.md,
# session 23).
CONFIRMERS = {"cbc": ("scip", "highs"), "highs": ("scip", "cbc"), "scip": ("highs", "cbc")}


def second_opinion(milp: SubtaskMILP, first: Solver, res: SolveResult) -> SolveResult | None:
    """Ask the solvers other than the one that answered ``res`` (infeasible), raced,
    whether ``milp``, the MILP it proved infeasible (the sub-task's, or a relaxation of
    it), has any plan: its feasibility alone, the objective dropped, so the first proof
    either way ends it. The result names the solver that answered, or, with no proof from
    either, both ("scip and cbc"). None when no other solver is installed."""
    from mtlc.race import race

    others = tuple(s for s in (SOLVERS[n](first.settings)
                               for n in CONFIRMERS.get(res.solver, ("highs", "cbc")))
                   if s.available())
    if not others:
        return None
    prob = milp.prob
    prob.setObjective(pulp.LpAffineExpression())
    try:
        out = race(prob, others, "feasibility", first.time_limit)
    except SolverError:
        return None
    if out.status.has_solution or out.status is Status.INFEASIBLE:
        return out
    return dataclasses.replace(out, solver=" and ".join(s.name for s in others))


# What HiGHS gets first of a feasibility question when the mission's solver is CBC or SCIP:
# these questions are small MILPs, many of them infeasible, which HiGHS decides far sooner
# than CBC (docs/performance.md, session 33); the mission's solver still has the last word
# on what HiGHS leaves open
FIRST_ASK_SECONDS = 2.0


def _any_plan(prob, solver: Solver) -> SolveResult:
    """Whether ``prob`` has a plan, asked as such: the objective dropped, so the first plan
    found ends the search. Under CBC or SCIP, HiGHS is asked first, briefly; what it does
    not decide in that time goes to ``solver``."""
    prob.setObjective(pulp.LpAffineExpression())
    if solver.name in ("cbc", "scip"):
        highs = SOLVERS["highs"](solver.settings)
        if highs.available():
            first = highs.limited(FIRST_ASK_SECONDS if solver.time_limit is None
                                  else min(FIRST_ASK_SECONDS, solver.time_limit))
            out = first.solve(prob, search="feasibility")
            if out.status.has_solution or out.status is Status.INFEASIBLE:
                return out
    return solver.solve(prob, search="feasibility")


def disagreement(problem: SubtaskProblem, res: SolveResult, other: SolveResult) -> SolverError:
    """The error for two solvers that disagree on whether a sub-task has a plan."""
    v, task = problem.vehicle, problem.task
    found = ("finds a plan" if other.status.has_solution
             else f"ends with `{other.status.value}`")
    return SolverError(f"the solvers disagree on {v.name}/{task.name} ({task.mode}): "
                       f"{res.solver} proves it infeasible, {other.solver} {found}",
                       task.span, f"a solver bug, not a verdict: try `--solver {other.solver}` "
                       "and report the mission file", source=problem.mission.source)


def explain_clearance(problem: SubtaskProblem, solver: Solver, clearance: float,
                      plan) -> NoPlanError:
    """The error for a clearance that cannot be kept, with the best robustness there is;
    when not even epsilon can be kept, the sub-task has no plan at all, and the error says
    why as :func:`culprit` finds it."""
    task, who = problem.task, f"{problem.vehicle.name}/{problem.task.name} ({problem.task.mode})"
    milp = problem.build(Margin(robust=True))
    res = solver.solve(milp.prob, search="robustness")
    if not res.status.has_solution:
        reason, hint = culprit(problem, solver)
        return NoPlanError(f"{who} is infeasible, with or without a clearance: {reason}",
                           task.span, hint, partial=plan, source=problem.mission.source)
    best = float(milp.rho.value())
    return NoPlanError(f"{who} cannot keep a clearance of {clearance:g} m", task.span,
                       f"the best achievable robustness is {best:.3g} m", partial=plan,
                       source=problem.mission.source)


def _feasible(problem: SubtaskProblem, solver: Solver) -> bool:
    return _any_plan(problem.build(PLAIN).prob, solver).status.has_solution


def culprit(problem: SubtaskProblem, solver: Solver) -> tuple[str, str | None]:
    """(reason, hint) for an infeasible sub-task."""
    mission, task = problem.mission, problem.task
    alone = problem.relaxed(handoff=Handoff(rest=False), separation={})
    if _feasible(alone, solver):
        if not _feasible(problem.relaxed(separation={}), solver):
            return _end_reason(problem, _box_causes(problem, solver))
        names = ", ".join(problem.others) or "other vehicles"
        fixed = (f"{names}'s plan is" if len(problem.others) == 1
                 else f"the plans of {names} are")
        return (f"it conflicts with the plan of higher-priority {names} "
                "(minimum separation or an exclusive region)",
                f"{fixed} fixed when this one is made, and each vehicle stays where its "
                "plan ends: put this vehicle first in `priority`, give this sub-task more "
                "time (a longer interval or a waiting sub-task), or plan every vehicle as "
                "one MILP with `mtlc solve --monolithic`, which does not fix the others' "
                "plans first")
    if not _feasible(alone.relaxed(include_formula=False), solver):
        return ("even without its formula, the mode's limits and the obstacles leave no "
                "trajectory", "check the start state against the mode's limits")
    toured = tour_reason(alone.mission, alone.vehicle, alone.task, alone.x0)
    if toured is not None:
        return toured
    parts = conjuncts(task.formula)
    needed = _needed(alone, len(parts), solver) if len(parts) > 1 else []
    if len(needed) == 1:
        part = parts[needed[0]]
        return f"`{part_text(part, mission)}` cannot be met", _hint(alone, solver, part)
    if needed:
        texts = [f"`{part_text(parts[j], mission)}`" for j in needed]
        listed = ", ".join(texts[:-1]) + f" and {texts[-1]}"
        # what the first of them needs, said as for it alone (a deadline whose distance
        # fits, and the region that cuts every path), or else that they disagree
        hint = _hint(alone, solver, parts[needed[0]]) or (
            f"each of them holds in some plan of the {task.mode} mode, but no plan meets "
            "them all at once: change one of them (its interval, its regions) so that "
            "they agree")
        return f"{listed} cannot be met together", hint
    text = task.text or part_text(task.formula, mission)
    return f"`{text}` cannot be met", _hint(alone, solver, task.formula)


def _needed(problem: SubtaskProblem, count: int, solver: Solver) -> list[int]:
    """Indices of top-level conjuncts that cannot hold together while each subset of them
    can (a deletion filter: a conjunct without which the rest still has no plan is dropped
    for good). The first conjunct whose dropping gives a plan is tried alone first, so a
    single culprit costs two solves past the search for it."""
    every = frozenset(range(count))
    known: dict = {}  # (the filter's first test can be the search's: solved once)

    def infeasible(kept) -> bool:
        kept = frozenset(kept)
        if kept not in known:
            known[kept] = not _feasible(problem.relaxed(drop_conjuncts=every - kept), solver)
        return known[kept]

    first = next((j for j in range(count) if not infeasible(every - {j})), None)
    if first is not None and infeasible({first}):
        return [first]
    keep = set(every)
    for i in range(count):
        if i != first and infeasible(keep - {i}):
            keep -= {i}
    return sorted(keep)


def _hint(problem: SubtaskProblem, solver: Solver, part: Formula) -> str | None:
    """The deadline hint for ``part``; when the straight line to its region fits in the
    deadline, the distance is not what fails, and the hint names what cuts every path
    instead: a region (an obstacle, or one the formula forbids) without which the
    sub-task has a plan."""
    mission, v, task = problem.mission, problem.vehicle, problem.task
    waiting = _waiting_hint(problem, part)
    if waiting is not None:
        return waiting
    recurring = _recurrence_hint(problem, part) or _until_hint(problem, part)
    if recurring is not None:
        return recurring
    hint, met = deadline_hint(mission, v, task, part, problem.x0)
    if not met:
        return hint
    # the bound is a relaxation: that it fits proves nothing, so first the part alone with
    # nothing in the way, which fails when the dynamics (speeding up) are what does not fit
    bare = _alone_in_the_open(problem, part)
    if _any_plan(bare.build(PLAIN).prob, solver).status is Status.INFEASIBLE:
        return (f"{hint}, but even alone, with nothing in the way, no trajectory from its "
                "start state meets it: that bound counts top speed from the first step, "
                "and speeding up, slowing down and turning take longer; give it more time")
    forbidden = [n.args[0].region for n in problem.formula.walk()
                 if n.op is Op.NOT and n.args[0].op is Op.IN and n.args[0].vehicle is None]
    cuts = [name for name in dict.fromkeys([*mission.obstacles, *forbidden])
            if _feasible(problem.without_region(name), solver)]
    if len(cuts) == 1:
        return (f"{hint}: the distance is not what fails; every path that meets it in "
                f"time enters {cuts[0]}")
    if cuts:
        listed = ", ".join(cuts[:-1]) + f" and {cuts[-1]}"
        return (f"{hint}: the distance is not what fails; {listed} together cut off every "
                "path that meets it in time, and without any one of them it has a plan")
    return (f"{hint}: the distance is not what fails; the mode's dynamics along the whole "
            "path (speeding up, turning) or the rest of the formula rule it out")


def _alone_in_the_open(problem: SubtaskProblem, part: Formula) -> SubtaskProblem:
    """``problem`` with ``part`` its only formula (the other top-level conjuncts dropped),
    in a world without obstacles."""
    parts = conjuncts(problem.task.formula)
    others = (frozenset(j for j, p in enumerate(parts) if p is not part)
              if any(p is part for p in parts) else frozenset())  # (the whole formula: none)
    return problem.relaxed(mission=dataclasses.replace(problem.mission, obstacles=()),
                           drop_conjuncts=problem.drop_conjuncts | others)


def _until_hint(problem: SubtaskProblem, part: Formula) -> str | None:
    """For `in L until (in R1 or ...)`: L must hold at every step before the one where an
    R holds, so a single step must take the vehicle from L into an R. When the regions'
    bounding boxes are farther apart along some axis than the mode moves in one step
    (mtlc.reach.max_step), for every such pair, no step does; the hint says so."""
    if part.op is not Op.UNTIL:
        return None
    left, right = part.args
    lefts = [a.region for a in conjuncts(left) if a.op is Op.IN and a.vehicle is None]
    rights = union_regions(right)
    if not lefts or not rights:
        return None
    mission, mode = problem.mission, problem.vehicle.modes[problem.task.mode]
    reach = problem.memo.max_step(mode.dynamics, mode)
    bounds = mission.workspace
    widest = None  # (gap - reach, L, R, axis, gap) of the pair that fails by the least
    for L in lefts:
        lo1, hi1 = problem.memo.bounding_box(mission.regions[L], bounds)
        for R in rights:
            lo2, hi2 = problem.memo.bounding_box(mission.regions[R], bounds)
            gap = np.maximum(lo2 - hi1, lo1 - hi2)
            over = gap - reach
            if not np.any(over > 1e-9):
                return None  # one step may join them: not this
            axis = int(np.argmax(over))
            if widest is None or over[axis] < widest[0]:
                widest = (over[axis], L, R, axis, gap[axis])
    _, L, R, axis, gap = widest
    others = [r for r in rights if r != R]
    into = R if not others else f"{R} (or {', '.join(others)})"
    name = "xyz"[axis] if axis < 3 else f"axis {axis}"
    return (f"`{part_text(left, mission)}` must hold at every step until the one where "
            f"`{part_text(right, mission)}` does, so one step must take the vehicle from "
            f"{L} into {into}; they are {gap:.2f} m apart along {name}, and the "
            f"{problem.task.mode} mode moves at most {reach[axis]:.2f} m in a step: make "
            f"{L} touch or overlap {R}")


def _recurrence_hint(problem: SubtaskProblem, part: Formula) -> str | None:
    """For `always [a, b] (... eventually [c, d] in R ...)`: every `eventually` inside must
    be met again from each step of [a, b], so the vehicle keeps coming back to its regions;
    the hint names what recurs and how often, and what to loosen."""
    if part.op is not Op.ALWAYS:
        return None
    inner = [n for n in part.args[0].walk() if n.op is Op.EVENTUALLY]
    if not inner:
        return None
    dt = problem.mission.dt
    N = problem.task.horizon
    hi = (N if part.hi is None else part.hi) * dt
    regions = list(dict.fromkeys(a.region for n in inner for a in n.walk()
                                 if a.op is Op.IN and a.vehicle is None))
    within = sorted({(N if n.hi is None else n.hi) * dt for n in inner})
    every = " or ".join(f"{w:g} s" for w in within)
    where = (f" to {' and '.join(regions)}" if regions else "")
    return (f"from every step of {part.lo * dt:g}–{hi:g} s it must be met again within "
            f"{every}, so the vehicle must keep coming back{where} that often, and no plan "
            "of this sub-task can: lengthen the inner interval, or shorten the outer one")


def _waiting_hint(problem: SubtaskProblem, part: Formula) -> str | None:
    """For `... until B` where B reads other vehicles only (a wait for them): when B holds
    at no step of the window on their plans, nothing this vehicle does can meet it, and
    the hint says so."""
    if part.op is not Op.UNTIL:
        return None
    right = part.args[1]
    atoms = [n for n in right.walk() if n.op is Op.IN]
    if not atoms or any(n.vehicle is None for n in atoms):
        return None
    mission, task = problem.mission, problem.task
    N = task.horizon
    tr = monitor.Trace(np.zeros((N + 1, len(mission.workspace_lo))), monitor.regions_of(mission),
                       problem.others)
    hi = N if part.hi is None else min(part.hi, N)
    if any(monitor.holds(right, tr, k) for k in range(part.lo, hi + 1)):
        return None
    who = ", ".join(sorted({n.vehicle for n in atoms}))
    dt, t0 = mission.dt, problem.start * mission.dt
    return (f"on {who}'s plan, `{part_text(right, mission)}` holds at no step of this "
            f"sub-task's window ({t0 + part.lo * dt:g}–{t0 + hi * dt:g} s of the mission), so "
            f"the wait cannot end in it: lengthen its `horizon`, or give {who} an earlier "
            "deadline")


def _who(res: SolveResult, confirmed: SolveResult | None) -> str:
    if confirmed is None:
        return f"{res.solver}; no second solver to confirm it"
    if confirmed.status is Status.INFEASIBLE:
        return f"{res.solver} and {confirmed.solver} agree"
    return f"{res.solver}; {confirmed.solver} could not confirm it in its time limit"


def _box_causes(problem: SubtaskProblem, solver: Solver) -> list:
    """What asks for the sides of the sub-task's end box (mtlc.deadlines.EndBox) that a
    plan of it without the box ends beyond; [] when it has no plan without it either (or no
    box): then the box is not what it cannot keep."""
    h = problem.handoff
    if h.within is None:
        return []
    milp = problem.relaxed(separation={}, handoff=dataclasses.replace(h, within=None)).build(PLAIN)
    if not _any_plan(milp.prob, solver).status.has_solution:
        return []
    pos = problem.vehicle.modes[problem.task.mode].dynamics.position
    out = []
    for a, i in enumerate(pos):
        p = milp.x[milp.N][i].value()
        if p is None:
            continue
        if p < h.within.lo[a] - 1e-6:
            out.append(h.within.why[a][0])
        if p > h.within.hi[a] + 1e-6:
            out.append(h.within.why[a][1])
    return list(dict.fromkeys(out)) or h.within.causes()


def _end_reason(problem: SubtaskProblem, box_causes: list | None = None) -> tuple[str, str]:
    """(reason, hint) when the sub-task can meet its formula but not end as it must;
    ``box_causes``: it could, but for these sides of its end box (:func:`_box_causes`)."""
    v, task, h = problem.vehicle, problem.task, problem.handoff
    if problem.index + 1 < len(v.tasks):
        nxt = v.tasks[problem.index + 1]
        needs = ["at rest"] if h.rest else []
        needs += [label for *_, label in h.linear]  # its guard, the next mode's limits
        if h.within is not None:
            needs += h.within.needs(v)
        first = step0_obligation(nxt.formula)
        if first.op is not Op.TRUE:
            needs.append(f"with `{part_str(first, problem.mission.dt)}` (what "
                         f"`{part_text(nxt.formula, problem.mission)}` asks at its start)")
        if task.end is not None:
            needs.append(f"with `end {part_text(task.end, problem.mission)}`")
        if box_causes:
            hint = _box_hint(v, nxt, box_causes)
        else:
            hint = ("lengthen this sub-task (its `horizon`, or a later deadline), or relax "
                    "what the next one asks at its start")
        return f"it cannot end as {v.name}/{nxt.name} must start: " + "; ".join(needs), hint
    needs = []
    if task.mode in v.automaton.final:
        needs.append(f"on the ground ({task.mode} ends the mission there)")
    if h.rest:
        needs.append("at rest, to stay parked while the other vehicles fly"
                     if len(problem.mission.vehicles) > 1 else "at rest")
    if task.end is not None:
        needs.append(f"with `end {part_text(task.end, problem.mission)}`")
    if h.parked_clear:
        needs.append("clear of where higher-priority vehicles go after it")
    reason = f"it cannot end as the vehicle's last sub-task must: {', '.join(needs)}"
    if task.mode in v.automaton.final:
        aloft = _kept_aloft(problem)
        if aloft is not None:
            return reason, aloft
    return reason, "lengthen this sub-task (its `horizon`, or a later deadline)"


def _box_hint(v, nxt, causes) -> str:
    """What to lengthen when a sub-task could end elsewhere but for its end box: the windows
    of the later sub-tasks that ask for it, the furthest first."""
    k, _ = max(causes)
    far = v.tasks[k]
    if all(phrase == LANDING for _, phrase in causes):
        between = (f"{v.name}/{nxt.name}" if far is nxt
                   else f"{v.name}/{nxt.name} to {v.name}/{far.name}")
        return (f"it could end higher, but from there {between} cannot come down in "
                f"{'its window' if far is nxt else 'their windows'}: give "
                f"{'it a longer one' if far is nxt else 'them longer ones'} (a `horizon`, "
                f"later deadlines), {v.name}/{far.name} first")
    if far is nxt:
        what = " or ".join(phrase.removeprefix("to ") for _, phrase in causes)
        return (f"it could end elsewhere, but from there {v.name}/{nxt.name} could not "
                f"{what}: give {v.name}/{nxt.name} more time (a `horizon`, a later deadline)")
    what = "; ".join(f"{v.name}/{v.tasks[j].name} {phrase}" for j, phrase in sorted(causes))
    return (f"it could end elsewhere, but from there {v.name}/{nxt.name} to "
            f"{v.name}/{far.name} could not keep what they must ({what}): give them more "
            f"time (a `horizon`, later deadlines), {v.name}/{far.name} first")


def _kept_aloft(problem: SubtaskProblem) -> str | None:
    """For a sub-task that must end on the ground: a top-level `always` over its whole
    window whose regions (`in R` or `in R1 or ...`) all lie above the floor, so that it
    can never touch down; the hint says so."""
    mission, task = problem.mission, problem.task
    if len(mission.workspace_lo) < 3:
        return None
    floor = float(mission.workspace_lo[2])
    bounds = mission.workspace
    for g in conjuncts(problem.formula):
        if g.op is not Op.ALWAYS or (g.hi is not None and g.hi < task.horizon):
            continue
        names = union_regions(g.args[0])
        if not names:
            continue
        lows = [float(problem.memo.bounding_box(mission.regions[n], bounds)[0][2])
                for n in names]
        if min(lows) > floor + mission.settings.epsilon:
            where = names[0] if len(names) == 1 else ", ".join(names[:-1]) + f" and {names[-1]}"
            return (f"`{part_text(g, mission)}` keeps it at least {min(lows) - floor:g} m "
                    f"above the ground, where {where} begin{'s' if len(names) == 1 else ''}, "
                    "so it cannot touch down: let the region reach the ground (a 2-D box is "
                    "every altitude)")
    return None
