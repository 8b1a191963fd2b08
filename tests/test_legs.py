"""A tour's first plan from its legs (mtlc.legs, Composer.tour_start): one leg per region
to reach, end to end a plan of the tour that its MILP starts from."""

import dataclasses
import time

import numpy as np
import pytest

from mtlc.compose import Composer
from mtlc.config import SEARCH
from mtlc.legs import legs, sequence, tour
from mtlc.objectives import Effort
from mtlc.solver import HiGHS, SolveResult, SolveSettings, Status
from mtlc.verify import verify_plan

from conftest import mission

TOUR = """
workspace [0, 10] x [0, 10]
timestep 1 s
region A = box [7, 8] x [1, 2]
region B = box [7, 8] x [7, 8]
region C = box [1, 2] x [7, 8]
region rock = box [4, 5] x [4, 5]
obstacle rock
model di = double_integrator { max_accel 1 m/s^2  max_speed 3 m/s }
vehicle r : di {
    start (1, 1)
    task go : move { eventually [0, 12 s] in C and eventually [0, 12 s] in A
                     and eventually [0, 12 s] in B and always not in rock }
}
"""


def test_a_tour_is_its_visits_and_its_always_conjuncts():
    task = mission(TOUR).vehicles[0].tasks[0]
    visits, always = tour(task)
    assert [v.region for v in visits] == ["C", "A", "B"]
    assert all((v.lo, v.hi) == (0, 12) for v in visits)
    assert len(always) == 1
    one = dataclasses.replace(task, formula=task.formula.args[0].args[0])  # C and A
    assert tour(one) is not None
    lone = TOUR.replace("eventually [0, 12 s] in C and ", "").replace(
        "and eventually [0, 12 s] in B ", "")
    assert tour(mission(lone).vehicles[0].tasks[0]) is None  # one visit: no tour
    until = TOUR.replace("always not in rock", "(not in rock until [0, 12 s] in B)")
    assert tour(mission(until).vehicles[0].tasks[0]) is None  # a conjunct of another kind


def test_legs_visit_in_the_shortest_order_and_share_the_window():
    task = mission(TOUR).vehicles[0].tasks[0]
    centres = {"A": (7.5, 1.5), "B": (7.5, 7.5), "C": (1.5, 7.5)}
    out = legs(task, np.array([1.0, 1.0]), lambda r: centres[r])
    order = [leg.formula.args[0].args[0].region for leg in out]
    assert order in (["A", "B", "C"], ["C", "B", "A"])  # the two shortest, 19 m each
    assert sum(leg.horizon for leg in out) == task.horizon
    assert all(leg.horizon >= 3 for leg in out)  # about a third each: equal lengths
    # a visit whose window ends before its leg could begin rules that order out: C by
    # 5 s must come first, however long the way
    early = mission(TOUR.replace("eventually [0, 12 s] in C", "eventually [0, 3 s] in C"))
    out = legs(early.vehicles[0].tasks[0], np.array([1.0, 1.0]), lambda r: centres[r])
    assert out[0].formula.args[0].args[0].region == "C"
    assert (out[0].formula.args[0].lo, out[0].formula.args[0].hi) == (0, min(3, out[0].horizon))


def _from_legs(text: str):
    """The mission's first sub-task's problem, its legs' plan, and the mission planned."""
    m = mission(text)
    c = Composer(m, solver="highs", pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    return m, problem, c.tour_start(problem, Effort(), 30.0), c.plan()


def test_the_tour_is_solved_from_its_legs_plan_and_keeps_the_optimum():
    m, problem, start, plan = _from_legs(TOUR)
    assert start is not None
    states, inputs = start
    assert states.shape[0] == problem.task.horizon + 1 and inputs.shape[0] == problem.task.horizon
    assert all(ch.ok for ch in verify_plan(plan))
    sp = plan.vehicles[0].subpaths[0]
    off = dataclasses.replace(SEARCH["highs"], tour_share=0.0, regions_on_demand=False)
    whole = Composer(m, solver="highs", pipeline=False, config=off).plan().vehicles[0].subpaths[0]
    assert sp.result.status.value == whole.result.status.value == "optimal"
    assert sp.result.objective == pytest.approx(whole.result.objective, abs=1e-5)


def test_a_tour_out_of_time_is_told_to_split_into_legs():
    """(Without legs and detours: each leg gets a moment however little is left, and these
    legs find a plan in it.)"""
    from mtlc.errors import NoPlanError
    from mtlc.compose import plan_mission
    alone = dataclasses.replace(SEARCH["cbc"], tour_share=0.0, detour_steps=0)
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(TOUR), solver="cbc", time_limit=0.01, config=alone)
    assert e.value.exit_code == 3
    assert "one sub-task per region" in e.value.diagnostics[0].hint


# the tour's workspace, regions and robot, its visits nested in one order instead
SEQUENCE = TOUR[:TOUR.index("    task go")] + """    task go : move { eventually [0, 8 s] (in A and eventually [2 s, 8 s] (in B and
                     eventually [0, 8 s] in C)) and always not in rock }
}
"""


def test_a_sequence_is_its_nested_visits_each_after_the_one_before():
    task = mission(SEQUENCE).vehicles[0].tasks[0]
    assert tour(task) is None  # not a tour: one conjunct holds all three visits
    visits, always = sequence(task)
    assert [(v.region, v.lo, v.hi) for v in visits] == [("A", 0, 8), ("B", 2, 8), ("C", 0, 8)]
    assert len(always) == 1
    two = SEQUENCE.replace("(in B and\n                     eventually [0, 8 s] in C)",
                           "in B and eventually [0, 8 s] in C")
    assert sequence(mission(two).vehicles[0].tasks[0]) is None  # A with two later visits


def test_a_sequences_legs_keep_its_order_and_every_interval():
    task = mission(SEQUENCE).vehicles[0].tasks[0]
    centres = {"A": (7.5, 1.5), "B": (7.5, 7.5), "C": (1.5, 7.5)}
    out = legs(task, np.array([1.0, 1.0]), lambda r: centres[r])
    visits = [leg.formula.args[0] for leg in out]  # each leg's eventually
    assert [v.args[0].region for v in visits] == ["A", "B", "C"]
    assert sum(leg.horizon for leg in out) == task.horizon == 24
    # the first two end in their region at their last step, within the interval after the
    # visit before; the last may visit anywhere in its interval
    for leg, v, (lo, hi) in zip(out[:2], visits, [(0, 8), (2, 8)]):
        assert v.lo == v.hi == leg.horizon and lo <= leg.horizon <= hi
    assert (visits[2].lo, visits[2].hi) == (0, 8)


def test_a_sequence_is_planned_from_its_legs():
    m, problem, start, plan = _from_legs(SEQUENCE)
    assert start is not None
    states, inputs = start
    assert states.shape[0] == problem.task.horizon + 1
    assert all(ch.ok for ch in verify_plan(plan))


class _LegsStop(HiGHS):
    """HiGHS, except that a tour's legs (their MILPs are named `<vehicle>_<task>#<n>`)
    stop without a plan after a while; every MILP's name and time limit is logged."""

    log: list = []

    def solve(self, prob, search="effort", time_limit=None, warm_start=False):
        type(self).log.append((prob.name, self.time_limit))
        if "#" in prob.name:
            time.sleep(0.5)
            return SolveResult(Status.TIMEOUT, None, 0.5, self.name)
        return super().solve(prob, search, time_limit, warm_start)


def test_a_tour_whose_legs_have_no_plan_leaves_the_whole_milp_the_rest_of_its_limit():
    """The legs' seconds count in the sub-task's limit: the whole MILP after them gets what
    they left (it once got the whole limit again, and the sub-task took the legs' time
    more than its `time_limit`)."""
    free = TOUR.replace(" and always not in rock", "").replace("obstacle rock\n", "")
    m = mission(free)
    _LegsStop.log = []
    plan = Composer(m, solver=_LegsStop(SolveSettings(time_limit=30.0)), pipeline=False).plan()
    assert plan.vehicles[0].subpaths[0].result.status.has_solution
    legs_tried = [lim for name, lim in _LegsStop.log if "#" in name]
    whole = [lim for name, lim in _LegsStop.log if "#" not in name]
    assert legs_tried and whole
    assert whole[-1] <= 30.0 - 0.5 * len(legs_tried)


class _FirstLegSlow(HiGHS):
    """HiGHS, whose first leg's MILP takes longer than the tour's whole budget (as a leg
    with no plan whose detour runs on top of its limit does); every MILP's name and time
    limit is logged."""

    log: list = []

    def solve(self, prob, search="effort", time_limit=None, warm_start=False):
        type(self).log.append((prob.name, self.time_limit))
        res = super().solve(prob, search, time_limit, warm_start)
        if "#1" in prob.name:
            time.sleep(1.5)
        return res


def test_a_leg_after_one_that_overran_the_budget_still_gets_its_turn():
    """The first leg takes more than the legs' whole budget; the next ones still get a
    second each, and the tour its plan from them (inventory's third leg was once left no
    time after the second's detour, and the scan no plan at all)."""
    m = mission(TOUR)
    _FirstLegSlow.log = []
    c = Composer(m, solver=_FirstLegSlow(SolveSettings(time_limit=2.0)), pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    budget = c.solver.config.tour_share * 2.0
    assert budget < 1.5
    assert c.tour_start(problem, Effort(), 2.0) is not None
    assert any("#2" in name for name, _ in _FirstLegSlow.log)
    assert any("#3" in name for name, _ in _FirstLegSlow.log)
