"""Reachability bounds (mtlc.reach): they may only remove states no trajectory reaches.

Each bound is checked against real trajectories (sampled steps, the solved rescue) and for
the tightness it promises; the encoder's use of them is checked by the optimum it keeps.
"""

import numpy as np
import pytest

from mtlc.checker import load
from mtlc.compose import Composer, Plan
from mtlc.memo import Memo
from mtlc.problem import free_space_boxes
from mtlc.geometry import Polytope, outside_cells
from mtlc import reach
from mtlc.reach import in_invariant, invariant_box, max_shift, max_step, reachable_boxes
from mtlc.solver import cost_tolerance, make_solver

from conftest import MISSIONS


@pytest.fixture(scope="module")
def rescue():
    return load(MISSIONS / "rescue.mtl")


def test_max_step_is_the_speed_limit_times_dt(rescue):
    """Steer climbs at 0.3 m/s: 0.06 m per 0.2 s step, where interval arithmetic on the
    input alone gave 0.256 m."""
    mode = rescue.vehicles[0].modes["steer"]
    step = max_step(mode.dynamics, mode)
    assert step[2] == pytest.approx(0.06, abs=1e-9)
    assert np.all(step[:2] < 0.1)


@pytest.mark.parametrize("name", ["takeoff", "steer", "hover", "grasp", "land"])
def test_no_step_between_admissible_states_exceeds_max_step(rescue, name):
    mode = rescue.vehicles[0].modes[name]
    model = mode.dynamics
    step = max_step(model, mode)
    lo, hi = invariant_box(mode, model.n)
    pos = list(model.position)
    lo[pos], hi[pos] = 0.0, 3.0
    rng = np.random.default_rng(7)
    seen = 0
    for _ in range(20000):
        x = rng.uniform(lo, hi)
        du = rng.uniform(mode.du_lo, mode.du_hi) * rng.choice([1.0, 0.1, 0.01])
        x2 = model.Ad @ x + model.Bd @ du + model.cd
        if not (in_invariant(mode, x) and in_invariant(mode, x2)):
            continue
        seen += 1
        assert np.all(np.abs(x2[pos] - x[pos]) <= step + 1e-9)
    assert seen > 50


def test_reaching_by_a_deadline_and_stopping_after_is_bounded_soundly(rescue, monkeypatch):
    """In 20 steps at 0.5 m/s, steer moves the vehicle at most 2 m (free end); it must stop
    again by the end, so less by its last step; and at *some* step up to the 20th, less
    than free, at least as far as rest to rest. Solved at 12 of those steps over a window a
    step longer, the bound holds what an LP at every step gives (the exact bound)."""
    mode = rescue.vehicles[0].modes["steer"]
    model = mode.dynamics
    free = max_shift(model, mode, 20, False)
    rest = max_shift(model, mode, 20, True)
    by = max_shift(model, mode, 20, True, by=20)
    assert np.all(free[:2] <= 0.5 * 20 * 0.2 + 1e-6)
    assert np.all(rest[:2] < free[:2] - 0.1) and np.all(rest <= free)
    assert np.all(by >= rest - 1e-9) and np.all(by[:2] < free[:2])
    assert np.allclose(max_shift(model, mode, 30, False, by=20), free)
    monkeypatch.setattr(reach, "AT_STEPS", 1000)
    exact = max_shift(model, mode, 20, True, by=20)
    assert np.all(exact <= by + 1e-9) and np.all(exact >= rest - 1e-9)


def test_the_climb_bounds_the_reachable_altitude(rescue):
    mode = rescue.vehicles[0].modes["steer"]
    model = mode.dynamics
    x0 = np.zeros(model.n)
    x0[list(model.position)] = [6.2, 4.2, 0.3]
    boxes = reachable_boxes(model, x0, mode, 20, rescue.workspace_lo, rescue.workspace_hi,
                            max_step(model, mode))
    for k, (_, hi) in enumerate(boxes):
        assert hi[2] <= 0.3 + 0.06 * k + 1e-9


def _wall_reach(rescue, x0, N, margin):
    mode = rescue.vehicles[0].modes["steer"]
    model = mode.dynamics
    step = max_step(model, mode)
    boxes = reachable_boxes(model, x0, mode, N, rescue.workspace_lo, rescue.workspace_hi, step)
    return free_space_boxes(rescue, mode, boxes, step, margin, Memo())


def test_the_window_is_reached_only_after_the_climb(rescue):
    """From the ground behind the wall, with a 0.25 m margin: the corridor (z >= 1.25) takes
    (1.25 - 0.3) / 0.06 steps of climbing, and the far side a crossing of the 0.9 m the
    wall and the margins span after that."""
    x0 = np.zeros(rescue.vehicles[0].modes["steer"].dynamics.n)
    x0[:3] = [6.2, 4.2, 0.3]
    _, hints = _wall_reach(rescue, x0, 50, 0.25)
    (per_step,) = hints[("O", 0.25)]
    (cells,) = outside_cells(rescue.regions["O"], Polytope.box(rescue.workspace_lo,
                                                               rescue.workspace_hi), 0.25)
    behind = next(j for j, C in enumerate(cells) if C.margin([6.0, 1.0, 0.5]) > 0)
    front = next(j for j, C in enumerate(cells) if C.margin([3.0, 1.0, 0.5]) > 0)
    corridor = 3 - behind - front
    first = {j: min(k for k, s in enumerate(per_step) if j in s) for j in range(3)}
    assert per_step[0] == {behind}
    assert first[corridor] >= int(np.ceil((1.25 - 0.3) / 0.06))
    assert first[front] >= first[corridor] + int(0.9 / 0.1)


def test_the_solved_rescue_stays_in_its_reachable_boxes(rescue_result, rescue):
    """Every crossing of the solved rescue, replayed through the bounds from its own start
    state: each state inside its box, each step's cell among the possible ones."""
    _, data, _ = rescue_result
    ws = Polytope.box(rescue.workspace_lo, rescue.workspace_hi)
    eps = rescue.settings.epsilon
    (cells,) = outside_cells(rescue.regions["O"], ws, eps)
    checked = 0
    for vj in data["vehicles"]:
        traj = vj["trajectory"]
        for sj in vj["subtasks"]:
            if sj["mode"] != "steer":
                continue
            a, b = sj["start_step"], sj["end_step"]
            states = np.array([traj[k]["state"] for k in range(a, b + 1)])
            boxes, hints = _wall_reach(rescue, states[0], b - a, eps)
            for k, x in enumerate(states):
                lo, hi = boxes[k]
                assert np.all(x >= lo - 1e-6) and np.all(x <= hi + 1e-6), (sj["name"], k)
                inside = {j for j, C in enumerate(cells) if C.margin(x[:3]) >= eps - 1e-6}
                assert inside & hints[("O", eps)][0][k], (sj["name"], k)
            checked += 1
    assert checked == 6


def test_pruning_keeps_the_optimum(rescue, monkeypatch):
    """q1/CF's effort MILP with and without the free-space bounds: the same optimum."""
    import mtlc.problem as problem

    c = Composer(rescue)
    v = rescue.vehicles[0]
    plan = Plan(rescue, [], "fast", "cbc")
    x, step = v.x0, 0
    for i in range(2):  # AA', AC: the start of CF
        sp = c.solve_subtask(c.problem(v, i, x, step, {}), plan)
        x, step = sp.states[-1], sp.end_step
    highs = make_solver("highs")
    pruned = c.problem(v, 2, x, step, {}).build()
    best = highs.solve(pruned.prob).objective
    monkeypatch.setattr(problem, "free_space_boxes", lambda mission, mode, boxes, *a: (boxes, {}))
    full = c.problem(v, 2, x, step, {}).build()
    assert full.binaries >= pruned.binaries
    # each solve is proven to the inputs' resolution (solver.cost_tolerance), no closer
    tol = cost_tolerance(pruned.prob, c.solver.config.input_resolution)
    assert highs.solve(full.prob).objective == pytest.approx(best, abs=tol)
    assert c.solver.solve(pruned.prob).objective == pytest.approx(best, abs=tol)


INSIDE = """
mission inside
workspace [0, 6] x [0, 4]
timestep 1 s
region wall = box [2.8, 3.2] x [0, 4] - box [2.8, 3.2] x [1.8, 2.2]
region R = box [3.4, 5.5] x [0, 4]
region G = box [4.5, 5.5] x [0.5, 1.5]
obstacle wall
model di = linear {
    A [[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]]
    B [[0, 0], [0, 0], [1, 0], [0, 1]]
    position (0, 1)
    max_input (0.5, 0.5)
    min_state (0, 0, -1, -1)
    max_state (6, 4, 1, 1)
}
vehicle r : di {
    state (3.6, 3, 0, 0)
    task go : move { always in R and eventually [0, 8 steps] in G }
}
"""


def test_a_region_the_vehicle_is_kept_in_cuts_its_boxes(monkeypatch):
    """`always in R` with R beside the wall: no step's box comes near the wall's east
    face, so its labels go (those of the door's band stay); the optimum is the one
    without the cut."""
    from mtlc.checker import check
    from mtlc.compose import Composer
    from mtlc.errors import Source
    from mtlc.parser import parse
    from mtlc.problem import SubtaskProblem
    from mtlc.solver import CBC

    m = check(parse(INSIDE, "inside.mtl"), Source("inside.mtl", INSIDE))
    v = m.vehicles[0]

    def solved(problem):
        milp = problem.build()
        res = CBC().solve(milp.prob)
        assert res.status.value == "optimal"
        return milp, res.objective

    problem = Composer(m).problem(v, 0, v.x0, 0, {})
    cut, cost = solved(problem)
    monkeypatch.setattr(SubtaskProblem, "_kept_inside", lambda self, boxes: boxes)
    whole, whole_cost = solved(Composer(m).problem(v, 0, v.x0, 0, {}))

    def labels(milp):
        return sum(1 for _, ys in milp.encoder._labels.values() for y in ys.values()
                   if not isinstance(y, int))

    assert labels(cut) < labels(whole)
    assert cut.binaries < whole.binaries and cut.constraints < whole.constraints
    assert cost == pytest.approx(whole_cost, abs=1e-6)
    for k in range(1, cut.N + 1):  # every step's position inside R's box
        assert cut.x[k][0].lowBound >= 3.4 - 1e-9 and cut.x[k][0].upBound <= 5.5 + 1e-9


def test_min_steps_never_exceeds_the_solved_rescues_first_visit(rescue_result, rescue):
    """The least steps to a region (mtlc.reach.min_steps, a relaxation of the MILP) is a
    lower bound: every sub-task of the solved rescue with a top-level `eventually ... in R`
    reaches R no sooner than it says (its effort-optimal plans arrive at the last step;
    the bounds are 9-28 steps), and the bound is not vacuous."""
    from mtlc.milp import conjuncts
    from mtlc.model import Op
    from mtlc.reach import min_steps
    _, data, _ = rescue_result
    checked = 0
    for v, vj in zip(rescue.vehicles, data["vehicles"]):
        traj = vj["trajectory"]
        for task, sj in zip(v.tasks, vj["subtasks"]):
            mode = v.modes[task.mode]
            a = sj["start_step"]
            for part in conjuncts(task.formula):
                if part.op is not Op.EVENTUALLY or part.args[0].op is not Op.IN:
                    continue
                (P,) = rescue.regions[part.args[0].region].pieces
                first = next(k for k in range(sj["end_step"] - a + 1)
                             if np.all(P.A @ np.array(traj[a + k]["state"])[:3] <= P.b + 1e-6))
                bound = min_steps(mode.dynamics, mode, np.array(traj[a]["state"]), [(P.A, P.b)])
                assert bound <= first + 1e-6, (v.name, task.name, bound, first)
                assert first == 0 or bound >= 1
                checked += 1
    assert checked >= 10
