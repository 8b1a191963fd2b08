"""Free-space cells: the convex cells outside a region, and the labels the encoder gives them.

The cells must measure exactly what the monitor measures (the pieces' robustness of `not in
R`), and the encoder's label transitions must exclude precisely the moves no step can make.
"""

import warnings

import numpy as np
import pulp
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtlc.encode import FormulaEncoder
from mtlc.geometry import Polytope, Region, cells_apart, outside_cells
from mtlc.model import F, Op

WS3 = Polytope.box([0, 0, 0], [10, 10, 3])
WALL = Region.convex(Polytope.box([4.8, 0, 0], [5.2, 10, 3])).difference(
    Region.convex(Polytope.box([4.5, 4.4, 1.0], [5.5, 5.6, 2.0]))).simplified(WS3)

WS2 = Polytope.box([0, 0], [4, 4])
RING = Region.convex(Polytope.box([0, 0], [3, 3])).difference(
    Region.convex(Polytope.box([1, 0.5], [2, 2.5]))).simplified(WS2)
TWO = Region.convex(Polytope.box([0, 0], [1, 1])).union(
    Region.convex(Polytope.box([2.5, 2.5], [4, 4]))).simplified(WS2)


def test_the_wall_with_a_window_has_three_cells():
    """In front of the wall, behind it, and the corridor through the window: the four
    pieces' 6^4 face choices reduce to these."""
    (cells,) = outside_cells(WALL, WS3, 1e-3)  # one group: the four pieces touch
    assert len(cells) == 3
    probes = {(3.0, 1.0, 0.5): 1.8, (6.0, 1.0, 0.5): 0.8, (5.0, 5.0, 1.5): 0.5, (5.0, 4.5, 1.2): 0.1}
    for p, depth in probes.items():
        assert max(C.margin(p) for C in cells) == pytest.approx(depth)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([(WALL, WS3), (RING, WS2), (TWO, WS2)]), st.data())
def test_cells_measure_the_pieces_robustness(case, data):
    """min over groups of max over the group's cells of the cell's margin = -margin(p in
    region) wherever the latter is at least the cells' margin, and stays below it
    elsewhere."""
    region, ws = case
    lo, hi = -ws.b[1::2], ws.b[0::2]
    p = np.array([data.draw(st.floats(float(a), float(b))) for a, b in zip(lo, hi)])
    groups = outside_cells(region, ws, 1e-3)
    outside = -region.margin(p)
    best = min(max((C.margin(p) for C in cells), default=-np.inf) for cells in groups)
    if outside >= 1e-3:
        assert best == pytest.approx(outside, abs=1e-9)
    else:
        assert best < 1e-3 + 1e-9


def test_separate_pieces_are_avoided_separately():
    """Pieces that do not touch are groups of their own (any split is exact), so a union
    of k pillars costs k small label sets, not the 4^k choices of one face per pillar."""
    assert [len(g) for g in outside_cells(TWO, WS2, 1e-3)] == [2, 2]
    pillars = [Region.convex(Polytope.box([x, 1, 0], [x + 0.3, 1.3, 3])) for x in range(1, 9)]
    union = pillars[0]
    for P in pillars[1:]:
        union = union.union(P)
    groups = outside_cells(union, WS3, 1e-3)
    assert len(groups) == 8 and all(len(g) == 4 for g in groups)


def test_a_step_cannot_cross_the_wall():
    slow, fast = [0.1, 0.1, 0.06], [0.5, 0.5, 0.5]
    (cells,) = outside_cells(WALL, WS3, 1e-3)
    one_sided = [C for C in cells if len(C.b) == 1]
    a, b = one_sided
    assert cells_apart(a, b, slow, WS3, 1e-3)
    assert not cells_apart(a, b, fast, WS3, 1e-3)  # 0.5 m steps jump the 0.4 m wall
    window = next(C for C in cells if len(C.b) == 4)
    assert not cells_apart(a, window, slow, WS3, 1e-3)
    assert not cells_apart(window, b, slow, WS3, 1e-3)
    assert not cells_apart(a, b, [np.inf, 0.1, 0.1], WS3, 1e-3)


def _feasible(positions, steps) -> bool:
    """Is `always not in O` satisfiable by this fixed trajectory, given the step bounds?"""
    prob = pulp.LpProblem("cells", pulp.LpMinimize)
    pos = [[prob.add_variable(f"p{k}_{i}", float(p[i]), float(p[i])) for i in range(3)]
           for k, p in enumerate(positions)]
    lo, hi = np.array([0, 0, 0.0]), np.array([10, 10, 3.0])
    enc = FormulaEncoder(prob, pos, [(lo, hi)] * len(positions), {"O": WALL}, {},
                         epsilon=1e-3, workspace=(lo, hi), steps=steps)
    enc.require(F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region="O"))), 0)
    if enc.infeasible_reasons:
        return False
    prob += pulp.lpSum([])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(pulp.PULP_CBC_CMD(msg=0))
    return prob.status == pulp.LpStatusOptimal


def test_labels_follow_the_trajectory_through_the_window():
    """Every position is outside the wall either way; the step bound decides whether the
    low path (hopping over the wall between two samples) is a path at all."""
    low = [(4.0, 2.0, 0.5), (4.7, 2.0, 0.5), (5.3, 2.0, 0.5), (6.0, 2.0, 0.5)]
    window = [(4.0, 5.0, 1.5), (4.7, 5.0, 1.5), (5.0, 5.0, 1.5), (5.3, 5.0, 1.5)]
    step = np.array([0.8, 0.8, 0.8])
    assert _feasible(low, None)
    assert _feasible(low, [step] * 3)  # 0.8 m steps can clear the 0.4 m wall
    assert not _feasible(low, [step / 2] * 3)
    assert _feasible(window, [step / 2] * 3)


def test_a_required_region_rules_out_the_cells_it_cannot_meet():
    """`in F` behind the wall at step 0 fixes the "in front of the wall" label to 0 even in
    the LP relaxation, where its big-M row alone would let it be fractional."""
    lo, hi = np.array([0, 0, 0.0]), np.array([10, 10, 3.0])
    regions = {"O": WALL, "F": Region.convex(Polytope.box([6.2, 3.4, 0], [7.0, 4.2, 3]))}
    prob = pulp.LpProblem("conflict", pulp.LpMaximize)
    pos = [[prob.add_variable(f"p{i}", float(lo[i]), float(hi[i])) for i in range(3)]]
    enc = FormulaEncoder(prob, pos, [(lo, hi)], regions, {}, epsilon=1e-3,
                         workspace=(lo, hi))
    enc.require(F(Op.IN, region="F"), 0)
    enc.require(F(Op.NOT, F(Op.IN, region="O")), 0)
    labels = enc._labels[("O", 0, 0)][1]
    front = next(j for j, C in enumerate(outside_cells(WALL, enc.bounds, 1e-3)[0])
                 if len(C.b) == 1 and C.A[0][0] > 0)
    prob.setObjective(labels[front])

    def relaxed_max():
        for v in prob.variables():
            v.cat = pulp.const.LpContinuous
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(pulp.PULP_CBC_CMD(msg=0))
        return labels[front].value()

    assert relaxed_max() > 0.1
    enc.finish()
    assert relaxed_max() == pytest.approx(0.0, abs=1e-9)


def test_pillars_in_a_row_share_their_common_faces():
    """Two boxes side by side with the same y-faces: "beyond y = 1.3" is one label for both,
    so avoiding them costs 6 labels, not 8, and the point between them is still allowed."""
    lo, hi = np.array([0, 0, 0.0]), np.array([10, 10, 3.0])
    row = Region.convex(Polytope.box([1, 1, 0], [1.3, 1.3, 3])).union(
        Region.convex(Polytope.box([3, 1, 0], [3.3, 1.3, 3])))
    prob = pulp.LpProblem("row", pulp.LpMinimize)
    pos = [[prob.add_variable(f"p{i}", v, v) for i, v in enumerate((2.0, 1.15, 1.0))]]
    enc = FormulaEncoder(prob, pos, [(lo, hi)], {"P": row}, {}, epsilon=1e-3,
                         workspace=(lo, hi))
    enc.require(F(Op.NOT, F(Op.IN, region="P")), 0)
    assert enc.counts.binaries == 6
    prob += pulp.lpSum([])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(pulp.PULP_CBC_CMD(msg=0))
    assert prob.status == pulp.LpStatusOptimal


# On a 0.05 m grid: a tie is then exact, where the LP's 1e-7 tolerance and the intervals'
# 1e-9 agree (off the grid they may differ within those tolerances, as two LP solvers would)
_coord = st.integers(0, 80).map(lambda i: i / 20)
_box = st.tuples(st.lists(_coord, min_size=2, max_size=2),
                 st.lists(_coord, min_size=2, max_size=2))


@settings(max_examples=150, deadline=None)
@given(_box, _box, st.integers(0, 20).map(lambda i: i / 20),
       st.integers(0, 40).map(lambda i: i / 20))
def test_the_box_shortcuts_agree_with_the_lps(p, q, margin, step):
    """Boxes are decided by interval arithmetic, other polytopes by an LP: the two must give
    the same answers. A box written with one slanted face (a redundant one, far away) takes
    the LP path with the same set."""
    from mtlc import geometry

    def boxes(b):
        lo, hi = np.minimum(*b), np.maximum(*b)
        P = Polytope.box(lo, hi)
        slant = np.array([[1.0, 1.0]]) / np.sqrt(2)
        return P, Polytope(np.vstack([P.A, slant]), np.concatenate([P.b, [100.0]]))

    (P, P_lp), (Q, Q_lp) = boxes(p), boxes(q)
    assert geometry._axis_box(P_lp.A, P_lp.b) is None
    fast = cells_apart(P, Q, np.array([step, step]), WS2, margin)
    slow = cells_apart(P_lp, Q_lp, np.array([step, step]), WS2, margin)
    assert fast == slow
    A, b = np.vstack([P.A, Q.A]), np.concatenate([P.b, Q.b]) - margin
    A_lp, b_lp = np.vstack([P_lp.A, Q_lp.A]), np.concatenate([P_lp.b, Q_lp.b]) - margin
    assert geometry._nonempty(A, b, WS2) == geometry._nonempty(A_lp, b_lp, WS2)
    lo, hi = P.bounding_box(WS2)
    lo_lp, hi_lp = P_lp.bounding_box(WS2)
    np.testing.assert_allclose(lo, lo_lp, atol=1e-7)
    np.testing.assert_allclose(hi, hi_lp, atol=1e-7)
    wlo, whi = np.minimum(*q), np.maximum(*q)  # the box the depth is asked over
    assert geometry.depth(P, wlo, whi) == pytest.approx(geometry.depth(P_lp, wlo, whi), abs=1e-7)
    half = Polytope(P.A[:1], P.b[:1])  # one face only: the tent has one side
    half_lp = Polytope(np.vstack([half.A, P_lp.A[-1:]]), np.r_[half.b, P_lp.b[-1]])
    assert geometry.depth(half, wlo, whi) == pytest.approx(geometry.depth(half_lp, wlo, whi),
                                                           abs=1e-7)


_face = st.tuples(st.integers(0, 1), st.sampled_from([1.0, -1.0]), _coord)


@settings(max_examples=150, deadline=None)
@given(st.lists(_face, min_size=1, max_size=8))
def test_a_box_is_simplified_as_the_lps_simplify_it(faces):
    """Chebyshev radius and redundant rows of a box (repeated and looser faces included) by
    interval arithmetic, and by the LPs on the same set with one far slanted face added
    (redundant: a loose outer box comes first)."""
    outer = [(axis, sign, 50.0) for axis in (0, 1) for sign in (1.0, -1.0)]
    A = np.array([np.eye(2)[axis] * sign for axis, sign, _ in outer + faces])
    b = np.array([sign * v if abs(v) < 50 else v for _, sign, v in outer + faces])
    P = Polytope(A, b)
    slant = np.array([[1.0, 1.0]]) / np.sqrt(2)
    P_lp = Polytope(np.vstack([A, slant]), np.concatenate([b, [100.0]]))
    r, _ = P.chebyshev(WS2)
    r_lp, _ = P_lp.chebyshev(WS2)
    assert r == pytest.approx(r_lp, abs=1e-7)
    if r > 1e-7:
        kept, kept_lp = P.without_redundant(), P_lp.without_redundant()
        np.testing.assert_array_equal(kept.A, kept_lp.A)
        np.testing.assert_allclose(kept.b, kept_lp.b, atol=1e-12)
