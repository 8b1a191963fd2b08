"""MTL to MILP: a sub-task (mode dynamics + formula + cost) becomes a PuLP problem.

Two encodings (docs/encoding.md):

``paper``  the paper's Solution Approach verbatim: a binary per halfspace per step with the
           two-sided big-M pair (one constant M), continuous indicators in [0, 1] for every
           operator with both-sided constraints, and the root indicator at step 0 fixed to 1.
``fast``   exact, and smaller: one-sided constraints by polarity, no indicator at all where a
           subformula must hold (a convex region required at a known step is plain linear
           constraints), big-M per halfspace and step from an interval over-approximation of
           the reachable set, and atoms decided by that set folded to constants.

Indicators are ``0``, ``1`` (Python ints: decided) or PuLP expressions. Polarity ``+1``
means only "K > 0 implies the formula" is needed, ``-1`` only "K < 1 implies its negation",
``0`` both (docs/encoding.md proves each rule keeps the MILP's feasible trajectories exactly
the satisfying ones).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np
import pulp

from mtlc.geometry import (Polytope, Region, bounding_box, cells_apart, depth, disjoint,
                           outside_cells)
from mtlc.model import F, Formula, Mission, Op, SubTask, Vehicle
from mtlc.reach import backward_tighten, free_space_reach, max_step, reachable_boxes

POS, NEG, BOTH = 1, -1, 0
PAPER_BIG_M = 100.0
# A halfspace whose a.p - b stays within this over the reachable box counts as decided.
# Hand-off states come from a previous solve and sit on region faces up to solver tolerance.
DECIDE_TOL = 1e-6


def _is_const(v) -> bool:
    return isinstance(v, int)


@dataclass
class Counts:
    binaries: int = 0
    continuous: int = 0


class FormulaEncoder:
    """Encodes formulas over one vehicle's position variables on a window of steps 0..N.

    ``pos[k]`` are the position expressions at step k, ``boxes[k]`` an outer box ``(lo, hi)``
    of where the position can be at step k (the workspace when nothing better is known),
    ``others[name][k]`` known positions of other vehicles on the same steps.
    """

    def __init__(self, prob: pulp.LpProblem, pos, boxes, regions: dict, others: dict,
                 encoding: str = "fast", big_m: float | None = None, epsilon: float = 1e-3,
                 prefix: str = "k", workspace: tuple | None = None, steps: list | None = None):
        self.prob = prob
        self.pos = pos
        self.boxes = boxes
        self.N = len(pos) - 1
        self.regions = regions
        self.others = others
        self.fast = encoding == "fast"
        self.M = big_m if big_m is not None else PAPER_BIG_M
        self.user_m = big_m
        self.eps = epsilon
        self.prefix = prefix
        self.counts = Counts()
        self._memo: dict = {}
        self._atoms: dict = {}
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
        self._inside: list = []  # (polytope, step, indicator): K = 1 -> p(step) inside it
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
        self.pieces_only = not self.fast
        self.diff_eps = self.eps
        self.m_in = self.m_in_lo = self.m_in_hi = 0.0
        self.m_out = self.m_out_lo = self.m_out_hi = self.eps

    def _forget(self) -> None:
        """Drop what was encoded at the old margins, so nothing is reused at the new ones."""
        for cache in (self._memo, self._faces, self._done, self._face_labels, self._labels,
                      self._inside, self.required):
            cache.clear()

    def atom(self, region: str) -> Formula:
        """One `in region` formula per region, so indicators of it are shared (memo)."""
        if region not in self._atoms:
            self._atoms[region] = F(Op.IN, region=region)
        return self._atoms[region]

    # ------------------------------------------------------------ variables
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

    # ------------------------------------------------------------ boolean combinators
    def conj(self, items, pol: int):
        """K = AND(items) (paper eq. for conjunction), folding decided items."""
        if any(_is_const(i) and i == 0 for i in items):
            return 0
        items = [i for i in items if not _is_const(i)]
        if not items:
            return 1
        if len(items) == 1:
            return items[0]
        K = self._var(False)
        if pol >= 0 or not self.fast:
            for i in items:
                self._add(K <= i)
        if pol <= 0 or not self.fast:
            self._add(K >= pulp.lpSum(items) - (len(items) - 1))
        return K

    def disj(self, items, pol: int):
        """K = OR(items) (paper eq. for disjunction)."""
        if any(_is_const(i) and i == 1 for i in items):
            return 1
        items = [i for i in items if not _is_const(i)]
        if not items:
            return 0
        if len(items) == 1:
            return items[0]
        K = self._var(False)
        if pol >= 0 or not self.fast:
            self._add(K <= pulp.lpSum(items))
        if pol <= 0 or not self.fast:
            for i in items:
                self._add(K >= i)
        return K

    @staticmethod
    def neg(v):
        return 1 - v  # an int for decided indicators, an expression otherwise

    # ------------------------------------------------------------ formulas
    def window(self, f: Formula, t: int) -> range:
        hi = self.N if f.hi is None else min(t + f.hi, self.N)
        return range(t + f.lo, hi + 1)

    def indicator(self, f: Formula, t: int, pol: int = POS):
        """The indicator of ``f`` at step ``t`` (a constant or an expression in [0, 1])."""
        if not self.fast:
            pol = BOTH
        key = (id(f), t, pol)
        if key not in self._memo:  # the entry keeps f alive, so its id cannot be reused
            self._memo[key] = (f, _ENCODE[f.op](self, f, t, pol))
        return self._memo[key][1]

    def require(self, f: Formula, t: int) -> None:
        """Constrain ``f`` to hold at ``t``; convex parts become plain constraints (fast)."""
        if not self.fast:
            K = self.indicator(f, t, BOTH)
            self._fix(K, 1, f)
            return
        op = f.op
        if op is Op.TRUE:
            return
        if op is Op.AND:
            for a in f.args:
                self.require(a, t)
        elif op is Op.ALWAYS:
            for k in self.window(f, t):
                self.require(f.args[0], k)
        elif op is Op.NOT:
            self.forbid(f.args[0], t)
        elif op is Op.NEXT and t + 1 <= self.N:
            self.require(f.args[0], t + 1)
        elif op is Op.IN and f.vehicle is None and self.pieces_only:
            pieces = self.regions[f.region].pieces
            if len(pieces) == 1:
                self.require_polytope(pieces[0], t, f.region)
            else:
                self._fix(self.indicator(f, t, POS), 1, f)
        elif op is Op.IN and f.vehicle is None:
            if (f.region, t) not in self.required:
                self.required.add((f.region, t))
                self.require_expr(self.regions[f.region].expr, t, f.region)
        elif (op is Op.EVENTUALLY and f.args[0].op is Op.IN and f.args[0].vehicle is None
              and any((f.args[0].region, k) in self.required for k in self.window(f, t))):
            return  # already met: the region is required at a step inside the window
        else:
            self._fix(self.indicator(f, t, POS), 1, f)

    def forbid(self, f: Formula, t: int) -> None:
        """Constrain ``f`` to be false at ``t``."""
        if not self.fast:
            self._fix(self.indicator(f, t, BOTH), 0, f)
            return
        op = f.op
        if op is Op.FALSE:
            return
        if op is Op.OR:
            for a in f.args:
                self.forbid(a, t)
        elif op is Op.EVENTUALLY:
            for k in self.window(f, t):
                self.forbid(f.args[0], k)
        elif op is Op.NOT:
            self.require(f.args[0], t)
        elif op is Op.IMPLIES:
            self.require(f.args[0], t)
            self.forbid(f.args[1], t)
        elif op is Op.IN and f.vehicle is None:
            self.forbid_region(f.region, t)
        else:
            self._fix(self.indicator(f, t, NEG), 0, f)

    def _fix(self, K, value: int, f: Formula):
        if _is_const(K):
            if K != value:
                self.impossible(f"{f.op.value} is decided {'false' if value else 'true'}")
            return
        self._add(K == value if not self.fast else (K >= 1 if value else K <= 0))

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
        if all(np.any(hmin > self.m_out_hi + DECIDE_TOL) for _, hmin in rows):
            return  # cannot come within the margin of any piece at this step
        for g, cells in enumerate(outside_cells(region, self.bounds, self.m_out_lo)):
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
        if any(len(active) == 0 for *_, active, _ in options):
            return  # a cell holds over the whole reachable box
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
            if a is None or b is None or not 0 <= k < len(self.steps) or self.steps[k] is None:
                continue
            for i, yi in a[1].items():
                for j, yj in b[1].items():
                    if not cells_apart(cells[i], cells[j], self.steps[k], self.bounds, m_lo):
                        continue
                    if _is_const(yi) and _is_const(yj):
                        self.impossible(f"cannot get around {name} from step {k} to {k + 1}")
                    else:
                        self._add(yi + yj <= 1)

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
                    if _is_const(y) or not disjoint(P, cells[j], self.bounds, self.m_in_lo,
                                                    self.m_out_lo):
                        continue
                    self._add(y <= 0 if _is_const(K) else K + y <= 1)

    def forbid_polytope(self, P: Polytope, t: int, what: str = "region") -> None:
        """x(t) outside P: some halfspace violated by at least epsilon. This is the plain
        condition whatever the margin mode: it serves separation from other vehicles and
        the hand-off's parked vehicles, which robustness and clearance do not shift."""
        eps = self.eps
        hmax, hmin = self._rows(P, t)
        if self.fast and np.any(hmin > eps + DECIDE_TOL):
            return  # cannot come within epsilon of P at this step
        cand = np.nonzero(hmax >= eps)[0] if self.fast else range(len(P.b))
        if len(cand) == 0:
            self.impossible(f"cannot leave {what} at step {t}")
            return
        if self.fast:
            betas = [self._beyond_face(P.A[i], float(P.b[i]), float(hmin[i]), t, plain=True)
                     for i in cand]
        else:
            betas = [self._var(True) for _ in cand]
            for beta, i in zip(betas, cand):
                self._add(self._lin(P.A[i], t) - float(P.b[i]) >= eps - self.M * (1 - beta))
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
        if not self.fast:
            return self._paper_piece(P, t)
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

    def _paper_piece(self, P: Polytope, t: int):
        """The paper's atom: b_i = 1 iff h_i . x <= a_i, for every halfspace, then AND."""
        bs = []
        for i in range(len(P.b)):
            b = self._var(True)
            e = self._lin(P.A[i], t) - float(P.b[i])
            self._add(e <= self.M * (1 - b))
            self._add(e >= self.eps - self.M * b)
            bs.append(b)
        return self.conj(bs, BOTH)


def _shifted(P: Polytope, shift: float) -> Polytope:
    return P if shift == 0.0 else Polytope(P.A, P.b + shift)


class VehicleView:
    """Another vehicle's positions as seen from a window that starts ``offset`` steps later
    on the mission clock than ``encoder``'s step 0 (held at its last step once it is done)."""

    def __init__(self, encoder: "FormulaEncoder", offset: int):
        self.encoder, self.offset = encoder, offset

    def indicator(self, region: str, t: int, pol: int):
        enc = self.encoder
        return enc.indicator(enc.atom(region), min(t + self.offset, enc.N), pol)


def _enc_true(enc, f, t, pol):
    return 1


def _enc_false(enc, f, t, pol):
    return 0


def region_margin(region: Region, q) -> float:
    """The robustness of `in region` at the point q (docs/encoding.md, "Robustness"): max
    over the pieces of min over their unit-normal faces of b - a.q."""
    return max((float(np.min(P.b - P.A @ q)) for P in region.pieces), default=-np.inf)


def _enc_in(enc: FormulaEncoder, f, t, pol):
    region = enc.regions[f.region]
    if f.vehicle is not None:
        src = enc.others[f.vehicle]
        if isinstance(src, VehicleView):  # its positions are variables of the same MILP
            return src.indicator(f.region, t, pol)
        q = np.asarray(src[t], float)  # known data (a higher-priority vehicle's plan)
        if not enc.margined:
            inside = any(np.all(p.A @ q - p.b <= DECIDE_TOL) for p in region.pieces)
            return 1 if inside else 0
        return enc.known_atom(region_margin(region, q), pol)
    if not enc.pieces_only:
        return enc.expr_indicator(region.expr, t, pol)
    return enc.disj([enc.piece_indicator(P, t, pol) for P in region.pieces], pol)


def _enc_not(enc, f, t, pol):
    return enc.neg(enc.indicator(f.args[0], t, -pol))


def _enc_and(enc, f, t, pol):
    return enc.conj([enc.indicator(a, t, pol) for a in f.args], pol)


def _enc_or(enc, f, t, pol):
    return enc.disj([enc.indicator(a, t, pol) for a in f.args], pol)


def _enc_implies(enc, f, t, pol):
    a, b = f.args
    return enc.disj([enc.neg(enc.indicator(a, t, -pol)), enc.indicator(b, t, pol)], pol)


def _enc_next(enc, f, t, pol):
    return enc.indicator(f.args[0], t + 1, pol) if t + 1 <= enc.N else 0


def _enc_eventually(enc, f, t, pol):
    return enc.disj([enc.indicator(f.args[0], k, pol) for k in enc.window(f, t)], pol)


def _enc_always(enc, f, t, pol):
    return enc.conj([enc.indicator(f.args[0], k, pol) for k in enc.window(f, t)], pol)


def _enc_until(enc, f, t, pol):
    """Paper eq. (until): c_tj = K_right(j) AND K_left(l) for l in [t, j-1]; K = OR_j c_tj."""
    left, right = f.args
    terms = []
    for j in enc.window(f, t):
        parts = [enc.indicator(right, j, pol)] + [enc.indicator(left, l, pol) for l in range(t, j)]
        terms.append(enc.conj(parts, pol))
    return enc.disj(terms, pol)


_ENCODE = {
    Op.TRUE: _enc_true, Op.FALSE: _enc_false, Op.IN: _enc_in, Op.NOT: _enc_not,
    Op.AND: _enc_and, Op.OR: _enc_or, Op.IMPLIES: _enc_implies, Op.NEXT: _enc_next,
    Op.EVENTUALLY: _enc_eventually, Op.ALWAYS: _enc_always, Op.UNTIL: _enc_until,
}


# ================================================================ the sub-task MILP

@dataclass
class Handoff:
    """What the state at the sub-task's last step must satisfy (built by mtlc.compose)."""

    linear: list = field(default_factory=list)  # (G, h, label): G x[N] <= h
    formula: Formula | None = None  # e.g. the next sub-task's step-0 obligations, `end`
    rest: bool = False  # last sub-task: every non-position state at rest (an equilibrium)
    parked_clear: list = field(default_factory=list)  # polytopes p[N] must stay out of
    # the next sub-task's step-0 obligations and the margin they must hold with, when the
    # next sub-task keeps one (robustness: epsilon, a clearance: itself); else in `formula`
    next_start: tuple | None = None


@dataclass
class SubtaskMILP:
    prob: pulp.LpProblem
    x: list  # (N+1) x n variables
    du: list  # N x m expressions
    N: int
    binaries: int
    constraints: int
    variables: int
    build_seconds: float
    encoder: FormulaEncoder
    effort: object = None  # the cost expression sum w |du|
    rho: object = None  # the robustness variable, when maximizing it


def build_subtask(mission: Mission, vehicle: Vehicle, task: SubTask, x0, others: dict,
                  handoff: Handoff, *, start_step: int = 0, encoding: str | None = None,
                  extra_obstacles: dict | None = None, include_formula=True,
                  drop_conjunct: int | None = None, margin=None,
                  rho_lo: float | None = None, give_up: bool = False) -> SubtaskMILP:
    """The MILP of one sub-task (paper Problem 3): dynamics, mode limits, formula, obstacles,
    separation from higher-priority vehicles (``extra_obstacles[k]``: polytopes to avoid at
    window step k), the hand-off conditions, and cost sum_k sum_j w_j |du_j(k)|.

    ``give_up``: encode the formula before the motion rows and stop there if it is already
    impossible (``encoder.infeasible_reasons``): a probe that reachability rules out costs
    a fraction of a build. The MILP is the same, its rows in another order."""
    t0 = time.perf_counter()
    encoding = encoding or mission.settings.encoding
    mode = vehicle.modes[task.mode]
    model = mode.dynamics
    N, n = task.horizon, model.n
    prob = pulp.LpProblem(f"{vehicle.name}_{task.name}".replace("'", "p"), pulp.LpMinimize)
    boxes = reachable_boxes(model, x0, mode, N, mission.workspace_lo, mission.workspace_hi)
    x = state_variables(prob, boxes, first=[float(v) for v in x0])
    du, effort = input_variables(prob, mode, N, task.weights or mission.settings.weights)
    prob += effort
    if not give_up:
        add_dynamics(prob, model, x, du)
        mode_invariant(prob, mode, x, N)
    pos = [[x[k][i] for i in model.position] for k in range(N + 1)]
    pos_boxes = [(b[0][list(model.position)], b[1][list(model.position)]) for b in boxes]
    target = target_box(mission, handoff)
    step = max_step(model, mode)  # from step 1 on, states keep to the mode's limits
    if target is not None:  # backward reachability from where the sub-task must end
        pos_boxes = backward_tighten(pos_boxes, target, step)
    workspace = (mission.workspace_lo, mission.workspace_hi)
    eps = mission.settings.epsilon
    if margin == "robustness":
        clear = max(rho_lo or 0.0, eps)
    else:
        clear = max(float(margin or 0.0), eps)
    pidx = list(model.position)
    boxes = [(lo.copy(), hi.copy()) for lo, hi in boxes]
    for (lo, hi), (plo, phi) in zip(boxes, pos_boxes):
        lo[pidx], hi[pidx] = plo, phi
    hints = {}
    if encoding == "fast" and mission.obstacles:
        boxes, hints = obstacle_reach(model, mode, boxes, mission, step, clear)
        pos_boxes = [(lo[pidx], hi[pidx]) for lo, hi in boxes]
    for k in range(1, N + 1):
        for i in range(n):
            lo, hi = boxes[k][0][i], boxes[k][1][i]
            if lo > hi + 1e-9:
                lo = hi = (lo + hi) / 2  # empty: the MILP is infeasible anyway
            x[k][i].lowBound = float(lo) if np.isfinite(lo) else None
            x[k][i].upBound = float(max(hi, lo)) if np.isfinite(hi) else None
    enc = FormulaEncoder(prob, pos, pos_boxes, mission.regions, others, encoding,
                         mission.settings.big_m, eps, workspace=workspace,
                         steps=[None] + [step] * (N - 1))
    enc.cell_hints = hints
    formula = task.formula
    if drop_conjunct is not None:
        parts = conjuncts(formula)
        parts = parts[:drop_conjunct] + parts[drop_conjunct + 1:]
        formula = _and_all(parts)
    # hand-off: guards, next mode's limits, next sub-task's step-0 obligations
    for G, h, _label in handoff.linear:
        for row, rhs in zip(G, h):
            if np.any(row):
                prob += pulp.lpSum(float(row[j]) * x[N][j] for j in range(n) if row[j]) <= float(rhs)
    if handoff.formula is not None:  # first, so the formula can reuse what it forces
        enc.require(handoff.formula, N)
    if handoff.next_start is not None:  # where the next sub-task starts with its margin
        f, m = handoff.next_start
        enc.set_margin(float(m), float(m))
        enc.require(f, N)
        enc.plain()
    obstacles = [F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))) for o in mission.obstacles]
    rho = None
    if margin == "robustness":
        hi = robustness_top(formula, mission, N, others)
        rho = prob.add_variable("rho", min(clear, hi), hi)
        enc.set_margin(rho, hi, min(clear, hi))
        prob.setObjective(-1.0 * rho)
    elif margin is not None:
        enc.set_margin(float(margin), float(margin))
    if include_formula:
        if enc.fast:
            enc.require(formula, 0)
            for o in obstacles:
                enc.require(o, 0)
        else:  # the paper: one root indicator K_0 = 1 for the whole specification
            enc.require(_and_all([formula, *obstacles]), 0)
    if give_up:
        if enc.infeasible_reasons:
            return SubtaskMILP(prob, x, du, N, 0, prob.numConstraints(), 0,
                               time.perf_counter() - t0, enc, effort, rho)
        add_dynamics(prob, model, x, du)
        mode_invariant(prob, mode, x, N)
    for k, polys in (extra_obstacles or {}).items():
        for P, label in polys:
            enc.forbid_polytope(P, k, label)
    if handoff.rest and vehicle.kind in ("quadrotor", "double_integrator"):
        for i in range(n):  # hover / standstill: zero velocity, level, no body rates
            if i not in model.position:
                prob += x[N][i] == 0.0
    for P, label in handoff.parked_clear:
        enc.forbid_polytope(P, N, label)
    enc.finish()
    ints = sum(1 for v in prob.variables() if v.cat == pulp.const.LpInteger)
    return SubtaskMILP(prob, x, du, N, ints, prob.numConstraints(), len(prob.variables()),
                       time.perf_counter() - t0, enc, effort, rho)


def obstacle_reach(model, mode, boxes, mission: Mission, step, margin: float):
    """Tighten the state boxes by reachability through the free space of each obstacle
    (reach.free_space_reach, one group of cells at a time: each pass is sound on its own,
    so their composition is). Returns the boxes and the hints for FormulaEncoder:
    {(obstacle, margin): [per group, per step, the cells the vehicle can be in]}."""
    bounds = Polytope.box(mission.workspace_lo, mission.workspace_hi)
    hints = {}
    for name in mission.obstacles:
        per_group = []
        for cells in outside_cells(mission.regions[name], bounds, margin):
            shrunk = [bounding_box(Region.convex(Polytope(C.A, C.b - margin)), bounds)
                      for C in cells]
            shrunk = [(np.nan_to_num(lo, nan=np.inf), np.nan_to_num(hi, nan=-np.inf))
                      for lo, hi in shrunk]

            def apart(i, j, k, cells=cells):
                return k > 0 and cells_apart(cells[i], cells[j], step, bounds, margin)

            boxes, possible = free_space_reach(model, mode, boxes, cells, shrunk, apart, step)
            per_group.append(possible)
        hints[(name, margin)] = per_group
    return boxes, hints


def state_variables(prob, boxes, first=None, prefix: str = "x") -> list:
    """State variables x[k][i] for k = 0..N, bounded by the reachable ``boxes``. ``first``:
    the given start state (constants, as bounds) or the previous window's last variables."""
    x = []
    for k, (blo, bhi) in enumerate(boxes):
        if k == 0 and first is not None and not isinstance(first[0], (int, float)):
            x.append(list(first))
            continue
        row = []
        for i in range(len(blo)):
            if k == 0 and first is not None:
                lo = hi = float(first[i])
            else:
                lo = float(blo[i]) if np.isfinite(blo[i]) else None
                hi = float(bhi[i]) if np.isfinite(bhi[i]) else None
            row.append(prob.add_variable(f"{prefix}_{k}_{i}", lo, hi))
        x.append(row)
    return x


def input_variables(prob, mode, N: int, weights=None, prefix: str = "u"):
    """Input deviations du[k][j] from the mode's trim and the cost sum_k sum_j w_j |du_j(k)|.

    |du| is split as du = dp - dn with dp, dn >= 0: minimizing w (dp + dn) makes one zero."""
    m = len(mode.du_lo)
    if weights is None or len(weights) != m:
        weights = (1.0,) * m
    du, cost = [], []
    for k in range(N):
        row = []
        for j in range(m):
            hi = float(max(mode.du_hi[j], 0.0)) if np.isfinite(mode.du_hi[j]) else None
            lo = float(max(-mode.du_lo[j], 0.0)) if np.isfinite(mode.du_lo[j]) else None
            dp = prob.add_variable(f"{prefix}p_{k}_{j}", 0, hi)
            dn = prob.add_variable(f"{prefix}n_{k}_{j}", 0, lo)
            row.append(dp - dn)
            if weights[j]:
                cost += [weights[j] * dp, weights[j] * dn]
        du.append(row)
    return du, pulp.lpSum(cost)


def add_row(prob, terms, sense: int, rhs: float) -> None:
    """Add sum(coef * var for var, coef in terms) <sense> rhs. Built as one dict, not by
    PuLP's operators, which copy the expression at every term (a third of the build time
    of a sub-task went there). Repeated variables add up; zero terms are left out."""
    coeffs: dict = {}
    for var, coef in terms:
        coeffs[var] = coeffs.get(var, 0.0) + coef
    coeffs = {var: c for var, c in coeffs.items() if c != 0}
    prob.addConstraint(pulp.LpConstraint(pulp.LpAffineExpression(coeffs), sense, rhs=rhs))


def add_dynamics(prob, model, x, du) -> None:
    """x[k+1] = Ad x[k] + Bd du[k] + cd (the mode's ZOH discretization, docs/dynamics.md)."""
    n, m = model.n, model.m
    Ad = [[(j, float(model.Ad[i, j])) for j in range(n) if abs(model.Ad[i, j]) > 1e-14]
          for i in range(n)]
    Bd = [[(j, float(model.Bd[i, j])) for j in range(m) if abs(model.Bd[i, j]) > 1e-14]
          for i in range(n)]
    for k in range(len(du)):
        for i in range(n):
            terms = [(x[k + 1][i], 1.0)]
            terms += [(x[k][j], -a) for j, a in Ad[i]]
            terms += [(var, -b * c) for j, b in Bd[i] for var, c in du[k][j].items()]
            add_row(prob, terms, pulp.LpConstraintEQ, float(model.cd[i]))


def robustness_top(f: Formula, mission: Mission, N: int, others: dict | None = None) -> float:
    """The upper bound of a sub-task's rho variable (docs/encoding.md, "The bound"): the
    bound of ``f`` at step 0 of a window of N steps (robustness_bound), at most half the
    workspace. It costs no solution, closes the LP bound whenever it is attained, shrinks
    every big-M and the margin within which obstacles need binaries at all, and is where
    the robustness search's probe looks first."""
    half = float(np.max(mission.workspace_hi - mission.workspace_lo)) / 2
    return max(min(half, robustness_bound(f, mission, N, others)), mission.settings.epsilon)


def robustness_bound(f: Formula, mission: Mission, N: int, others: dict | None = None,
                     t: int = 0) -> float:
    """An upper bound on the robustness of ``f`` at step ``t`` over every trajectory of the
    vehicle in the workspace, on a window of steps 0..N: the monitor's semantics evaluated
    on intervals. The vehicle's own `in R` lies in [-inf, depth of R] (how deep a point of
    the workspace can be inside it); another vehicle's is its value on ``others[name]``
    (known positions, one row per step); `not` swaps and negates, the rest are monotone.
    So `until` waiting for another vehicle is bounded by what holds while waiting."""
    lo, hi = mission.workspace_lo, mission.workspace_hi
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
            return -np.inf, max((depth(P, lo, hi) for P in mission.regions[g.region].pieces),
                                default=-np.inf)
        if op is Op.IN:
            traj = (others or {}).get(g.vehicle)
            if traj is None or len(traj) == 0:
                return -np.inf, np.inf
            q = np.asarray(traj[min(t, len(traj) - 1)], float)
            m = region_margin(mission.regions[g.region], q)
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


def _required_regions(f: Formula | None) -> list[str]:
    """Regions the vehicle must be in where ``f`` is required (its conjunct atoms)."""
    if f is None:
        return []
    return [c.region for c in conjuncts(f) if c.op is Op.IN and c.vehicle is None]


def target_box(mission: Mission, handoff: Handoff):
    names = _required_regions(handoff.formula)
    if handoff.next_start is not None:
        names += _required_regions(handoff.next_start[0])
    if not names:
        return None
    lo, hi = mission.workspace_lo.copy(), mission.workspace_hi.copy()
    for name in names:
        rlo, rhi = bounding_box(mission.regions[name], mission.workspace)
        lo, hi = np.maximum(lo, rlo), np.minimum(hi, rhi)
    return lo, hi


def mode_invariant(prob, mode, x, N, prefix: str = "phase"):
    """G x[k] <= h for k = 1..N; for grasp, phases in order with one binary per step."""
    n = len(x[0])

    def lin(row, k):
        return [(x[k][j], float(row[j])) for j in range(n) if row[j]]

    LE = pulp.LpConstraintLE
    if len(mode.phases) == 1:
        G, h = mode.phases[0]
        for k in range(1, N + 1):
            for row, rhs in zip(G, h):
                add_row(prob, lin(row, k), LE, float(rhs))
        return
    (G0, h0), (G1, h1) = mode.phases
    hmax = np.maximum(h0, h1)
    sigma = [None] + [prob.add_variable(f"{prefix}_{k}", 0, 1, cat="Binary") for k in range(1, N + 1)]
    for k in range(1, N + 1):
        if k < N:
            prob += sigma[k] <= sigma[k + 1]  # descend first, then climb: no way back
        for r in range(len(h0)):
            e = lin(G0[r], k)
            if h0[r] == h1[r]:
                add_row(prob, e, LE, float(h0[r]))
                continue
            # phase 0 rows relax by (hmax - h0) once sigma = 1, phase 1 rows while sigma = 0
            add_row(prob, e + [(sigma[k], -float(hmax[r] - h0[r]))], LE, float(h0[r]))
            add_row(prob, e + [(sigma[k], float(hmax[r] - h1[r]))], LE, float(hmax[r]))


def conjuncts(f: Formula) -> list[Formula]:
    """Top-level conjuncts of f (for explaining infeasibility part by part)."""
    if f.op is Op.AND:
        return [c for a in f.args for c in conjuncts(a)]
    return [f]


def _and_all(parts: list[Formula]) -> Formula:
    if not parts:
        return F(Op.TRUE)
    out = parts[0]
    for p in parts[1:]:
        out = F(Op.AND, out, p)
    return out
