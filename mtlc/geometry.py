"""Regions of the workspace as finite unions of convex polytopes in halfspace form.

A :class:`Polytope` is ``{p : A p <= b}`` with unit-norm rows, so ``b - A p`` is a distance
in metres. A :class:`Region` is a union of polytopes ("pieces"); differences such as the wall
O with the window E cut out are decomposed into disjoint convex pieces here, once, so both
the encoder and the monitor only ever see unions of convex sets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOL = 1e-9


def linprog(*args, **kw):
    """scipy's linprog, imported on first use: scipy.optimize takes ~0.4 s to import, and
    boxes (most missions' regions) never need an LP (``mtlc check`` on the rescue makes none)."""
    from scipy.optimize import linprog as _linprog

    return _linprog(*args, **kw)


@dataclass(frozen=True)
class Polytope:
    """``{p in R^d : A p <= b}``; rows of ``A`` have unit Euclidean norm."""

    A: np.ndarray
    b: np.ndarray

    @staticmethod
    def from_halfspaces(A, b) -> "Polytope":
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.asarray(b, dtype=float).reshape(-1)
        norms = np.linalg.norm(A, axis=1)
        keep = norms > TOL
        # a 0 <= c row is either always true (dropped) or always false (kept as 0 <= -1)
        trivial_false = (~keep) & (b < -TOL)
        A, b, norms = A[keep], b[keep], norms[keep]
        A, b = A / norms[:, None], b / norms
        if trivial_false.any():
            d = A.shape[1] if A.size else np.atleast_2d(A).shape[1]
            A = np.vstack([A, np.eye(d)[:1], -np.eye(d)[:1]])
            b = np.concatenate([b, [-1.0], [-1.0]])
        return Polytope(A, b)

    @staticmethod
    def box(lo, hi) -> "Polytope":
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        d = len(lo)
        rows, rhs = [], []
        for i in range(d):
            if np.isfinite(hi[i]):
                rows.append(np.eye(d)[i]); rhs.append(hi[i])
            if np.isfinite(lo[i]):
                rows.append(-np.eye(d)[i]); rhs.append(-lo[i])
        return Polytope(np.array(rows).reshape(-1, d), np.array(rhs))

    @property
    def dim(self) -> int:
        return self.A.shape[1]

    def intersect(self, other: "Polytope") -> "Polytope":
        return Polytope(np.vstack([self.A, other.A]), np.concatenate([self.b, other.b]))

    def margin(self, p) -> float:
        """min_i (b_i - a_i . p): positive inside, the distance to the nearest face's plane."""
        if len(self.b) == 0:
            return np.inf
        return float(np.min(self.b - self.A @ np.asarray(p, float)))

    def chebyshev(self, bounds: "Polytope | None" = None) -> tuple[float, np.ndarray | None]:
        """Radius and centre of the largest ball inside (within ``bounds``); -inf if empty."""
        P = self if bounds is None else self.intersect(bounds)
        d = P.dim
        if len(P.b) == 0:
            return np.inf, np.zeros(d)
        box = _axis_box(P.A, P.b)
        if box is not None:  # the LP's answer, as interval arithmetic
            return _box_chebyshev(*box)
        c = np.zeros(d + 1); c[-1] = -1.0
        A_ub = np.hstack([P.A, np.ones((len(P.b), 1))])
        res = linprog(c, A_ub=A_ub, b_ub=P.b, bounds=[(None, None)] * d + [(None, 1e6)],
                      method="highs")
        if res.status != 0:
            return -np.inf, None
        return float(res.x[-1]), res.x[:-1]

    def without_redundant(self) -> "Polytope":
        """Drop halfspaces implied by the others (fewer binaries when encoded)."""
        keep = list(range(len(self.b)))
        if _axis_box(self.A, self.b) is not None and _nonempty(self.A, self.b, None):
            # a row of a box is implied only by a row of the same axis and sign at least as
            # tight: the loop below without its LPs, dropping the same rows in the same order
            side = [(int(np.argmax(a != 0.0)), bool(a[np.argmax(a != 0.0)] > 0)) for a in self.A]
            for i in range(len(self.b)):
                if any(j != i and side[j] == side[i] and self.b[j] <= self.b[i] + 1e-9
                       for j in keep):
                    keep.remove(i)
            return Polytope(self.A[keep], self.b[keep])
        for i in range(len(self.b)):
            others = [j for j in keep if j != i]
            if not others:
                continue
            res = linprog(-self.A[i], A_ub=self.A[others], b_ub=self.b[others],
                          bounds=[(None, None)] * self.dim, method="highs")
            if res.status == 0 and -res.fun <= self.b[i] + 1e-9:
                keep = others
        return Polytope(self.A[keep], self.b[keep])

    def bounding_box(self, bounds: "Polytope") -> tuple[np.ndarray, np.ndarray]:
        P = self.intersect(bounds)
        box = _axis_box(P.A, P.b)
        if box is not None:  # as the LPs below: nan where empty or unbounded
            if np.any(box[0] > box[1] + TOL):
                return np.full(self.dim, np.nan), np.full(self.dim, np.nan)
            return (np.where(np.isfinite(box[0]), box[0], np.nan),
                    np.where(np.isfinite(box[1]), box[1], np.nan))
        lo, hi = np.zeros(self.dim), np.zeros(self.dim)
        for i in range(self.dim):
            e = np.eye(self.dim)[i]
            r1 = linprog(e, A_ub=P.A, b_ub=P.b, bounds=[(None, None)] * self.dim, method="highs")
            r2 = linprog(-e, A_ub=P.A, b_ub=P.b, bounds=[(None, None)] * self.dim, method="highs")
            lo[i] = r1.fun if r1.status == 0 else np.nan
            hi[i] = -r2.fun if r2.status == 0 else np.nan
        return lo, hi


@dataclass(frozen=True)
class Region:
    """A union of convex pieces (the empty union is the empty set), plus the set expression
    it was written as: ``("poly", P)``, ``("or", a, b)`` or ``("diff", a, b)``.

    ``pieces`` is the convex decomposition the paper encoding, the monitor and the JSON use;
    ``expr`` lets the fast encoder say "not in W - E" as "not in W or in E", which needs far
    fewer binaries than avoiding every piece of the decomposition.
    """

    pieces: tuple[Polytope, ...]
    expr: tuple | None = None

    @staticmethod
    def convex(P: Polytope) -> "Region":
        return Region((P,), ("poly", P))

    def contains(self, p, tol: float = 1e-6) -> bool:
        return self.margin(p) >= -tol

    def margin(self, p) -> float:
        """Signed clearance: max over pieces of the piece's margin (> 0 strictly inside)."""
        if not self.pieces:
            return -np.inf
        return max(piece.margin(p) for piece in self.pieces)

    def union(self, other: "Region") -> "Region":
        return Region(self.pieces + other.pieces, ("or", self.expr, other.expr))

    def intersect(self, poly: Polytope) -> "Region":
        return Region(tuple(p.intersect(poly) for p in self.pieces), _expr_and(self.expr, poly))

    def difference(self, other: "Region") -> "Region":
        """Disjoint convex decomposition of ``self \\ other`` (closed: shared faces stay)."""
        pieces = list(self.pieces)
        for q in other.pieces:
            out = []
            for p in pieces:
                # p \ q = union over i of p ∩ {q_i . x >= b_i} ∩ {q_j . x <= b_j, j < i}
                for i in range(len(q.b)):
                    A = np.vstack([p.A, -q.A[i:i + 1], q.A[:i]])
                    b = np.concatenate([p.b, -q.b[i:i + 1], q.b[:i]])
                    out.append(Polytope(A, b))
            pieces = out
        return Region(tuple(pieces), ("diff", self.expr, other.expr))

    def simplified(self, bounds: Polytope, min_radius: float = 1e-7) -> "Region":
        """Clip to ``bounds``' reach, drop empty or flat pieces and redundant halfspaces."""
        kept = []
        for p in self.pieces:
            r, _ = p.chebyshev(bounds)
            if r > min_radius:
                kept.append(p.without_redundant())
        return Region(tuple(kept), _expr_simplify(self.expr, bounds, min_radius))

    def to_json(self) -> list[dict]:
        return [{"A": p.A.tolist(), "b": p.b.tolist()} for p in self.pieces]


def _expr_and(e, poly: Polytope):
    """Intersect a set expression with a polytope: (A - B) & C = (A & C) - B."""
    kind = e[0]
    if kind == "poly":
        return ("poly", e[1].intersect(poly))
    if kind == "or":
        return ("or", _expr_and(e[1], poly), _expr_and(e[2], poly))
    if kind == "diff":
        return ("diff", _expr_and(e[1], poly), e[2])
    return e  # empty


def _expr_simplify(e, bounds: Polytope, min_radius: float):
    """Drop empty leaves and redundant halfspaces; ("empty",) for the empty set."""
    kind = e[0]
    if kind == "poly":
        r, _ = e[1].chebyshev(bounds)
        return ("poly", e[1].without_redundant()) if r > min_radius else ("empty",)
    if kind == "empty":
        return e
    a = _expr_simplify(e[1], bounds, min_radius)
    b = _expr_simplify(e[2], bounds, min_radius)
    if kind == "or":
        return b if a[0] == "empty" else a if b[0] == "empty" else ("or", a, b)
    if a[0] == "empty":
        return a
    return a if b[0] == "empty" else ("diff", a, b)


# ------------------------------------------------------------------ free space around a region
# These are pure functions of their values; mtlc.memo.Memo memoizes them for one mission.
def _axis_box(A, b) -> tuple[np.ndarray, np.ndarray] | None:
    """The box ``{p : A p <= b}`` when every row is axis-aligned (unit rows: one entry of
    +-1), else None. Boxes are what mission files mostly write, and for them feasibility and
    distance questions are interval arithmetic instead of an LP (2 ms each through scipy;
    a build at a new margin asks ~80 of them)."""
    nz = A != 0.0
    if A.size and not np.all(nz.sum(axis=1) == 1):
        return None
    d = A.shape[1]
    lo, hi = np.full(d, -np.inf), np.full(d, np.inf)
    axis = np.argmax(nz, axis=1)
    for i, a, r in zip(axis, A[np.arange(len(b)), axis], b):
        if a > 0:
            hi[i] = min(hi[i], r / a)
        else:
            lo[i] = max(lo[i], r / a)
    return lo, hi


def _box_chebyshev(lo, hi) -> tuple[float, np.ndarray]:
    """The largest ball in the box [lo, hi] (radius negative when empty, at most 1e6 as the
    LP's bound), centred where the LP would be free to put it."""
    r = float(min(np.min((hi - lo) / 2), 1e6))
    centre = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2,
                      np.where(np.isfinite(lo), lo + r, np.where(np.isfinite(hi), hi - r, 0.0)))
    return r, centre


def _nonempty(A, b, bounds: Polytope | None) -> bool:
    if len(b) == 0:
        return True
    if bounds is not None:
        A = np.vstack([A, bounds.A]); b = np.concatenate([b, bounds.b])
    box = _axis_box(A, b)
    if box is not None:
        return bool(np.all(box[0] <= box[1] + TOL))
    res = linprog(np.zeros(A.shape[1]), A_ub=A, b_ub=b, bounds=[(None, None)] * A.shape[1],
                  method="highs")
    return res.status == 0


# A group of touching pieces whose face choices would give more cells than this is split
# into single pieces (exact either way; see outside_cells).
MAX_CELLS = 64


def outside_cells(region: Region, bounds: Polytope,
                  margin: float) -> tuple[tuple[Polytope, ...], ...]:
    """Groups of convex cells: p in ``bounds`` is ``margin`` outside ``region`` iff it is
    in some cell of every group, with the same robustness: for p in ``bounds``,

        -margin_of(p in region) = min over pieces of max over their faces of (a.p - b)
                               = min over groups of max over the group's cells C
                                 of min over C's faces of (a.p - b).

    The pieces are split into groups that touch (any split is exact, since a min over
    pieces is a min over groups); within a group, the min and max are swapped: a cell is a
    choice of one face per piece (the faces it lies beyond), and only the minimal choices
    that are not empty at ``margin`` within ``bounds`` matter (a superset of faces only
    lowers the min). The wall W - E is one group of three cells: in front of it, behind
    it, and the corridor through the window; separate pillars are a group each. A group
    with no cell means no point of ``bounds`` is that far outside."""
    out = []
    for group in _touching(region.pieces, bounds):
        cells = _choices(group, bounds, margin)
        if cells is None:  # too many choices: avoid each piece on its own
            out += [_choices([P], bounds, margin) for P in group]
        else:
            out.append(cells)
    return tuple(out)


def _touching(pieces, bounds: Polytope) -> list[list[Polytope]]:
    """Connected components of the pieces under "their closures meet within bounds"."""
    n = len(pieces)
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if root(i) != root(j) and _nonempty(np.vstack([pieces[i].A, pieces[j].A]),
                                                 np.concatenate([pieces[i].b, pieces[j].b])
                                                 + 1e-9, bounds):
                parent[root(j)] = root(i)
    groups: dict = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(pieces[i])
    return list(groups.values())


def _choices(pieces, bounds: Polytope, margin: float) -> tuple[Polytope, ...] | None:
    """The minimal non-empty choices of one face per piece, as cells; None past MAX_CELLS."""
    faces: dict = {}  # rounded (a, b) -> the face as a row of a cell: -a . p <= -b
    per_piece = []
    for P in pieces:
        mine = set()
        for a, b in zip(P.A, P.b):
            if not _nonempty(a[None, :] * -1.0, np.array([-b - margin]), bounds):
                continue  # nothing in bounds lies beyond this face by the margin
            k = (tuple(np.round(a, 12)), round(float(b), 12))
            faces.setdefault(k, (-a, -float(b)))
            mine.add(k)
        per_piece.append(frozenset(mine))

    def rows(T):
        A = np.array([faces[k][0] for k in sorted(T)]).reshape(-1, bounds.dim)
        return A, np.array([faces[k][1] for k in sorted(T)])

    choices = {frozenset()}
    for S in per_piece:  # minimal hitting sets of the pieces' face sets, piece by piece
        grown = set()
        for T in choices:
            grown.update([T] if T & S else [T | {k} for k in S])
        if len(grown) > MAX_CELLS and len(pieces) > 1:
            return None
        grown = {T for T in grown if _nonempty(rows(T)[0], rows(T)[1] - margin, bounds)}
        choices = {T for T in grown if not any(U < T for U in grown)}
    return tuple(Polytope(*rows(T)) for T in sorted(choices, key=sorted))


def cells_apart(P: Polytope, Q: Polytope, step, bounds: Polytope, margin: float) -> bool:
    """True when no point ``margin`` inside P and point ``margin`` inside Q (both within
    ``bounds``) are within ``step`` of each other on every axis: one step cannot go from
    one cell to the other."""
    step = np.asarray(step, float)
    if not np.all(np.isfinite(step)):
        return False
    p = _axis_box(np.vstack([P.A, bounds.A]), np.concatenate([P.b - margin, bounds.b]))
    q = _axis_box(np.vstack([Q.A, bounds.A]), np.concatenate([Q.b - margin, bounds.b]))
    if p is not None and q is not None:  # boxes: apart on some axis, or one is empty
        gap = np.maximum(p[0] - q[1], q[0] - p[1])
        return bool(np.any(p[0] > p[1] + TOL) or np.any(q[0] > q[1] + TOL)
                    or np.any(gap > step + TOL))
    # otherwise an LP over (p, q): p in P, q in Q, |p - q| <= step on every axis
    d = P.dim
    Z = np.zeros
    A = np.vstack([np.hstack([P.A, Z((len(P.b), d))]),
                   np.hstack([Z((len(Q.b), d)), Q.A]),
                   np.hstack([bounds.A, Z((len(bounds.b), d))]),
                   np.hstack([Z((len(bounds.b), d)), bounds.A]),
                   np.hstack([np.eye(d), -np.eye(d)]), np.hstack([-np.eye(d), np.eye(d)])])
    b = np.concatenate([P.b - margin, Q.b - margin, bounds.b, bounds.b, step, step])
    res = linprog(np.zeros(2 * d), A_ub=A, b_ub=b, bounds=[(None, None)] * (2 * d),
                  method="highs")
    return res.status == 2  # infeasible


def disjoint(P: Polytope, Q: Polytope, bounds: Polytope, margin_p: float, margin_q: float) -> bool:
    """True when no point of ``bounds`` is ``margin_p`` inside P and ``margin_q`` inside Q."""
    A = np.vstack([P.A, Q.A]); b = np.concatenate([P.b - margin_p, Q.b - margin_q])
    return not _nonempty(A, b, bounds)


def piece_vertices(A, b, lo, hi) -> np.ndarray:
    """The vertices ``(k, d)`` of ``{p : A p <= b}`` cut to the box ``[lo, hi]``; empty (0, d)
    when the cut has no interior. ``A``, ``b`` as lists (a result file's pieces) or arrays."""
    from scipy.spatial import HalfspaceIntersection

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    d = len(lo)
    A = np.vstack([np.asarray(A, float).reshape(-1, d), np.eye(d), -np.eye(d)])
    b = np.concatenate([np.asarray(b, float).reshape(-1), hi, -lo])
    norm = np.linalg.norm(A, axis=1)
    res = linprog(np.r_[np.zeros(d), -1], A_ub=np.c_[A, norm], b_ub=b,
                  bounds=[(None, None)] * d + [(0, None)], method="highs")
    if res.status != 0 or res.x[-1] < 1e-6:
        return np.zeros((0, d))
    return HalfspaceIntersection(np.c_[A, -b], res.x[:-1]).intersections


def depth(P: Polytope, lo, hi) -> float:
    """max over p in the box [lo, hi] of min_i (b_i - a_i . p): rows are unit-norm, so this
    is the margin by which a point of the box can be inside P (the box's own faces do not
    count); -inf when P misses the box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = _axis_box(P.A, P.b)
    if box is not None:
        return _box_depth(*box, lo, hi)
    c = np.zeros(P.dim + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.hstack([P.A, np.ones((len(P.b), 1))]), b_ub=P.b,
                  bounds=[(float(a), float(b)) for a, b in zip(lo, hi)] + [(None, 1e6)],
                  method="highs")
    return float(res.x[-1]) if res.status == 0 else -np.inf


def _box_depth(plo, phi, lo, hi) -> float:
    """:func:`depth` of the box [plo, phi]: the faces of one axis leave p a margin
    min(phi - p, p - plo), a tent that each axis maximizes alone (at the point of [lo, hi]
    nearest its peak), so the depth is the least of those maxima (at most 1e6, the LP's
    bound on it); -inf when [lo, hi] is empty, where the LP has no point."""
    if np.any(lo > hi):
        return -np.inf
    with np.errstate(invalid="ignore"):  # an axis with one face or none: inf - inf
        peak = np.where(np.isfinite(plo) & np.isfinite(phi), (plo + phi) / 2,
                        np.where(np.isfinite(phi), lo, hi))  # one face: far from it
        p = np.clip(peak, lo, hi)
        margin = np.minimum(phi - p, p - plo)
    margin = margin[np.isfinite(plo) | np.isfinite(phi)]
    return float(min(np.min(margin, initial=np.inf), 1e6))


def margin_range(P: Polytope, lo, hi, depth_hi: float = np.inf) -> tuple[float, float]:
    """Bounds on P's margin (:meth:`Polytope.margin`) over the points of the box [lo, hi],
    without an LP: the least exactly (each row's least over a box is at a corner, and the
    margin is their minimum), the most exactly for an axis-aligned P (:func:`_box_depth`),
    else each row's most, at most ``depth_hi`` (P's depth over a larger box)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.any(lo > hi):
        return -np.inf, -np.inf
    if len(P.b) == 0:
        return np.inf, np.inf
    with np.errstate(invalid="ignore"):  # 0 * inf: a row that does not see the axis
        top = np.where(P.A > 0, P.A * hi, np.where(P.A < 0, P.A * lo, 0.0)).sum(axis=1)
        bottom = np.where(P.A > 0, P.A * lo, np.where(P.A < 0, P.A * hi, 0.0)).sum(axis=1)
    least = float(np.min(P.b - top))
    box = _axis_box(P.A, P.b)
    most = _box_depth(*box, lo, hi) if box is not None else min(float(np.min(P.b - bottom)),
                                                               depth_hi)
    return least, most


def segment_meets(P: Polytope, p0, p1, tol: float = 1e-9) -> bool:
    """Whether the segment p0 -> p1 has a point in polytope ``P`` (each halfspace clips
    the segment's parameter range [0, 1])."""
    p0, d = np.asarray(p0, float), np.asarray(p1, float) - np.asarray(p0, float)
    lo, hi = 0.0, 1.0
    for a, b in zip(P.A, P.b):
        rate, slack = float(a @ d), float(b - a @ p0)
        if abs(rate) <= tol:
            if slack < -tol:
                return False
        elif rate > 0:
            hi = min(hi, slack / rate)
        else:
            lo = max(lo, slack / rate)
        if lo > hi + tol:
            return False
    return True


def bounding_box(region: Region, bounds: Polytope) -> tuple[np.ndarray, np.ndarray]:
    """The smallest box around the region's pieces within ``bounds``."""
    los, his = zip(*(P.bounding_box(bounds) for P in region.pieces))
    return np.nanmin(los, axis=0), np.nanmax(his, axis=0)
