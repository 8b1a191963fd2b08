"""The monolithic baseline: one MILP for the whole mission, checked by the same monitor."""

import json

import pytest
from typer.testing import CliRunner

from conftest import MISSIONS
from mtlc.checker import check, load
from mtlc.cli import app
from mtlc.compose import plan_mission
from mtlc.errors import NoPlanError, Source, UsageError
from mtlc.monolithic import build_monolithic, plan_monolithic
from mtlc.parser import parse
from mtlc.verify import verify_plan

runner = CliRunner()


def total_cost(plan) -> float:
    return sum(sp.result.objective for vp in plan.vehicles for sp in vp.subpaths)


@pytest.fixture(scope="module")
def swap():
    m = load(MISSIONS / "swap.mtl")
    return m, plan_mission(m), plan_monolithic(m)


def test_monolithic_plan_verifies(swap):
    _, _, mono = swap
    checks = verify_plan(mono)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    assert mono.monolithic.result.status.value == "optimal"
    # the windows are the composed plan's: back to back on the shared clock
    for vp in mono.vehicles:
        for a, b in zip(vp.subpaths, vp.subpaths[1:]):
            assert a.end_step == b.start_step and (a.states[-1] == b.states[0]).all()


def test_monolithic_optimum_bounds_the_composed_cost(swap):
    """Every composed plan is feasible for the monolithic MILP (it only adds rest at the
    hand-offs and fixes the higher-priority plan), so the optimum can only be lower."""
    _, composed, mono = swap
    assert mono.monolithic.result.objective == pytest.approx(total_cost(mono), abs=1e-6)
    assert total_cost(mono) <= total_cost(composed) + 1e-6
    assert total_cost(mono) < total_cost(composed) - 0.1  # free hand-offs do pay here


def test_monolithic_couples_the_vehicles(swap):
    """b's wait depends on a's positions, which are now variables: the monitor, reading the
    plan's actual positions, must agree the formula holds."""
    _, _, mono = swap
    checks = verify_plan(mono)  # sets each sub-path's verdict, with the others' positions
    assert all(c.ok for c in checks)
    assert mono.vehicles[1].subpaths[0].verdict.holds
    milp = build_monolithic(swap[0])
    # separation and the exclusive door need binaries on both vehicles' positions
    assert any(v.name.startswith("sep0_1_") for v in milp.prob.variables())


def test_impossible_separation_names_the_monolithic_milp():
    # 4.8 m apart at the start, 4.5 m kept: passing each other in a 4 m high workspace is not
    # possible, which no check before the MILP sees (starts closer would be: mtlc.conflicts)
    text = (MISSIONS / "swap.mtl").read_text().replace("min_separation 0.5 m", "min_separation 4.5 m")
    text = text.replace("start (1, 2)", "start (0.6, 2)").replace("start (5, 2)", "start (5.4, 2)")
    m = check(parse(text, "s.mtl"), Source("s.mtl", text))
    with pytest.raises(NoPlanError, match="monolithic MILP of mission swap is infeasible"):
        plan_monolithic(m)


def test_monolithic_refuses_the_robustness_objective():
    with pytest.raises(UsageError):
        plan_monolithic(load(MISSIONS / "swap.mtl"), objective="robustness")


def test_cli_monolithic_json(tmp_path):
    res = runner.invoke(app, ["solve", str(MISSIONS / "swap.mtl"), "--monolithic", "-q",
                              "--json", str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.output
    import re
    counts = re.search(r"(\d+)/(\d+) checks pass", res.output)
    assert "monolithic MILP:" in res.output and counts and counts[1] == counts[2]
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["monolithic"]["status"] == "optimal"
    assert data["monolithic"]["bound"] == pytest.approx(data["monolithic"]["objective"])
    assert all(st["solve_seconds"] is None for v in data["vehicles"] for st in v["subtasks"])


def test_export_monolithic_is_the_model_solved(swap, tmp_path):
    """`mtlc export --monolithic` writes the one MILP without solving; HiGHS reading the
    file reaches the optimum mtlc's own solve found."""
    import highspy

    res = runner.invoke(app, ["export", str(MISSIONS / "swap.mtl"), "--monolithic", "-o",
                              str(tmp_path)])
    assert res.exit_code == 0, res.output
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    assert h.readModel(str(tmp_path / "swap_monolithic.lp")) == highspy.HighsStatus.kOk
    h.run()
    assert h.getInfo().objective_function_value == pytest.approx(
        swap[2].monolithic.result.objective, rel=1e-4, abs=1e-6)


def test_started_from_the_composed_plan_it_always_answers(swap):
    """With a limit too short to find anything alone, the MIP start is the answer: a plan
    no worse than composition, verified by the monitor."""
    m, composed, _ = swap
    quick = plan_monolithic(m, time_limit=0.01, solver="cbc")
    info = quick.monolithic
    # the composed plan, pinned to 1e-5 per variable (the completion may shave that off)
    assert total_cost(composed) - 0.01 <= info.start_objective <= total_cost(composed) + 1e-6
    assert info.result.status.value in ("feasible", "optimal")
    assert total_cost(quick) <= total_cost(composed) + 1e-4
    assert all(c.ok for c in verify_plan(quick) if c.required)


def test_infeasible_with_a_known_start_is_a_solver_error(swap, monkeypatch):
    import mtlc.monolithic as mono
    from mtlc.errors import SolverError
    from mtlc.solver import SolveResult, Status

    class Liar:
        name = "liar"

        def solve(self, prob, search="effort", time_limit=None, warm_start=False):
            return SolveResult(Status.INFEASIBLE, None, 0.0, "liar")

    real = mono.make_solver
    monkeypatch.setattr(mono, "make_solver",
                        lambda name, **kw: real(name, **kw) if name == "highs" else Liar())
    with pytest.raises(SolverError, match="composed plan is a feasible point"):
        plan_monolithic(swap[0], solver="cbc")
