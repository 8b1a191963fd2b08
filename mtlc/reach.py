"""Reachability: interval over-approximations of where a vehicle can be at each step.

The encoder uses them for its big-M constants and to decide atoms that cannot change
(docs/encoding.md, "Big-M"): every bound here only removes states no trajectory of the
mode can reach, so tightening with them never cuts off a plan.
"""

from __future__ import annotations

import numpy as np


def invariant_box(mode, n: int):
    """Per-state bounds implied by the axis-aligned rows of the mode's invariant, hulled
    over its phases (grasp moves through two)."""
    los, his = [], []
    for G, h in mode.phases:
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        for row, rhs in zip(G, h):
            nz = np.nonzero(row)[0]
            if len(nz) != 1:
                continue
            i = nz[0]
            if row[i] > 0:
                hi[i] = min(hi[i], rhs / row[i])
            else:
                lo[i] = max(lo[i], rhs / row[i])
        los.append(lo); his.append(hi)
    return np.min(los, axis=0), np.max(his, axis=0)


def reachable_boxes(model, x0, mode, N: int, ws_lo, ws_hi, step: np.ndarray):
    """Interval over-approximation of the states reachable at each step from the state
    ``x0`` or from any state in the box ``x0 = (lo, hi)`` (sound: the invariant and input
    bounds only remove states). ``step``: the mode's :func:`max_step`."""
    n = model.n
    lo_b, hi_b = invariant_box(mode, n)
    pos = list(model.position)
    lo_b[pos] = np.maximum(lo_b[pos], ws_lo)
    hi_b[pos] = np.minimum(hi_b[pos], ws_hi)
    du_c, du_r = (mode.du_lo + mode.du_hi) / 2, (mode.du_hi - mode.du_lo) / 2
    du_c = np.where(np.isfinite(du_c), du_c, 0.0)
    if isinstance(x0, tuple):  # a box of start states (a free hand-off: mtlc.monolithic)
        lo0, hi0 = (np.asarray(a, float) for a in x0)
        boxes = [(lo0.copy(), hi0.copy())]
        fin = np.isfinite(lo0) & np.isfinite(hi0)
        c = np.where(fin, (lo0 + hi0) / 2, 0.0)
        r = np.where(fin, (hi0 - lo0) / 2, np.inf)
    else:
        c, r = np.asarray(x0, float).copy(), np.zeros(n)
        boxes = [(c.copy(), c.copy())]
    absA, absB = np.abs(model.Ad), np.abs(model.Bd)
    for k in range(N):
        c2 = model.Ad @ c + model.Bd @ du_c + model.cd
        with np.errstate(invalid="ignore"):
            r2 = np.nan_to_num(absA @ r + absB @ du_r, nan=np.inf)  # 0 * inf: unbounded
        lo, hi = np.maximum(c2 - r2, lo_b), np.minimum(c2 + r2, hi_b)
        if k > 0 or (not isinstance(x0, tuple) and in_invariant(mode, x0)):
            plo, phi = boxes[-1]
            lo[pos] = np.maximum(lo[pos], plo[pos] - step)
            hi[pos] = np.minimum(hi[pos], phi[pos] + step)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        boxes.append((lo, hi))
        c = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, c2)
        r = np.where(np.isfinite(lo) & np.isfinite(hi), (hi - lo) / 2, np.inf)
    return boxes


def max_step(model, mode) -> np.ndarray:
    """Per axis, the most a position can change in one step between two states that both
    keep to the mode's invariant (any of its phases), under the mode's inputs: an LP per
    axis and sign, max (p(k+1) - p(k))_i with G x(k) <= h, G (Ad x(k) + Bd du + cd) <= h.

    Interval arithmetic would add the largest input's effect to the largest speed's (for
    a quadrotor's climb, 0.256 m per 0.2 s step against the 0.06 m that 0.3 m/s allows);
    requiring the next state to keep to the speed limit too is what rules that out. Valid
    for steps k -> k + 1 with k >= 1, where the MILP keeps x(k) to the invariant.
    A few dozen small LPs: mtlc.memo.Memo keeps the answer for the mission."""
    from scipy.optimize import linprog

    n, m = model.n, model.m
    D = np.hstack([model.Ad - np.eye(n), model.Bd])  # p(k+1) - p(k) over (x(k), du)
    du_bounds = [(float(lo) if np.isfinite(lo) else None, float(hi) if np.isfinite(hi) else None)
                 for lo, hi in zip(mode.du_lo, mode.du_hi)]
    out = np.zeros(len(model.position))
    for d, i in enumerate(model.position):
        best = 0.0
        for Ga, ha in mode.phases:
            for Gb, hb in mode.phases:
                A_ub = np.vstack([np.hstack([Ga, np.zeros((len(ha), m))]),
                                  np.hstack([Gb @ model.Ad, Gb @ model.Bd])])
                b_ub = np.concatenate([ha, hb - Gb @ model.cd])
                for sign in (1.0, -1.0):
                    res = linprog(-sign * D[i], A_ub=A_ub, b_ub=b_ub,
                                  bounds=[(None, None)] * n + du_bounds, method="highs")
                    if res.status == 3:  # unbounded
                        best = np.inf
                    elif res.status == 0:
                        best = max(best, -res.fun + sign * model.cd[i])
        out[d] = best
    return out


AT_STEPS = 12  # how many steps max_shift(by=...) solves at, at most (each one an LP)


def max_shift(model, mode, steps: int, rest_end: bool, threads: int = 1,
              by: int | None = None) -> np.ndarray:
    """Per position axis, the most a trajectory of ``steps`` steps from rest can move it down
    and up: ``[[down, up], ...]`` (metres, ``inf`` where nothing bounds it), at rest again at
    its last step when ``rest_end``; with ``by``, the most it can have moved it at some step
    up to ``by`` (a deadline within the window). ``threads``: as :func:`mtlc.lp.minimize`.

    An LP per axis and sign over the dynamics' part that holds the axis (the model's
    independent parts, :func:`mtlc.milp.dynamics_axes`), with the invariant's rows within
    that part: the other parts and the rows that couple them are dropped, so it is a
    relaxation, and each bound is sound. Started from rest, a trajectory can wait there
    (rest is an equilibrium), so with a free end the bound at step ``by`` bounds every
    earlier step too; one that must be at rest again at its last step is solved at up to
    AT_STEPS steps down from ``by``, over a window a little longer (as the comment below
    says why): reaching farther sooner may leave it too little time to stop. A mode of
    several phases (grasp) gets ``by`` times :func:`max_step` instead, as sound and looser."""
    from mtlc import lp
    from mtlc.milp import dynamics_axes

    deadline = by is not None
    by = steps if by is None else min(by, steps)
    at: range | tuple = (by,)
    if not rest_end:
        steps = by  # (the steps after it ask nothing of the free end)
    elif deadline:
        # a plan in R at step t, then at rest at N, waits g - 1 more steps at its start to be
        # there at the next of every g-th step down from b, then at rest at N + g - 1: so an
        # LP at each of those steps over N + g - 1 steps bounds every step up to b
        g = -(-by // AT_STEPS)
        at, steps = range(by, 0, -g), steps + g - 1
    pos = list(model.position)
    out = np.zeros((len(pos), 2))
    if by < 1:
        return out
    if len(mode.phases) != 1:
        step = max_step(model, mode)
        return np.column_stack([by * step, by * step])
    G_all, h_all = mode.phases[0]
    for a, p in enumerate(pos):
        S, U = next((list(s), list(u)) for s, u in dynamics_axes(model) if p in s)
        outside = [j for j in range(model.n) if j not in S]
        keep = [r for r in range(len(h_all)) if not np.any(G_all[r, outside])]
        G, h = G_all[np.ix_(keep, S)], h_all[keep]
        ns, nu = len(S), len(U)
        Ad, Bd, cd = model.Ad[np.ix_(S, S)], model.Bd[np.ix_(S, U)], model.cd[S]
        ncol = (steps + 1) * ns + steps * nu
        xs = [k * ns for k in range(steps + 1)]
        us = [(steps + 1) * ns + k * nu for k in range(steps)]
        eq, eq_rhs, ub, ub_rhs = [], [], [], []
        for k in range(steps):
            for i in range(ns):  # x(k+1) = Ad x(k) + Bd u(k) + cd
                r = np.zeros(ncol)
                r[xs[k + 1] + i] = 1.0
                r[xs[k]:xs[k] + ns] -= Ad[i]
                r[us[k]:us[k] + nu] -= Bd[i]
                eq.append(r); eq_rhs.append(cd[i])
            for g, b in zip(G, h):  # the invariant at steps 1..N
                r = np.zeros(ncol)
                r[xs[k + 1]:xs[k + 1] + ns] = g
                ub.append(r); ub_rhs.append(b)
        for k in (0, steps) if rest_end else (0,):
            for i in range(ns):  # at rest: every state of the part but the positions zero
                if k == 0 or S[i] not in pos:
                    r = np.zeros(ncol)
                    r[xs[k] + i] = 1.0
                    eq.append(r); eq_rhs.append(0.0)  # (and the start's positions at 0)
        lo, hi = np.full(ncol, -np.inf), np.full(ncol, np.inf)
        for k in range(steps):
            lo[us[k]:us[k] + nu] = np.asarray(mode.du_lo, float)[U]
            hi[us[k]:us[k] + nu] = np.asarray(mode.du_hi, float)[U]
        costs = []
        for sign in (1.0, -1.0):  # min p(t): down; min -p(t): up
            for t in at:
                c = np.zeros(ncol)
                c[xs[t] + S.index(p)] = sign
                costs.append(c)
        found = lp.minimize_each(costs, np.array(ub) if ub else None, np.array(ub_rhs),
                                 np.array(eq), np.array(eq_rhs), lo, hi, threads)
        half = len(found) // 2
        for side, answers in enumerate((found[:half], found[half:])):
            out[a, side] = (max(0.0, *(-value for _, value in answers))
                            if all(status == lp.OPTIMAL for status, _ in answers)
                            else np.inf)  # (unbounded, or no answer: no bound)
    return out


def _visited_at_start(p0, start_in, stop) -> bool:
    """Whether the start (the point ``p0``, or some point of the polytope ``start_in``)
    lies in the polytope ``stop``: then it is visited at step 0."""
    A, b = stop
    if start_in is None:
        return bool(np.all(A @ p0 <= b + 1e-9))
    from mtlc import lp
    status, _ = lp.minimize(np.zeros(len(p0)), np.vstack([start_in[0], A]),
                            np.concatenate([start_in[1], b]),
                            lo=np.full(len(p0), -np.inf), hi=np.full(len(p0), np.inf))
    return status != lp.INFEASIBLE  # (an LP without a verdict claims nothing: as visited)


def backward_tighten(boxes, target, step: np.ndarray):
    """p(k) lies within (N - k) steps of the target box: intersect with that."""
    N = len(boxes) - 1
    tlo, thi = target
    out = []
    for k, (lo, hi) in enumerate(boxes):
        reach = (N - k) * step
        out.append((np.maximum(lo, tlo - reach), np.minimum(hi, thi + reach)))
    return out


def in_invariant(mode, x, tol: float = 1e-9) -> bool:
    """Whether the state ``x`` keeps to one of the mode's invariant phases."""
    x = np.asarray(x, float)
    return any(np.all(G @ x <= h + tol) for G, h in mode.phases)


def post(model, mode, lo, hi, step=None):
    """The box of states one step after any state of the box [lo, hi], under any input the
    mode allows (interval arithmetic on x+ = Ad x + Bd du + cd; an unbounded state
    spreads to whatever depends on it). ``step``: the positions' bound from
    :func:`max_step`, for a box within the invariant."""
    fin = np.isfinite(lo) & np.isfinite(hi)
    c = np.where(fin, (lo + hi) / 2, 0.0)
    r = np.where(fin, (hi - lo) / 2, 0.0)
    du_c, du_r = (mode.du_lo + mode.du_hi) / 2, (mode.du_hi - mode.du_lo) / 2
    du_fin = np.isfinite(du_c)
    centre = model.Ad @ c + model.Bd @ np.where(du_fin, du_c, 0.0) + model.cd
    radius = np.abs(model.Ad) @ r + np.abs(model.Bd) @ np.where(du_fin, du_r, 0.0)
    wild = (np.abs(model.Ad[:, ~fin]).sum(axis=1) > 0) | (
        np.abs(model.Bd[:, ~du_fin]).sum(axis=1) > 0)
    radius = np.where(wild, np.inf, radius)
    lo2, hi2 = centre - radius, centre + radius
    if step is not None:
        pos = list(model.position)
        lo2[pos] = np.maximum(lo2[pos], lo[pos] - step)
        hi2[pos] = np.minimum(hi2[pos], hi[pos] + step)
    return lo2, hi2


def _empty(lo, hi) -> bool:
    return bool(np.any(lo > hi + 1e-9))


def _hull(boxes):
    return (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))


def free_space_reach(model, mode, boxes, cells, cell_boxes, apart, step):
    """Reachability through the convex cells of the free space around one obstacle group
    (docs/encoding.md, "Reachability through the free space").

    ``boxes``: the state boxes of steps 0..N (step 0 the start state; the others from
    :func:`reachable_boxes`, possibly tightened). ``cells``: the group's cells; at every
    step the vehicle is in one of them, by a margin at least the one their position boxes
    ``cell_boxes`` (lo, hi) were shrunk by. ``apart(i, j, k)``: no step k -> k + 1 goes
    from cell i to cell j. ``step``: the per-axis bound on a position step from step 1 on.

    Forward, a cell's box at step k + 1 is the hull of the one-step images of the boxes of
    the cells that can lead to it, cut to the cell; backward, a cell's position box at step
    k must come within a step of a box it can lead to at k + 1. Returns the tightened state
    boxes and, per step, the indices of the cells the vehicle can be in (none: no plan).
    Every box over-approximates the states of trajectories that keep to the mode and to
    the cells, so nothing a plan can do is cut off."""
    pos = list(model.position)
    N = len(boxes) - 1

    def cut(lo, hi, k, j):
        lo, hi = np.maximum(lo, boxes[k][0]), np.minimum(hi, boxes[k][1])
        clo, chi = cell_boxes[j]
        lo[pos], hi[pos] = np.maximum(lo[pos], clo), np.minimum(hi[pos], chi)
        return None if _empty(lo, hi) else (lo, hi)

    fwd = [{j: b for j in range(len(cells))
            if (b := cut(boxes[0][0].copy(), boxes[0][1].copy(), 0, j)) is not None}]
    start_ok = in_invariant(mode, boxes[0][0]) and np.array_equal(boxes[0][0], boxes[0][1])
    for k in range(N):
        clamp = step if k > 0 or start_ok else None
        images = {i: post(model, mode, *b, clamp) for i, b in fwd[k].items()}
        nxt = {}
        for j in range(len(cells)):
            parts = [images[i] for i in images if not apart(i, j, k)]
            if parts and (b := cut(*_hull(parts), k + 1, j)) is not None:
                nxt[j] = b
        fwd.append(nxt)
    back = [dict() for _ in range(N + 1)]
    back[N] = {j: (lo[pos], hi[pos]) for j, (lo, hi) in fwd[N].items()}
    for k in range(N - 1, -1, -1):
        reach = step if k > 0 else np.full(len(pos), np.inf)  # x(0) may break the limits
        for j, (lo, hi) in fwd[k].items():
            parts = []
            for i, (nlo, nhi) in back[k + 1].items():
                if apart(j, i, k):
                    continue
                plo, phi = np.maximum(lo[pos], nlo - reach), np.minimum(hi[pos], nhi + reach)
                if not _empty(plo, phi):
                    parts.append((plo, phi))
            if parts:
                back[k][j] = _hull(parts)
    out = []
    for k in range(N + 1):
        if not back[k]:
            out.append(boxes[k])
            continue
        lo, hi = _hull([fwd[k][j] for j in back[k]])
        plo, phi = _hull(list(back[k].values()))
        lo[pos], hi[pos] = plo, phi
        out.append((lo, hi))
    return out, [frozenset(b) for b in back]


def min_steps(model, mode, x0, stops, deadlines=None, threads: int = 1,
              start_in=None) -> float | None:
    """A lower bound on the steps a trajectory of the mode needs from the state ``x0`` to
    visit the polytopes ``stops`` (each ``(A, b)``, ``A p <= b``) in order, or None when
    the mode's limits bound nothing (a model without speed limits).

    A relaxation of the sub-task's MILP, so sound: the first step is exact from ``x0``
    (its next state keeps to the invariant); every later step moves the position by a
    displacement ``p(k+1) - p(k)`` of two states that both keep to it (any phases), a set D,
    so ``t`` such steps move it by a point of ``t``·conv D, written with the phases' rows
    scaled by ``t`` (each leg's ``t`` continuous). ``deadlines``: per stop, the latest step
    by which it must be visited (cumulative); then the result is the least total that
    meets them all, ``inf`` when none does. ``threads``: as :func:`mtlc.lp.minimize`.
    ``start_in``: a polytope ``(A, b)`` the start position may be anywhere in (the state's
    other components as ``x0`` gives them): the bound from the best point of it."""
    from mtlc import lp

    n, m, d = model.n, model.m, len(model.position)
    pos = list(model.position)
    C = np.zeros((d, n)); C[np.arange(d), pos] = 1.0
    x0 = np.asarray(x0, float)
    stops = list(stops)
    if not stops:
        return 0.0
    if _visited_at_start(x0[pos], start_in, stops[0]):  # the first stop, at step 0 already
        rest = None if deadlines is None else list(deadlines)[1:]
        return (min_steps(model, mode, x0, stops[1:], rest, threads, start_in)
                if len(stops) > 1 else 0.0)
    pairs = [(a, b) for a in mode.phases for b in mode.phases]
    lo_u, hi_u = np.asarray(mode.du_lo, float), np.asarray(mode.du_hi, float)
    # columns: u0 (m), the start position if free (d), then per stop: q (d), then per
    # pair: X (n), U (m), t (1)
    free = start_in is not None
    if free:
        x0 = x0.copy(); x0[pos] = 0.0  # the position is the p0 columns'
    off = m + (d if free else 0)
    per_pair = n + m + 1
    per_stop = d + len(pairs) * per_pair
    ncol = off + len(stops) * per_stop
    step_D = C @ (model.Ad - np.eye(n)), C @ model.Bd, C @ model.cd
    ad_p0 = model.Ad @ C.T  # x(1) over the start position
    best, unsolved = None, False
    for G1, h1 in mode.phases:  # the phase x(1) keeps to
        eq_rows, eq_rhs, ub_rows, ub_rhs = [], [], [], []
        def row():
            return np.zeros(ncol)
        # x(1) = Ad x0 + Bd u0 + cd keeps to (G1, h1)
        for g, g_p, h in zip(G1 @ model.Bd, G1 @ ad_p0, h1 - G1 @ (model.Ad @ x0 + model.cd)):
            r = row(); r[:m] = g
            if free:
                r[m:off] = g_p
            ub_rows.append(r); ub_rhs.append(h)
        if free:
            for a_row, b_val in zip(*start_in):
                r = row(); r[m:off] = a_row; ub_rows.append(r); ub_rhs.append(b_val)
        cost = row()
        steps_of = []  # per stop: its leg's step count as (row over the columns, constant)
        for s, (A, b) in enumerate(stops):
            base = off + s * per_stop
            q = slice(base, base + d)
            # q_s - q_{s-1} (q_{-1}: the first step's end) = sum of the pairs' displacements
            for i in range(d):
                r = row(); r[base + i] = 1.0
                if s == 0:
                    r[:m] = -step_D[1][i]
                    if free:
                        r[m:off] = -(C @ ad_p0)[i]
                    rhs = (C @ model.Ad @ x0)[i] + step_D[2][i]
                else:
                    r[base - per_stop + i] = -1.0
                    rhs = 0.0
                for j in range(len(pairs)):
                    c0 = base + d + j * per_pair
                    r[c0:c0 + n] -= step_D[0][i]
                    r[c0 + n:c0 + n + m] -= step_D[1][i]
                    r[c0 + n + m] -= step_D[2][i]
                eq_rows.append(r); eq_rhs.append(rhs)
            for a_row, b_val in zip(A, b):
                r = row(); r[q] = a_row; ub_rows.append(r); ub_rhs.append(b_val)
            leg = row()
            for j, ((Ga, ha), (Gb, hb)) in enumerate(pairs):
                c0 = base + d + j * per_pair
                X, U, t = slice(c0, c0 + n), slice(c0 + n, c0 + n + m), c0 + n + m
                for g, h in zip(Ga, ha):  # x(k) keeps to phase a
                    r = row(); r[X] = g; r[t] = -h; ub_rows.append(r); ub_rhs.append(0.0)
                for g_x, g_u, h in zip(Gb @ model.Ad, Gb @ model.Bd, hb - Gb @ model.cd):
                    r = row(); r[X] = g_x; r[U] = g_u; r[t] = -h  # ... and x(k+1) to b
                    ub_rows.append(r); ub_rhs.append(0.0)
                for i in range(m):
                    if np.isfinite(hi_u[i]):
                        r = row(); r[c0 + n + i] = 1.0; r[t] = -hi_u[i]
                        ub_rows.append(r); ub_rhs.append(0.0)
                    if np.isfinite(lo_u[i]):
                        r = row(); r[c0 + n + i] = -1.0; r[t] = lo_u[i]
                        ub_rows.append(r); ub_rhs.append(0.0)
                leg[t] = 1.0
            cost += leg
            steps_of.append((leg, 1.0 if s == 0 else 0.0))
        if deadlines is not None:
            total, const = row(), 0.0
            for (leg, c), dl in zip(steps_of, deadlines):
                total, const = total + leg, const + c
                if dl is not None:
                    ub_rows.append(total.copy()); ub_rhs.append(dl - const)
        any_x, t_free = [-np.inf] * (n + m), [0.0]
        lo = np.array(list(lo_u) + [-np.inf] * (off - m)
                      + ([-np.inf] * d + (any_x + t_free) * len(pairs)) * len(stops))
        hi = np.array(list(hi_u) + [np.inf] * (off - m + len(stops) * per_stop))
        status, value = lp.minimize(cost, ub_rows, ub_rhs, eq_rows, eq_rhs, lo, hi, threads)
        if status == lp.UNBOUNDED:
            return None  # t >= 0 bounds the cost below: only a degenerate model gets here
        if status == lp.OPTIMAL:
            best = 1.0 + value if best is None else min(best, 1.0 + value)
        elif status != lp.INFEASIBLE:
            unsolved = True
    if best is None:
        # no phase of x(1), or no leg, fits: not reachable at all; unless an LP ended
        # without a verdict, which proves nothing (a deadline is never ruled out on it)
        return None if unsolved else np.inf
    return best
