"""Region atoms: one vehicle's position at one step inside or outside a region.

:class:`AtomEncoder` owns what every atom needs: the MILP's variables (named ``<prefix><n>``
in creation order), the reachable box per step that each big-M is read from, and the
margins atoms must hold with (docs/encoding.md, "Robustness"). It encodes a convex piece
(inside, required inside, kept out) and a set expression of pieces. :class:`FreeSpace`
adds "outside a region" as a choice among the convex cells of the free space around it,
with the labels of consecutive steps tied by which cells one step can join (rule 4).
:class:`mtlc.encode.FormulaEncoder` builds formulas on top of both.

Indicators are ``0``, ``1`` (Python ints: decided) or PuLP expressions.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pulp

from mtlc.geometry import Polytope
from mtlc.memo import Memo
from mtlc.model import F, Op

POS, NEG, BOTH = 1, -1, 0
PAPER_BIG_M = 100.0
# A halfspace whose a.p - b stays within this over the reachable box counts as decided.
# Hand-off states come from a previous solve and sit on region faces up to solver tolerance.
DECIDE_TOL = 1e-6


def _is_const(v) -> bool:
    return isinstance(v, int)


def is_union_of_pieces(expr) -> bool:
    """Whether a region's set expression is convex polytopes joined by `|` only."""
    if expr is None:
        return False
    if expr[0] == "poly":
        return True
    return expr[0] == "or" and is_union_of_pieces(expr[1]) and is_union_of_pieces(expr[2])


class StepMotion:
    """A window's motion inside its steps: state variables ``x[k]``, input expressions
    ``du[k]`` (held over step k) and the mode's model, so a face's polynomial along step k
    can be written as rows on them."""

    def __init__(self, x, du, model, dt: float, memo: Memo):
        self.x, self.du, self.model, self.dt, self.memo = x, du, model, dt, memo
        self._z: dict = {}  # step -> its (variable or expression, lower, upper) on z

    def _bounded(self, k: int) -> list:
        if k not in self._z:
            self._z[k] = ([(v, v.lowBound, v.upBound) for v in self.x[k]]
                          + [(e, *_expr_bounds(e)) for e in self.du[k]])
        return self._z[k]

    def rows(self, a, k: int) -> list[tuple[pulp.LpAffineExpression, float]] | None:
        """The interior Bernstein coefficients of ``a . p`` over step k, each an expression
        with its largest value over the variables' bounds (inf where unbounded); None when
        the model's in-step series is too long (milp.face_control_points)."""
        if k >= len(self.du):
            return []
        ws = self.memo.control_points(self.model, self.dt, a)
        if ws is None:
            return None
        z = self._bounded(k)
        out = []
        for w in ws:
            coeffs: dict = {}
            hi = float(w[-1])
            for (v, lo, up), c in zip(z, w[:-1]):
                if c == 0:
                    continue
                for var, cv in (v.items() if isinstance(v, pulp.LpAffineExpression) else ((v, 1.0),)):
                    coeffs[var] = coeffs.get(var, 0.0) + c * cv
                end = up if c > 0 else lo
                hi += c * end if end is not None else np.inf
            expr = pulp.LpAffineExpression({v: c for v, c in coeffs.items() if c != 0},
                                           constant=float(w[-1]))
            out.append((expr, hi))
        return out


def _expr_bounds(e: pulp.LpAffineExpression) -> tuple[float | None, float | None]:
    lo = hi = e.constant
    for v, c in e.items():
        a, b = (v.lowBound, v.upBound) if c > 0 else (v.upBound, v.lowBound)
        lo = None if lo is None or a is None else lo + c * a
        hi = None if hi is None or b is None else hi + c * b
    return lo, hi


@dataclass
class Counts:
    binaries: int = 0
    continuous: int = 0


class AtomEncoder:
    """Atoms over one vehicle's position variables on a window of steps 0..N.

    ``pos[k]`` are the position expressions at step k, ``boxes[k]`` an outer box ``(lo, hi)``
    of where the position can be at step k (the workspace when nothing better is known),
    ``others[name][k]`` known positions of other vehicles on the same steps; ``memo``: the
    mission's geometry answers (a fresh one when None).
    """

    PIECES_ONLY = False  # regions by their set expression; True: by their convex pieces

    def __init__(self, prob: pulp.LpProblem, pos, boxes, regions: dict, others: dict, *,
                 memo: Memo | None = None, big_m: float | None = None, epsilon: float = 1e-3,
                 prefix: str = "k", workspace: tuple | None = None, steps: list | None = None):
        self.prob = prob
        self.pos = pos
        self.boxes = boxes
        self.N = len(pos) - 1
        self.regions = regions
        self.others = others
        self.memo = memo or Memo()
        self.M = big_m if big_m is not None else PAPER_BIG_M  # the paper encoding's one M
        self.eps = epsilon
        self.prefix = prefix
        self.counts = Counts()
        self._memo: dict = {}  # (formula, step, polarity) -> indicator (FormulaEncoder)
        self._faces: dict = {}  # (step, face) -> its "beyond the face" binary
        self._names = itertools.count()
        self.infeasible_reasons: list[str] = []
        self.required: set[tuple[str, int]] = set()  # (region, step) already forced true
        # Free-space cells (forbid_region): the box they are cut from, and per step k a
        # per-axis bound on |p(k+1) - p(k)| (None: unknown), which rules out cell changes
        # no step can make.
        lo = np.min([b[0] for b in boxes], axis=0) if workspace is None else workspace[0]
        hi = np.max([b[1] for b in boxes], axis=0) if workspace is None else workspace[1]
        self.bounds = Polytope.box(lo, hi)
        self.steps = steps or [None] * len(pos)
        # (region, margin) -> per group, per step, the cells the vehicle can be in there
        # (reach.free_space_reach); cells missing from it get no label
        self.cell_hints: dict = {}
        self._done: set = set()  # (region, step) already kept out of
        self._face_labels: dict = {}  # (step, face) -> its shared label
        self._labels: dict = {}  # (region, group, step) -> (its cells, {cell index: label})
        self._widened: dict = {}  # (region, group, step) -> the chord its segment in held it by
        self._inside: list = []  # (polytope, step, indicator): K = 1 -> p(step) inside it
        # Safe between samples (docs/encoding.md, "Between samples"): per axis, how far the
        # path inside a step can leave the chord between its samples (one array, or a list
        # of them per step when the steps have different modes); None: samples only.
        self.chord: np.ndarray | list | None = None
        # The motion inside each step (StepMotion), for regions required at both its ends:
        # None where only the samples are planned.
        self.motion: StepMotion | None = None
        self._held: set = set()  # (polytope, step) required inside at that step
        # Margins (docs/encoding.md, "Robustness"): positive atoms must hold `m_in` inside
        # their faces, negative ones `m_out` outside. Plain satisfaction: pos 0, neg epsilon.
        self.plain()

    def set_margin(self, margin, margin_hi: float, margin_lo: float | None = None) -> None:
        """From here on, atoms must hold with robustness ``margin`` (a float, or a variable
        within ``[margin_lo, margin_hi]``, margin_lo defaulting to epsilon). Regions are
        then encoded by their convex pieces, whose margins are what the monitor's
        robustness measures."""
        self._forget()
        self.margined = True
        self.pieces_only = True
        self.diff_eps = 0.0  # the margin (>= epsilon) already keeps the two sides apart
        if isinstance(margin, (int, float)):
            self.m_in = self.m_in_lo = self.m_in_hi = float(margin)
            self.m_out = self.m_out_lo = self.m_out_hi = max(float(margin), self.eps)
        else:  # a variable, bounded below by margin_lo (at least epsilon)
            lo = max(self.eps, margin_lo or 0.0)
            self.m_in, self.m_in_lo, self.m_in_hi = margin, lo, margin_hi
            self.m_out, self.m_out_lo, self.m_out_hi = margin, lo, margin_hi

    def plain(self) -> None:
        """Back to plain satisfaction (the constructor's margins) after set_margin."""
        self._forget()
        self.margined = False
        self.pieces_only = self.PIECES_ONLY
        self.diff_eps = self.eps
        self.m_in = self.m_in_lo = self.m_in_hi = 0.0
        self.m_out = self.m_out_lo = self.m_out_hi = self.eps

    def _forget(self) -> None:
        """Drop what was encoded at the old margins, so nothing is reused at the new ones."""
        for cache in (self._memo, self._faces, self._done, self._face_labels, self._labels,
                      self._inside, self.required, self._held):
            cache.clear()


    def _var(self, binary: bool):
        name = f"{self.prefix}{next(self._names)}"
        if binary:
            self.counts.binaries += 1
            return self.prob.add_variable(name, 0, 1, cat="Binary")
        self.counts.continuous += 1
        return self.prob.add_variable(name, 0, 1)

    def _add(self, constraint):
        self.prob += constraint

    def impossible(self, why: str):
        self.infeasible_reasons.append(why)
        z = self.prob.add_variable(f"{self.prefix}_false{next(self._names)}", 0, 0)
        self._add(z >= 1)

    def known_atom(self, r: float, pol: int):
        """The indicator of an atom whose robustness ``r`` is known (another vehicle's
        `in R` on its plan), under margins: K = 1 -> r >= the inside margin, where the
        atom is used positively; K = 0 -> r <= -(the outside margin), where negatively.
        With the margin a variable, that is a bound on it: rho <= r while K = 1 (rho <= -r
        while K = 0), so the MILP's rho is the monitor's robustness of the whole formula."""
        tol = DECIDE_TOL
        if pol > 0:
            if r >= self.m_in_hi - tol:
                return 1
            if r < self.m_in_lo - tol:
                return 0
            K = self._var(True)  # K = 1 -> m_in <= r
            self._add(self.m_in <= r + (self.m_in_hi - r) * (1 - K))
            return K
        if pol < 0:
            if r <= -self.m_out_hi + tol:
                return 0
            if r > -self.m_out_lo + tol:
                return 1
            K = self._var(True)  # K = 0 -> m_out <= -r
            self._add(self.m_out <= -r + (self.m_out_hi + r) * K)
            return K
        K = self._var(True)  # both uses: both implications
        if r < self.m_in_hi:
            self._add(self.m_in <= r + (self.m_in_hi - r) * (1 - K))
        if r > -self.m_out_hi:
            self._add(self.m_out <= -r + (self.m_out_hi + r) * K)
        return K

    # ------------------------------------------------------------ region atoms

    def _rows(self, P: Polytope, t: int):
        """Per halfspace a.p - b: its max and min over the step's reachable box."""
        lo, hi = self.boxes[t]
        c, r = (lo + hi) / 2, (hi - lo) / 2
        mid = P.A @ c - P.b
        spread = np.abs(P.A) @ r
        return mid + spread, mid - spread

    def _lin(self, a, t):
        return pulp.lpSum(float(a[i]) * self.pos[t][i] for i in range(len(a)) if a[i] != 0)

    # Set expressions (fast encoding): in(A | B) = in A or in B; in(A - B) = in A and not in
    # int(B). A - B is closed (it keeps B's faces, as the convex decomposition the monitor
    # reads does), so B is shrunk by epsilon: "in B" there means clearly inside B.
    def expr_indicator(self, e, t: int, pol: int, shift: float = 0.0):
        kind = e[0]
        if kind == "empty":
            return 0
        if kind == "poly":
            return self.piece_indicator(_shifted(e[1], shift), t, pol)
        if kind == "or":
            return self.disj([self.expr_indicator(e[1], t, pol, shift),
                              self.expr_indicator(e[2], t, pol, shift)], pol)
        return self.conj([self.expr_indicator(e[1], t, pol, shift),
                          self.neg(self.expr_indicator(e[2], t, -pol, shift - self.diff_eps))], pol)

    def require_expr(self, e, t: int, what: str, shift: float = 0.0) -> None:
        kind = e[0]
        if kind == "poly":
            self.require_polytope(_shifted(e[1], shift), t, what)
        elif kind == "diff":
            self.require_expr(e[1], t, what, shift)
            self.forbid_expr(e[2], t, what, shift - self.diff_eps)
        else:
            self._fix(self.expr_indicator(e, t, POS, shift), 1, F(Op.IN, region=what))

    def forbid_expr(self, e, t: int, what: str, shift: float = 0.0) -> None:
        kind = e[0]
        if kind == "empty":
            return
        if kind == "poly":
            self.forbid_polytope(_shifted(e[1], shift), t, what)
        elif kind == "or":
            self.forbid_expr(e[1], t, what, shift)
            self.forbid_expr(e[2], t, what, shift)
        else:  # not in (A - B)  =  not in A  or  in int(B)
            K = self.disj([self.neg(self.expr_indicator(e[1], t, NEG, shift)),
                           self.expr_indicator(e[2], t, POS, shift - self.diff_eps)], POS)
            self._fix(K, 1, F(Op.NOT, F(Op.IN, region=what)))

    def require_polytope(self, P: Polytope, t: int, what: str = "region") -> None:
        hmax, hmin = self._rows(P, t)
        if np.any(hmin + self.m_in_lo > DECIDE_TOL):
            self.impossible(f"{what} cannot be reached at step {t}")
            return
        for i in np.nonzero(hmax + self.m_in_hi > DECIDE_TOL)[0]:
            self._add(self._lin(P.A[i], t) - float(P.b[i]) + self.m_in <= 0)
        self._inside.append((P, t, 1))
        key = (P.A.tobytes(), P.b.tobytes())
        if self.motion is not None and (key, t) not in self._held:
            # required at both ends of a step: inside all along it
            self._held.add((key, t))
            for k in (t - 1, t):
                if (key, k) in self._held and (key, k + 1) in self._held and k >= 0:
                    self._hold_between(P, k)

    def require_union(self, name: str, t: int) -> None:
        """Region ``name``, a union of convex pieces, is required at step t (its samples are
        encoded by the caller). Where it is required at both ends of a step, the motion
        along the step stays in one piece: a binary per piece and step, one of which holds,
        each keeping both samples and the interior Bernstein coefficients in its piece (a
        chord between two pieces could cut the corner between them)."""
        region = self.regions[name]
        if self.motion is None or not is_union_of_pieces(region.expr) or (name, t) in self._held:
            return
        self._held.add((name, t))
        for k in (t - 1, t):
            if k >= 0 and (name, k) in self._held and (name, k + 1) in self._held:
                self._hold_union_between(region.pieces, k)

    def _hold_union_between(self, pieces, k: int) -> None:
        choices = []
        for P in pieces:
            rows = [self.motion.rows(a, k) for a in P.A]
            if any(r is None or any(not np.isfinite(hi) for _, hi in r) for r in rows):
                # no big-M for these rows: the samples alone. Not met in practice: the
                # reachable boxes bound every state from a bounded input
                return
            terms = []
            for step in (k, k + 1):
                hmax, _ = self._rows(P, step)
                terms += [(self._lin(P.A[i], step), float(P.b[i]), float(hmax[i]))
                          for i in range(len(P.b))]
            terms += [(expr, float(P.b[i]), hi - float(P.b[i])) for i, r in enumerate(rows)
                      for expr, hi in r]
            choices.append(terms)
        labels = []
        for terms in choices:
            y = self._var(True)
            labels.append(y)
            for expr, b, hmax in terms:  # y = 1 -> expr <= b - margin
                M = hmax + self.m_in_hi
                if M > DECIDE_TOL:
                    self._add(expr - b + self.m_in <= M * (1 - y))
        self._add(pulp.lpSum(labels) >= 1)

    def _hold_between(self, P: Polytope, k: int) -> None:
        """The motion from step k to k + 1 inside the convex P, by the margin: every
        interior Bernstein coefficient of each face's polynomial (milp.face_control_points)
        inside that face; the samples already are. Where the model's series is too long to
        cut, only the samples and the chord are kept (a warning check of the monitor's)."""
        for a, b in zip(P.A, P.b):
            rows = self.motion.rows(a, k)
            for expr, hi in rows or ():
                if hi - float(b) + self.m_in_hi > DECIDE_TOL:
                    self._add(expr - float(b) + self.m_in <= 0)

    def forbid_polytope(self, P: Polytope, t: int, what: str = "region") -> None:
        """x(t) outside P: some halfspace violated by at least epsilon. This is the plain
        condition whatever the margin mode: it serves separation from other vehicles and
        the hand-off's parked vehicles, which robustness and clearance do not shift."""
        eps = self.eps
        hmax, hmin = self._rows(P, t)
        if np.any(hmin > eps + DECIDE_TOL):
            return  # cannot come within epsilon of P at this step
        cand = np.nonzero(hmax >= eps)[0]
        if len(cand) == 0:
            self.impossible(f"cannot leave {what} at step {t}")
            return
        betas = [self._beyond_face(P.A[i], float(P.b[i]), float(hmin[i]), t, plain=True)
                 for i in cand]
        self._add(pulp.lpSum(betas) >= 1)

    def _beyond_face(self, a, b: float, hmin: float, t: int, plain: bool = False):
        """A binary beta with beta = 1 -> a.p(t) - b >= the outside margin (epsilon when
        ``plain``). Overlapping polytopes share faces: one binary per distinct face, step
        and margin serves them all."""
        key = (t, tuple(np.round(a, 12)), round(b, 12), plain)
        beta = self._faces.get(key)
        if beta is None:
            beta = self._faces[key] = self._var(True)
            m, m_hi = (self.eps, self.eps) if plain else (self.m_out, self.m_out_hi)
            M = m_hi - hmin
            self._add(self._lin(a, t) - b >= m - M * (1 - beta))
        return beta

    def piece_indicator(self, P: Polytope, t: int, pol: int):
        hmax, hmin = self._rows(P, t)
        never_inside = bool(np.any(hmin + self.m_in_lo > DECIDE_TOL))
        always_clear = bool(np.any(hmin > self.m_out_hi + DECIDE_TOL))  # outside by the margin
        if always_clear or (pol > 0 and never_inside):
            return 0
        active = np.nonzero(hmax + self.m_in_hi > DECIDE_TOL)[0]
        if len(active) == 0:
            return 1  # inside by the margin over the whole reachable box
        K = self._var(pol >= 0)
        if pol >= 0:
            self._inside.append((P, t, K))
            for i in active:  # K = 1 -> inside by the margin (M from the reachable box)
                M = float(hmax[i]) + self.m_in_hi
                self._add(self._lin(P.A[i], t) - float(P.b[i]) + self.m_in <= M * (1 - K))
        if pol <= 0:
            cand = np.nonzero(hmax >= self.m_out_lo)[0]
            if len(cand) == 0:
                self._add(K >= 1)  # cannot be certified outside: treat as inside
            else:
                betas = [self._beyond_face(P.A[i], float(P.b[i]), float(hmin[i]), t) for i in cand]
                self._add(pulp.lpSum(betas) >= 1 - K)
        return K


class FreeSpace(AtomEncoder):
    """"Outside a region" by the convex cells of the free space around it (rule 4)."""

    def forbid_region(self, name: str, t: int) -> None:
        """p(t) outside region ``name`` by the outside margin (docs/encoding.md, rule 4):
        for each group of touching pieces, in exactly one of the convex cells the space
        outside them splits into, chosen by a binary label per cell. At consecutive steps,
        labels of cells no step can join exclude each other, so a path through a wall must
        pass its window."""
        if (name, t) in self._done:
            return
        self._done.add((name, t))
        region = self.regions[name]
        rows = [self._rows(P, t) for P in region.pieces]
        if self.chord is None and all(np.any(hmin > self.m_out_hi + DECIDE_TOL) for _, hmin in rows):
            return  # cannot come within the margin of any piece at this step
        for g, cells in enumerate(self.memo.outside_cells(region, self.bounds, self.m_out_lo)):
            self._label(name, g, cells, t)

    def _label(self, name: str, g: int, cells, t: int) -> None:
        m_lo = self.m_out_lo
        hint = self.cell_hints.get((name, m_lo))
        options = []  # (index, cell, its rows that can be violated, their max) if possible
        for j, C in enumerate(cells):
            if hint is not None and j not in hint[g][t]:
                continue  # no trajectory gets there (free-space reachability)
            hmax, hmin = self._rows(C, t)
            if np.all(hmin + m_lo <= DECIDE_TOL):
                active = np.nonzero(hmax + self.m_out_hi > DECIDE_TOL)[0]
                options.append((j, C, active, hmax))
        if not options:
            self.impossible(f"cannot leave {name} at step {t}")
            return
        if self.chord is None and any(len(active) == 0 for *_, active, _ in options):
            return  # a cell holds over the whole reachable box
        # Between samples, a step's label is also the cell its segment to the next sample
        # stays in, so every cell that can hold is a choice, even one that holds anyway.
        # A group whose cells are single faces (one convex piece: "beyond this face") shares
        # its labels with every other such group that has the face, as pillars in a row
        # share a face plane; then a label means "beyond the face" and a group needs one
        # or more (exactly one could be infeasible for three groups sharing pairwise).
        # Other groups (a wall with a window) keep their own labels, exactly one of them.
        shared = len(options) > 1 and all(len(C.b) == 1 for _, C, _, _ in options)
        labels = {}
        for j, C, active, hmax in options:
            key = (t, C.A.tobytes(), C.b.tobytes())
            if shared and key in self._face_labels:
                labels[j] = self._face_labels[key]
                continue
            y = 1 if len(options) == 1 else self._var(True)
            if shared:
                self._face_labels[key] = y
            labels[j] = y
            for i in active:  # y = 1 -> inside the cell by the margin
                row = self._lin(C.A[i], t) - float(C.b[i]) + self.m_out
                M = float(hmax[i]) + self.m_out_hi
                self._add(row <= 0 if _is_const(y) else row <= M * (1 - y))
        if shared:
            self._add(pulp.lpSum(labels.values()) >= 1)
        elif len(options) > 1:
            self._add(pulp.lpSum(labels.values()) == 1)
        self._labels[(name, g, t)] = (cells, labels)
        for k in (t - 1, t):  # the steps k -> k + 1 this step is part of
            a, b = self._labels.get((name, g, k)), self._labels.get((name, g, k + 1))
            if a is None or b is None:
                continue
            if self.chord is not None:
                self._segment(cells, a[1], k)
                self._widened[(name, g, k + 1)] = self._chord_at(k)
            if not 0 <= k < len(self.steps) or self.steps[k] is None:
                continue
            for i, yi in a[1].items():
                for j, yj in b[1].items():
                    if not self.memo.cells_apart(cells[i], cells[j], self.steps[k], self.bounds, m_lo):
                        continue
                    if _is_const(yi) and _is_const(yj):
                        self.impossible(f"cannot get around {name} from step {k} to {k + 1}")
                    else:
                        self._add(yi + yj <= 1)

    def _segment(self, cells, labels: dict, k: int) -> None:
        """The straight segment p(k) -> p(k + 1) in the cell labelled at step k: both ends in
        it (convex: so is the segment), each by the margin plus how far the path between the
        samples can leave the chord towards the face (``chord`` per axis, weighted by the
        face's normal)."""
        self._in_cells(cells, labels, (k, k + 1), self._chord_at(k))

    def _in_cells(self, cells, labels: dict, steps, chord: np.ndarray) -> None:
        """p at each of ``steps`` in the cell labelled (label y = 1 implies it) by the
        margin plus ``chord`` per axis, weighted by each face's normal."""
        for j, y in labels.items():
            C = cells[j]
            extra = np.abs(C.A) @ chord
            for step in steps:
                hmax, _ = self._rows(C, step)
                for i in range(len(C.b)):
                    M = float(hmax[i]) + self.m_out_hi + float(extra[i])
                    if M <= DECIDE_TOL:
                        continue  # holds over the whole reachable box
                    row = self._lin(C.A[i], step) - float(C.b[i]) + self.m_out + float(extra[i])
                    self._add(row <= 0 if _is_const(y) else row <= M * (1 - y))

    def _chord_at(self, k: int) -> np.ndarray:
        return self.chord[k] if isinstance(self.chord, list) else self.chord

    def clear_for_next(self, names, t: int, chord: np.ndarray) -> None:
        """p(t), the last step, where the next sub-task's first segment starts, in its
        labelled cell of each region in ``names`` by the margin plus the *next* mode's
        ``chord`` (per axis, weighted by the face's normal), as that sub-task's own
        encoding holds its step 0 (docs/composition.md, "The hand-off rule"). Regions with
        no labels at t (left out, or never near) are skipped, and so are those whose
        segment into t already holds p(t) by as much (the same mode, or a wider one)."""
        for (name, g, k), (cells, labels) in list(self._labels.items()):
            if k != t or name not in names:
                continue
            held = self._widened.get((name, g, t))
            if held is not None and np.all(chord <= held + 1e-12):
                continue
            self._in_cells(cells, labels, (t,), chord)

    def finish(self) -> None:
        """Conflicts at one step between being inside a polytope (required, or an
        indicator's K = 1) and a free-space label whose cell cannot meet it (with both
        margins): K + y <= 1, or y = 0 where the polytope is required. Valid for every
        trajectory; it ties "in H1 at step k" to "on H1's side of the wall at step k"."""
        by_step: dict = {}
        for (_, _, k), entry in self._labels.items():
            by_step.setdefault(k, []).append(entry)
        for P, t, K in self._inside:
            for cells, labels in by_step.get(t, ()):
                for j, y in labels.items():
                    if _is_const(y) or not self.memo.disjoint(P, cells[j], self.bounds, self.m_in_lo,
                                                    self.m_out_lo):
                        continue
                    self._add(y <= 0 if _is_const(K) else K + y <= 1)


def _shifted(P: Polytope, shift: float) -> Polytope:
    return P if shift == 0.0 else Polytope(P.A, P.b + shift)


