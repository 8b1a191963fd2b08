"""A first plan around the obstacles in a sub-task's straight way: a shortest path on a
grid of the free space, whose free-space cells the plan is held to, step by step.

A sub-task whose straight way to its goal is blocked by box-like obstacles (racks, pillars,
buildings: free-space cells that are single faces, docs/encoding.md rule 4) has an LP
relaxation that flies through them with its labels spread thin (bound 0), so its MILP can
spend its whole limit without a plan: an inventory drone's 20 s leg around one rack took
SCIP 17 s to its first plan. Here a path is found geometrically instead: Dijkstra on a grid
of the workspace with every obstacle grown by the clearance (scipy.sparse.csgraph), timed
along the window by its length so that it arrives when the sub-task's `eventually` ends;
at each step, the label of the free-space cell that holds the path's point deepest is held
at 1, and HiGHS completes the rest (the positions, the formula's indicators) into a plan of
the MILP, or finds there is none (the path's timing too fast for the mode: no start). The
plan is a start for the search to fall back on (mtlc.compose, "A detour" in
docs/composition.md); the optimum is still the MILP's to prove.
"""

from __future__ import annotations

import time

import numpy as np

from mtlc.geometry import Polytope
from mtlc.milp import conjuncts
from mtlc.model import Op

# the grid has at most this many nodes (its spacing follows from the workspace's volume):
# scipy's Dijkstra over 26 neighbours each takes ~0.1 s at this size
MAX_NODES = 40_000


def grid_path(p0, goals: list[Polytope], obstacles: list[Polytope], lo, hi,
              clearance: float, weights=None, max_nodes: int = MAX_NODES) -> np.ndarray | None:
    """The shortest path on a grid of the box [lo, hi] from ``p0`` to a point inside one of
    ``goals``, through grid nodes at least ``clearance`` (plus half a diagonal of a grid
    cell, so that no edge cuts a corner) outside every polytope of ``obstacles``, each
    axis's distance times its entry of ``weights`` (default 1): the polyline's vertices,
    from ``p0`` to that point; None when no node path joins them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    lo, hi, p0 = (np.asarray(a, float) for a in (lo, hi, p0))
    d = len(lo)
    weights = np.ones(d) if weights is None else np.asarray(weights, float)
    h = float((np.prod(hi - lo) / max_nodes) ** (1.0 / d))
    shape = np.maximum(1, np.floor((hi - lo) / h).astype(int))
    axes = [lo[i] + (np.arange(shape[i]) + 0.5) * (hi[i] - lo[i]) / shape[i] for i in range(d)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d)
    grow = clearance + 0.5 * h * np.sqrt(d)
    free = np.ones(len(pts), bool)
    for P in obstacles:
        norms = np.linalg.norm(P.A, axis=1)
        free &= ~np.all(pts @ P.A.T <= P.b + grow * norms, axis=1)
    in_goal = np.zeros(len(pts), bool)
    for G in goals:
        in_goal |= np.all(pts @ G.A.T <= G.b, axis=1)
    in_goal &= free
    if not in_goal.any() or not free.any():
        return None
    index = np.arange(len(pts)).reshape(shape)
    rows, cols, lengths = [], [], []
    for offset in np.ndindex(*([3] * d)):
        step = np.array(offset) - 1
        if not step.any():
            continue
        src = tuple(slice(max(0, -s), shape[i] - max(0, s)) for i, s in enumerate(step))
        dst = tuple(slice(max(0, s), shape[i] - max(0, -s)) for i, s in enumerate(step))
        a, b = index[src].ravel(), index[dst].ravel()
        keep = free[a] & free[b]
        rows.append(a[keep]); cols.append(b[keep])
        lengths.append(np.full(keep.sum(), np.linalg.norm(weights * step * (hi - lo) / shape)))
    graph = coo_matrix((np.concatenate(lengths), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(len(pts), len(pts))).tocsr()
    gap = np.where(free, np.linalg.norm(pts - p0, axis=1), np.inf)
    first = int(np.argmin(gap))
    dist, pred = dijkstra(graph, indices=first, return_predecessors=True)
    reach = np.where(in_goal, dist, np.inf)
    last = int(np.argmin(reach))
    if not np.isfinite(reach[last]):
        return None
    nodes = [last]
    while nodes[-1] != first:
        nodes.append(int(pred[nodes[-1]]))
    return np.vstack([p0, pts[nodes[::-1]]])


def timed(path: np.ndarray, steps: int, arrive: int) -> np.ndarray:
    """The path's point at each step 0..``steps``: along it from rest to rest (a smooth
    step in time, 3 tau^2 - 2 tau^3: slow where it starts and where it arrives, so that the
    plan held to its cells need neither start nor end fast), at its end at step
    ``arrive``, and there after it."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    out = np.empty((steps + 1, path.shape[1]))
    for k in range(steps + 1):
        tau = min(1.0, k / max(arrive, 1))
        along = total * tau * tau * (3.0 - 2.0 * tau)
        j = min(int(np.searchsorted(s, along, side="right")) - 1, len(seg) - 1)
        f = 0.0 if seg[j] == 0 else (along - s[j]) / seg[j]
        out[k] = path[j] + f * (path[j + 1] - path[j])
    return out


def label_pins(labels: dict, points: np.ndarray) -> list | None:
    """(label, value) pins for the free-space labels of an encoder (its ``_labels``:
    (region, group, step) -> (cells, {cell index: label})): 1 for the label of the cell,
    among those the step may take, that holds the step's point of ``points`` deepest, 0
    for every other (a face label shared by groups is 1 if any group takes it). None when
    a point is in none of them (the path goes where the MILP cannot)."""
    import pulp

    chosen, every = {}, {}
    for (_, _, t), (cells, options) in labels.items():
        if t >= len(points):
            continue
        p = points[t]
        best, depth = None, -np.inf
        for j, y in options.items():
            if isinstance(y, pulp.LpVariable):
                every[y.name] = y
            C = cells[j]
            slack = np.min((C.b - C.A @ p) / np.linalg.norm(C.A, axis=1))
            if slack > depth:
                best, depth = y, slack
        if depth < 0:
            return None
        if isinstance(best, pulp.LpVariable):
            chosen[best.name] = best
    return [(y, 1.0 if name in chosen else 0.0) for name, y in every.items()]


def goal(problem, objective, config, memo):
    """The goal (the top-level `eventually in R`) of a sub-task that may take a detour:
    ``config.detour_steps`` or more, under effort or clearance, with one goal and a
    box-like obstacle (free-space cells of single faces) in its straight way; else None.
    (A wall's window is the first passage's to narrow, mtlc.passage.)"""
    task, mission = problem.task, problem.mission
    if (objective.kind == "robustness" or not config.detour_steps
            or task.horizon < config.detour_steps):
        return None
    goals = [g for g in conjuncts(problem.formula)
             if g.op is Op.EVENTUALLY and g.args[0].op is Op.IN and g.args[0].vehicle is None]
    if len(goals) != 1:
        return None
    bounds = Polytope.box(mission.workspace_lo, mission.workspace_hi)
    way = problem.in_the_way()
    if not any(all(len(C.b) == 1 for C in cells)
               for key, r, *_ in problem.avoid_items() if key in way
               for cells in memo.outside_cells(mission.regions[r], bounds,
                                               mission.settings.epsilon)):
        return None
    return goals[0]


def plan(problem, objective, to, config, memo, threads: int = 1):
    """A plan of the sub-task's whole MILP along a grid path round every region it keeps
    out of, to the goal ``to`` (:func:`goal`) and on to where the sub-task must end (the
    next one's start, its `end`) when the goal is not there: an
    :class:`mtlc.objectives.Outcome` whose MILP holds it, feasible, of its cost; None when
    there is no path or the path's cells hold no plan (HiGHS completes the rest)."""
    from mtlc.objectives import Outcome
    from mtlc.solver import SolveResult, Status, complete_start, make_solver

    t0 = time.perf_counter()
    task, mission = problem.task, problem.mission
    mode = problem.vehicle.modes[task.mode]
    pos = list(mode.dynamics.position)
    chord = (float(np.max(memo.chord(mode, mission.dt)))
             if mission.settings.segments == "safe" else 0.0)
    weights = np.ones(len(pos))
    if len(pos) == 3:
        weights[2] = config.detour_climb
    avoid = [P for _, r, *_ in problem.avoid_items() for P in mission.regions[r].pieces]
    clear = mission.settings.epsilon + chord + config.detour_clearance
    lo, hi = mission.workspace_lo, mission.workspace_hi
    path = grid_path(problem.x0[pos], list(mission.regions[to.args[0].region].pieces), avoid,
                     lo, hi, clear, weights)
    if path is None:
        return None
    N = task.horizon
    arrive = N if to.hi is None else min(to.hi, N)
    h = problem.handoff
    box = h.end_box(mission, memo)
    if box is not None and not np.all((box[0] <= path[-1]) & (path[-1] <= box[1])):
        # where it must end is beyond the goal: on to there, the goal passed when the
        # path's time says
        on = grid_path(path[-1], [Polytope.box(*box)], avoid, lo, hi, clear, weights)
        if on is None:
            return None
        path, arrive = np.vstack([path, on[1:]]), N
    milp = objective.model(problem)
    pins = label_pins(milp.encoder._labels, timed(path, N, arrive))
    if not pins:
        return None
    cost = complete_start(milp.prob, pins, make_solver("highs", time_limit=60.0,
                                                       threads=threads))
    if cost is None:
        return None
    return Outcome(milp, SolveResult(Status.FEASIBLE, cost, time.perf_counter() - t0, "highs"))
