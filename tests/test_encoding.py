"""The encodings against the semantics.

For a fixed trajectory, the MILP's indicator of a formula must be forced to the monitor's
verdict: ``K = 1`` feasible iff the formula holds, ``K = 0`` feasible iff it does not. The
positions are fixed through variable bounds while the encoder is told only the workspace
box, so every atom really is encoded (nothing is decided by reachability).
"""

import itertools
import warnings

import numpy as np
import pulp
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtlc import monitor
from mtlc.encode import BOTH, ENCODERS, FormulaEncoder
from mtlc.geometry import Polytope, Region
from mtlc.model import F, Formula, Op

WS = Polytope.box([0, 0], [4, 4])
LO, HI = np.zeros(2), np.full(2, 4.0)


def box(lo, hi):
    return Region.convex(Polytope.box(lo, hi))


REGIONS = {
    "R1": box([1, 1], [2, 2]).simplified(WS),
    "R2": box([0, 0], [3, 3]).difference(box([1, 0.5], [2, 2.5])).simplified(WS),  # a ring
    "R3": box([0, 0], [1, 1]).union(box([2.5, 2.5], [4, 4])).simplified(WS),  # two boxes
}
# grid points never within epsilon of a face (faces sit at multiples of 0.5)
GRID = [0.25, 0.75, 1.25, 1.5, 1.75, 2.25, 2.75, 3.25, 3.75]
IN_R1, OUT_R1 = (1.5, 1.5), (3.25, 0.25)


def solve_feasible(prob, solver):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmd = pulp.PULP_CBC_CMD(msg=0) if solver == "cbc" else pulp.HiGHS(msg=0)
        prob.solve(cmd)
    return prob.status == pulp.LpStatusOptimal


def fixed_encoder(name: str, positions, encoding: str, others=None):
    """A MILP whose positions are fixed at ``positions``, and its formula encoder."""
    prob = pulp.LpProblem(name, pulp.LpMinimize)
    pos = [[prob.add_variable(f"p{k}_{i}", float(p[i]), float(p[i])) for i in range(2)]
           for k, p in enumerate(positions)]
    return prob, ENCODERS[encoding](prob, pos, [(LO, HI)] * len(positions), REGIONS,
                                    others or {}, epsilon=1e-3)


def milp_verdicts(f: Formula, positions, encoding: str, others=None, solver="cbc"):
    """(K = 1 feasible, K = 0 feasible) for the formula at step 0 of the fixed trajectory."""
    out = []
    for value in (1, 0):
        prob, enc = fixed_encoder("truth", positions, encoding, others)
        K = enc.indicator(f, 0, BOTH)
        if isinstance(K, int):
            out.append(K == value)
            continue
        prob += K == value
        prob += pulp.lpSum([])  # objective: feasibility only
        out.append(solve_feasible(prob, solver))
    return tuple(out)


def milp_required(f: Formula, positions, encoding: str, others=None, solver="highs") -> bool:
    """Whether the MILP with ``f`` required at step 0 (as a sub-task's formula is: its
    indicators needed positively only, polarity +1) has the fixed trajectory."""
    prob, enc = fixed_encoder("required", positions, encoding, others)
    enc.require(f, 0)
    if enc.infeasible_reasons:
        return False
    prob += pulp.lpSum([])
    return solve_feasible(prob, solver)


def trace(positions, others=None):
    return monitor.Trace(positions, {n: [(p.A, p.b) for p in r.pieces] for n, r in REGIONS.items()},
                         others)


def reference(f: Formula, positions, others=None) -> bool:
    """Brute force, bottom-up: the satisfaction set of every subformula as a boolean array
    over all steps (a different algorithm from the monitor's recursion)."""
    N = len(positions) - 1
    P = np.asarray(positions, float)

    def sat(g) -> np.ndarray:
        if g.op is Op.TRUE:
            return np.ones(N + 1, bool)
        if g.op is Op.FALSE:
            return np.zeros(N + 1, bool)
        if g.op is Op.IN:
            pts = P if g.vehicle is None else np.asarray(others[g.vehicle])
            return np.array([any(np.all(p.A @ q <= p.b + 1e-9) for p in REGIONS[g.region].pieces)
                             for q in pts])
        a = [sat(x) for x in g.args]
        if g.op is Op.NOT:
            return ~a[0]
        if g.op is Op.AND:
            return a[0] & a[1]
        if g.op is Op.OR:
            return a[0] | a[1]
        if g.op is Op.IMPLIES:
            return ~a[0] | a[1]
        if g.op is Op.NEXT:
            return np.r_[a[0][1:], False]
        out = np.zeros(N + 1, bool)
        for t in range(N + 1):
            hi = N if g.hi is None else min(t + g.hi, N)
            js = range(t + g.lo, hi + 1)
            if g.op is Op.EVENTUALLY:
                out[t] = any(a[0][j] for j in js)
            elif g.op is Op.ALWAYS:
                out[t] = all(a[0][j] for j in js)
            else:
                out[t] = any(a[1][j] and all(a[0][t:j]) for j in js)
        return out

    return bool(sat(f)[0])


def check(f, positions, encoding, others=None, solver="highs"):
    """The MILP's verdicts at step 0 agree with the monitor's and the reference's. HiGHS by
    default: in-process, it settles these tiny MILPs in a third of the time of a CBC run."""
    expected = monitor.holds(f, trace(positions, others))
    assert reference(f, positions, others) == expected, "monitor disagrees with the reference"
    assert milp_verdicts(f, positions, encoding, others, solver) == (expected, not expected)
    assert milp_required(f, positions, encoding, others, solver) == expected, "required"


ENCODINGS = ["fast", "paper"]
inR = lambda r="R1": F(Op.IN, region=r)  # noqa: E731


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("name,make", [
    ("in", lambda: inR()), ("not", lambda: F(Op.NOT, inR())),
    ("and", lambda: F(Op.AND, inR(), inR("R2"))), ("or", lambda: F(Op.OR, inR(), inR("R3"))),
    ("implies", lambda: F(Op.IMPLIES, inR(), inR("R2"))), ("next", lambda: F(Op.NEXT, inR())),
    ("eventually", lambda: Formula(Op.EVENTUALLY, (inR(),), lo=1, hi=2)),
    ("always", lambda: Formula(Op.ALWAYS, (inR(),), lo=0, hi=2)),
    ("always-unbounded", lambda: Formula(Op.ALWAYS, (inR(),), lo=1, hi=None)),
    ("not-diff", lambda: F(Op.NOT, inR("R2"))), ("not-union", lambda: F(Op.NOT, inR("R3"))),
])
def test_truth_table(encoding, name, make):
    """Every in/out sequence of length 3 for R1 (with R2/R3 along), both values."""
    f = make()
    for bits in itertools.product([0, 1], repeat=3):
        positions = [IN_R1 if b else OUT_R1 for b in bits]
        check(f, positions, encoding)
    # and the non-convex regions on their own points
    for pts in itertools.product([(0.25, 0.25), (1.5, 0.25), (1.5, 1.5), (3.25, 3.25)], repeat=2):
        check(f, list(pts) + [pts[0]], encoding)


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("lo,hi", [(0, 0), (0, 2), (1, 1), (2, 2), (0, None), (1, None)],
                         ids=["t1=t2=0", "t1=0", "t1=t2", "last-step", "unbounded", "t1=1-unbounded"])
def test_until_corner_cases(encoding, lo, hi):
    """left until right over every (left, right) pattern of three steps: t1 = 0, t1 = t2,
    and an interval ending at the last step of the horizon."""
    f = Formula(Op.UNTIL, (inR("R2"), inR("R3")), lo=lo, hi=hi)
    # R2 only, R3 only, both (none exists: R2 and R3 overlap at (0.25, 0.25)), neither
    pts = {(1, 0): (2.75, 0.25), (0, 1): (3.25, 3.25), (1, 1): (0.25, 0.25), (0, 0): (1.5, 1.5)}
    for pattern in itertools.product(pts, repeat=3):
        check(f, [pts[p] for p in pattern], encoding)


def test_until_other_vehicle_is_data():
    """`always in R1 until not q1 in R1`: the other vehicle's atom is a known constant."""
    f = Formula(Op.UNTIL, (Formula(Op.ALWAYS, (inR(),)), F(Op.NOT, F(Op.IN, region="R1", vehicle="q1"))))
    for q1 in itertools.product([IN_R1, OUT_R1], repeat=3):
        for me in itertools.product([IN_R1, OUT_R1], repeat=3):
            for enc in ENCODINGS:
                check(f, list(me), enc, {"q1": np.array(q1)})


atoms = st.sampled_from(["R1", "R2", "R3"]).map(lambda r: F(Op.IN, region=r))
consts = st.sampled_from([F(Op.TRUE), F(Op.FALSE)])
lohi = st.tuples(st.integers(0, 3), st.one_of(st.none(), st.integers(0, 3))).map(
    lambda p: (p[0], None if p[1] is None else p[0] + p[1]))


def _temporal(op, n):
    return st.builds(lambda a, iv: Formula(op, (a,), lo=iv[0], hi=iv[1]), n, lohi)


def _formulas(leaves):
    return st.recursive(leaves, lambda n: st.one_of(
        n.map(lambda a: F(Op.NOT, a)), n.map(lambda a: F(Op.NEXT, a)),
        st.builds(lambda a, b: F(Op.AND, a, b), n, n), st.builds(lambda a, b: F(Op.OR, a, b), n, n),
        st.builds(lambda a, b: F(Op.IMPLIES, a, b), n, n),
        _temporal(Op.EVENTUALLY, n), _temporal(Op.ALWAYS, n),
        st.builds(lambda a, b, iv: Formula(Op.UNTIL, (a, b), lo=iv[0], hi=iv[1]), n, n, lohi)),
        max_leaves=6)


formulas = _formulas(st.one_of(atoms, consts))
# with atoms about another vehicle, q1, whose positions are known data
with_others = _formulas(st.one_of(atoms, consts, st.sampled_from(
    [F(Op.IN, region=r, vehicle="q1") for r in ("R1", "R2")])))


def depth(f):
    return 1 + max((depth(a) for a in f.args), default=0)


trajectories = st.integers(1, 5).flatmap(
    lambda n: st.lists(st.tuples(st.sampled_from(GRID), st.sampled_from(GRID)), min_size=n, max_size=n))
q1_trajectories = st.lists(st.tuples(st.sampled_from(GRID), st.sampled_from(GRID)),
                           min_size=5, max_size=5)  # cut to the vehicle's length


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas.filter(lambda f: depth(f) <= 4), trajectories, st.sampled_from(ENCODINGS))
def test_random_formulas_milp_equals_monitor(f, positions, encoding):
    check(f, positions, encoding, solver="highs")


@settings(max_examples=300, deadline=None)
@given(formulas, trajectories)
def test_monitor_equals_reference(f, positions):
    assert monitor.holds(f, trace(positions)) == reference(f, positions)


@settings(max_examples=200, deadline=None)
@given(formulas, trajectories)
def test_robustness_sign_agrees_with_verdict(f, positions):
    v = monitor.evaluate(f, trace(positions))
    if v.robustness > 1e-6:
        assert v.holds
    if v.robustness < -1e-6:
        assert not v.holds


def milp_robustness(f: Formula, positions, solver="highs", others=None):
    """max rho such that f holds with every atom met by rho (fixed trajectory), or None."""
    prob = pulp.LpProblem("rho", pulp.LpMaximize)
    pos = [[prob.add_variable(f"p{k}_{i}", float(p[i]), float(p[i])) for i in range(2)]
           for k, p in enumerate(positions)]
    enc = FormulaEncoder(prob, pos, [(LO, HI)] * len(positions), REGIONS, others or {},
                         epsilon=1e-3)
    rho = prob.add_variable("rho", 1e-3, 2.0)
    enc.set_margin(rho, 2.0)
    enc.require(f, 0)
    prob.setObjective(rho)
    return float(rho.value()) if solve_feasible(prob, solver) else None


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas.filter(lambda f: depth(f) <= 4), trajectories)
def test_random_formulas_milp_robustness_equals_monitor(f, positions):
    """The robustness objective's rho is the monitor's robustness (capped at the variable's
    bound; below epsilon the formula counts as not robustly satisfiable)."""
    expected = monitor.robustness(f, trace(positions))
    got = milp_robustness(f, positions)
    if expected < 1e-3 - 1e-9:
        assert got is None
    else:
        # HiGHS keeps rows to within 1e-6, so rho may pass the exact value by that
        assert got == pytest.approx(min(expected, 2.0), abs=1e-5)


@settings(max_examples=300, deadline=None)
@given(with_others, trajectories, q1_trajectories)
def test_robustness_bound_is_an_upper_bound(f, positions, q1):
    """The bound mtlc puts on the rho variable never cuts a trajectory off, whatever the
    formula says about another vehicle's known positions."""
    from mtlc.bound import robustness_bound
    from mtlc.model import Mission, Settings

    mission = Mission("t", 1.0, LO, HI, REGIONS, (), (), (), Settings())
    others = {"q1": q1[:len(positions)]}
    N = len(positions) - 1
    assert (monitor.robustness(f, trace(positions, others))
            <= robustness_bound(f, mission, N, others) + 1e-9)


@settings(max_examples=150, deadline=None)
@given(with_others, trajectories, q1_trajectories, st.data())
def test_robustness_bound_over_boxes_is_an_upper_bound(f, positions, q1, data):
    """On boxes around the trajectory (a point at step 0, as the reachable boxes from a
    start state are) the bound still cuts no trajectory off, and is no looser than the
    bound over the workspace."""
    from mtlc.bound import robustness_bound
    from mtlc.model import Mission, Settings

    mission = Mission("t", 1.0, LO, HI, REGIONS, (), (), (), Settings())
    others = {"q1": q1[:len(positions)]}
    N = len(positions) - 1
    grow = st.floats(0, 2)
    boxes = [(np.asarray(p, float), np.asarray(p, float)) if k == 0 else
             (np.maximum(LO, np.asarray(p) - [data.draw(grow), data.draw(grow)]),
              np.minimum(HI, np.asarray(p) + [data.draw(grow), data.draw(grow)]))
             for k, p in enumerate(positions)]
    tight = robustness_bound(f, mission, N, others, boxes=boxes)
    assert monitor.robustness(f, trace(positions, others)) <= tight + 1e-9
    assert tight <= robustness_bound(f, mission, N, others) + 1e-9


def test_robustness_bound_counts_the_start_and_the_obstacles():
    """stlpy's NarrowPassage starts 0.4 m below obstacle1, which its formula says to keep
    out of at every step: no plan is more robust than that, though the goals are 0.5 m
    deep. An obstacle of the mission bounds rho the same way."""
    import dataclasses

    from conftest import MISSIONS
    from mtlc.checker import load
    from mtlc.compose import Composer

    m = load(MISSIONS / "stlpy" / "narrow_passage.mtl")
    v = m.vehicles[0]
    assert Composer(m).problem(v, 0, v.x0, 0, {}).robustness_bound() == pytest.approx(0.4)
    # only the goals in the formula, obstacle1 an obstacle of the mission, 0.2 m above
    task = v.tasks[0]
    goals = dataclasses.replace(task, formula=task.formula.args[0])
    start = dataclasses.replace(v, x0=np.array([3.0, 3.8, 0.0, 0.0]), tasks=(goals,))
    m2 = dataclasses.replace(m, vehicles=(start,), obstacles=("obstacle1",))
    assert Composer(m2).problem(start, 0, start.x0, 0, {}).robustness_bound() == pytest.approx(0.2)
    m3 = dataclasses.replace(m2, obstacles=())
    assert Composer(m3).problem(start, 0, start.x0, 0, {}).robustness_bound() == pytest.approx(0.5)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(with_others.filter(lambda f: depth(f) <= 4), trajectories, q1_trajectories)
def test_random_formulas_with_another_vehicle_milp_robustness_equals_monitor(f, positions, q1):
    """Another vehicle's atoms count with their known robustness (swap.mtl's `in right
    until not a in left` promised 0.5 m where the monitor measured 0.375 m before)."""
    others = {"q1": q1[:len(positions)]}
    expected = monitor.robustness(f, trace(positions, others))
    got = milp_robustness(f, positions, others=others)
    if expected < 1e-3 - 1e-9:
        assert got is None
    else:
        assert got == pytest.approx(min(expected, 2.0), abs=1e-5)


def test_robustness_bound_of_the_rescue_sub_tasks():
    """Depths of the regions each formula must enter: A' is 0.4 m tall, F' 0.3 m, C and H1
    0.8 m wide; `always not in O` adds no bound."""
    from conftest import MISSIONS
    from mtlc.checker import load
    from mtlc.bound import robustness_bound

    m = load(MISSIONS / "rescue.mtl")
    got = {t.name: robustness_bound(t.formula, m, t.horizon) for t in m.vehicles[0].tasks}
    want = {"AA'": 0.2, "AC": 0.4, "CF": 0.4, "FF'": 0.15, "FH1": 0.4, "H1H1'": 0.4}
    assert got == pytest.approx(want, abs=1e-9)
    # q2 hovers in D until q1 leaves C: with q1 in C at the start, D's depth bounds it
    q2 = m.vehicles[1]
    d = next(t for t in q2.tasks if t.name == "D")
    inside_c = [[3.9, 4.2, 1.5]] * 10 + [[5.0, 5.0, 1.5]] * (d.horizon + 1 - 10)
    assert robustness_bound(d.formula, m, d.horizon, {"q1": inside_c}) == pytest.approx(0.4)
    assert robustness_bound(d.formula, m, d.horizon, {}) == np.inf  # q1 unknown: no bound
