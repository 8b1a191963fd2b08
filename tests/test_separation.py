"""Separation from higher-priority vehicles added as plans break it (Composer.search):
the same optimum as the sub-task's whole MILP, from a smaller one."""

import dataclasses

import pytest

from mtlc.checker import load
from mtlc.compose import Composer, _extend
from mtlc.config import SEARCH
from mtlc.objectives import Effort
from mtlc.solver import cost_tolerance
from mtlc.verify import verify_plan

from conftest import MISSIONS


def _b_go(composer, plan):
    """swap.mtl's b/go as the composer poses it: b crosses the door after a's plan."""
    m = composer.mission
    b, vb = m.vehicles[1], plan.vehicles[1]
    others = {"a": _extend(plan.vehicles[0].positions(), composer.horizon_cap)}
    return composer.problem(b, 1, vb.subpaths[0].states[-1], vb.subpaths[0].end_step, others)


def test_a_plan_that_broke_separation_gets_it_and_keeps_the_optimum():
    c = Composer(load(MISSIONS / "swap.mtl"), solver="cbc", pipeline=False)
    plan = c.plan()
    assert all(ch.ok for ch in verify_plan(plan))
    problem, sp = _b_go(c, plan), plan.vehicles[1].subpaths[1]
    # without separation b's plan goes through a: the search needed more than one MILP
    alone = Effort().solve(problem.relaxed(separation={}), c.solver)
    assert problem.broken_separation(alone.milp.states())
    whole = Effort().solve(problem, c.solver)
    tol = cost_tolerance(whole.milp.prob, c.solver.config.input_resolution)
    assert sp.result.objective == pytest.approx(whole.result.objective, abs=tol)
    assert sp.result.objective > alone.result.objective + tol  # separation costs b effort
    assert not problem.broken_separation(sp.states)
    assert sp.binaries < whole.milp.binaries


def test_out_of_rounds_the_whole_separation_is_solved():
    config = dataclasses.replace(SEARCH["cbc"], separation_rounds=1)
    c = Composer(load(MISSIONS / "swap.mtl"), solver="cbc", pipeline=False, config=config)
    plan = c.plan()
    problem, sp = _b_go(c, plan), plan.vehicles[1].subpaths[1]
    whole = Effort().solve(problem, c.solver)
    assert sp.binaries == whole.milp.binaries
    assert all(ch.ok for ch in verify_plan(plan))
