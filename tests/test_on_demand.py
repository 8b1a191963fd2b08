"""Regions on demand (Composer.search): an effort sub-task is solved first without the
obstacles and `always not in R` conjuncts it keeps out of, and each comes back when a plan
enters it. The optimum is the whole MILP's, and what the optimum never comes near costs
no labels."""

import dataclasses

import numpy as np
import pytest

from mtlc.checker import check, load
from mtlc.compose import Composer
from mtlc.config import SEARCH
from mtlc.geometry import Polytope, Region
from mtlc.memo import Memo
from mtlc.objectives import Effort
from mtlc.errors import MtlcError, Source
from mtlc.parser import parse
from mtlc.problem import SubtaskProblem, _unkept
from mtlc.solver import cost_tolerance
from mtlc.verify import verify_plan

from conftest import MISSIONS

OFF = dataclasses.replace(SEARCH["highs"], regions_on_demand=False)


def load_text(text: str, name: str):
    return check(parse(text, name), Source(name, text))


def _solve(mission, config=None):
    c = Composer(mission, solver="highs", pipeline=False, config=config)
    plan = c.plan()
    assert all(ch.ok for ch in verify_plan(plan)), [ch for ch in verify_plan(plan) if not ch.ok]
    return c, plan.vehicles[0].subpaths[-1]


def _same_optimum(sp, whole):
    tol = cost_tolerance(whole.milp.prob, SEARCH["highs"].input_resolution)
    assert whole.result.status.value == "optimal" and sp.result.status.value == "optimal"
    assert sp.result.objective == pytest.approx(whole.result.objective, abs=tol)


def test_an_obstacle_the_plan_enters_comes_back_and_the_optimum_is_the_whole_one(monkeypatch):
    # the obstacle lies in the straight way, so the search would keep it from the start;
    # here it is left out, and the first plan flies through it
    monkeypatch.setattr(SubtaskProblem, "in_the_way", lambda self: frozenset())
    m = load(MISSIONS / "reach_avoid.mtl")
    c, sp = _solve(m)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    dropped = c.on_demand(problem, Effort())
    # the obstacle is both declared and a conjunct of the formula: two items, both dropped
    assert dropped == {("obstacle", "obstacle"), ("conjunct", 1, "obstacle")}
    alone = Effort().solve(problem.relaxed(dropped=dropped), c.solver)
    assert problem.relaxed(dropped=dropped).broken_avoid(alone.milp.states())
    whole = Effort().solve(problem, c.solver)
    _same_optimum(sp, whole)
    assert sp.result.objective > alone.result.objective  # going around costs effort


def test_an_obstacle_the_optimum_never_nears_costs_no_labels():
    text = (MISSIONS / "reach_avoid.mtl").read_text().replace(
        "obstacle obstacle", "region rock = box [8.5, 9.5] x [1, 2]\nobstacle obstacle, rock")
    m = load_text(text, "rock.mtl")
    c, sp = _solve(m)
    _, off = _solve(m, OFF)
    v = m.vehicles[0]
    whole = Effort().solve(c.problem(v, 0, v.x0, 0, {}), c.solver)
    _same_optimum(sp, whole)
    assert sp.binaries < off.binaries == whole.milp.binaries
    assert sp.result.objective == pytest.approx(off.result.objective,
                                                abs=cost_tolerance(whole.milp.prob, 1e-7))


def test_an_unneeded_always_not_in_is_left_out_and_checked():
    text = (MISSIONS / "reach_avoid.mtl").read_text().replace(
        "in goal and always not in obstacle",
        "in goal and always not in obstacle and always [0, 4 s] not (in rock or in rock2)"
    ).replace("obstacle obstacle", "region rock = box [0, 1] x [9, 10]\n"
              "region rock2 = box [9, 10] x [0, 1]\nobstacle obstacle")
    m = load_text(text, "rocks.mtl")
    c, sp = _solve(m)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    items = {key: (lo, hi) for key, _, lo, hi in problem.avoid_items()}
    assert items[("conjunct", 2, "rock")] == items[("conjunct", 2, "rock2")] == (0, 8)
    _same_optimum(sp, Effort().solve(problem, c.solver))


@pytest.mark.parametrize("segments, broken", [("safe", True), ("samples", False)])
def test_a_segment_that_cuts_a_corner_is_entering(segments, broken):
    box = Region.convex(Polytope.box(np.array([3.0, 4.0]), np.array([5.0, 6.0])))
    bounds = Polytope.box(np.zeros(2), np.full(2, 10.0))
    groups = Memo().outside_cells(box, bounds, 1e-3)
    # both samples outside, by 5 cm, on two different faces: the chord crosses the corner
    pos = np.array([[2.95, 5.5], [3.5, 6.05]])
    chord = np.zeros(2) if segments == "safe" else None
    assert (_unkept(groups, pos, 0, 1, 1e-3, chord) == [0]) is broken  # its segment from 0
    assert _unkept(groups, pos[:1], 0, 0, 1e-3, chord) == []
    assert _unkept(groups, np.array([[4.0, 5.0]]), 0, 0, 1e-3, chord) == [0]


def test_what_lies_in_the_straight_way_to_the_goal_is_kept_from_the_start():
    m = load(MISSIONS / "rescue.mtl")
    c = Composer(m, solver="highs", pipeline=False)
    q1 = m.vehicles[0]
    # q1/AC flies to C in front of the wall, q1/CF through it (from C's centre)
    ac = c.problem(q1, 1, np.array([2.5, 3.0, 1.5] + [0.0] * 9), 25, {})
    cf = c.problem(q1, 2, np.array([3.9, 4.2, 1.5] + [0.0] * 9), 50, {})
    assert ac.in_the_way() == frozenset()
    assert cf.in_the_way() == {("obstacle", "O"), ("conjunct", 1, "O")}
    assert c.on_demand(cf, Effort()) == frozenset()


def test_each_goal_of_a_choice_has_its_straight_way():
    """`eventually (in goal1 or in goal2)`: the obstacles in the straight way to either goal
    are kept from the start (stlpy's NarrowPassage: obstacle1 lies towards goal1, obstacle3
    towards goal2, the other two in neither), not found one round at a time."""
    m = load(MISSIONS / "stlpy" / "narrow_passage.mtl")
    c = Composer(m, solver="highs", pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    assert {r for (_, _, r) in problem.in_the_way()} == {"obstacle1", "obstacle3"}

def test_segment_meets():
    from mtlc.geometry import segment_meets
    P = Polytope.box(np.array([3.0, 4.0]), np.array([5.0, 6.0]))
    assert segment_meets(P, [2, 5], [6, 5])          # straight through
    assert segment_meets(P, [4, 5], [4, 5])          # a point inside
    assert not segment_meets(P, [2, 2], [6, 3.9])    # below it
    assert not segment_meets(P, [2, 7], [2.9, 3])    # beside it
    assert segment_meets(P, [2, 3], [3.5, 4.5])      # ends inside


class StopsFirst:
    """HiGHS, but its first answer is reported as stopped at the time limit, unproven."""

    def __init__(self):
        from mtlc.solver import make_solver
        self.real = make_solver("highs", time_limit=30)
        self.name, self.config, self.settings = self.real.name, self.real.config, self.real.settings
        self.time_limit, self.gap, self.calls = 30, None, []

    def require(self):
        self.real.require()

    def crossing(self):
        return self  # (the race's relief is not what these test)

    def limited(self, seconds):
        return self

    def solve(self, prob, search="effort", time_limit=None, warm_start=False):
        from mtlc.solver import Status
        res = self.real.solve(prob, search, time_limit, warm_start)
        if not self.calls:
            res = dataclasses.replace(res, status=Status.FEASIBLE, bound=0.0)
        self.calls.append((prob.numVariables(), res))
        return res


def test_a_clean_plan_stopped_unproven_leaves_the_rest_of_the_time_to_the_whole_milp():
    # (the whole MILP starts from that plan: its completion is HiGHS's own run, not a call)
    text = (MISSIONS / "reach_avoid.mtl").read_text().replace(
        "obstacle obstacle", "region rock = box [8.5, 9.5] x [1, 2]\nobstacle obstacle, rock")
    solver = StopsFirst()
    plan = Composer(load_text(text, "rock.mtl"), solver=solver, pipeline=False).plan()
    (first_vars, first), (whole_vars, whole) = solver.calls
    assert first_vars < whole_vars  # the rock was left out of the first, kept in the whole
    sp = plan.vehicles[0].subpaths[0]
    assert sp.result.status.value == "optimal"  # the whole MILP proved it
    assert sp.result.objective <= first.objective + 1e-9
    # both MILPs' seconds count, and the completion of the start the whole one had
    assert sp.result.seconds >= first.seconds + whole.seconds


class Limits:
    """HiGHS, recording the time limit each solve was given."""

    def __init__(self, limit=None, calls=None, config=None):
        from mtlc.solver import make_solver
        self.real = make_solver("highs", time_limit=limit, config=config)
        self.name, self.config, self.settings = self.real.name, self.real.config, self.real.settings
        self.time_limit, self.gap = limit, None
        self.calls = [] if calls is None else calls

    def require(self):
        self.real.require()

    def crossing(self):
        return self  # (the race's relief is not what these test)

    def limited(self, seconds):
        return Limits(seconds, self.calls, self.config)

    def solve(self, prob, search="effort", time_limit=None, warm_start=False):
        self.calls.append((prob.numVariables(), self.time_limit))
        return self.real.solve(prob, search, time_limit, warm_start)


def test_once_everything_is_back_the_whole_milp_gets_all_the_time_left(monkeypatch):
    """The first plan enters the obstacle left out; with it back nothing is left out, so
    the next MILP is the sub-task's whole one: solved once, with what is left of the
    limit, not within the rounds' share (then again from scratch). Under a short limit
    that share was too little for missions/inspect.mtl's crossing to find any plan."""
    monkeypatch.setattr(SubtaskProblem, "in_the_way", lambda self: frozenset())
    # (the steps it entered at and their neighbours: here every step of its span)
    solver = Limits(30.0, config=dataclasses.replace(SEARCH["highs"], avoid_reach=1000))
    plan = Composer(load(MISSIONS / "reach_avoid.mtl"), solver=solver, pipeline=False).plan()
    # (the first MILP's plan may come from its witness start, without a call)
    whole_vars = max(n for n, _ in solver.calls)
    (whole_limit,) = [limit for n, limit in solver.calls if n == whole_vars]
    assert SEARCH["highs"].separation_share * 30.0 < whole_limit <= 30.0
    assert plan.vehicles[0].subpaths[0].result.status.value == "optimal"


def test_an_obstacle_entered_comes_back_at_the_steps_it_was_entered_at(monkeypatch):
    """Left out and entered, an obstacle is kept out of at the steps the plan entered it
    and their neighbours (`avoid_reach`), not at every step of the window: the MILP that
    proves the optimum is smaller than the whole one, and its optimum is the whole one's."""
    monkeypatch.setattr(SubtaskProblem, "in_the_way", lambda self: frozenset())
    m = load(MISSIONS / "reach_avoid.mtl")
    solver = Limits(30.0)
    c = Composer(m, solver=solver, pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    whole = Effort().solve(problem, c.solver)
    solver.calls.clear()
    out = c.search(problem, Effort())
    assert out.result.status.value == "optimal"  # (the first plan may need no call)
    assert max(n for n, _ in solver.calls) < whole.milp.prob.numVariables()
    tol = cost_tolerance(whole.milp.prob, SEARCH["highs"].input_resolution)
    assert out.result.objective == pytest.approx(whole.result.objective, abs=tol)
    # and the plan keeps out of it at every step all the same
    assert not problem.relaxed(dropped=c.on_demand(problem, Effort())).broken_avoid(
        out.milp.states())


def test_a_plan_through_an_obstacle_brings_it_back_whole_and_one_cutting_its_corner_not():
    """`SubtaskProblem.crossed`: in on one side, out on the opposite one, the plan could
    cross at any other step as well, so the region comes back at every step; a corner cut
    (in and out by faces that meet) only at the steps it was entered at."""
    m = load(MISSIONS / "reach_avoid.mtl")  # obstacle [3, 5] x [4, 6]
    c = Composer(m, solver="highs", pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    key = ("obstacle", "obstacle")
    problem = problem.relaxed(dropped=frozenset({key}))
    nx = problem.vehicle.modes[problem.task.mode].dynamics.n

    (_, _, lo, hi), = [item for item in problem.avoid_items() if item[0] == key]

    def states(*points):  # the window's states: the points, then at rest at the last
        out = np.zeros((hi + 1, nx))
        out[:, :2] = points[-1]
        out[:len(points), :2] = points
        return out

    through = states((2.0, 5.0), (4.0, 5.0), (6.0, 5.0))  # west face to east face
    corner = states((2.9, 5.5), (3.2, 5.8), (3.5, 6.1))  # west face to north face
    # (segments safe: a step whose segment to the next enters counts as well)
    assert problem.broken_avoid(through) == {key: [0, 1]}
    assert problem.crossed(key, through, [0, 1])
    assert problem.broken_avoid(corner) == {key: [0, 1]}
    assert not problem.crossed(key, corner, [0, 1])


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacle=st.tuples(st.floats(2, 6), st.floats(2, 6), st.floats(0.5, 3), st.floats(0.5, 3)),
       goal=st.tuples(st.floats(6, 9), st.floats(6, 9)), start=st.tuples(st.floats(0.5, 2),
                                                                           st.floats(0.5, 2)),
       zone=st.tuples(st.floats(0, 8), st.floats(0, 8), st.sampled_from([0, 3, 5, 8])),
       deadline=st.sampled_from([10, 15, 20]))
def test_on_demand_finds_the_whole_milps_optimum_on_missions_it_was_not_written_for(
        obstacle, goal, start, zone, deadline):
    """Random reach-avoid missions (a box obstacle, a no-fly zone for the first seconds or
    none, a goal): the search with regions on demand (whole, per step, crossed) proves the
    same optimum as the whole MILP, or both say there is none."""
    (ox, oy, w, h), (gx, gy), (sx, sy), (fx, fy, closed) = obstacle, goal, start, zone
    nofly = f" and always [0, {closed} s] not in zone" if closed else ""
    m = load_text(f"""workspace [0, 10] x [0, 10]
timestep 0.5 s
region obstacle = box [{ox:.2f}, {ox + w:.2f}] x [{oy:.2f}, {oy + h:.2f}]
region zone = box [{fx:.2f}, {fx + 1.5:.2f}] x [{fy:.2f}, {fy + 1.5:.2f}]
region goal = box [{gx:.2f}, {gx + 0.8:.2f}] x [{gy:.2f}, {gy + 0.8:.2f}]
obstacle obstacle
model di = double_integrator {{ max_accel 0.5 m/s^2  max_speed 1.5 m/s }}
vehicle r : di {{ start ({sx:.2f}, {sy:.2f})
  task go : move {{ eventually [0, {deadline} s] in goal{nofly} }} }}
""", "random.mtl")
    outcomes = []
    for config in (None, OFF):
        try:
            plan = Composer(m, solver="highs", pipeline=False, config=config).plan()
        except MtlcError as e:
            outcomes.append(type(e).__name__)
            continue
        sp = plan.vehicles[0].subpaths[0]
        assert all(ch.ok for ch in verify_plan(plan))
        outcomes.append((sp.result.status.value, sp.result.objective))
    on, off = outcomes
    if isinstance(on, str) or isinstance(off, str):
        assert on == off
        return
    assert on[0] == off[0] == "optimal"
    assert on[1] == pytest.approx(off[1], abs=1e-4)  # (costs of 1-5; tolerances below it)
