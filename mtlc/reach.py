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


def reachable_boxes(model, x0, mode, N: int, ws_lo, ws_hi):
    """Interval over-approximation of the states reachable at each step from the state
    ``x0`` or from any state in the box ``x0 = (lo, hi)`` (sound: the invariant and input
    bounds only remove states)."""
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
    for _ in range(N):
        c2 = model.Ad @ c + model.Bd @ du_c + model.cd
        with np.errstate(invalid="ignore"):
            r2 = np.nan_to_num(absA @ r + absB @ du_r, nan=np.inf)  # 0 * inf: unbounded
        lo, hi = np.maximum(c2 - r2, lo_b), np.minimum(c2 + r2, hi_b)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        boxes.append((lo, hi))
        c = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, c2)
        r = np.where(np.isfinite(lo) & np.isfinite(hi), (hi - lo) / 2, np.inf)
    return boxes


def max_step(model, mode) -> np.ndarray:
    """Per axis, a bound on |p(k+1) - p(k)| over the mode's invariant box and inputs."""
    n = model.n
    lo_b, hi_b = invariant_box(mode, n)
    D = model.Ad - np.eye(n)
    out = []
    for i in model.position:
        total = abs(model.cd[i])
        for j in range(n):
            if abs(D[i, j]) < 1e-14:
                continue
            if not (np.isfinite(lo_b[j]) and np.isfinite(hi_b[j])):
                total = np.inf
                break
            total += abs(D[i, j]) * max(abs(lo_b[j]), abs(hi_b[j]))
        for j in range(model.m):
            if abs(model.Bd[i, j]) < 1e-14:
                continue
            r = max(abs(mode.du_lo[j]), abs(mode.du_hi[j]))
            total += abs(model.Bd[i, j]) * r
        out.append(total)
    return np.array(out)


def backward_tighten(boxes, target, step: np.ndarray):
    """p(k) lies within (N - k) steps of the target box: intersect with that."""
    N = len(boxes) - 1
    tlo, thi = target
    out = []
    for k, (lo, hi) in enumerate(boxes):
        reach = (N - k) * step
        out.append((np.maximum(lo, tlo - reach), np.minimum(hi, thi + reach)))
    return out
