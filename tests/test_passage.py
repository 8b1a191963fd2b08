"""A crossing's first passage (mtlc.passage): found where every plan must pass, bounds
that hold for every plan, and narrowed solves with the optimum of the plain one."""

import dataclasses

import numpy as np
import pytest

from mtlc import config, lp, passage
from mtlc.compose import plan_mission
from mtlc.milp import dynamics_axes
from mtlc.solver import Status, cost_tolerance, make_solver

from conftest import mission, first_milp

WALL = """
workspace [0, 10] x [0, 8] x [0, 3]
timestep 0.5 s
region W = box [4.8, 5.2] x [0, 8] x [0, 3]
region E = box [4.5, 5.5] x [3.6, 4.4] x [1, 2]
region O = W - E
obstacle O
region goal = box [1, 2] x [5.5, 6.5] x [0, 3]
model bot = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }
"""


def crossing(deadline: float = 12.0, extra: str = "") -> str:
    """From behind the wall to the goal in front of it, ending there (as the rescue's
    crossings end where their next sub-task starts)."""
    return WALL + (f"vehicle r : bot {{ start (8, 1, 0.5)  task go : move {{ "
                   f"eventually [0, {deadline:g} s] in goal and always not in O {extra} "
                   f"end in goal }} }}")


@pytest.fixture
def everywhere(monkeypatch):
    """Narrowing wherever the bounds lift the root's at all (the default asks for twice)."""
    for name, cfg in list(config.SEARCH.items()):
        monkeypatch.setitem(config.SEARCH, name, dataclasses.replace(cfg, passage_root_share=1.0))


def first_passage(milp, p) -> int:
    """The index, among the passage's labels, of the first one the solved plan sets."""
    for i, (_, y) in enumerate(p.labels):
        if not isinstance(y, (int, float)) and y.value() > 0.5:
            return i
        if isinstance(y, (int, float)):
            return i
    raise AssertionError("the plan never passes the window")


def test_the_window_is_the_passage():
    """Behind the wall at the start, the goal in front of it: the window's corridor is
    the one cell every plan passes and none starts in; the far side is kept only as a
    fallback (it is passed later and bounds less)."""
    milp = first_milp(crossing())
    found = passage.passages(milp.encoder)
    assert len(found) == 1
    p = found[0]
    corridor = milp.encoder._labels[(p.region, p.group, p.labels[0][0])][0][p.cells[0]]
    # the corridor cell lies inside the wall's x range and the window's y range
    assert np.all(corridor.A @ np.array([5.0, 4.0, 1.5]) <= corridor.b)
    steps = [t for t, _ in p.labels]
    assert steps == sorted(steps) and steps[0] > 0


TWO_DOORS = WALL.replace("region E = box [4.5, 5.5] x [3.6, 4.4] x [1, 2]",
                         "region E = box [4.5, 5.5] x [1.2, 2.0] x [1, 2] "
                         "| box [4.5, 5.5] x [6.0, 6.8] x [1, 2]")


def two_door_crossing(deadline: float = 14.0) -> str:
    """As :func:`crossing`, through a wall with two windows, from halfway between them."""
    return TWO_DOORS + (f"vehicle r : bot {{ start (8, 4, 1.5)  task go : move {{ "
                        f"eventually [0, {deadline:g} s] in home and always not in O "
                        f"end in home }} }}\nregion home = box [1, 2] x [3.5, 4.5] x [1, 2]\n")


def test_two_windows_are_one_passage_together():
    """Neither window is passed by every plan, but every plan passes one of them: the two
    are one passage, a label per window at each step, in step order."""
    milp = first_milp(two_door_crossing())
    found = passage.passages(milp.encoder)
    assert len(found) == 1
    p, = found
    assert len(p.cells) == 2 and sorted(set(p.cell_of)) == sorted(p.cells)
    steps = [t for t, _ in p.labels]
    assert steps == sorted(steps) and p.steps == len(set(steps)) < len(p.labels)
    cells = milp.encoder._labels[(p.region, p.group, steps[0])][0]
    for c, door in zip(p.cells, ([5.0, 1.6, 1.5], [5.0, 6.4, 1.5])):
        assert np.all(cells[c].A @ np.array(door) <= cells[c].b)


def test_two_windows_bound_the_optimal_plan_and_keep_its_optimum(everywhere, monkeypatch):
    """The least first-passage bound over both windows lifts the root's and holds for the
    optimal plan, and the narrowed solve (with its cost floor) keeps the plain optimum."""
    milp = first_milp(two_door_crossing())
    p, = passage.passages(milp.encoder)
    s, = passage.sweep(milp, [p])
    res = make_solver("highs").solve(milp.prob)
    tol = cost_tolerance(milp.prob, config.SearchConfig.input_resolution)
    assert s.root + 1e-6 < min(s.bounds) <= res.objective + tol
    assert s.bounds[first_passage(milp, p)] <= res.objective + tol
    costs = []
    for on in (False, True):
        monkeypatch.setattr(passage, "CUTS", on)
        sp = plan_mission(mission(two_door_crossing()), solver="cbc").vehicles[0].subpaths[0]
        assert sp.result.status is Status.OPTIMAL
        costs.append(sp.result.objective)
    assert costs[1] == pytest.approx(costs[0], abs=2 * sp.tolerance)


def test_nothing_to_pass_in_free_space():
    text = WALL.replace("obstacle O\n", "") + (
        "vehicle r : bot { start (8, 1, 0.5)  task go : move { eventually [0, 12 s] in goal } }")
    assert passage.passages(first_milp(text).encoder) == []


def test_the_bounds_hold_for_the_optimal_plan():
    """The least first-passage bound is above the root's and below the optimum, and the
    optimal plan costs at least the bound of the step it first passes at."""
    milp = first_milp(crossing())
    p, = passage.passages(milp.encoder)
    s, = passage.sweep(milp, [p])
    res = make_solver("highs").solve(milp.prob)  # the plain MILP
    assert res.status is Status.OPTIMAL
    tol = cost_tolerance(milp.prob, config.SearchConfig.input_resolution)
    assert s.root + 1e-6 < min(s.bounds) <= res.objective + tol
    assert s.bounds[first_passage(milp, p)] <= res.objective + tol


class LostOnce:
    """A part's HiGHS whose third run ends "unknown" from its warm basis, as HiGHS may,
    until it is cleared."""

    def __init__(self, h):
        self.h, self.runs, self.lost = h, 0, False

    def run(self):
        self.runs += 1
        self.lost = self.runs == 3
        return self.h.run()

    def clearSolver(self):
        self.lost = False
        return self.h.clearSolver()

    def getModelStatus(self):
        import highspy
        return highspy.HighsModelStatus.kUnknown if self.lost else self.h.getModelStatus()

    def __getattr__(self, name):
        return getattr(self.h, name)


def test_a_sweep_lp_lost_from_its_basis_is_solved_again(monkeypatch):
    milp = first_milp(crossing())
    p, = passage.passages(milp.encoder)
    plain, = passage.sweep(milp, [p])
    real = lp.relaxation_parts
    monkeypatch.setattr(lp, "relaxation_parts", lambda *a, **k: [
        (LostOnce(h), index) for h, index in real(*a, **k)])
    again, = passage.sweep(milp, [p])
    assert again is not None  # (not dropped, as a budget run out would be)
    assert again.bounds == pytest.approx(plain.bounds, rel=1e-7, abs=1e-9)


def test_the_parts_bound_the_whole_lp_from_below():
    """At every first step, the sum over the dynamics' parts is at most the whole LP's
    least cost with the same labels fixed."""
    milp = first_milp(crossing())
    p, = passage.passages(milp.encoder)
    s, = passage.sweep(milp, [p])
    h, index = lp.relaxation(milp.prob)
    for i, y in enumerate(s.labels):
        for j, z in enumerate(s.labels):
            if z is not None:
                h.changeColBounds(index[z.name], *((0.0, 0.0) if j < i else
                                                   (1.0, 1.0) if j == i else (0.0, 1.0)))
        h.run()
        status, value = lp.outcome(h)
        whole = value if status == lp.OPTIMAL else float("inf")
        assert s.bounds[i] <= whole + 1e-7


@pytest.mark.parametrize("deadline, extra", [
    (12.0, ""),
    (20.0, ""),
    (14.0, "and eventually [0, 6 s] in E"),
])
def test_narrowing_keeps_the_optimum(deadline, extra, everywhere, monkeypatch):
    """The same optimum, to the cost's tolerance, with and without narrowing; and with
    the first guess at the least bound itself, which forces the second solve."""
    text = crossing(deadline, extra)
    costs = []
    for on, guess in ((False, 0.1), (True, 0.1), (True, 0.0)):
        monkeypatch.setattr(passage, "CUTS", on)
        for name, cfg in list(config.SEARCH.items()):
            monkeypatch.setitem(config.SEARCH, name, dataclasses.replace(
                cfg, passage_guess=guess, passage_guess_long=guess))
        sp = plan_mission(mission(text), solver="cbc").vehicles[0].subpaths[0]
        assert sp.result.status is Status.OPTIMAL
        costs.append(sp.result.objective)
    assert costs[1] == pytest.approx(costs[0], abs=2 * sp.tolerance)
    assert costs[2] == pytest.approx(costs[0], abs=2 * sp.tolerance)


def test_narrowing_is_used_and_counted(everywhere, monkeypatch):
    """The narrowed solve answers (its seconds count the sweep), and the MILP written by
    export is the plain one: narrowing happens only while solving."""
    calls = []
    real = passage.solve_narrowed

    def spy(milp, solver):
        res = real(milp, solver)
        calls.append(res)
        return res

    monkeypatch.setattr(passage, "solve_narrowed", spy)
    milp = first_milp(crossing())
    rows = len(milp.prob.constraints)
    plan = plan_mission(mission(crossing()), solver="cbc")
    assert calls and calls[0] is not None and calls[0].seconds > 0
    assert plan.vehicles[0].subpaths[0].result.status is Status.OPTIMAL
    assert len(first_milp(crossing()).prob.constraints) == rows


def test_a_sweep_that_cannot_pay_is_dropped():
    """A passage whose bounds do not rise above the root's over the share is swept no
    further (None), and the same sweep with no such demand gives every step's bound."""
    milp = first_milp(crossing())
    found = passage.passages(milp.encoder)
    full = passage.sweep(milp, found)[0]
    assert full is not None and min(full.bounds) > full.root
    demand = full.root / min(full.bounds)  # a share the least bound just misses
    assert demand > 0
    assert passage.sweep(milp, found, share=demand * 1.001)[0] is not None
    assert passage.sweep(milp, found, share=demand * 0.999)[0] is None


class AheadThread:
    """A thread that runs its target at once, when started: the split sweep's second run
    then takes all its steps before the first run takes any."""

    def __init__(self, target, args=(), **_):
        self.target, self.args = target, args

    def start(self):
        self.target(*self.args)

    def join(self):
        pass


@pytest.mark.parametrize("ahead", [False, True], ids=["side-by-side", "second-first"])
@pytest.mark.parametrize("text", [crossing(), two_door_crossing()], ids=["one", "two"])
def test_a_split_sweep_answers_as_one_in_step_order(text, ahead, monkeypatch):
    """Swept in blocks on two copies of its LPs, a passage has the same bounds, and the
    same first step at most a bound (in the one sweep's order: the middle, then step by
    step) wherever that step lies, as swept in one; also where the second copy's blocks
    all come before the first's."""
    milp = first_milp(text)
    found = passage.passages(milp.encoder)
    copies = []
    real_copy = passage._copy
    monkeypatch.setattr(passage, "_copy", lambda h: copies.append(h) or real_copy(h))
    monkeypatch.setattr(passage, "usable_cores", lambda: 2)
    monkeypatch.setattr(passage, "BLOCK", 2)
    if ahead:
        monkeypatch.setattr(passage.threading, "Thread", AheadThread)

    def swept(split: int, tolerance: float = 0.0):
        monkeypatch.setattr(passage, "SPLIT", split)
        return passage.sweep(milp, found, tolerance=tolerance, share=1e12)[0]

    one, two = swept(10 ** 6), swept(2)
    assert copies and isinstance(one, passage.Sweep)
    assert two.bounds == pytest.approx(one.bounds, rel=1e-7, abs=1e-9)
    # (whole binaries may differ: another warm start can end at another optimal vertex)
    finite = sorted(b for b in one.bounds if b < float("inf"))
    for q in (0.1, 0.5, 0.9):  # a step at most the bound found early, midway or late
        tolerance = finite[int(q * (len(finite) - 1))] - one.root + 1e-12
        drift_one, drift_two = swept(10 ** 6, tolerance), swept(2, tolerance)
        assert isinstance(drift_one, passage.Drift) and isinstance(drift_two, passage.Drift)
        assert drift_two.at == drift_one.at


class Broken:
    """A copy of a part's HiGHS that fails when it solves."""

    def __init__(self, h):
        self.h = h

    def run(self):
        raise RuntimeError("the copy failed")

    def __getattr__(self, name):
        return getattr(self.h, name)


def test_a_split_sweep_whose_copy_fails_raises(monkeypatch):
    """The second run's error reaches the caller: its steps were never taken, so the
    bounds without them would be no bounds."""
    milp = first_milp(crossing())
    found = passage.passages(milp.encoder)
    real_copy = passage._copy
    monkeypatch.setattr(passage, "_copy", lambda h: Broken(real_copy(h)))
    monkeypatch.setattr(passage, "usable_cores", lambda: 2)
    monkeypatch.setattr(passage, "SPLIT", 2)
    monkeypatch.setattr(passage, "BLOCK", 2)
    with pytest.raises(RuntimeError, match="the copy failed"):
        passage.sweep(milp, found, share=1e12)


DRIFT = """
workspace [0, 10] x [0, 10] x [0, 3]
timestep 5 Hz
region W = box [4.8, 5.2] x [0, 10] x [0, 3]
region E = box [4.5, 5.5] x [4.4, 5.6] x [1.0, 2.0]
region O = W - E
obstacle O
region A = box [2.0, 3.0] x [2.5, 3.5]
region A' = A at altitude [1.3, 1.7]
region C = box [3.5, 4.3] x [3.8, 4.6]
region F = box [6.2, 7.0] x [3.4, 4.2]
region F' = F at altitude [0.0, 0.3]
model quad = quadrotor { mass 0.5 kg  inertia (0.0023, 0.0023, 0.004) kg*m^2
                         max_thrust 9.81 N  max_torque 0.1 N*m
                         mode steer { max_speed 0.5 m/s  max_tilt 15 deg } }
vehicle q : quad {
  start (2.5, 3.0, 0.0)
  task up : takeoff { always in A and eventually [0, 5 s] in A' }
  task toC : steer { eventually [0, 5 s] in C and always not in O  end in C }
  task CF : steer { eventually [0, 30 s] in F and always not in O }
  task grab : grasp { always in F and eventually [0, 10 s] in F' }
}
"""


def test_a_drift_through_the_window_is_its_lp_completed(monkeypatch):
    """The rescue's q1/CF given 30 s drifts through the window for ~5e-5, within the
    cost's tolerance of the root bound: no step is worth narrowing away (a Drift, not a
    Sweep), and the whole LP with the passage first at that step, its binaries completed,
    is a plan within the tolerance of the root, so optimal with no MILP search (CBC took
    3.5 s to prove a plan a third dearer). Its cost is the plain MILP's optimum, to the
    tolerance."""
    costs = {}
    for on in (True, False):
        monkeypatch.setattr(passage, "CUTS", on)
        sp = plan_mission(mission(DRIFT), solver="cbc").vehicles[0].subpaths[2]
        assert sp.result.status is Status.OPTIMAL
        costs[on] = sp
    drift, plain = costs[True], costs[False]
    assert drift.result.solver == "highs" and plain.result.solver == "cbc"
    assert drift.result.objective <= drift.result.bound + drift.tolerance
    assert drift.result.objective == pytest.approx(plain.result.objective,
                                                   abs=2 * drift.tolerance)


def test_the_dynamics_split_by_axis():
    m = mission(crossing())
    v = m.vehicles[0]
    model = v.modes[v.tasks[0].mode].dynamics
    parts = dynamics_axes(model)
    assert len(parts) == 3  # x, y and z of a double integrator
    assert sorted(i for s, _ in parts for i in s) == list(range(model.n))
    assert sorted(j for _, u in parts for j in u) == list(range(model.m))


def test_a_stopped_narrowed_solve_is_feasible_with_a_bound_and_leaves_the_milp(everywhere):
    """A narrowed run stopped at its limit (here: a CBC that says so after solving) is a
    plan, not a proof: feasible, with a bound no plan beats, and the MILP as it was."""
    from mtlc.solver import SOLVERS

    class Stopped(SOLVERS["cbc"]):
        def solve(self, prob, *args, **kw):
            res = super().solve(prob, *args, **kw)
            return dataclasses.replace(res, status=Status.FEASIBLE, bound=res.objective)

    plain = first_milp(crossing())
    optimum = make_solver("cbc").solve(plain.prob).objective
    milp = first_milp(crossing())
    names = list(milp.prob.constraints)
    ups = {v.name: v.upBound for v in milp.prob.variables()}
    res = passage.solve_narrowed(milp, Stopped())
    assert res is not None and res.status is Status.FEASIBLE
    tol = cost_tolerance(milp.prob, config.SEARCH["cbc"].input_resolution)
    assert res.bound is not None and res.bound <= optimum + tol <= res.objective + 2 * tol
    assert list(milp.prob.constraints) == names
    assert {v.name: v.upBound for v in milp.prob.variables()} == ups
