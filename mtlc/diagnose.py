"""Why a sub-task has no plan, in the user's terms (STYLE: explain failures).

:func:`explain` names the vehicle, the sub-task and the part that cannot be met, by solving
relaxations of the sub-task's problem (:meth:`mtlc.problem.SubtaskProblem.relaxed`): without
its hand-off and the other vehicles, without its formula, without one conjunct at a time.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from mtlc import monitor
from mtlc.errors import NoPlanError, SolverError
from mtlc.legs import MAX_PERMUTED, tour
from mtlc.milp import conjuncts, step0_obligation
from mtlc.model import Formula, Mission, Op, SubTask, Vehicle
from mtlc.problem import PLAIN, Handoff, Margin, SubtaskMILP, SubtaskProblem
from mtlc.solver import CBC, HiGHS, SolveResult, Solver, Status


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
    return NoPlanError(msg, task.span, hint, partial=plan, source=mission.source)


def start_violation(problem: SubtaskProblem, plan) -> NoPlanError | None:
    """The error for a first sub-task whose given start already breaks what its formula
    asks of step 0 (e.g. a start inside a region the formula forbids), found without a
    solver; None when the start is fine."""
    mission, v, task = problem.mission, problem.vehicle, problem.task
    pos = problem.x0[list(v.modes[task.mode].dynamics.position)]
    trace = monitor.Trace([pos], monitor.regions_of(mission),
                          {n: traj[:1] for n, traj in problem.others.items()})
    where = "(" + ", ".join(f"{c:g}" for c in pos) + ")"
    for o in mission.obstacles:
        if trace.margin(o, pos) > monitor.TOL:
            return NoPlanError(f"{v.name}/{task.name} ({task.mode}) cannot start: its start "
                               f"{where} is inside obstacle {o}", task.span,
                               "move the vehicle's start out of the obstacle",
                               partial=plan, source=mission.source)
    for part in conjuncts(problem.formula):
        if not monitor.holds(step0_obligation(part), trace):
            return NoPlanError(
                f"{v.name}/{task.name} ({task.mode}) cannot start: `{_part_text(part, mission)}` "
                f"is already false at its start {where}", task.span,
                "move the vehicle's start, or let the formula allow where it starts",
                partial=plan, source=mission.source)
    return None


def out_of_reach(problem: SubtaskProblem, plan) -> NoPlanError | None:
    """The error for a sub-task whose deadlines its mode's limits alone rule out, found
    without a solver (:func:`mtlc.reach.min_steps`, a relaxation of its MILP, is a proof):
    a top-level `eventually [a, b] in R` that no trajectory can reach by b, a tour no
    order of whose visits fits, or a hand-off region (where the next sub-task must start)
    out of reach in the window. None when the limits do not rule it out."""
    mission, v, task = problem.mission, problem.vehicle, problem.task
    what = f"{v.name}/{task.name} ({task.mode}) is infeasible (its mode's limits rule it out)"
    toured = _tour_reason(problem)
    if toured is not None:
        return NoPlanError(f"{what}: {toured[0]}", task.span, toured[1], partial=plan,
                           source=mission.source)
    for part in conjuncts(task.formula):
        found = _deadline_steps(mission, v, task, part, problem.x0)
        if found is not None and found[1] > found[2]:
            hint, _ = _deadline_hint(mission, v, task, part, problem.x0)
            return NoPlanError(f"{what}: `{_part_text(part, mission)}` cannot be met",
                               task.span, hint, partial=plan, source=mission.source)
    from mtlc.deadlines import _handoff_errors  # (it builds on this module)
    pos = problem.x0[list(v.modes[task.mode].dynamics.position)]
    where = "where it starts (" + ", ".join(f"{c:.3g}" for c in pos) + ")"
    for d in _handoff_errors(mission, v, problem.index, problem.x0, None, where):
        return NoPlanError(d.message, d.span, d.hint, partial=plan, source=mission.source)
    return None


def second_opinion(problem: SubtaskProblem, milp: SubtaskMILP, first: Solver,
                   res: SolveResult) -> SolveResult | None:
    """Ask a solver other than the one that answered ``res`` (infeasible) whether the
    sub-task's MILP has any plan: its feasibility alone, the objective dropped. None when
    no other solver is installed."""
    other = HiGHS if res.solver == "cbc" else CBC
    solver = other(first.settings)
    milp.prob.setObjective(0 * milp.x[0][0])
    try:
        return solver.solve(milp.prob, search="proof")
    except SolverError:
        return None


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
    """The error for a clearance that cannot be kept, with the best robustness there is."""
    task = problem.task
    milp = problem.build(Margin(robust=True))
    res = solver.solve(milp.prob, search="robustness")
    best = float(milp.rho.value()) if res.status.has_solution else None
    hint = (f"the best achievable robustness is {best:.3g} m" if best is not None else
            "even the smallest margin (epsilon) cannot be met; see the sub-task without "
            "a clearance")
    return NoPlanError(f"{problem.vehicle.name}/{task.name} ({task.mode}) cannot keep a "
                       f"clearance of {clearance:g} m", task.span, hint, partial=plan,
                       source=problem.mission.source)


def _feasible(problem: SubtaskProblem, solver: Solver) -> bool:
    return solver.solve(problem.build(PLAIN).prob).status.has_solution


def culprit(problem: SubtaskProblem, solver: Solver) -> tuple[str, str | None]:
    """(reason, hint) for an infeasible sub-task."""
    mission, task = problem.mission, problem.task
    alone = problem.relaxed(handoff=Handoff(rest=False), separation={})
    if _feasible(alone, solver):
        if not _feasible(problem.relaxed(separation={}), solver):
            return _end_reason(problem)
        names = ", ".join(problem.others) or "other vehicles"
        return (f"it conflicts with the plan of higher-priority {names} "
                "(minimum separation or an exclusive region)",
                "give this sub-task more time (a longer interval or a waiting sub-task)")
    if not _feasible(alone.relaxed(include_formula=False), solver):
        return ("even without its formula, the mode's limits and the obstacles leave no "
                "trajectory", "check the start state against the mode's limits")
    toured = _tour_reason(alone)
    if toured is not None:
        return toured
    parts = conjuncts(task.formula)
    for j, part in enumerate(parts):
        if len(parts) > 1 and _feasible(alone.relaxed(drop_conjunct=j), solver):
            return (f"`{_part_text(part, mission)}` cannot be met",
                    _hint(alone, solver, part))
    text = task.text or _part_text(task.formula, mission)
    return f"`{text}` cannot be met", _hint(alone, solver, task.formula)


def _hint(problem: SubtaskProblem, solver: Solver, part: Formula) -> str | None:
    """The deadline hint for ``part``; when the straight line to its region fits in the
    deadline, the distance is not what fails, and the hint names what cuts every path
    instead: a region (an obstacle, or one the formula forbids) without which the
    sub-task has a plan."""
    mission, v, task = problem.mission, problem.vehicle, problem.task
    waiting = _waiting_hint(problem, part)
    if waiting is not None:
        return waiting
    hint, met = _deadline_hint(mission, v, task, part, problem.x0)
    if not met:
        return hint
    forbidden = [n.args[0].region for n in problem.formula.walk()
                 if n.op is Op.NOT and n.args[0].op is Op.IN and n.args[0].vehicle is None]
    for name in dict.fromkeys([*mission.obstacles, *forbidden]):
        if _feasible(problem.without_region(name), solver):
            return (f"{hint}: the distance is not what fails; every path that meets it in "
                    f"time enters {name}")
    return (f"{hint}: the distance is not what fails; the mode's dynamics along the whole "
            "path (speeding up, turning) or the rest of the formula rule it out")


def _tour_reason(problem: SubtaskProblem) -> tuple[str, str] | None:
    """(reason, hint) for a tour (:func:`mtlc.legs.tour`) that no order of its visits can
    complete in time at the mode's limits; None when some order could, or the bound says
    nothing."""
    return tour_reason(problem.mission, problem.vehicle, problem.task, problem.x0)


def tour_reason(mission: Mission, vehicle: Vehicle, task: SubTask, x0,
                start_in=None) -> tuple[str, str] | None:
    """:func:`_tour_reason` from the state ``x0`` (``start_in``: its position anywhere in
    that polytope, as :func:`mtlc.reach.min_steps`), by :func:`_least_steps` with each
    visit's deadline, for every order."""
    found = tour(task)
    if found is None or len(found[0]) > MAX_PERMUTED:
        return None
    mode = vehicle.modes[task.mode]
    quickest = None
    for order in itertools.permutations(found[0]):
        regions = [mission.regions[v.region] for v in order]
        timed = _least_steps(mission, mode, x0, regions, [v.hi for v in order], start_in)
        if timed is None:
            return None
        if np.isfinite(timed):
            return None  # this order fits as far as the limits tell
        least = _least_steps(mission, mode, x0, regions, start_in=start_in)
        if least is not None and (quickest is None or least < quickest[0]):
            quickest = (least, order)
    names = [v.region for v in found[0]]
    listed = ", ".join(names[:-1]) + f" and {names[-1]}"
    reason = f"no order of visiting {listed} meets their deadlines"
    if quickest is None or not np.isfinite(quickest[0]):
        return reason, f"the {task.mode} mode's limits cannot reach every one of them"
    least, order = quickest
    route = " → ".join(v.region for v in order)
    deadlines = sorted({v.hi for v in found[0]})
    last = ", ".join(f"{d * mission.dt:g}" for d in deadlines)
    return reason, (f"the quickest order, {route}, takes at least {least * mission.dt:.1f} s "
                    f"at the {task.mode} mode's limits; the deadline{'s' * (len(deadlines) > 1)} "
                    f"{'are' if len(deadlines) > 1 else 'is'} {last} s: allow more time, or "
                    "drop a visit")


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
    return (f"on {who}'s plan, `{_part_text(right, mission)}` holds at no step of this "
            f"sub-task's window ({t0 + part.lo * dt:g}–{t0 + hi * dt:g} s of the mission), so "
            f"the wait cannot end in it: lengthen its `horizon`, or give {who} an earlier "
            "deadline")


def _who(res: SolveResult, confirmed: SolveResult | None) -> str:
    if confirmed is None:
        return f"{res.solver}; no second solver to confirm it"
    if confirmed.status is Status.INFEASIBLE:
        return f"{res.solver} and {confirmed.solver} agree"
    return f"{res.solver}; {confirmed.solver} could not confirm it in its time limit"


def _end_reason(problem: SubtaskProblem) -> tuple[str, str]:
    """(reason, hint) when the sub-task can meet its formula but not end as it must."""
    v, task, h = problem.vehicle, problem.task, problem.handoff
    if problem.index + 1 < len(v.tasks):
        return ("it cannot end in a state that the next sub-task can start from "
                "(mode-switch guard, next mode's limits or next formula)",
                "lengthen this sub-task or relax the next one's requirements at its start")
    needs = []
    if task.mode in v.automaton.final:
        needs.append(f"on the ground ({task.mode} ends the mission there)")
    if h.rest:
        needs.append("at rest, to stay parked while the other vehicles fly")
    if task.end is not None:
        needs.append(f"with `end {_part_text(task.end, problem.mission)}`")
    if h.parked_clear:
        needs.append("clear of where higher-priority vehicles go after it")
    return (f"it cannot end as the vehicle's last sub-task must: {', '.join(needs)}",
            "lengthen this sub-task (its `horizon`, or a later deadline)")


def _part_text(part: Formula, mission: Mission) -> str:
    """The part as the user wrote it, or printed from the model when there is no source."""
    if mission.source is not None and part.span is not None and part.span.line:
        from mtlc.checker import _source_text
        text = _source_text(mission.source.text, part.span)
        if text:
            return text
    return part_str(part, mission.dt)


def part_str(f: Formula, dt: float) -> str:
    op = f.op
    if op is Op.IN:
        return f"in {f.region}" if f.vehicle is None else f"{f.vehicle} in {f.region}"
    if op in (Op.TRUE, Op.FALSE):
        return op.value
    iv = ""
    if op in (Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL) and not (f.lo == 0 and f.hi is None):
        hi = "inf" if f.hi is None else f"{f.hi * dt:g}"
        iv = f"[{f.lo * dt:g}, {hi} s] "
    args = [part_str(a, dt) for a in f.args]
    args = [f"({a})" if " " in a and not a.startswith("in ") else a for a in args]
    if op in (Op.NOT, Op.NEXT):
        return f"{op.value} {args[0]}"
    if op in (Op.EVENTUALLY, Op.ALWAYS):
        return f"{op.value} {iv}{args[0]}"
    if op is Op.UNTIL:
        return f"{args[0]} until {iv}{args[1]}"
    return f" {op.value} ".join(args)


def _deadline_hint(mission: Mission, v: Vehicle, task: SubTask, part: Formula,
                   x0) -> tuple[str | None, bool]:
    """For `eventually [a, b] in R`: how long reaching R takes at least under the mode's
    limits (:func:`mtlc.reach.min_steps`, a relaxation of the MILP, so a proof when it
    exceeds the deadline), and whether that fits in the deadline."""
    found = _deadline_steps(mission, v, task, part, x0)
    if found is None:
        return None, False
    name, steps, last = found
    mode = v.modes[task.mode]
    dist = _distance_to(mission.regions[name], x0[list(mode.dynamics.position)], mission)
    away = f"{name} is {dist:.2f} m away" if dist is not None else f"{name}"
    have = last * mission.dt
    if not np.isfinite(steps):
        return (f"{away}, and no trajectory within the {task.mode} mode's limits reaches it"
                ), False
    need = steps * mission.dt
    if steps <= last:
        return (f"{away}; the {task.mode} mode's limits allow reaching it in {need:.1f} s at "
                f"best, within the {have:g} s deadline"), True
    return (f"{away}; at the {task.mode} mode's limits that takes at least {need:.1f} s, "
            f"the deadline is {have:g} s"), False


def _deadline_steps(mission: Mission, v: Vehicle, task: SubTask, part: Formula,
                    x0, start_in=None) -> tuple[str, float, int] | None:
    """For `eventually [a, b] in R`: (R, the least steps to reach it, b in steps, at most
    the horizon); None for another part, or when the mode's limits bound nothing."""
    f = part
    if f.op is not Op.EVENTUALLY or f.args[0].op is not Op.IN or f.args[0].vehicle is not None:
        return None
    name = f.args[0].region
    steps = _least_steps(mission, v.modes[task.mode], x0, [mission.regions[name]],
                         start_in=start_in)
    if steps is None or steps <= 0:
        return None
    return name, steps, min(f.hi, task.horizon) if f.hi is not None else task.horizon


def _least_steps(mission: Mission, mode, x0, regions, deadlines=None,
                 start_in=None) -> float | None:
    """The least whole number of steps :func:`mtlc.reach.min_steps` allows for visiting
    ``regions`` in order (the best of their convex pieces), None when it bounds nothing;
    ``start_in``: as there."""
    from mtlc import reach
    best = None
    for pieces in itertools.islice(itertools.product(*(r.pieces for r in regions)), 64):
        got = reach.min_steps(mode.dynamics, mode, x0, [(P.A, P.b) for P in pieces],
                              deadlines, mission.settings.threads, start_in)
        if got is None:
            return None
        best = got if best is None else min(best, got)
    if best is None or not np.isfinite(best):
        return best
    return float(math.ceil(best - 1e-3))  # a solver's tolerances must not make a plan "faster"


def _distance_to(region, p, mission) -> float | None:
    from scipy.optimize import minimize  # small QP per piece; only on the failure path
    best = None
    for P in region.pieces:
        cons = [{"type": "ineq", "fun": (lambda q, a=a, b=b: b - a @ q)} for a, b in zip(P.A, P.b)]
        r = minimize(lambda q: float(np.sum((q - p) ** 2)), p, constraints=cons, method="SLSQP")
        if r.success:
            d = float(np.sqrt(r.fun))
            best = d if best is None else min(best, d)
    return best
