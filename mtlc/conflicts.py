"""Vehicles that the mission itself puts in each other's way, found before anything is solved.

Sub-tasks run back to back on fixed windows (docs/composition.md), so a formula that
requires a region at fixed steps of its window (`always [a, b] in R`, `in R` at step 0, an
`end in R`) requires it at known steps of the mission clock, whatever the plan. Two vehicles
required at one step in the same exclusive region, or in a region too small for two of them
at `min_separation`, cannot both be planned: no priority, time limit or monolithic MILP
changes that. `mtlc check` reports it (exit 3) and `mtlc solve` stops on it before its first
MILP, at the lower-priority vehicle's formula, naming the other's.
"""

from __future__ import annotations

import numpy as np

from mtlc.errors import Diagnostic
from mtlc.formula_text import part_text
from mtlc.geometry import bounding_box
from mtlc.milp import conjuncts
from mtlc.model import Formula, Mission, Op


def required_conflicts(mission: Mission) -> list[Diagnostic]:
    """One diagnostic per pair of vehicles and region they are both required in at some
    step, where the region is exclusive or smaller than the separation."""
    sep = mission.settings.min_separation
    crowded = {name for name in mission.exclusive}
    if sep > 0:
        crowded |= {name for name, r in mission.regions.items()
                    if _too_small(r, sep, mission)}
    if not crowded:
        return []
    needs = [_required(mission, v, crowded) for v in mission.vehicles]  # in priority order
    out = []
    for j, v in enumerate(mission.vehicles):
        for i in range(j):
            for region in sorted(crowded):
                both = sorted(needs[i].get(region, {}).keys() & needs[j].get(region, {}).keys())
                if both:
                    out.append(_conflict(mission, mission.vehicles[i], v, region, both,
                                         needs[i][region][both[0]], needs[j][region][both[0]]))
    return out


def _too_small(region, sep: float, mission: Mission) -> bool:
    """Whether two positions in ``region`` are always closer than ``sep`` (inf-norm, the
    separation's): every side of its bounding box (within the workspace) is shorter."""
    lo, hi = bounding_box(region, mission.workspace)
    return bool(np.all(np.isfinite(hi - lo)) and np.all(hi - lo < sep - 1e-9))


def _required(mission: Mission, v, crowded: set) -> dict:
    """region -> {mission step: (sub-task, conjunct)} where ``v`` must be in it, for the
    regions of ``crowded``."""
    out: dict = {}
    start = 0
    for task in v.tasks:
        N = task.horizon
        found: list = []
        for part in conjuncts(task.formula):
            found += [(r, start + k, task, part) for r, k in _steps(part, 0, N)]
        if task.end is not None:
            found += [(r, start + k, task, task.end) for r, k in _steps(task.end, N, N)]
        for region, step, t, part in found:
            if region in crowded:
                out.setdefault(region, {}).setdefault(step, (t, part))
        start += N
    return out


def _steps(f: Formula, t: int, N: int):
    """(region, step) pairs ``f`` at step ``t`` requires of the vehicle in any plan."""
    if f.op is Op.IN and f.vehicle is None:
        yield f.region, t
    elif f.op is Op.AND:
        for a in f.args:
            yield from _steps(a, t, N)
    elif f.op is Op.ALWAYS:
        hi = N if f.hi is None else min(t + f.hi, N)
        for k in range(t + f.lo, hi + 1):
            yield from _steps(f.args[0], k, N)
    elif f.op is Op.NEXT and t + 1 <= N:
        yield from _steps(f.args[0], t + 1, N)


def _conflict(mission: Mission, a, b, region: str, steps: list, need_a, need_b) -> Diagnostic:
    dt = mission.dt
    runs = _runs(steps)
    when = ", ".join(f"{lo * dt:g}–{hi * dt:g} s" if hi > lo else f"{lo * dt:g} s"
                     for lo, hi in runs[:3]) + (", ..." if len(runs) > 3 else "")
    task_a, part_a = need_a
    task_b, part_b = need_b
    if region in mission.exclusive:
        why = f"the exclusive region {region} admits one vehicle at a time"
    else:
        lo, hi = bounding_box(mission.regions[region], mission.workspace)
        size = " x ".join(f"{s:.3g}" for s in hi - lo)
        why = (f"{region} ({size} m) is too small for two vehicles kept "
               f"{mission.settings.min_separation:g} m apart (`min_separation`)")
    line = (part_a.span or task_a.span).line if (part_a.span or task_a.span) else None
    return Diagnostic(
        f"{b.name}/{task_b.name} and {a.name}/{task_a.name} must both be in {region} at "
        f"{when} of the mission: {why}",
        part_b.span or task_b.span,
        f"`{part_text(part_b, mission)}` ({b.name}) and `{part_text(part_a, mission)}` "
        f"({a.name}{f', line {line}' if line else ''}) overlap whatever the plan, as "
        "sub-tasks run back to back on fixed windows: move one of the windows, or let one "
        "of the vehicles wait in a sub-task before it")


def _runs(steps: list) -> list[tuple[int, int]]:
    """Sorted steps as runs of consecutive ones, (first, last)."""
    runs: list = []
    for s in steps:
        if runs and s == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], s)
        else:
            runs.append((s, s))
    return runs
