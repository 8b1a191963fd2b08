"""Witness cuts (docs/encoding.md, rule 8): valid, and what they are for."""

import pytest

from mtlc import lp, witness
from mtlc.compose import plan_mission

from conftest import mission, first_milp

FETCH = """
workspace [0, 10] x [0, 8]
timestep 0.5 s
region pick = box [4.6, 5.4] x [3, 4]
region rack = box [6, 7] x [0, 5]
region dock = box [0.5, 1.5] x [0.5, 1.5]
model bot = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }
"""


def root_bound(milp) -> float:
    status, value = lp.outcome(lp.relaxation(milp.prob)[0])
    assert status == lp.OPTIMAL
    return value


def test_a_reach_has_its_least_effort_as_the_root_bound(monkeypatch):
    """A 30 s fetch with nothing in the way: spread over the window's 60 steps, the
    eventually's relaxation needs no motion at all (bound 0); with the cut the LP bound is
    the optimum."""
    text = FETCH + "vehicle r : bot { start (9, 1)  task fetch : move { eventually [0, 30 s] in pick } }"
    best = plan_mission(mission(text), solver="highs").vehicles[0].subpaths[0].result.objective
    assert best > 0.3
    with_cuts = first_milp(text)
    assert root_bound(with_cuts) >= 0.999 * best
    monkeypatch.setattr(witness, "CUTS", False)
    assert root_bound(first_milp(text)) < 0.01 * best


@pytest.mark.parametrize("formula", [
    "eventually [0, 12 s] in pick and always not in rack",
    "(eventually [0, 8 s] in pick) or (eventually [0, 8 s] in dock)",
    "eventually [0, 15 s] in pick and eventually [0, 15 s] in dock and always not in rack",
    "(not in rack) until [0, 12 s] in pick",
    "always [0, 4 s] (in dock implies eventually [0, 6 s] in pick)",
])
def test_the_cuts_keep_the_optimum(formula, monkeypatch):
    """The same optimum, to the cost's tolerance, with and without the cuts."""
    text = FETCH + f"vehicle r : bot {{ start (9, 1)  task t : move {{ {formula} }} }}"
    costs = []
    for on in (True, False):
        monkeypatch.setattr(witness, "CUTS", on)
        sp = plan_mission(mission(text), solver="highs").vehicles[0].subpaths[0]
        assert sp.result.status.value == "optimal"
        costs.append(sp.result.objective)
    assert costs[0] == pytest.approx(costs[1], abs=2 * sp.tolerance)


def test_the_work_has_a_budget(monkeypatch):
    """Within a budget of 5 simplex iterations times rows the root LP is not solved: no cut, the MILP as it was;
    with the default budget, the cut."""
    kept = []
    monkeypatch.setattr(witness, "add_witness_cuts",
                        lambda *a, **k: kept.append(a) or witness.Cuts())
    text = FETCH + "vehicle r : bot { start (9, 1)  task fetch : move { eventually [0, 30 s] in pick } }"
    milp = first_milp(text)
    monkeypatch.undo()
    (prob, effort, witnesses, tol, _threads), = kept
    assert prob is milp.prob and len(witnesses) == 1 and len(witnesses[0]) > 40
    rows = len(prob.constraints)
    assert witness.add_witness_cuts(prob, effort, witnesses, tol, work=5).added == 0
    assert len(prob.constraints) == rows
    assert witness.add_witness_cuts(prob, effort, witnesses, tol).added == 1
    assert len(prob.constraints) > rows


def test_a_loose_window_in_free_space_is_proven_from_the_witness_plan(monkeypatch):
    """A quadrotor's 30 s steer with nothing in the way: its optimum lies below the cost's
    tolerance, so the search is a hunt for any plan (HiGHS: 2-37 s by its seed). The LP
    with the goal required at the last step is one, within the tolerance of the root's
    bound: it is the plan, proven, and no MILP search runs."""
    from mtlc.solver import HiGHS
    searches = []
    solve = HiGHS.solve
    monkeypatch.setattr(HiGHS, "solve", lambda self, prob, search="effort", *a, **k: (
        searches.append(search), solve(self, prob, search, *a, **k))[1])
    text = """
workspace [0, 12] x [0, 8] x [0, 3]
timestep 5 Hz
region goal = box [9, 10] x [5, 6] x [1, 2]
model quad = quadrotor { mode steer { max_speed 1 m/s } }
vehicle q : quad { start (1.5, 1.5, 1.5)  velocity (0, 0, 0)
  task go : steer { eventually [0, 30 s] in goal } }"""
    plan = plan_mission(mission(text), solver="highs")
    sp = plan.vehicles[0].subpaths[0]
    assert sp.result.status.value == "optimal" and sp.result.objective <= sp.tolerance
    assert searches == ["proof"]  # the start's completion, and no effort search
