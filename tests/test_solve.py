"""Solve and verify small missions; infeasible sub-tasks; exactness of the fast encoding;
LP export read back by HiGHS."""

import dataclasses
import warnings

import highspy
import pytest

from mtlc.checker import check, load
from mtlc.compose import Composer, Plan, plan_mission
from mtlc.config import SEARCH, Budget
from mtlc.errors import NoPlanError, Source
from mtlc.parser import parse
from mtlc.problem import PLAIN, Margin, SubtaskProblem
from mtlc.robustness import Descent, Search, maximize_robustness
from mtlc.solver import SolveResult, Status, make_solver
from mtlc.verify import verify_plan

from conftest import MISSIONS

HEADER = """
workspace [0, 6] x [0, 6] x [0, 2]
timestep 0.2 s
region pad = box [0.5, 1.5] x [0.5, 1.5]
region pad' = pad at altitude [0.8, 1.2]
region goal = box [4, 5] x [4, 5] x [0.8, 1.2]
region wall = box [2.8, 3.2] x [0, 6] x [0, 2] - box [2.8, 3.2] x [2.5, 3.5] x [0.5, 1.5]
obstacle wall
model quad = quadrotor { mass 0.5 kg }
"""


def mission(body: str, with_source: bool = True):
    text = HEADER + body
    return check(parse(text, "t.mtl"), Source("t.mtl", text) if with_source else None)


def test_small_mission_solves_and_verifies():
    m = load(MISSIONS / "hop.mtl")
    plan = plan_mission(m)
    checks = verify_plan(plan)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    assert plan.vehicles[0].subpaths[-1].verdict.holds


def test_fast_and_paper_encodings_reach_the_same_optimum():
    """The fast encoding is exact: same optimal cost as the paper's, sub-task by sub-task.
    Judged by HiGHS: on the paper encoding of `go` (one big-M of 100), CBC 2.10 calls a
    plan 0.5 % above the optimum optimal (docs/performance.md), which is a solver matter,
    not an encoding one; the fast encoding under CBC is checked against it as well. hop's
    `go` window cut from 8 s to 6 s: the paper encoding's MILP takes HiGHS 21 s at 8 s."""
    text = (MISSIONS / "hop.mtl").read_text().replace("eventually [0, 8 s] always",
                                                       "eventually [0, 6 s] always")
    assert "[0, 6 s]" in text
    m = check(parse(text, "hop6.mtl"), Source("hop6.mtl", text))
    fast = plan_mission(m, encoding="fast", solver="highs")
    paper = plan_mission(m, encoding="paper", solver="highs")
    cbc = plan_mission(m, encoding="fast")
    for a, b, c in zip(fast.vehicles[0].subpaths, paper.vehicles[0].subpaths,
                       cbc.vehicles[0].subpaths):
        # optimal to the cost's tolerance (docs/encoding.md, "Optimal, to what"): a plan
        # proven from its witness plan may be another optimum within it
        tol = 2 * max(a.tolerance, b.tolerance, 1e-9)
        assert a.result.objective == pytest.approx(b.result.objective, rel=1e-6, abs=tol)
        assert c.result.objective == pytest.approx(b.result.objective, rel=1e-6, abs=tol)
        assert a.binaries < b.binaries


BODY_GO = """
vehicle q : quad {
    start (1, 1, 0)
    task up : takeoff { always in pad and eventually [0, 3 s] in pad' }
    task go : steer { eventually [0, 2 s] in goal and always not in wall }
}"""


def test_impossible_deadline_is_reported_not_crashed():
    """`go` starts at rest in pad (`up` keeps to it), from where goal is out of reach in
    2 s: known before anything is solved (mtlc.deadlines), so nothing is planned."""
    m = mission(BODY_GO)
    with pytest.raises(NoPlanError) as e:
        plan_mission(m)
    msg = e.value.message
    assert "q/go" in msg and "infeasible" in msg and "eventually [0, 2 s] in goal" in msg
    assert "takes at least" in (e.value.diagnostics[0].hint or "")
    assert "from pad, where q/up hands over at rest" in e.value.diagnostics[0].hint
    assert e.value.partial.vehicles[0].subpaths == []
    with pytest.raises(NoPlanError) as e:  # without the source text, printed from the model
        plan_mission(mission(BODY_GO, with_source=False))
    assert "eventually [0, 2 s] in goal" in e.value.message


def test_a_sub_task_found_infeasible_while_planning_keeps_what_was_planned():
    """A contradiction no bound sees (the goal required and forbidden, in a form the check
    pass does not read) is found by the solvers once `up` is planned: the error carries
    that plan (for `--json`)."""
    body = BODY_GO.replace("eventually [0, 2 s] in goal and always not in wall",
                           "eventually [0, 9 s] in goal and always (not in goal or in pad)")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(body))
    assert "q/go" in e.value.message and "infeasible" in e.value.message
    assert e.value.partial.vehicles[0].subpaths[0].task.name == "up"  # what was planned


def test_highs_gives_the_same_optimum_as_cbc():
    m = load(MISSIONS / "hop.mtl")
    cbc = plan_mission(m, solver="cbc")
    hi = plan_mission(m, solver="highs")
    for a, b in zip(cbc.vehicles[0].subpaths, hi.vehicles[0].subpaths):
        assert a.result.objective == pytest.approx(b.result.objective, rel=1e-4, abs=1e-6)


def test_exported_lp_files_reach_cbcs_objective_in_highs(tmp_path):
    from typer.testing import CliRunner

    from mtlc.cli import app

    res = CliRunner().invoke(app, ["export", str(MISSIONS / "hop.mtl"), "-o", str(tmp_path), "--mps"])
    assert res.exit_code == 0, res.output
    plan = plan_mission(load(MISSIONS / "hop.mtl"))
    for sp in plan.vehicles[0].subpaths:
        for ext in ("lp", "mps"):
            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            assert h.readModel(str(tmp_path / f"q_{sp.task.name}.{ext}")) == highspy.HighsStatus.kOk
            h.run()
            assert h.getInfo().objective_function_value == pytest.approx(
                sp.result.objective, rel=1e-4, abs=1e-6)


def test_export_writes_the_last_milp_without_solving_it(tmp_path):
    # the lowest-priority vehicle's last sub-task is needed by no other MILP: written, not
    # solved, so a one-sub-task mission exports however hard its MILP is to solve
    from mtlc.export import export_files
    from test_deadlines import NoSolver

    for objective in ("robustness", "effort"):
        out = tmp_path / objective
        export_files(MISSIONS / "stlpy" / "either_or.mtl", ["lp"], out,
                     solve_options={"solver": NoSolver(), "objective": objective})
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        assert h.readModel(str(out / "robot_spec.lp")) == highspy.HighsStatus.kOk
        assert sum(t == highspy.HighsVarType.kInteger for t in h.getLp().integrality_) > 50


BAY = """
workspace [0, 10] x [0, 10]
timestep 0.5 s
region bay = box [1, 3] x [1, 3]
region far = box [8, 9] x [8, 9]
region rock = box [4, 6] x [4, 6]
obstacle rock
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle r : di { start (2, 2)  task wait : move { TASK } }
"""


def test_a_wait_at_rest_is_planned_by_staying_put():
    # at rest where the formula holds, no input is the optimum: no solver is asked
    from test_deadlines import NoSolver

    import conftest

    plan = plan_mission(conftest.mission(BAY.replace("TASK", "always in bay  horizon 20 s")),
                        solver=NoSolver())
    sp = plan.vehicles[0].subpaths[0]
    assert sp.result.status is Status.OPTIMAL and sp.result.objective == 0.0
    assert (sp.states == sp.states[0]).all() and all(c.ok for c in verify_plan(plan))


def test_staying_put_is_not_tried_where_the_formula_needs_a_move():
    import conftest
    from mtlc.objectives import stay

    m = conftest.mission(BAY.replace("TASK", "eventually [0, 10 s] in far"))
    v = m.vehicles[0]
    c = Composer(m, solver="cbc", pipeline=False)
    problem = c.problem(v, 0, v.x0, 0, {})
    assert stay(problem, c.objective(v.tasks[0]).model(problem), c.solver) is None


def test_timeout_without_solution_is_reported():
    m = load(MISSIONS / "rescue.mtl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(NoPlanError) as e:
            plan_mission(m, time_limit=0.01)
    assert e.value.exit_code == 3


def test_general_linear_vehicle():
    text = """
workspace [0, 10] x [0, 10]
timestep 0.5 s
region goal = box [6, 7] x [6, 7]
region rock = box [3, 5] x [3, 5]
obstacle rock
model lti = linear {
    A [[1, 0, 0.5, 0], [0, 1, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]]
    B [[0.125, 0], [0, 0.125], [0.5, 0], [0, 0.5]]
    position (0, 1)
    max_input (0.5, 0.5)
}
vehicle r : lti { state (1, 1, 0, 0)  task go : move { eventually [0, 10 s] in goal } }
"""
    m = check(parse(text, "lti.mtl"), Source("lti.mtl", text))
    plan = plan_mission(m)
    assert all(c.ok for c in verify_plan(plan))


def test_missing_solver_is_an_mtlc_error(monkeypatch):
    import pulp

    from mtlc.errors import SolverError

    monkeypatch.setattr(pulp.PULP_CBC_CMD, "available", lambda self: False)
    with pytest.raises(SolverError) as e:
        plan_mission(load(MISSIONS / "hop.mtl"), solver="cbc")
    assert e.value.exit_code == 4 and "pip install" in e.value.diagnostics[0].hint


@pytest.mark.parametrize("solver", ["cbc", "highs"])  # rounds of 1 s, and one round
def test_reach_avoid_robustness_is_half_the_goal_width(solver):
    """The textbook value: the 1 m goal can be reached at its centre, 0.5 m from its faces."""
    plan = plan_mission(load(MISSIONS / "reach_avoid.mtl"), objective="robustness",
                        solver=solver)
    sp = plan.vehicles[0].subpaths[0]
    assert sp.milp_robustness == pytest.approx(0.5, abs=1e-6)
    assert sp.spec_robustness == pytest.approx(sp.milp_robustness, abs=1e-6)
    assert all(c.ok for c in verify_plan(plan))


def test_robustness_then_the_least_effort_that_keeps_it():
    """The second stage: among plans with the optimal rho, the least effort. Given the time
    to finish (its budget is otherwise what is left of a second, which a loaded machine may
    not leave), it equals the effort-optimal plan at (just below) that clearance."""
    config = dataclasses.replace(SEARCH["cbc"], subtask_seconds=120.0,
                                 effort_stage_min_seconds=60.0, effort_stage_seconds=60.0)
    m = load(MISSIONS / "reach_avoid.mtl")
    robust = plan_mission(m, objective="robustness", config=config).vehicles[0].subpaths[0]
    kept = plan_mission(m, clearance=0.5 - 1e-5).vehicles[0].subpaths[0]
    assert robust.result.status.value == "optimal"
    assert kept.result.objective <= robust.result.objective + 1e-6
    assert robust.result.objective == pytest.approx(kept.result.objective, rel=1e-2)


@pytest.mark.parametrize("solver", ["cbc", "highs"])
def test_settle_fixes_the_choices_exactly(solver):
    """A MILP solver may return a binary 1e-6 away from a whole number; through a big-M
    that is metres * 1e-6 of slack. settle() re-solves with the binaries fixed, so the
    plan meets its constraints exactly and rho is what the continuous part gives."""
    import pulp

    from mtlc.objectives import settle

    prob = pulp.LpProblem("t", pulp.LpMinimize)
    x, rho = prob.add_variable("x", 0, 10), prob.add_variable("rho", 0, 1)
    y = prob.add_variable("y", 0, 1, cat="Binary")
    M = 10.0
    prob += -rho
    prob += x - 3 + rho <= M * (1 - y)  # y = 1 -> x <= 3 - rho
    prob += x >= 2.5
    prob += y >= 1
    y.varValue, x.varValue, rho.varValue = 1 - 1e-6, 2.5, 0.5 + 1e-5  # tolerance-exact only
    res = settle(make_solver(solver), prob, SolveResult(Status.OPTIMAL, -rho.varValue, 1.0, solver))
    assert y.varValue == 1
    assert rho.varValue == pytest.approx(0.5, abs=1e-9)
    assert x.varValue - 3 + rho.varValue <= 1e-9
    assert res.status is Status.OPTIMAL and res.objective == pytest.approx(-0.5, abs=1e-9)
    assert res.seconds > 1.0
    assert (y.lowBound, y.upBound) == (0, 1)


class Recording:
    """A solver through the search's one seam: it records every call and may answer some
    itself (``answer`` returns a SolveResult, or None to let the real solver run)."""

    def __init__(self, real, answer=None):
        self.real, self.answer, self.calls = real, answer, []
        self.name, self.config, self.settings = real.name, real.config, real.settings
        self.time_limit, self.gap = real.time_limit, real.gap

    def solve(self, prob, search="effort", time_limit=None):
        res = self.answer(len(self.calls), prob, search, time_limit) if self.answer else None
        if res is None:
            res = self.real.solve(prob, search, time_limit)
        self.calls.append((prob, search, time_limit, res))
        return res

    def require(self):
        self.real.require()

    def crossing(self):
        return self  # (the race's relief is not what these test)

    def limited(self, seconds):
        out = Recording(self.real.limited(seconds), self.answer)
        out.calls = self.calls  # (one record of every call)
        return out


@dataclasses.dataclass(frozen=True)
class LoggedProblem(SubtaskProblem):
    """A sub-task problem that logs every build: (its rho level, ruled out while building)."""

    log: list = dataclasses.field(default_factory=list)

    def build(self, margin=PLAIN, *, give_up=False):
        milp = super().build(margin, give_up=give_up)
        self.log.append((margin.rho_lo, bool(milp.encoder.infeasible_reasons)))
        return milp


def first_problem(composer):
    """The composer's problem for its first vehicle's first sub-task, logging builds."""
    v = composer.mission.vehicles[0]
    p = composer.problem(v, 0, v.x0, 0, {})
    return LoggedProblem(**{f.name: getattr(p, f.name) for f in dataclasses.fields(p)})


def search(problem, solver):
    return maximize_robustness(problem, solver, Budget.of(solver.time_limit))


def test_robustness_rounds_raise_the_bound_until_optimal():
    """A first round that stops early with a poor plan (here: rho capped at 0.1, as a
    time-out would leave it): the next round's MILP is rebuilt with that rho as a lower
    bound, and it reaches the optimum 0.2, proven."""
    config = dataclasses.replace(SEARCH["cbc"], probe_slack=None)  # the rounds from below

    def first_round_stops_early(n, prob, search, time_limit):
        if n:
            return None
        rho = prob.variablesDict()["rho"]
        hi, rho.upBound = rho.upBound, 0.1
        r = real.solve(prob, search, time_limit)
        rho.upBound = hi
        return SolveResult(Status.FEASIBLE, r.objective, r.seconds, r.solver)

    real = make_solver("cbc", time_limit=60.0, config=config)
    solver = Recording(real, first_round_stops_early)
    c = Composer(load(MISSIONS / "hop.mtl"), objective="robustness", solver=solver)
    problem = first_problem(c)
    up = c.solve_subtask(problem, Plan(c.mission, [], "fast", "cbc"))  # checked by the monitor
    assert solver.calls[0][3].objective == pytest.approx(-0.1, abs=1e-6)
    assert problem.log[1][0] == pytest.approx(0.1 - config.round_slack, abs=1e-6)
    assert up.result.status is Status.OPTIMAL
    assert up.milp_robustness == pytest.approx(0.2, abs=1e-6)
    assert up.spec_robustness == pytest.approx(0.2, abs=1e-6)


def test_a_plan_at_the_bound_is_optimal_whatever_its_run_proved():
    """A round that stops early (reported FEASIBLE) with a plan whose rho is the bound r-bar
    (hop's `up`, 0.2 m): no plan is more robust, so it is optimal, and the search builds
    no MILP to climb from it."""
    config = dataclasses.replace(SEARCH["cbc"], probe_slack=None)  # the bottom first

    def stops_unproven(n, prob, search, time_limit):
        if n:
            return None
        r = real.solve(prob, search, time_limit)
        return SolveResult(Status.FEASIBLE, r.objective, r.seconds, r.solver)

    real = make_solver("cbc", time_limit=60.0, config=config)
    solver = Recording(real, stops_unproven)
    c = Composer(load(MISSIONS / "hop.mtl"), objective="robustness", solver=solver)
    problem = first_problem(c)
    assert problem.robustness_bound() == pytest.approx(0.2, abs=1e-9)
    up = c.solve_subtask(problem, Plan(c.mission, [], "fast", "cbc"))
    assert [level for level, _ in problem.log] == [None]  # the bottom only: no climb
    assert solver.calls[0][3].status is Status.FEASIBLE
    assert up.result.status is Status.OPTIMAL
    assert up.milp_robustness == pytest.approx(0.2, abs=1e-6)


def test_robustness_counts_another_vehicles_margin():
    """swap.mtl's b waits `in right until not a in left`: under the robustness objective
    a must be rho clear of `left` where b stops waiting, so the MILP's rho is the monitor's
    (it promised 0.5 m where the monitor measured 0.375 m when a's atom was a constant)."""
    plan = plan_mission(load(MISSIONS / "swap.mtl"), objective="robustness")
    for vp in plan.vehicles:
        for sp in vp.subpaths:
            assert sp.spec_robustness == pytest.approx(sp.milp_robustness, abs=1e-6)
    assert all(c.ok for c in verify_plan(plan))


def test_robustness_probe_at_the_bound_proves_the_optimum_in_one_round():
    """hop's `up` can be entered as deep as its region allows (rho 0.2): the probe, built
    with rho within probe_slack of that bound, finds and proves it; no MILP at
    rho >= epsilon is built."""
    c = Composer(load(MISSIONS / "hop.mtl"), objective="robustness")
    problem = first_problem(c)
    up = c.solve_subtask(problem, Plan(c.mission, [], "fast", "cbc"))
    assert [level for level, _ in problem.log] == [
        pytest.approx(0.2 - SEARCH["cbc"].probe_slack)]
    assert up.result.status is Status.OPTIMAL
    assert up.milp_robustness == pytest.approx(0.2, abs=1e-6)


def _hop_in(seconds: str):
    """hop.mtl with its climb to pad' due in ``seconds`` at 20 Hz."""
    text = (MISSIONS / "hop.mtl").read_text()
    text = text.replace("eventually [0, 4 s] in pad'", f"eventually [0, {seconds} s] in pad'")
    text = text.replace("timestep 0.2 s", "timestep 0.05 s")
    return check(parse(text, "hop.mtl"), Source("hop.mtl", text))


@dataclasses.dataclass(frozen=True)
class WorkspaceBound(LoggedProblem):
    """The bound as it was over the workspace alone: pad' is 0.4 m tall, 0.2 m deep."""

    def robustness_bound(self):
        return 0.2


def test_robustness_descends_from_a_bound_out_of_reach():
    """hop's climb to pad' with a 1.35 s deadline at 20 Hz, from a bound the boxes of the
    encoder rule out (0.2 m, pad's depth): the probe is ruled out while building and 0.16 m
    is proven out of reach by the solver; the test 0.8 of the way from epsilon up to that
    finds the optimum and proves it, without the MILP at rho >= epsilon. That optimum is
    the one the MILP at rho >= epsilon has."""
    m = _hop_in("1.35")
    c = Composer(m, objective="robustness")
    p = first_problem(c)
    problem = WorkspaceBound(**{f.name: getattr(p, f.name) for f in dataclasses.fields(p)})
    solver = Recording(c.solver)
    milp, res = search(problem, solver)
    cfg, eps = solver.config, m.settings.epsilon
    top = 0.2 - cfg.probe_slack
    second = eps + cfg.descent * (top - eps)
    third = eps + cfg.descent * (second - eps)
    assert problem.log == [(pytest.approx(top), True), (pytest.approx(second), False),
                           (pytest.approx(third), False)]
    assert [call[3].status for call in solver.calls[:2]] == [Status.INFEASIBLE, Status.OPTIMAL]
    assert res.status is Status.OPTIMAL
    rho = float(milp.rho.value())
    assert third < rho < second
    bottom = problem.build(Margin(robust=True))
    assert c.solver.solve(bottom.prob).status is Status.OPTIMAL
    assert float(bottom.rho.value()) == pytest.approx(rho, abs=1e-6)


def test_robustness_bound_sees_how_high_the_deadline_lets_it_climb():
    """The same climb with the bound over the boxes the vehicle can reach: in 1.35 s it
    cannot be 0.2 m inside pad', so the probe starts lower, where the boxes allow, and is
    not ruled out while building; the search ends at the same optimum."""
    m = _hop_in("1.35")
    c = Composer(m, objective="robustness")
    solver, problem = Recording(c.solver), first_problem(c)
    top = problem.robustness_bound()
    assert 0.15 < top < 0.2
    milp, res = search(problem, solver)
    assert problem.log[0] == (pytest.approx(top - solver.config.probe_slack), False)
    assert not any(ruled_out for _, ruled_out in problem.log)
    assert res.status is Status.OPTIMAL
    assert 0.14 < float(milp.rho.value()) < top


def test_a_descent_stage_alone_with_a_fake_solver():
    """The descent on its own, with a solver that proves every level infeasible: it runs
    at most descent_tests tests, each lower than the one before, and ends at the bottom,
    where rho (and so every big-M sized by it) is capped at the lowest level proven empty."""
    c = Composer(load(MISSIONS / "hop.mtl"), objective="robustness")

    def nothing_anywhere(n, prob, search, time_limit):
        return SolveResult(Status.INFEASIBLE, None, 0.01, "fake")

    solver = Recording(c.solver, nothing_anywhere)
    problem = first_problem(c)
    s = Descent().run(Search(problem, solver, Budget(10.0)))
    levels = [level for level, _ in problem.log]
    assert levels[-1] is None and s.current.level is None  # the bottom, after the tests
    tested = [lv for lv in levels[:-1]]
    assert tested == sorted(tested, reverse=True)
    assert s.ceiling == tested[-1] and s.current.rho.upBound == pytest.approx(tested[-1])
    assert problem.build(Margin(robust=True)).rho.upBound > tested[0]  # r-bar, uncapped
    assert len(solver.calls) <= solver.config.descent_tests + 1
    assert s.result.status is Status.INFEASIBLE


def test_narrow_passage_robustness_is_half_the_goal_width():
    """The second textbook value: goal1 (1 m wide) entered at its centre, 0.5 m, proven.
    HiGHS, whose probe proves it in about 2 s (CBC: ~30 s, docs/performance.md)."""
    plan = plan_mission(load(MISSIONS / "narrow_passage.mtl"), objective="robustness",
                        solver="highs")
    sp = plan.vehicles[0].subpaths[0]
    assert sp.result.status.value == "optimal"
    assert sp.milp_robustness == pytest.approx(0.5, abs=1e-6)
    assert sp.spec_robustness == pytest.approx(sp.milp_robustness, abs=1e-6)
    assert all(c.ok for c in verify_plan(plan))


def test_give_up_build_is_the_same_milp_or_stops_where_it_is_impossible():
    """build(give_up=True) encodes the formula before the motion rows: the same optimum
    where the margin can be kept, and the full build's reasons, without the motion rows,
    where reachability rules it out (a 0.4 s climb to 0.8 m)."""
    c = Composer(load(MISSIONS / "hop.mtl"), objective="robustness")
    problem = first_problem(c)
    margin = Margin(robust=True, rho_lo=0.1)
    results = [c.solver.solve(problem.build(margin, give_up=g).prob).objective
               for g in (False, True)]
    assert results[0] == pytest.approx(results[1], abs=1e-9)

    m = load_text(MISSIONS / "hop.mtl", "eventually [0, 4 s] in pad'", "eventually [0, 0.4 s] in pad'")
    c = Composer(m, objective="robustness")
    problem = first_problem(c)
    full, early = problem.build(margin), problem.build(margin, give_up=True)
    assert full.encoder.infeasible_reasons
    assert early.encoder.infeasible_reasons == full.encoder.infeasible_reasons
    assert early.constraints < full.constraints
    with pytest.raises(NoPlanError):
        c.plan()


def load_text(path, old: str, new: str):
    text = path.read_text()
    assert old in text
    return check(parse(text.replace(old, new), str(path)), Source(str(path), text.replace(old, new)))


HANDOFF = """mission twostep
workspace [0, 10] x [0, 10]
timestep 0.5 s
region goal = box [7, 8] x [8, 9]
model di = double_integrator { max_accel 0.5 m/s^2  max_speed 2 m/s }
vehicle r : di {
    start (2, 2)
    task reach : move { eventually [0, 10 s] in goal  objective effort }
    task stay  : move { always in goal  horizon 2 s }
}
"""


@pytest.mark.parametrize("kind", ["robustness", "clearance"])
def test_a_sub_task_hands_over_inside_the_next_ones_margin(kind):
    """`reach` minimizes effort, so left alone it stops on goal's nearest face, where
    `stay` (with a margin: rho >= epsilon, or the clearance) cannot start. The hand-off
    asks for the next sub-task's start obligations with that margin."""
    text = HANDOFF.replace("horizon 2 s", "horizon 2 s  " + (
        "objective robustness" if kind == "robustness" else "clearance 0.2 m"))
    m = check(parse(text, "h.mtl"), Source("h.mtl", text))
    plan = plan_mission(m)
    stay = plan.vehicles[0].subpaths[1]
    need = m.settings.epsilon if kind == "robustness" else 0.2
    assert stay.spec_robustness >= need - 1e-6
    assert all(c.ok for c in verify_plan(plan))


def test_clearance_is_kept_or_explained():
    m = load(MISSIONS / "hop.mtl")
    plan = plan_mission(m, clearance=0.1)
    for sp in plan.vehicles[0].subpaths:
        assert sp.spec_robustness >= 0.1 - 1e-6
    with pytest.raises(NoPlanError) as e:
        plan_mission(m, clearance=0.5)
    assert "cannot keep a clearance of 0.5 m" in e.value.message
    assert "best achievable robustness is 0.2 m" in e.value.diagnostics[0].hint


def test_robustness_needs_the_fast_encoding():
    from mtlc.errors import UsageError
    with pytest.raises(UsageError):
        plan_mission(load(MISSIONS / "hop.mtl"), objective="robustness", encoding="paper")


def test_double_integrator_may_start_moving():
    text = (MISSIONS / "reach_avoid.mtl").read_text().replace(
        "    start (2, 2)", "    start (2, 2)\n    velocity (0.5, 0)")
    m = check(parse(text, "di.mtl"), Source("di.mtl", text))
    assert list(m.vehicles[0].x0) == [2, 2, 0.5, 0]


def test_a_cost_is_proven_to_the_inputs_resolution(monkeypatch):
    """Each run proves an effort to input_resolution times its weighted inputs, absolute,
    in both solvers: CBC as its allowable gap and its cutoff increment (whose silent 1e-5
    used to be the real tolerance), HiGHS as mip_abs_gap. rho keeps the solvers' own."""
    import pulp

    from mtlc import solver as solver_module

    m = load(MISSIONS / "hop.mtl")
    c = Composer(m)
    v = m.vehicles[0]
    milp = c.problem(v, 0, v.x0, 0, {}).build(PLAIN)
    task = v.tasks[0]
    inputs = task.horizon * len(v.modes[task.mode].du_lo)  # weights 1
    tol = solver_module.cost_tolerance(milp.prob, 1e-7)
    assert tol == pytest.approx(1e-7 * inputs)
    rho = pulp.LpProblem("r", pulp.LpMinimize)
    rho += -1.0 * rho.add_variable("rho", 0, 1)
    assert solver_module.cost_tolerance(rho, 1e-7) is None

    seen = {}
    for name, cls in (("cbc", "PULP_CBC_CMD"), ("highs", "HiGHS")):
        real = getattr(pulp, cls)

        def capture(*a, _real=real, _name=name, **kw):
            seen[_name] = kw
            return _real(*a, **kw)

        monkeypatch.setattr(pulp, cls, capture)
        res = make_solver(name, time_limit=30.0).solve(milp.prob)
        assert res.status is Status.OPTIMAL
    assert seen["cbc"]["gapAbs"] == pytest.approx(tol) and f"increment {tol:.6g}" in seen["cbc"]["options"]
    assert seen["highs"]["gapAbs"] == pytest.approx(tol)


def test_a_start_is_pinned_within_each_variables_own_bounds():
    import pulp

    from mtlc.solver import complete_start, make_solver
    prob = pulp.LpProblem("pins", pulp.LpMinimize)
    x = pulp.LpVariable("x", 0, 5)
    y = pulp.LpVariable("y", 0, 1, cat="Binary")
    prob += x + y
    prob += x + 3 * y >= 0.5
    # pinned at 0 with a tolerance, x could go below its own bound: a cost below the plan's
    cost = complete_start(prob, [(x, 0.0)], make_solver("highs", time_limit=10))
    assert cost == pytest.approx(1.0) and x.varValue >= 0 and y.varValue == pytest.approx(1)
    assert (x.lowBound, x.upBound) == (0, 5)


def test_a_completed_start_holds_its_pinned_values_exactly_where_the_rows_allow():
    """The solver may move a pinned variable within FIX_TOL to lower the cost; the
    completed start puts it back where every row still holds (a hover held still stays
    still), and keeps the solver's values where one would not."""
    import pulp

    from mtlc.solver import FIX_TOL, complete_start, make_solver
    prob = pulp.LpProblem("snap", pulp.LpMinimize)
    x = pulp.LpVariable("x", -10, 10)
    y = pulp.LpVariable("y", 0, 1, cat="Binary")
    prob += x + y  # lower x is cheaper: the solver takes x = 2 - FIX_TOL
    prob += x >= 1 - 5 * y
    cost = complete_start(prob, [(x, 2.0)], make_solver("highs", time_limit=10))
    assert x.varValue == 2.0 and y.varValue == 0 and cost == pytest.approx(2.0, abs=1e-12)
    prob += x >= 2 + FIX_TOL / 2, "tight"  # 2 itself now breaks a row: kept as solved
    cost = complete_start(prob, [(x, 2.0)], make_solver("highs", time_limit=10))
    assert x.varValue == pytest.approx(2 + FIX_TOL / 2) and cost == pytest.approx(x.varValue)


def test_a_stopped_plan_shows_its_gap_absolute_as_well_as_relative():
    # a long window's effort: "gap 100%" alone would hide that the plan costs 0.0066
    from types import SimpleNamespace

    from mtlc.report import _status_cell

    stopped = SimpleNamespace(result=SolveResult(Status.FEASIBLE, 0.006616, 30.0, "scip",
                                                 bound=2e-14), objective_kind="effort")
    assert _status_cell(stopped) == "feasible, gap 100.0% (0.0066 above its bound)"
    proven = SimpleNamespace(result=SolveResult(Status.OPTIMAL, 0.5, 1.0, "cbc", bound=0.5),
                             objective_kind="effort")
    assert _status_cell(proven) == "optimal"


def test_a_cutoff_above_the_optimum_keeps_it_and_one_below_leaves_no_plan():
    """CBC given a cutoff (a plan held by the caller, mtlc.solver.below) finds the optimum
    it finds without one; with a cutoff under the optimum there is no plan to find."""
    from mtlc.solver import below, cost_tolerance
    from conftest import first_milp
    from test_passage import crossing  # (a crossing through a wall's window: branching)

    cbc = make_solver("cbc")
    plain = cbc.solve(first_milp(crossing()).prob)
    assert plain.status is Status.OPTIMAL and plain.objective > 0
    prob = first_milp(crossing()).prob
    tol = cost_tolerance(prob, cbc.config.input_resolution)
    above = cbc.solve(prob, **below(cbc, plain.objective, tol))
    assert above.status is Status.OPTIMAL
    assert above.objective == pytest.approx(plain.objective, abs=2 * tol)
    under = cbc.solve(first_milp(crossing()).prob, cutoff=plain.objective * 0.5)
    assert not under.status.has_solution
    # (only where the solver takes one, and a cost has a tolerance to stand above it by)
    assert below(make_solver("highs"), 1.0, tol) == {} and below(cbc, 1.0, None) == {}
    assert below(make_solver("race"), 1.0, tol) == {"cutoff": 1.0 + 2 * tol}
