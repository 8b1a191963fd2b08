"""An upper bound on a sub-task's robustness, before any solve (docs/encoding.md, "The bound").

The monitor's semantics evaluated on intervals: the vehicle's own `in R` lies between the
least and the most margin of R over the box the vehicle can be in at that step (exact at
step 0, where the box is the start; without boxes, [-inf, how deep a point of the
workspace can be inside R]), another vehicle's is known from its plan. The robustness search's probe looks there first, and the bound shrinks the rho
variable's big-Ms.
"""

from __future__ import annotations

import numpy as np

from mtlc.geometry import margin_range
from mtlc.memo import Memo
from mtlc.model import Formula, Mission, Op


def robustness_top(f: Formula, mission: Mission, N: int, others: dict | None, memo: Memo,
                   boxes: list | None = None, also: tuple = ()) -> float:
    """The upper bound of a sub-task's rho variable (docs/encoding.md, "The bound"): the
    bound of ``f`` and of each formula in ``also`` (the obstacles, held to rho as well) at
    step 0 of a window of N steps (robustness_bound, on the position ``boxes`` the vehicle
    can reach), at most half the workspace. It costs no solution, closes the LP bound
    whenever it is attained, shrinks every big-M and the margin within which obstacles
    need binaries at all, and is where the robustness search's probe looks first."""
    half = float(np.max(mission.workspace_hi - mission.workspace_lo)) / 2
    top = min(robustness_bound(g, mission, N, others, memo, boxes=boxes) for g in (f, *also))
    return max(min(half, top), mission.settings.epsilon)


def robustness_bound(f: Formula, mission: Mission, N: int, others: dict | None = None,
                     memo: Memo | None = None, t: int = 0, boxes: list | None = None) -> float:
    """An upper bound on the robustness of ``f`` at step ``t`` over every trajectory of the
    vehicle in the workspace, on a window of steps 0..N: the monitor's semantics evaluated
    on intervals. The vehicle's own `in R` lies in [-inf, depth of R] (how deep a point of
    the workspace can be inside it), or with ``boxes`` (per step 0..N, the (lo, hi) its
    position lies in) between R's least and most margin over the step's box; another vehicle's is its value on ``others[name]``
    (known positions, one row per step); `not` swaps and negates, the rest are monotone.
    So `until` waiting for another vehicle is bounded by what holds while waiting."""
    lo, hi = mission.workspace_lo, mission.workspace_hi
    geometry = memo or Memo()
    memo: dict = {}

    def window(g: Formula, t: int) -> range:
        return range(t + g.lo, (N if g.hi is None else min(t + g.hi, N)) + 1)

    def iv(g: Formula, t: int) -> tuple[float, float]:
        key = (id(g), t)
        if key not in memo:
            memo[key] = (g, _iv(g, t))
        return memo[key][1]

    def _iv(g: Formula, t: int) -> tuple[float, float]:
        op, args = g.op, g.args
        if op is Op.TRUE:
            return np.inf, np.inf
        if op is Op.FALSE:
            return -np.inf, -np.inf
        if op is Op.IN and g.vehicle is None:
            pieces = mission.regions[g.region].pieces
            deep = [geometry.depth(P, lo, hi) for P in pieces]
            if boxes is None:
                return -np.inf, max(deep, default=-np.inf)
            # a union's margin is its pieces' largest: at least the largest least
            ranges = [margin_range(P, *boxes[t], d) for P, d in zip(pieces, deep)]
            return (max((a for a, _ in ranges), default=-np.inf),
                    max((b for _, b in ranges), default=-np.inf))
        if op is Op.IN:
            traj = (others or {}).get(g.vehicle)
            if traj is None or len(traj) == 0:
                return -np.inf, np.inf
            q = np.asarray(traj[min(t, len(traj) - 1)], float)
            m = mission.regions[g.region].margin(q)
            return m, m
        if op is Op.NOT:
            a, b = iv(args[0], t)
            return -b, -a
        if op in (Op.AND, Op.OR, Op.IMPLIES):
            parts = [iv(a, t) for a in args]
            if op is Op.IMPLIES:
                parts[0] = (-parts[0][1], -parts[0][0])
            pick = min if op is Op.AND else max
            return pick(p[0] for p in parts), pick(p[1] for p in parts)
        if op is Op.NEXT:
            return iv(args[0], t + 1) if t + 1 <= N else (-np.inf, -np.inf)
        if op in (Op.EVENTUALLY, Op.ALWAYS):
            parts = [iv(args[0], k) for k in window(g, t)]
            pick, empty = (max, -np.inf) if op is Op.EVENTUALLY else (min, np.inf)
            if not parts:
                return empty, empty
            return pick(p[0] for p in parts), pick(p[1] for p in parts)
        if op is Op.UNTIL:
            left, right = args
            r = window(g, t)
            best = (-np.inf, -np.inf)
            if not r:
                return best
            prefix = (np.inf, np.inf)  # the left side's least on [t, j - 1]
            for k in range(t, r.start):
                a, b = iv(left, k)
                prefix = (min(prefix[0], a), min(prefix[1], b))
            for j in r:
                a, b = iv(right, j)
                best = (max(best[0], min(a, prefix[0])), max(best[1], min(b, prefix[1])))
                a, b = iv(left, j)
                prefix = (min(prefix[0], a), min(prefix[1], b))
            return best
        raise ValueError(f"unknown operator {op}")

    return iv(f, t)[1]
