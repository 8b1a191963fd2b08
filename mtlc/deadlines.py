"""Deadlines the modes' limits rule out, found before anything is solved (a check pass).

A sub-task's start is known before the plan for its first sub-task (the vehicle's start
state), and for a later one up to where it lies: every switch is at rest
(docs/composition.md, "The hand-off rule"), within the box of positions the sub-task
before can end at (mtlc.reach's boxes, chained from the vehicle's start), in every region
its own formula requires at step 0 (`always in F and ...` starts in F) and every region
the sub-task before it must end in (its `end in C`, or an `always [a, b] in R` whose
window reaches its last step).
From there, :func:`mtlc.reach.min_steps` bounds the steps to each top-level
`eventually [a, b] in R` (and `eventually [a, b] always [c, d] in R`, which must reach R
by b + c) and to a tour's visits in any order; a deadline below the bound
cannot be met by any plan, whatever the earlier sub-tasks do. `mtlc check` reports them
and `mtlc solve` stops on them before its first MILP; :func:`out_of_reach` repeats them
from each sub-task's exact start state before its MILP, and mtlc.diagnose's hints use the
same bound (:func:`deadline_hint`).

Backwards, :func:`handoff_boxes` bounds where each sub-task must end for the later ones'
deadlines and hand-offs to stay in reach (docs/composition.md, "Ending where the later
sub-tasks can go on"): the end condition the composer gives each sub-task.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mtlc import lp
from mtlc.checker import MODE_PARAMS, UNITS
from mtlc.errors import Diagnostic, NoPlanError
from mtlc.formula_text import part_text
from mtlc.geometry import Polytope, Region
from mtlc.legs import MAX_PERMUTED, tour
from mtlc.memo import Memo
from mtlc.milp import conjuncts, ends_at_rest, step0_obligation
from mtlc.model import Formula, Mission, Op, SubTask, Vehicle
from mtlc.reach import reachable_boxes

if TYPE_CHECKING:
    from mtlc.problem import SubtaskProblem


def unmeetable(mission: Mission, memo: Memo | None = None) -> list[Diagnostic]:
    """Every top-level deadline of every sub-task that its mode's limits rule out, from the
    start it is known to have, as diagnostics at the deadline's formula. ``memo``: the
    mission's (the Composer's), for the modes' one-step bounds."""
    memo = memo or Memo()
    out = []
    for v in mission.vehicles:
        ends = None  # the box of positions the sub-task before can end at
        stuck = start_out_of_limits(mission, v)
        if stuck is not None:  # every deadline after it would be blamed for it
            out.append(stuck)
            continue
        for i, task in enumerate(v.tasks):
            start = _known_start(mission, v, i, ends)
            ends = None
            if start is not None:
                # one error a sub-task: a deadline out of reach, or else its hand-off
                out += (_task_errors(mission, v, task, *start)
                        or handoff_errors(mission, v, i, *start))
                ends = _end_box(mission, v, i, start, memo)
    return out


def start_out_of_limits(mission: Mission, v: Vehicle) -> Diagnostic | None:
    """``v``'s start state when no input of its first mode brings it within the mode's
    limits at the first step (the MILP holds every step from the first on to them, so a
    start a step can mend is fine): a double integrator started at 5 m/s under a 1 m/s
    `max_speed`, say. None otherwise."""
    if not v.tasks:
        return None
    task = v.tasks[0]
    mode = v.modes[task.mode]
    model = mode.dynamics
    m = model.m
    x1 = model.Ad @ v.x0 + model.cd  # the first step's state without input, then + Bd du
    for G, h in mode.phases:
        # least t with G (x1 + Bd du) - h <= t over the mode's inputs
        A = np.hstack([G @ model.Bd, -np.ones((len(h), 1))])
        status, t = lp.minimize(np.r_[np.zeros(m), 1.0], A, h - G @ x1,
                                lo=np.r_[mode.du_lo, -np.inf], hi=np.r_[mode.du_hi, np.inf])
        if status != lp.OPTIMAL or t <= 1e-7:
            return None
    n_pos = len(v.position)
    rest = v.x0[n_pos:2 * n_pos] if v.kind in ("quadrotor", "double_integrator") else None
    moving = rest is not None and np.any(rest != 0)
    what = ("velocity (" + ", ".join(f"{c:g}" for c in rest) + ") m/s" if moving
            else "state (" + ", ".join(f"{c:g}" for c in v.x0) + ")")
    limits = ", ".join(_limit_text(k, val) for k, val in mode.limits.items()
                       if k.startswith("max_") and k in MODE_PARAMS)
    return Diagnostic(
        f"{v.name}/{task.name} ({task.mode}) cannot start: from its start {what}, no input "
        f"of the {task.mode} mode keeps it within the mode's limits at the first step",
        v.start_span or task.span,
        f"start within what the {task.mode} mode allows"
        + (f" ({limits}; docs/dynamics.md)" if limits else " (docs/dynamics.md)")
        + ", or one step of its inputs away from it")


def _limit_text(name: str, value: float) -> str:
    """A mode's limit as a mission file writes it, in the first unit the checker accepts
    for it (`max_tilt 15 deg`)."""
    unit, factor = next(iter(UNITS[MODE_PARAMS[name]].items()))
    return f"{name} {value / factor:.3g} {unit}"


def _known_start(mission: Mission, v: Vehicle, i: int, ends):
    """(x0, start_in, where) for sub-task ``i``: the state it starts in, with its position
    anywhere in the polytope ``start_in`` when that is not None; ``where`` says so in
    words. ``ends``: the box the sub-task before can end at (mtlc.reach's boxes, sound).
    None when nothing bounds the start (a later sub-task of a `linear` model, whose
    switches keep no rest state) or no position is left."""
    if i == 0:
        where = "its start (" + ", ".join(f"{c:g}" for c in v.x0[list(v.position)]) + ")"
        return v.x0, None, where
    if v.kind not in ("quadrotor", "double_integrator"):
        return None
    names, rows = _start_rows(mission, v, i)
    prev = f"{v.name}/{v.tasks[i - 1].name}"
    where = (" and ".join(names) + f", where {prev} hands over at rest" if names
             else f"where {prev} can end, at rest")
    d = len(v.position)
    # within the box the sub-task before can end at; without it when that box misses the
    # regions (the sub-task before is then out of reach itself, and reported)
    for box in ([ends] if ends is not None else []) + [None]:
        parts = list(rows)
        if box is not None:
            lo, hi = box
            parts.append((np.vstack([np.eye(d), -np.eye(d)]), np.concatenate([hi, -lo])))
        if not parts:
            return None
        A, b = np.vstack([a for a, _ in parts]), np.concatenate([c for _, c in parts])
        if not np.isnan(_start_box((A, b), mission)[0]).any():  # (nan: empty)
            return np.zeros(v.modes[v.tasks[i].mode].dynamics.n), (A, b), where
    return None  # it cannot start where it must: the solve says why, as a hand-off's failure


def _end_box(mission: Mission, v: Vehicle, i: int, start, memo: Memo):
    """The box of positions sub-task ``i`` can end at (mtlc.reach.reachable_boxes from its
    start: the state, or rest anywhere in the start's bounding box)."""
    x0, start_in, _ = start
    mode = v.modes[v.tasks[i].mode]
    model = mode.dynamics
    pos = list(model.position)
    if start_in is None:
        first = x0
    else:
        lo, hi = np.array(x0, float), np.array(x0, float)
        lo[pos], hi[pos] = _start_box(start_in, mission)
        first = (lo, hi)
    boxes = reachable_boxes(model, first, mode, v.tasks[i].horizon, mission.workspace_lo,
                            mission.workspace_hi, memo.max_step(model, mode))
    lo, hi = boxes[-1]
    return lo[pos], hi[pos]


def _start_box(poly, mission: Mission):
    """The box of the polytope ``(A, b)`` within the workspace (nan where it is empty)."""
    return Polytope(*poly).bounding_box(Polytope.box(mission.workspace_lo, mission.workspace_hi))


def _start_rows(mission: Mission, v: Vehicle, i: int) -> tuple[list[str], list]:
    """The convex regions sub-task ``i`` is sure to start in (:func:`_start_regions`; a
    union bounds nothing as one polytope) and their rows, ``(A, b)`` each."""
    names = [n for n in _start_regions(mission, v, i) if len(mission.regions[n].pieces) == 1]
    return names, [(mission.regions[n].pieces[0].A, mission.regions[n].pieces[0].b)
                   for n in names]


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
        found = deadline_steps(mission, v, task, part, x0, start_in)
        if found is None or found[1] <= found[2]:
            continue
        name, steps, last = found
        if start_in is None:
            hint, _ = deadline_hint(mission, v, task, part, x0)
        else:
            hint = (f"from {where}, reaching {name} takes at least {steps * mission.dt:.1f} s "
                    f"at the {task.mode} mode's limits; {_deadline(part, last, mission)}")
        out.append(Diagnostic(f"{what}: `{part_text(part, mission)}` cannot be met",
                              part.span or task.span, hint))
    return out


def handoff_errors(mission: Mission, v: Vehicle, i: int, x0, start_in,
                   where: str) -> list[Diagnostic]:
    """Sub-task ``i`` must end in every region the next one requires at its step 0 and its
    own `end` asks for (the hand-off rule): when its mode's limits cannot get there within
    its window, no plan of it can hand over. A last sub-task whose mode ends the mission on
    the ground (land) must reach the floor within its window."""
    if i + 1 >= len(v.tasks):
        return _touchdown_errors(mission, v, i, x0, start_in, where)
    task, nxt = v.tasks[i], v.tasks[i + 1]
    names = [c.region for part in conjuncts(nxt.formula)
             for c in conjuncts(step0_obligation(part)) if c.op is Op.IN and c.vehicle is None]
    if task.end is not None:
        names += [c.region for c in conjuncts(task.end) if c.op is Op.IN and c.vehicle is None]
    names = [n for n in dict.fromkeys(names) if len(mission.regions[n].pieces) == 1]
    if not names:
        return []
    pieces = [mission.regions[n].pieces[0] for n in names]
    where_to = Region.convex(Polytope(np.vstack([P.A for P in pieces]),
                                      np.concatenate([P.b for P in pieces])))
    if where_to.pieces[0].chebyshev(mission.workspace)[0] < -1e-9:
        return []  # the regions do not meet: mtlc.conflicts says so, whatever the limits
    steps = least_steps(mission, v.modes[task.mode], x0, [where_to], start_in=start_in)
    if steps is None or steps <= task.horizon:
        return []
    target = " and ".join(names)
    need = ("cannot reach it" if not np.isfinite(steps)
            else f"takes at least {steps * mission.dt:.1f} s at the {task.mode} mode's limits")
    return [Diagnostic(
        f"{v.name}/{task.name} ({task.mode}) is infeasible (its mode's limits rule it out): it "
        f"cannot end in {target}, where {v.name}/{nxt.name} must start", task.span,
        f"from {where}, reaching {target} {need}; the sub-task's window is "
        f"{task.horizon * mission.dt:g} s: give it a later deadline or a longer `horizon`, or "
        "let the next sub-task start where this one can end")]


def _touchdown_errors(mission: Mission, v: Vehicle, i: int, x0, start_in,
                      where: str) -> list[Diagnostic]:
    """The last sub-task ``i``, when its mode ends the mission on the ground: no plan of it
    when its mode's limits cannot bring it down to the floor within its window."""
    task = v.tasks[i]
    if task.mode not in v.automaton.final or len(mission.workspace_lo) < 3:
        return []
    lo, hi = np.array(mission.workspace_lo, float), np.array(mission.workspace_hi, float)
    hi[2] = lo[2]
    steps = least_steps(mission, v.modes[task.mode], x0, [Region.convex(Polytope.box(lo, hi))],
                        start_in=start_in)
    if steps is None or steps <= task.horizon:
        return []
    need = ("cannot get there" if not np.isfinite(steps)
            else f"takes at least {steps * mission.dt:.1f} s at the {task.mode} mode's limits "
                 f"({_limit_text('max_descent', v.modes[task.mode].limits['max_descent'])})")
    return [Diagnostic(
        f"{v.name}/{task.name} ({task.mode}) is infeasible (its mode's limits rule it out): it "
        f"cannot touch down within its window, as the vehicle's last sub-task must", task.span,
        f"from {where}, reaching the ground {need}; the sub-task's window is "
        f"{task.horizon * mission.dt:g} s: give it a longer `horizon`")]


@dataclass(frozen=True)
class EndBox:
    """Where a sub-task must end for the ones after it to keep what they must in reach: per
    position axis ``lo <= p[N] <= hi`` (``-inf``/``inf``: no bound), and per side what asks
    for it, ``(later sub-task, phrase)`` or None (:func:`handoff_boxes`)."""

    lo: np.ndarray
    hi: np.ndarray
    why: tuple  # per axis, (why lo, why hi)
    # the same with every reach whole, without handoff_boxes' reserve (None: the same)
    whole_lo: np.ndarray | None = None
    whole_hi: np.ndarray | None = None

    def whole(self) -> EndBox:
        """The box without the reserve: the one that is only necessary."""
        if self.whole_lo is None:
            return self
        return EndBox(self.whole_lo, self.whole_hi, self.why)

    def needs(self, v: Vehicle) -> list[str]:
        """The bounds in words, grouped by what asks for them: "at most 3.37 m up, for
        p/down to touch down within its window"."""
        groups: dict = {}
        for a, ((lo, hi), (wlo, whi)) in enumerate(zip(zip(self.lo, self.hi), self.why)):
            for bound, why, most in ((lo, wlo, False), (hi, whi, True)):
                if why is not None and np.isfinite(bound):
                    groups.setdefault(why, []).append(_bound_text(a, bound, most))
        return [" and ".join(texts) + f", for {v.name}/{v.tasks[k].name} {phrase}"
                for (k, phrase), texts in groups.items()]

    def causes(self) -> list[tuple[int, str]]:
        """What asks for its sides, ``(later sub-task, phrase)``, each once."""
        return list(dict.fromkeys(w for pair in self.why for w in pair if w is not None))


def _bound_text(axis: int, bound: float, most: bool) -> str:
    if axis == 2:
        return f"{'at most' if most else 'at least'} {bound:.2f} m up"
    return f"{'xyz'[axis] if axis < 3 else f'p{axis}'} {'at most' if most else 'at least'} {bound:.2f} m"


LANDING = "to touch down within its window"


def handoff_boxes(mission: Mission, v: Vehicle, memo: Memo | None = None,
                  reserve: float = 0.0) -> list[EndBox | None]:
    """Per sub-task of ``v``, the box it must end in for every later sub-task still to keep
    its deadlines and hand-offs in reach, None where that asks nothing of it.

    From the last sub-task backwards: it must end where its mode and `end` say (land: on
    the floor); sub-task k can start only within the most its mode can move the vehicle in
    its window of that box (:func:`mtlc.reach.max_shift`, rest to rest, or to a free end),
    and within the most it can move it by each top-level deadline of that deadline's region
    (`eventually [a, b] in R` by b, and as :func:`_deadline_part` reads the others), where
    it must still come to rest by its window's end if it ends at rest;
    that start box, within where sub-task k - 1 hands over (its `end`, what k requires at
    its start), is where k - 1 must end, and so on. Each shift is an LP relaxation of its
    sub-task (one dynamics part, no formula, no obstacles), so each box is necessary: a
    sub-task that ends outside it leaves a later one no plan (docs/composition.md, "Ending
    where the later sub-tasks can go on"). Sub-tasks greedy for their own effort otherwise end where is cheapest
    for them: a photo drone's climb and hover at the top of a 4-5 m box, from where the
    default land window is too short; a corridor scan at its near end, from where the door
    is out of reach of the next sub-task's 4 s.

    ``reserve``: each reach counts for this share less (SearchConfig.reach_reserve), as far
    as the box then still meets where its sub-task hands over: a sub-task ends on its box's
    face, and at the exact limit the later one has a single plan, as thin as a solver's
    tolerance. A box is given only where it cuts into where the sub-task hands over; the
    chain stops where a start box misses that altogether (no plan either way: the later
    sub-task's own check, from where it is known to start, says why)."""
    memo = memo or Memo()
    out: list[EndBox | None] = [None] * len(v.tasks)
    if len(v.tasks) < 2 or v.kind not in ("quadrotor", "double_integrator"):
        return out
    d, dt, threads = len(v.position), mission.dt, mission.settings.threads
    ws_lo = np.asarray(mission.workspace_lo, float)[:d]
    ws_hi = np.asarray(mission.workspace_hi, float)[:d]
    last = v.tasks[-1]
    lo, hi = ws_lo.copy(), ws_hi.copy()  # where sub-task k ends (with the reserve), and why
    flo, fhi = lo.copy(), hi.copy()  # the same with every reach whole
    why = [[None, None] for _ in range(d)]
    if last.mode in v.automaton.final and d >= 3:
        hi[2] = fhi[2] = lo[2]
        why[2][1] = (len(v.tasks) - 1, LANDING)
    keep = 1.0 - reserve
    targets = [_end_target(mission, v, i, memo) for i in range(len(v.tasks))]
    for k in range(len(v.tasks) - 1, 0, -1):
        task, mode = v.tasks[k], v.modes[v.tasks[k].mode]
        model = mode.dynamics
        tlo, thi, names = targets[k]
        rest = ends_at_rest(mission, v, k)
        for a in range(d):
            if tlo[a] > lo[a]:
                lo[a], why[a][0] = tlo[a], (k, f"to end in {names}")
            if thi[a] < hi[a]:
                hi[a], why[a][1] = thi[a], (k, f"to end in {names}")
        flo, fhi = np.maximum(flo, tlo), np.minimum(fhi, thi)
        if np.any(flo > fhi + 1e-9):
            break  # it cannot end where it must: its own check says why
        if np.any((flo > ws_lo) | (fhi < ws_hi)):  # the start within its window's reach
            shift = memo.max_shift(model, mode, task.horizon, rest, threads)
            lo, hi = lo - keep * shift[:, 1], hi + keep * shift[:, 0]
            flo, fhi = flo - shift[:, 1], fhi + shift[:, 0]
        for part in conjuncts(task.formula):
            found = _deadline_part(task, part)
            if found is None:
                continue
            name, steps = found
            rlo, rhi = memo.bounding_box(mission.regions[name], mission.workspace)
            rlo, rhi = rlo[:d], rhi[:d]
            if np.isnan(rlo).any():  # (a region outside the workspace: mtlc.conflicts')
                continue
            shift = memo.max_shift(model, mode, task.horizon, rest, threads, by=steps)
            cause = (k, f"to reach {name} within {steps * dt:g} s")
            for a in range(d):
                if rlo[a] - keep * shift[a, 1] > lo[a]:
                    lo[a], why[a][0] = rlo[a] - keep * shift[a, 1], cause
                if rhi[a] + keep * shift[a, 0] < hi[a]:
                    hi[a], why[a][1] = rhi[a] + keep * shift[a, 0], cause
            flo, fhi = np.maximum(flo, rlo - shift[:, 1]), np.minimum(fhi, rhi + shift[:, 0])
        plo, phi, _ = targets[k - 1]
        flo, fhi = np.maximum(flo, plo), np.minimum(fhi, phi)
        if np.any(flo > fhi + 1e-9):
            break  # no plan either way: sub-task k's own check says why, and where
        # the reserve as far as it leaves room, then within the workspace where none is asked
        lo, hi = np.minimum(lo, np.maximum(flo, phi)), np.maximum(hi, np.minimum(fhi, plo))
        for a in range(d):
            if lo[a] <= ws_lo[a] + 1e-9:
                lo[a], why[a][0] = ws_lo[a], None
            if hi[a] >= ws_hi[a] - 1e-9:
                hi[a], why[a][1] = ws_hi[a], None
        cut_lo, cut_hi = flo > plo + 1e-6, fhi < phi - 1e-6  # (where it is necessary)
        if cut_lo.any() or cut_hi.any():
            box = EndBox(np.where(cut_lo, lo, -np.inf), np.where(cut_hi, hi, np.inf),
                         tuple((why[a][0] if cut_lo[a] else None,
                                why[a][1] if cut_hi[a] else None) for a in range(d)))
            whole_lo, whole_hi = np.where(cut_lo, flo, -np.inf), np.where(cut_hi, fhi, np.inf)
            if not (np.array_equal(whole_lo, box.lo) and np.array_equal(whole_hi, box.hi)):
                box = dataclasses.replace(box, whole_lo=whole_lo, whole_hi=whole_hi)
            out[k - 1] = box
    return out


def _end_target(mission: Mission, v: Vehicle, i: int, memo: Memo):
    """(lo, hi, names): the box of the regions sub-task ``i`` must end in (its `end`, what
    the next one requires at its start, an `always in R` of its own to its end; the
    workspace where none), and those regions' names in words."""
    d = len(v.position)
    lo = np.asarray(mission.workspace_lo, float)[:d].copy()
    hi = np.asarray(mission.workspace_hi, float)[:d].copy()
    if i + 1 < len(v.tasks):
        names = _start_regions(mission, v, i + 1)
    else:
        task = v.tasks[i]
        names = ([c.region for c in conjuncts(task.end) if c.op is Op.IN and c.vehicle is None]
                 if task.end is not None else [])
    for name in names:
        rlo, rhi = memo.bounding_box(mission.regions[name], mission.workspace)
        if not np.isnan(rlo).any():
            lo, hi = np.maximum(lo, rlo[:d]), np.minimum(hi, rhi[:d])
    return lo, hi, " and ".join(names)


def out_of_reach(problem: SubtaskProblem, plan) -> NoPlanError | None:
    """The error for a sub-task whose deadlines its mode's limits alone rule out, found
    without a solver (:func:`mtlc.reach.min_steps`, a relaxation of its MILP, is a proof):
    a top-level `eventually [a, b] in R` that no trajectory can reach by b, a tour no
    order of whose visits fits, or a hand-off region (where the next sub-task must start)
    out of reach in the window. None when the limits do not rule it out."""
    mission, v, task = problem.mission, problem.vehicle, problem.task
    what = f"{v.name}/{task.name} ({task.mode}) is infeasible (its mode's limits rule it out)"
    toured = tour_reason(mission, v, task, problem.x0)
    if toured is not None:
        return NoPlanError(f"{what}: {toured[0]}", task.span, toured[1], partial=plan,
                           source=mission.source)
    for part in conjuncts(task.formula):
        found = deadline_steps(mission, v, task, part, problem.x0)
        if found is not None and found[1] > found[2]:
            hint, _ = deadline_hint(mission, v, task, part, problem.x0)
            return NoPlanError(f"{what}: `{part_text(part, mission)}` cannot be met",
                               task.span, hint, partial=plan, source=mission.source)
    pos = problem.x0[list(v.modes[task.mode].dynamics.position)]
    where = "where it starts (" + ", ".join(f"{c:.3g}" for c in pos) + ")"
    for d in handoff_errors(mission, v, problem.index, problem.x0, None, where):
        return NoPlanError(d.message, d.span, d.hint, partial=plan, source=mission.source)
    return None


def tour_reason(mission: Mission, vehicle: Vehicle, task: SubTask, x0,
                start_in=None) -> tuple[str, str] | None:
    """(reason, hint) for a tour (:func:`mtlc.legs.tour`) from the state ``x0`` that no order
    of its visits can complete in time at the mode's limits (``start_in``: the position
    anywhere in that polytope, as :func:`mtlc.reach.min_steps`), by :func:`least_steps`
    with each visit's deadline; None when some order could, or the bound says nothing."""
    found = tour(task)
    if found is None or len(found[0]) > MAX_PERMUTED:
        return None
    mode = vehicle.modes[task.mode]
    quickest = None
    for order in itertools.permutations(found[0]):
        regions = [mission.regions[v.region] for v in order]
        timed = least_steps(mission, mode, x0, regions, [v.hi for v in order], start_in)
        if timed is None:
            return None
        if np.isfinite(timed):
            return None  # this order fits as far as the limits tell
        least = least_steps(mission, mode, x0, regions, start_in=start_in)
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


def deadline_hint(mission: Mission, v: Vehicle, task: SubTask, part: Formula,
                   x0) -> tuple[str | None, bool]:
    """For `eventually [a, b] in R` (or `... always [c, d] in R`, by b + c: see
    :func:`deadline_steps`): how long reaching R takes at least under the mode's
    limits (:func:`mtlc.reach.min_steps`, a relaxation of the MILP, so a proof when it
    exceeds the deadline), and whether that fits in the deadline."""
    found = deadline_steps(mission, v, task, part, x0)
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
        return (f"{away}; the {task.mode} mode's limits rule out reaching it sooner than "
                f"{need:.1f} s, within the {have:g} s deadline"), True
    return (f"{away}; at the {task.mode} mode's limits that takes at least {need:.1f} s, "
            f"{_deadline(part, last, mission)}"), False


def _deadline(part: Formula, last: int, mission: Mission) -> str:
    """The deadline ``last`` (steps) of :func:`deadline_steps`, in the formula's terms."""
    if part.op is Op.ALWAYS:
        return f"it must be there from {last * mission.dt:g} s on (the `always`'s start)"
    inner = part.args[0]
    if inner.op is Op.ALWAYS and inner.lo and part.hi is not None and last == part.hi + inner.lo:
        return (f"it must be there by {last * mission.dt:g} s (the `eventually`'s "
                f"{part.hi * mission.dt:g} s, then {inner.lo * mission.dt:g} s to its "
                "`always`)")
    return f"the deadline is {last * mission.dt:g} s"


def deadline_steps(mission: Mission, v: Vehicle, task: SubTask, part: Formula,
                    x0, start_in=None) -> tuple[str, float, int] | None:
    """For `eventually [a, b] in R`: (R, the least steps to reach it, b in steps, at most
    the horizon); for the other deadlines :func:`_deadline_part` reads, as it reads them.
    None for another part, or when the mode's limits bound nothing."""
    found = _deadline_part(task, part)
    if found is None:
        return None
    name, last = found
    steps = least_steps(mission, v.modes[task.mode], x0, [mission.regions[name]],
                        start_in=start_in)
    if steps is None or steps <= 0:
        return None
    return name, steps, last


def _deadline_part(task: SubTask, part: Formula) -> tuple[str, int] | None:
    """(R, the step by which the vehicle must be in R) for a top-level part of ``task``'s
    formula: `eventually [a, b] in R` by b (the horizon where b is), `eventually [a, b]
    always [c, d] in R` (reach and stay) by b + c, `always [a, b] in R` with a > 0 by a;
    None for another part."""
    f = part
    if f.op is Op.ALWAYS and f.lo > 0:  # in R from step a on: reached by a
        inner, last = f.args[0], min(f.lo, task.horizon)
    elif f.op is Op.EVENTUALLY:
        inner, delay = f.args[0], 0
        if inner.op is Op.ALWAYS and inner.args[0].op is Op.IN:
            inner, delay = inner.args[0], inner.lo  # in R from c steps after the chosen step
        last = task.horizon if f.hi is None else min(f.hi + delay, task.horizon)
    else:
        return None
    if inner.op is not Op.IN or inner.vehicle is not None:
        return None
    return inner.region, last


def least_steps(mission: Mission, mode, x0, regions, deadlines=None,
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
