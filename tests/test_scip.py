"""`--solver scip`: SCIP through pyscipopt behind mtlc's solver adapter."""

import pickle

import pulp
import pytest

from mtlc.checker import load
from mtlc.compose import plan_mission
from mtlc.errors import SolverError
from mtlc.solver import SCIP, Status, make_solver
from mtlc.verify import verify_plan

from conftest import MISSIONS

def _knapsack(extra: float | None = None) -> tuple[pulp.LpProblem, dict]:
    prob = pulp.LpProblem("pick", pulp.LpMinimize)
    x = {i: pulp.LpVariable(f"x{i}", cat="Binary") for i in range(12)}
    y = pulp.LpVariable("y", 0, 5)
    prob += pulp.lpSum((i % 5 + 1) * x[i] for i in x) + 0.5 * y
    prob += pulp.lpSum((i % 3 + 2) * x[i] for i in x) + y >= 13.5
    if extra is not None:
        prob += pulp.lpSum(x.values()) >= extra
    return prob, x


def test_scip_finds_the_optimum_cbc_and_highs_find():
    costs = {}
    for name in ("cbc", "highs", "scip"):
        prob, _ = _knapsack()
        r = make_solver(name, time_limit=30).solve(prob)
        assert r.status is Status.OPTIMAL, name
        assert r.solver == name
        costs[name] = r.objective
    assert costs["scip"] == pytest.approx(costs["cbc"], abs=1e-6)
    assert costs["scip"] == pytest.approx(costs["highs"], abs=1e-6)


def test_a_stop_at_the_asked_gap_is_optimal_and_nothing_of_scip_stays_on_the_problem():
    """SCIP ends at the absolute gap mtlc asks for with "gaplimit", which PuLP reports as a
    plan only: it is mtlc's proof (the same as CBC's and HiGHS's stop at that gap). The
    problem pickles afterwards (a race's entrants get it pickled)."""
    prob, _ = _knapsack()
    solver = SCIP()
    with solver._command((), 30.0, tolerance=100.0) as (cmd, bound_of):
        prob.solve(cmd)
        assert solver.status(prob) is Status.OPTIMAL
        assert bound_of(prob) is not None and bound_of(prob) <= pulp.value(prob.objective)
    pickle.dumps(prob)
    assert not hasattr(prob, "solverModel")


def test_infeasible_is_proven_with_no_bound():
    prob, _ = _knapsack(extra=13)  # 12 binaries cannot sum to 13
    r = make_solver("scip", time_limit=30).solve(prob)
    assert r.status is Status.INFEASIBLE
    assert r.bound is None


def test_a_mission_planned_by_scip_is_the_one_cbc_plans_and_verifies():
    mission = load(MISSIONS / "swap.mtl")  # two vehicles, one waiting for the other
    by = {name: plan_mission(mission, solver=name) for name in ("cbc", "scip")}
    for name, plan in by.items():
        assert all(c.ok for c in verify_plan(plan)), name
    costs = {name: [sp.result.objective for vp in plan.vehicles for sp in vp.subpaths]
             for name, plan in by.items()}
    tol = 1e-6 * max(1.0, max(costs["cbc"]))
    assert costs["scip"] == pytest.approx(costs["cbc"], abs=max(tol, 2e-5))
    # (a sub-task proven from its witness plan names HiGHS, which completed that plan)
    assert "scip" in {sp.result.solver for vp in by["scip"].vehicles for sp in vp.subpaths}


def test_a_missing_scip_is_a_solver_error_with_the_install_hint(monkeypatch):
    monkeypatch.setattr(SCIP, "available", lambda self: False)
    with pytest.raises(SolverError) as e:
        make_solver("scip").require()
    assert "SCIP" in e.value.message and "pyscipopt" in e.value.diagnostics[0].hint


def _many(n: int) -> pulp.LpProblem:
    prob = pulp.LpProblem("many", pulp.LpMinimize)
    x = [pulp.LpVariable(f"x{i}", cat="Binary") for i in range(n)]
    prob += pulp.lpSum((i % 7 + 1) * v for i, v in enumerate(x))
    prob += pulp.lpSum((i % 4 + 1) * v for i, v in enumerate(x)) >= n / 3 + 0.5
    return prob


def test_the_race_gives_large_effort_milps_to_cbc_and_scip(monkeypatch):
    """At SCIP_BINARIES binaries or more, an effort MILP is raced by SCIP and CBC; smaller
    ones by CBC and HiGHS, and every robustness search by HiGHS in two seeds. The large
    one, raced for real, has the optimum CBC alone finds."""
    from mtlc import race as race_mod

    seen = []
    real = race_mod.race

    def recording(prob, entrants, *args):
        seen.append(tuple(e.name for e in entrants))
        return real(prob, entrants, *args)

    monkeypatch.setattr(race_mod, "race", recording)
    solver = make_solver("race", time_limit=30)
    large = race_mod.SCIP_BINARIES
    r = solver.solve(_many(large))
    solver.solve(_many(large - 1))
    solver.solve(_many(large), search="robustness")
    assert seen == [("scip", "cbc"), ("cbc", "highs"), ("highs", "highs")]
    assert r.status is Status.OPTIMAL
    alone = make_solver("cbc", time_limit=30).solve(_many(large))
    assert r.objective == pytest.approx(alone.objective, abs=1e-6)


def test_a_robust_plan_by_scip_keeps_the_rho_it_promises():
    """SCIP held to the rows' tolerance of the others (1e-7): at its own 1e-6, stlpy's
    EitherOr came out promising rho 0.5 with 0.499997 m kept, an internal error."""
    plan = plan_mission(load(MISSIONS / "stlpy" / "either_or.mtl"), solver="scip")
    sp = plan.vehicles[0].subpaths[0]
    assert sp.result.status is Status.OPTIMAL
    assert sp.milp_robustness == pytest.approx(0.5, abs=1e-4)
    assert sp.spec_robustness == pytest.approx(sp.milp_robustness, abs=1e-6)
    assert all(c.ok for c in verify_plan(plan))
