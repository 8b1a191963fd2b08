"""Deadlines the modes' limits rule out, found before anything is solved (a check pass).

A sub-task's start is known before the plan for its first sub-task (the vehicle's start
state), and for a later one up to where it lies: every switch is at rest
(docs/composition.md, "The hand-off rule"), in every region its own formula requires at
step 0 (`always in F and ...` starts in F) and every region the sub-task before it must
end in (its `end in C`, or an `always [a, b] in R` whose window reaches its last step).
From there, :func:`mtlc.reach.min_steps` bounds the steps to each top-level
`eventually [a, b] in R` and to a tour's visits in any order; a deadline below the bound
cannot be met by any plan, whatever the earlier sub-tasks do. `mtlc check` reports them
and `mtlc solve` stops on them before its first MILP; the solve-time check
(:func:`mtlc.diagnose.out_of_reach`) repeats them from each sub-task's exact start state.
"""

from __future__ import annotations

import numpy as np

from mtlc.diagnose import _deadline_hint, _deadline_steps, _part_text, tour_reason
from mtlc.errors import Diagnostic
from mtlc.milp import conjuncts, step0_obligation
from mtlc.model import Mission, Op, SubTask, Vehicle


def unmeetable(mission: Mission) -> list[Diagnostic]:
    """Every top-level deadline of every sub-task that its mode's limits rule out, from the
    start it is known to have, as diagnostics at the deadline's formula."""
    out = []
    for v in mission.vehicles:
        for i, task in enumerate(v.tasks):
            start = _known_start(mission, v, i)
            if start is not None:
                out += _task_errors(mission, v, task, *start)
    return out


def _known_start(mission: Mission, v: Vehicle, i: int):
    """(x0, start_in, where) for sub-task ``i``: the state it starts in, with its position
    anywhere in the polytope ``start_in`` when that is not None; ``where`` says so in
    words. None when nothing bounds the start (a later sub-task of a `linear` model, whose
    switches keep no rest state, or one no region is required at)."""
    if i == 0:
        where = "its start (" + ", ".join(f"{c:g}" for c in v.x0[list(v.position)]) + ")"
        return v.x0, None, where
    if v.kind not in ("quadrotor", "double_integrator"):
        return None
    names = _start_regions(mission, v, i)
    rows = [(P.A, P.b) for n in names for P in mission.regions[n].pieces
            if len(mission.regions[n].pieces) == 1]  # a union bounds nothing as one polytope
    if not rows:
        return None
    A = np.vstack([a for a, _ in rows])
    b = np.concatenate([b for _, b in rows])
    named = [n for n in names if len(mission.regions[n].pieces) == 1]
    where = " and ".join(named) + f", where {v.name}/{v.tasks[i - 1].name} hands over at rest"
    return np.zeros(v.modes[v.tasks[i].mode].dynamics.n), (A, b), where


def _start_regions(mission: Mission, v: Vehicle, i: int) -> list[str]:
    """The regions sub-task ``i`` is sure to start in (own vehicle's, in the order found)."""
    task, prev = v.tasks[i], v.tasks[i - 1]
    found = [c.region for part in conjuncts(task.formula)
             for c in conjuncts(step0_obligation(part)) if c.op is Op.IN and c.vehicle is None]
    if prev.end is not None:
        found += [c.region for c in conjuncts(prev.end) if c.op is Op.IN and c.vehicle is None]
    N = prev.horizon
    for g in conjuncts(prev.formula):
        a = g.args[0] if g.args else None
        if (g.op is Op.ALWAYS and a.op is Op.IN and a.vehicle is None and g.lo <= N
                and (g.hi is None or g.hi >= N)):
            found.append(a.region)
    return list(dict.fromkeys(found))


def _task_errors(mission: Mission, v: Vehicle, task: SubTask, x0, start_in,
                 where: str) -> list[Diagnostic]:
    what = f"{v.name}/{task.name} ({task.mode}) is infeasible (its mode's limits rule it out)"
    toured = tour_reason(mission, v, task, x0, start_in)
    if toured is not None:
        return [Diagnostic(f"{what}: {toured[0]}", task.span, f"from {where}, {toured[1]}")]
    out = []
    for part in conjuncts(task.formula):
        found = _deadline_steps(mission, v, task, part, x0, start_in)
        if found is None or found[1] <= found[2]:
            continue
        name, steps, last = found
        if start_in is None:
            hint, _ = _deadline_hint(mission, v, task, part, x0)
        else:
            hint = (f"from {where}, reaching {name} takes at least {steps * mission.dt:.1f} s "
                    f"at the {task.mode} mode's limits; the deadline is {last * mission.dt:g} s")
        out.append(Diagnostic(f"{what}: `{_part_text(part, mission)}` cannot be met",
                              part.span or task.span, hint))
    return out
