"""MTL to MILP: a formula over one vehicle's window becomes indicators and constraints.

Two encodings (docs/encoding.md):

``fast``   (:class:`FormulaEncoder`) exact, and small: one-sided constraints by polarity,
           no indicator at all where a subformula must hold (a convex region required at a
           known step is plain linear constraints), big-M per halfspace and step from an
           interval over-approximation of the reachable set, and atoms decided by that set
           folded to constants.
``paper``  (:class:`PaperEncoder`, the fast one with a few entries overridden) the paper's
           Solution Approach verbatim: a binary per halfspace per step with the two-sided
           big-M pair (one constant M), continuous indicators in [0, 1] for every operator
           with both-sided constraints, and the root indicator at step 0 fixed to 1.

Polarity ``+1`` means only "K > 0 implies the formula" is needed, ``-1`` only "K < 1
implies its negation", ``0`` both (docs/encoding.md proves each rule keeps the MILP's
feasible trajectories exactly the satisfying ones). Each operator is one small function
of the :data:`_ENCODE` table, as cvxpy canonicalizes.
"""

from __future__ import annotations

import numpy as np
import pulp

from mtlc.atoms import BOTH, DECIDE_TOL, NEG, POS, FreeSpace, _is_const
from mtlc.geometry import Polytope
from mtlc.model import F, Formula, Op


class FormulaEncoder(FreeSpace):
    """The fast encoding of formulas over one vehicle's window (see :class:`AtomEncoder`
    for the arguments)."""

    USES_CELL_HINTS = True  # the free-space labels read reach.free_space_reach's cells

    def __init__(self, *args, **kw):
        self._atoms: dict = {}
        # When set, the disjuncts of each disjunction required at step 0 (an eventually's
        # steps, an or's arguments, an until's witnesses) are kept in `witnesses`, one
        # list of indicators each, for the effort objective's witness cuts (mtlc.witness,
        # docs/encoding.md rule 8); the MILP itself is written as without them
        self.witnessed = False
        self.witnesses: list[list] = []
        self._captured: list | None = None  # the items of each disj() while encoding one
        super().__init__(*args, **kw)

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
        if pol >= 0:
            for i in items:
                self._add(K <= i)
        if pol <= 0:
            self._add(K >= pulp.lpSum(items) - (len(items) - 1))
        return K

    def disj(self, items, pol: int):
        """K = OR(items) (paper eq. for disjunction)."""
        if self._captured is not None:  # the last one is the outermost (post-order)
            self._captured.append(items)
        if any(_is_const(i) and i == 1 for i in items):
            return 1
        items = [i for i in items if not _is_const(i)]
        if not items:
            return 0
        if len(items) == 1:
            return items[0]
        K = self._var(False)
        if pol >= 0:
            self._add(K <= pulp.lpSum(items))
        if pol <= 0:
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
        key = (id(f), t, pol)
        if key not in self._memo:  # the entry keeps f alive, so its id cannot be reused
            self._memo[key] = (f, _ENCODE[f.op](self, f, t, pol))
        return self._memo[key][1]

    def require(self, f: Formula, t: int) -> None:
        """Constrain ``f`` to hold at ``t``; convex parts become plain constraints."""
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
                self.require_union(f.region, t)
        elif op is Op.IN and f.vehicle is None:
            if (f.region, t) not in self.required:
                self.required.add((f.region, t))
                self.require_expr(self.regions[f.region].expr, t, f.region)
                if len(self.regions[f.region].pieces) > 1:
                    self.require_union(f.region, t)
        elif (op is Op.EVENTUALLY and f.args[0].op is Op.IN and f.args[0].vehicle is None
              and any((f.args[0].region, k) in self.required for k in self.window(f, t))):
            return  # already met: the region is required at a step inside the window
        elif self.witnessed and t == 0 and op in _DISJUNCTS:
            self._captured = []
            K = self.indicator(f, t, POS)
            items, self._captured = self._captured[-1] if self._captured else [], None
            self._fix(K, 1, f)
            if not any(_is_const(i) and i == 1 for i in items):
                items = [i for i in items if not _is_const(i)]
                if len(items) > 1:
                    self.witnesses.append(items)
        else:
            self._fix(self.indicator(f, t, POS), 1, f)

    def forbid(self, f: Formula, t: int) -> None:
        """Constrain ``f`` to be false at ``t``."""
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
        self._add(K >= 1 if value else K <= 0)


    def atom(self, region: str) -> Formula:
        """One `in region` formula per region, so indicators of it are shared (memo)."""
        if region not in self._atoms:
            self._atoms[region] = F(Op.IN, region=region)
        return self._atoms[region]

    def require_spec(self, formula: Formula, obstacles: list[Formula]) -> None:
        """The sub-task's formula and its obstacles (`always not in O`) at step 0."""
        self.require(formula, 0)
        for o in obstacles:
            self.require(o, 0)


class PaperEncoder(FormulaEncoder):
    """The paper's encoding: the fast one with both polarities everywhere, one root
    indicator, each region by its convex pieces with a binary per halfspace, and one M."""

    PIECES_ONLY = True
    USES_CELL_HINTS = False

    def indicator(self, f: Formula, t: int, pol: int = POS):
        return super().indicator(f, t, BOTH)

    def conj(self, items, pol: int):
        return super().conj(items, BOTH)

    def disj(self, items, pol: int):
        return super().disj(items, BOTH)

    def require(self, f: Formula, t: int) -> None:
        self._fix(self.indicator(f, t, BOTH), 1, f)

    def forbid(self, f: Formula, t: int) -> None:
        self._fix(self.indicator(f, t, BOTH), 0, f)

    def require_spec(self, formula: Formula, obstacles: list[Formula]) -> None:
        """One root indicator K_0 = 1 for the whole specification."""
        out = formula
        for o in obstacles:
            out = F(Op.AND, out, o)
        self.require(out, 0)

    def _fix(self, K, value: int, f: Formula):
        if _is_const(K):
            super()._fix(K, value, f)
        else:
            self._add(K == value)

    def piece_indicator(self, P: Polytope, t: int, pol: int):
        """The paper's atom: b_i = 1 iff h_i . x <= a_i, for every halfspace, then AND."""
        bs = []
        for i in range(len(P.b)):
            b = self._var(True)
            e = self._lin(P.A[i], t) - float(P.b[i])
            self._add(e <= self.M * (1 - b))
            self._add(e >= self.eps - self.M * b)
            bs.append(b)
        return self.conj(bs, BOTH)



    def forbid_polytope(self, P: Polytope, t: int, what: str = "region") -> None:
        """x(t) outside P: a binary per halfspace with the paper's big-M, one of them set."""
        betas = [self._var(True) for _ in range(len(P.b))]
        if not betas:
            self.impossible(f"cannot leave {what} at step {t}")
            return
        for beta, i in zip(betas, range(len(P.b))):
            self._add(self._lin(P.A[i], t) - float(P.b[i]) >= self.eps - self.M * (1 - beta))
        self._add(pulp.lpSum(betas) >= 1)


ENCODERS = {"fast": FormulaEncoder, "paper": PaperEncoder}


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
        return enc.known_atom(region.margin(q), pol)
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


# what a disjunction required at step 0 is (FormulaEncoder.require keeps its disjuncts)
_DISJUNCTS = (Op.EVENTUALLY, Op.OR, Op.IMPLIES, Op.UNTIL)

_ENCODE = {
    Op.TRUE: _enc_true, Op.FALSE: _enc_false, Op.IN: _enc_in, Op.NOT: _enc_not,
    Op.AND: _enc_and, Op.OR: _enc_or, Op.IMPLIES: _enc_implies, Op.NEXT: _enc_next,
    Op.EVENTUALLY: _enc_eventually, Op.ALWAYS: _enc_always, Op.UNTIL: _enc_until,
}
