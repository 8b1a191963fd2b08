"""``--clearance auto``: a margin per sub-task that covers how far the vehicle is flown off
its plan.

Plan, fly the plan (:func:`mtlc.simulate.simulate`), and give every sub-task its plan's margin
does not cover a clearance of :data:`SAFETY` times the error measured in it (the 2-norm, of
this vehicle and of every vehicle its formula names), then plan again: a plan that keeps
farther from the faces is flown differently, so the loop repeats until every sub-task is
covered, or a sub-task cannot keep the margin it needs (the verdict then names it and the
most it can keep), or :data:`MAX_ROUNDS` rounds have passed. A clearance never goes down.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from mtlc.errors import NoPlanError

SAFETY = 1.5  # the new plan moves, and its error with it: half the error again as reserve
MAX_ROUNDS = 5
FLOOR = 0.005  # metres: the least clearance worth asking for (below: solver tolerance)


@dataclass
class Round:
    clearances: dict  # (vehicle, sub-task) -> metres asked for (absent: none)
    uncovered: list  # (vehicle, sub-task, planned margin, error) after flying this round's plan


@dataclass
class AutoResult:
    plan: object  # mtlc.compose.Plan: the last plan that could be made
    checks: list
    doc: dict  # its result document, with "simulation" and "clearance_auto"
    rounds: list[Round] = field(default_factory=list)
    covered: bool = False
    failure: str | None = None  # why the loop stopped short


def with_clearances(mission, clearances: dict):
    """The mission with sub-task clearances (metres) set where ``clearances`` names them."""
    vehicles = []
    for v in mission.vehicles:
        tasks = tuple(dataclasses.replace(t, clearance=clearances[(v.name, t.name)], objective=None)
                      if (v.name, t.name) in clearances else t for t in v.tasks)
        vehicles.append(dataclasses.replace(v, tasks=tasks))
    return dataclasses.replace(mission, vehicles=tuple(vehicles))


def auto_clearance(mission, dist, plan_options: dict, plan_fn=None) -> AutoResult:
    """The loop of the module docstring; ``plan_fn(mission) -> plan`` plans a mission (default:
    :func:`mtlc.compose.plan_mission` with ``plan_options``)."""
    from mtlc.compose import plan_mission
    from mtlc.report import plan_to_json
    from mtlc.simulate import simulate
    from mtlc.verify import require_verified, verify_plan

    plan_fn = plan_fn or (lambda m: plan_mission(m, **plan_options))
    clearances: dict = {}
    result = None
    for n in range(MAX_ROUNDS):
        try:
            plan = plan_fn(with_clearances(mission, clearances))
        except NoPlanError as e:
            if result is None:
                raise
            result.failure = (f"round {n + 1} asked for more than the mission allows: {e.message}"
                              + _most(mission, clearances, e, plan_fn))
            return result
        checks = verify_plan(plan)
        require_verified(plan, checks)
        doc = plan_to_json(plan, checks)
        doc["simulation"] = sim = simulate(doc, dist)
        uncovered = [(v["name"], st["name"], st["planned_robustness"], st["max_error"])
                     for v in sim["vehicles"] for st in v["subtasks"] if not st["covered"]]
        result = AutoResult(plan, checks, doc, (result.rounds if result else [])
                            + [Round(dict(clearances), uncovered)])
        if not uncovered:
            result.covered = True
            break
        grew = False
        for name, task, _, _ in uncovered:
            need = _need(sim, name, task)
            want = max(FLOOR, SAFETY * need)
            if want > clearances.get((name, task), 0.0) + 1e-9:
                clearances[(name, task)] = round(want, 6)
                grew = True
        if not grew:
            result.failure = "the clearances stopped growing without covering every sub-task"
            break
    else:
        result.failure = f"not every sub-task covered after {MAX_ROUNDS} rounds"
    result.doc["clearance_auto"] = {
        "safety_factor": SAFETY, "covered": result.covered, "failure": result.failure,
        "rounds": [{"clearances": [{"vehicle": v, "subtask": t, "clearance": c}
                                   for (v, t), c in r.clearances.items()],
                    "uncovered": [{"vehicle": v, "subtask": t, "planned_robustness": rho,
                                   "max_error": err} for v, t, rho, err in r.uncovered]}
                   for r in result.rounds]}
    return result


def _need(sim: dict, vehicle: str, task: str) -> float:
    """The error a sub-task's margin must cover: its own vehicle's and any vehicle's its
    formula names."""
    v = next(v for v in sim["vehicles"] if v["name"] == vehicle)
    return next(s for s in v["subtasks"] if s["name"] == task)["covering_error"]


def failing_subtask(mission, e: NoPlanError) -> tuple[str, str] | None:
    """(vehicle, sub-task) a NoPlanError stopped at: the first one its partial plan lacks."""
    partial = e.partial
    if partial is None:
        return None
    done = {vp.vehicle.name: len(vp.subpaths) for vp in partial.vehicles}
    for v in mission.vehicles:
        if done.get(v.name, 0) < len(v.tasks):
            return v.name, v.tasks[done.get(v.name, 0)].name
    return None


def _most(mission, clearances: dict, e: NoPlanError, plan_fn) -> str:
    """What the failing sub-task can keep: its best robustness, the others as asked."""
    where = failing_subtask(mission, e)
    if where is None or where not in clearances:
        return ""
    asked = clearances[where]
    rest = {k: c for k, c in clearances.items() if k != where}
    m = with_clearances(mission, rest)
    m = dataclasses.replace(m, vehicles=tuple(
        dataclasses.replace(v, tasks=tuple(dataclasses.replace(t, objective="robustness", clearance=None)
                                           if (v.name, t.name) == where else t for t in v.tasks))
        for v in m.vehicles))
    try:
        plan = plan_fn(m)
    except NoPlanError as again:  # a later sub-task's clearance: the failing one was planned
        plan = again.partial
    vp = next((vp for vp in plan.vehicles if vp.vehicle.name == where[0]), None) if plan else None
    sp = next((sp for sp in vp.subpaths if sp.task.name == where[1]), None) if vp else None
    if sp is None:
        return f"; {where[0]}/{where[1]} was asked for {asked:.4g} m"
    best = sp.spec_robustness if sp.spec_robustness is not None else sp.milp_robustness
    return (f"; {where[0]}/{where[1]} can keep at most {best:.4g} m of margin, and "
            f"{SAFETY:g} x its flown error is {asked:.4g} m")
