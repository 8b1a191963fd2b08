"""Requirements that contradict each other on the mission clock, found before anything is
solved.

Sub-tasks run back to back on fixed windows (docs/composition.md), so a formula that
requires a region at fixed steps of its window (`always [a, b] in R`, `in R` at step 0, an
`end in R`) requires it at known steps of the mission clock, whatever the plan. Two vehicles
required at one step in the same exclusive region, or in a region too small for two of them
at `min_separation`, cannot both be planned; nor can one vehicle required at one step in
two regions that do not meet (its own formula, or one sub-task's `end` and the next one's
start), nor in a region that what it must be out of then covers (an obstacle, an `always
[a, b] not in R`); nor can two vehicles start closer than `min_separation` or in one
exclusive region; nor can a top-level `eventually [a, b] in R` be met when that covers R at
every step of [a, b]. A vehicle stays where its plan ends, so a region required at its
last step is required to the end of the mission clock. No priority, time limit or
monolithic MILP changes that. `mtlc check`
reports them (exit 3) and `mtlc solve` stops on them before its first MILP, at the later
formula (for two vehicles, the lower-priority one's), naming the other.
"""

from __future__ import annotations

import numpy as np

from mtlc import monitor
from mtlc.errors import Diagnostic
from mtlc.formula_text import part_text
from mtlc.geometry import bounding_box
from mtlc.milp import conjuncts, step0_obligation
from mtlc.model import Formula, Mission, Op


def required_conflicts(mission: Mission) -> list[Diagnostic]:
    """One diagnostic per vehicle and pair of regions it is required in at once that do not
    meet, per vehicle and region it is required in where what it must be out of covers it
    (and per `eventually [a, b] in R` covered so at every step of [a, b]), and per pair of
    vehicles and region they are both required in at some step, where the region is
    exclusive or smaller than the separation, and per pair of vehicles that start closer
    than the separation or in one exclusive region; in the order of the file."""
    obligations = [_obligations(mission, v) for v in mission.vehicles]  # in priority order
    needs = [need for need, _, _ in obligations]
    out = []
    starts = {v.name: v.x0[list(v.position)][None, :] for v in mission.vehicles}
    for v, (need, out_of, later) in zip(mission.vehicles, obligations):
        out += _apart(mission, v, need) + _inside_forbidden(mission, v, need, out_of, later)
        if v.tasks:
            broken = start_broken(mission, v, v.tasks[0], v.x0[list(v.position)],
                                  v.tasks[0].formula, starts)
            out += [broken] if broken is not None else []
    sep = mission.settings.min_separation
    crowded = {name for name in mission.exclusive}
    if sep > 0:
        crowded |= {name for name in {r for need in needs for r in need}
                    if _too_small(mission.regions[name], sep, mission)}
    # after its last sub-task a vehicle stays where it ended (docs/composition.md), so a
    # region required at its last step is its region to the end of the mission clock
    ends = [sum(t.horizon for t in v.tasks) for v in mission.vehicles]
    clock = max(ends, default=0)
    for j, v in enumerate(mission.vehicles):
        for i in range(j):
            out += _starts(mission, mission.vehicles[i], v)
            for region in sorted(crowded):
                steps_i = _held(needs[i].get(region, {}), ends[i], clock)
                steps_j = _held(needs[j].get(region, {}), ends[j], clock)
                both = sorted(steps_i.keys() & steps_j.keys())
                if both:
                    out.append(_conflict(mission, mission.vehicles[i], v, region, both,
                                         steps_i[both[0]], steps_j[both[0]]))
    return sorted(out, key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))


def _starts(mission: Mission, a, b) -> list[Diagnostic]:
    """Higher-priority ``a`` and ``b`` placed where no plan can start from: closer than the
    separation (inf-norm), or both in one exclusive region."""
    pa, pb = a.x0[list(a.position)], b.x0[list(b.position)]
    if len(pa) != len(pb):
        return []
    out = []
    sep = mission.settings.min_separation
    gap = float(np.max(np.abs(pa - pb)))
    if sep > 0 and gap < sep - 1e-9:
        out.append(Diagnostic(
            f"{b.name} starts {gap:.3g} m from {a.name} (inf-norm, the largest of the axes' "
            f"distances), closer than `min_separation` {sep:g} m: no plan keeps them apart "
            "at the first step",
            b.start_span or b.span,
            f"move one of the starts at least {sep:g} m away from the other along some "
            f"axis, or lower `min_separation`"))
    for region in mission.exclusive:
        if all(mission.regions[region].margin(p) > 1e-9 for p in (pa, pb)):
            out.append(Diagnostic(
                f"{b.name} and {a.name} both start in the exclusive region {region}, which "
                "admits one vehicle at a time",
                b.start_span or b.span,
                f"start one of them outside {region}"))
    return out


def start_broken(mission: Mission, v, task, pos, formula: Formula,
                 others: dict) -> Diagnostic | None:
    """What ``v`` starting at ``pos`` already breaks of its first sub-task ``task`` (its
    formula ``formula``) at step 0: an obstacle it starts inside, or a conjunct whose step-0
    obligation is false there (``others``: name -> the other vehicles' positions from step
    0, for their atoms); None when the start is fine."""
    trace = monitor.Trace([pos], monitor.regions_of(mission), others)
    where = "(" + ", ".join(f"{c:g}" for c in pos) + ")"
    for o in mission.obstacles:
        if trace.margin(o, pos) > monitor.TOL:
            return Diagnostic(f"{v.name}/{task.name} ({task.mode}) cannot start: its start "
                              f"{where} is inside obstacle {o}", v.start_span or task.span,
                              "move the vehicle's start out of the obstacle")
    for part in conjuncts(formula):
        obligation = step0_obligation(part)
        if not monitor.holds(obligation, trace):
            at = f" (line {v.start_span.line})" if v.start_span else ""
            whose = {n.vehicle for n in obligation.walk() if n.op is Op.IN}
            when = f"at its start {where}"
            if None in whose:  # where this vehicle starts decides it
                hint = f"move the vehicle's start{at}, or let the formula allow where it starts"
            elif whose:
                names = ", ".join(sorted(whose))
                when = "at the first step, where " + ", ".join(
                    f"{n} starts at (" + ", ".join(f"{c:g}" for c in others[n][0]) + ")"
                    for n in sorted(whose) if n in others)
                hint = (f"at the first step it depends on where {names} start"
                        f"{'s' if len(whose) == 1 else ''}, not {v.name}: move "
                        f"{'its' if len(whose) == 1 else 'their'} start, or change the formula")
            else:
                when, hint = "wherever it starts", "it holds at no start: change the formula"
            return Diagnostic(
                f"{v.name}/{task.name} ({task.mode}) cannot start: `{part_text(part, mission)}` "
                f"is already false {when}", part.span or task.span, hint)
    return None


def _held(need: dict, end: int, clock: int) -> dict:
    """``need`` (step -> (sub-task, conjunct)) for one region as step -> (sub-task,
    conjunct, parked), with every step after ``end`` to ``clock`` added (parked) when the
    vehicle is required in the region at its last step ``end``: it stays there."""
    steps = {k: (*why, False) for k, why in need.items()}
    if end in need:
        steps.update({k: (*need[end], True) for k in range(end + 1, clock + 1)})
    return steps


def _too_small(region, sep: float, mission: Mission) -> bool:
    """Whether two positions in ``region`` are always closer than ``sep`` (inf-norm, the
    separation's): every side of its bounding box (within the workspace) is shorter."""
    lo, hi = bounding_box(region, mission.workspace)
    return bool(np.all(np.isfinite(hi - lo)) and np.all(hi - lo < sep - 1e-9))


def _obligations(mission: Mission, v) -> tuple[dict, dict, list]:
    """What ``v``'s formulas ask of it at known steps of the mission clock: the regions it
    must be in (region -> {step: (sub-task, conjunct)}), the regions it must be out of
    (step -> {region: (sub-task, conjunct or None for an obstacle)}), and its top-level
    `eventually [a, b] in R` as (sub-task, conjunct, R, mission steps)."""
    need: dict = {}
    out_of: dict = {}
    later: list = []
    start = 0
    for task in v.tasks:
        N = task.horizon
        found: list = []
        for part in conjuncts(task.formula):
            found += [(r, start + k, sign, task, part) for r, k, sign in _steps(part, 0, N)]
            inner = part.args[0] if part.op is Op.EVENTUALLY else None
            if inner is not None and inner.op is Op.IN and inner.vehicle is None:
                hi = N if part.hi is None else min(part.hi, N)
                later.append((task, part, inner.region, range(start + part.lo, start + hi + 1)))
        if task.end is not None:
            found += [(r, start + k, sign, task, task.end) for r, k, sign in _steps(task.end, N, N)]
        for region, step, sign, t, part in found:
            if sign > 0:
                need.setdefault(region, {}).setdefault(step, (t, part))
            else:
                out_of.setdefault(step, {}).setdefault(region, (t, part))
        for k in range(start, start + N + 1):
            for o in mission.obstacles:
                out_of.setdefault(k, {}).setdefault(o, (task, None))
        start += N
    return need, out_of, later


def _apart(mission: Mission, v, need: dict) -> list[Diagnostic]:
    """``v`` required at one step in two regions with no point in common."""
    out = []
    names = sorted(need)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            both = sorted(need[a].keys() & need[b].keys())
            if not both or _meet(mission, a, b):
                continue
            (task_a, part_a), (task_b, part_b) = need[a][both[0]], need[b][both[0]]
            at_a, at_b = _span(part_a, task_a), _span(part_b, task_b)
            if at_a and at_b and (at_a.line, at_a.column) > (at_b.line, at_b.column):
                a, b, task_a, part_a, task_b, part_b = b, a, task_b, part_b, task_a, part_a
            text_a, text_b = _text(mission, task_a, part_a), _text(mission, task_b, part_b)
            if task_a is task_b:
                who, why = (f"{v.name}/{task_a.name}",
                            "shorten one of the windows so that they do not overlap, or make "
                            "the regions meet")
            else:
                who, why = (f"{v.name} ({v.name}/{task_a.name}, then {v.name}/{task_b.name})",
                            "sub-tasks run back to back on fixed windows, so the hand-off "
                            "needs both: let one sub-task end where the next can start")
            out.append(Diagnostic(
                f"{who} must be in {a} and in {b} at {_when(mission, both)} of the mission: "
                f"{a} and {b} do not meet",
                _span(part_b, task_b),
                f"{text_a}{_line(part_a, task_a)} and {text_b} ask for both at once; {why}"))
    return out


def _text(mission: Mission, task, part) -> str:
    return f"`end {part_text(part, mission)}`" if part is task.end else f"`{part_text(part, mission)}`"


def _meet(mission: Mission, a: str, b: str, volume: bool = False) -> bool:
    """Whether regions ``a`` and ``b`` have a point in common (``volume``: more than a
    face)."""
    ws, least = mission.workspace, 1e-7 if volume else -1e-9
    return any(P.intersect(Q).chebyshev(ws)[0] > least
               for P in mission.regions[a].pieces for Q in mission.regions[b].pieces)


def _steps(f: Formula, t: int, N: int, sign: int = 1):
    """(region, step, +1) for each region ``f`` at step ``t`` requires the vehicle to be in,
    (region, step, -1) for each it must be out of, in any plan."""
    if f.op is Op.IN and f.vehicle is None:
        yield f.region, t, sign
    elif f.op is Op.NOT:
        yield from _steps(f.args[0], t, N, -sign)
    elif f.op is (Op.AND if sign > 0 else Op.OR):
        for a in f.args:
            yield from _steps(a, t, N, sign)
    elif f.op is Op.ALWAYS and sign > 0:
        hi = N if f.hi is None else min(t + f.hi, N)
        for k in range(t + f.lo, hi + 1):
            yield from _steps(f.args[0], k, N, sign)
    elif f.op is Op.NEXT and t + 1 <= N:
        yield from _steps(f.args[0], t + 1, N, sign)


def _inside_forbidden(mission: Mission, v, need: dict, out_of: dict,
                      later: list) -> list[Diagnostic]:
    """``v`` required in a region at steps where what it must be out of then covers it,
    and a top-level `eventually [a, b] in R` whose R is covered at every step of [a, b]."""
    ws = mission.workspace
    covered: dict = {}
    centres: dict = {}

    def cover(region: str, step: int) -> list | None:
        """The regions out of bounds at ``step`` that cover ``region``, or None."""
        banned = out_of.get(step, {})
        key = (region, frozenset(banned))
        if key not in covered:
            if region not in centres:  # a point deep in each piece
                centres[region] = [P.chebyshev(ws)[1] for P in mission.regions[region].pieces]
            if any(c is not None and all(mission.regions[n].margin(c) < -1e-9 for n in banned)
                   for c in centres[region]):
                covered[key] = None  # a point of it out of all of them: the usual answer
                return None
            left = mission.regions[region]
            for name in banned:
                left = left.difference(mission.regions[name]).simplified(ws)
                if not left.pieces:
                    break
            # named: the ones that share some volume with it (the others cover none of it)
            covered[key] = None if left.pieces else [
                n for n in sorted(banned) if _meet(mission, region, n, volume=True)]
        return covered[key]

    out = []
    for region in sorted(need):
        bad = [k for k in sorted(need[region]) if cover(region, k) is not None]
        if bad:
            task, part = need[region][bad[0]]
            out.append(_covered(mission, v, task, part, region, bad,
                                out_of[bad[0]], cover(region, bad[0])))
    for task, part, region, steps in later:
        if steps and all(cover(region, k) is not None for k in steps):
            out.append(_covered(mission, v, task, part, region, list(steps),
                                out_of[steps[0]], cover(region, steps[0])))
    return out


def _covered(mission: Mission, v, task, part, region: str, steps: list, banned: dict,
             names: list) -> Diagnostic:
    obstacles = [n for n in names if banned[n][1] is None]
    kept = [n for n in names if banned[n][1] is not None]
    what = []
    if obstacles:
        what.append(("the obstacle " if len(obstacles) == 1 else "the obstacles ")
                    + ", ".join(obstacles))
    for n in kept:
        t, p = banned[n]
        what.append(f"{'' if n == region else n + ', '}which {_text(mission, t, p)}"
                    f"{_line(p, t)} keeps {v.name} out of")
    inside = " and ".join(what)
    if region in kept and len(names) == 1:
        t, p = banned[region]
        inside = f"{_text(mission, t, p)}{_line(p, t)} keeps {v.name} out of {region}"
        lies = ""
    else:
        lies = f"{region} lies inside "
    if kept:
        hint = ("a region cannot be both required and kept out of at once: change one of the "
                "two formulas or their windows")
    elif region in obstacles:  # the goal is itself declared an obstacle, at every step
        inside, lies, steps = f"{region} is declared an obstacle (`obstacle {region}`)", "", []
        hint = (f"no vehicle may ever be in an obstacle: remove `obstacle {region}`, or ask "
                "for another region")
    else:
        o = obstacles[0]
        hint = (f"no vehicle may ever be in {', '.join(obstacles)}: move {region} out of it, "
                f"or cut it out of the obstacle (`region {o}' = {o} - {region}`, then "
                f"`obstacle {o}'`)")
    when = f"at {_when(mission, steps)} of the mission " if steps else ""
    return Diagnostic(
        f"{v.name}/{task.name}: {_text(mission, task, part)} cannot be met: "
        f"{when}{lies}{inside}", _span(part, task), hint)


def _when(mission: Mission, steps: list) -> str:
    dt = mission.dt
    runs = _runs(steps)
    return ", ".join(f"{lo * dt:g}–{hi * dt:g} s" if hi > lo else f"{lo * dt:g} s"
                     for lo, hi in runs[:3]) + (", ..." if len(runs) > 3 else "")


def _span(part, task):
    """Where a conjunct is written (its sub-task's name where it has no span)."""
    return part.span or task.span


def _line(part, task) -> str:
    span = _span(part, task)
    return f" (line {span.line})" if span else ""


def _conflict(mission: Mission, a, b, region: str, steps: list, need_a, need_b) -> Diagnostic:
    when = _when(mission, steps)
    task_a, part_a, parked_a = need_a
    task_b, part_b, parked_b = need_b
    if region in mission.exclusive:
        why = f"the exclusive region {region} admits one vehicle at a time"
    else:
        lo, hi = bounding_box(mission.regions[region], mission.workspace)
        size = " x ".join(f"{s:.3g}" for s in hi - lo)
        why = (f"{region} ({size} m) is too small for two vehicles kept "
               f"{mission.settings.min_separation:g} m apart (`min_separation`)")
    span_a = _span(part_a, task_a)
    line = span_a.line if span_a else None
    text_a = f"{_text(mission, task_a, part_a)} ({a.name}{f', line {line}' if line else ''})"
    text_b = f"{_text(mission, task_b, part_b)} ({b.name})"
    if not (parked_a or parked_b):
        return Diagnostic(
            f"{b.name}/{task_b.name} and {a.name}/{task_a.name} must both be in {region} at "
            f"{when} of the mission: {why}",
            _span(part_b, task_b),
            f"{text_b} and {text_a} overlap whatever the plan, as sub-tasks run back to back "
            "on fixed windows: move one of the windows, or let one of the vehicles wait in a "
            "sub-task before it")
    # one of them (or both) ended its plan in the region and stays there
    stays = [v.name for v, p in ((b, parked_b), (a, parked_a)) if p]
    after = ("stays in it after its last sub-task" if len(stays) == 1
             else "stay in it after their last sub-tasks")
    return Diagnostic(
        f"{b.name}/{task_b.name} and {a.name}/{task_a.name} must both be in {region} at "
        f"{when} of the mission: {why}, and {' and '.join(stays)} {after} (a vehicle stays "
        "where its plan ends)",
        _span(part_b, task_b),
        f"{text_b} and {text_a} meet in {region} once {' and '.join(stays)} "
        f"{'have' if len(stays) == 2 else 'has'} stopped there, whatever the plan or the "
        f"priority: let {' or '.join(stays)} end outside {region} (a last sub-task that "
        "leaves it), or give one of them another region")


def _runs(steps: list) -> list[tuple[int, int]]:
    """Sorted steps as runs of consecutive ones, (first, last)."""
    runs: list = []
    for s in steps:
        if runs and s == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], s)
        else:
            runs.append((s, s))
    return runs
