"""A detour (mtlc.detour, Composer.detour_start): a sub-task whose straight way a box-like
obstacle blocks starts from the plan of a grid path round it."""

import numpy as np

from mtlc import detour
from mtlc.compose import Composer
from mtlc.geometry import Polytope
from mtlc.objectives import Effort
from mtlc.solver import HiGHS, SolveResult, Status
from mtlc.verify import verify_plan

from conftest import mission

RACK = """
workspace [0, 12] x [0, 8]
timestep 2 Hz
region rack = box [2, 10] x [3.5, 4.5]
obstacle rack
region goal = box [5.5, 6.5] x [6, 7]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1.5 m/s }
vehicle r : di {
    start (6, 1)
    task go : move { eventually [0, 20 s] in goal and always not in rack }
}
"""


def test_a_grid_path_goes_round_the_obstacle_and_is_timed_from_rest_to_rest():
    rack = Polytope.box(np.array([2.0, 3.5]), np.array([10.0, 4.5]))
    goal = Polytope.box(np.array([5.5, 6.0]), np.array([6.5, 7.0]))
    path = detour.grid_path(np.array([6.0, 1.0]), [goal], [rack], [0, 0], [12, 8], 0.1)
    assert np.allclose(path[0], [6, 1]) and np.all(goal.A @ path[-1] <= goal.b)
    assert np.all(np.any(path @ rack.A.T > rack.b + 0.1, axis=1))  # every vertex clear
    assert path[:, 0].min() < 2.0 or path[:, 0].max() > 10.0  # round one of its ends
    points = detour.timed(path, 40, 30)
    assert np.allclose(points[0], path[0]) and np.allclose(points[30:], path[-1])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert steps[0] < steps[15] and steps[29] < steps[15]  # slow at both ends
    # no node path: the goal walled in
    shut = [Polytope.box(np.array([0.0, 5.0]), np.array([12.0, 5.5]))]
    assert detour.grid_path(np.array([6.0, 1.0]), [goal], shut, [0, 0], [12, 8], 0.1) is None


def test_the_detour_is_a_plan_of_the_milp_round_the_rack():
    m = mission(RACK)
    c = Composer(m, solver="highs", pipeline=False)
    v = m.vehicles[0]
    problem = c.problem(v, 0, v.x0, 0, {})
    goal = c.detour_goal(problem, Effort())
    assert goal is not None and goal.args[0].region == "goal"
    out = c.detour_start(problem, Effort(), goal)
    assert out.result.status is Status.FEASIBLE and out.result.objective > 0
    states = out.milp.states()
    assert states.shape == (problem.task.horizon + 1, 4)
    rack = m.regions["rack"].pieces[0]
    assert np.all(np.any(states[:, :2] @ rack.A.T > rack.b, axis=1))
    short = mission(RACK.replace("eventually [0, 20 s]", "eventually [0, 12 s]"))
    p = Composer(short, solver="highs").problem(short.vehicles[0], 0, short.vehicles[0].x0, 0, {})
    assert Composer(short, solver="highs").detour_goal(p, Effort()) is None  # 24 steps


class _NoPlan(HiGHS):
    """A solver that never finds a plan of a MILP in its time (the detour's completion
    runs on a HiGHS of its own)."""

    def solve(self, prob, search="effort", time_limit=None, warm_start=False):
        return SolveResult(Status.TIMEOUT, None, 0.01, self.name)


def test_a_sub_task_whose_milp_finds_nothing_keeps_the_detours_plan():
    """The plan the search falls back on: verified, unproven, with no bound. With a solver
    that finds plans, the search's own optimum (the detour's plan is dearer)."""
    plan = Composer(mission(RACK), solver=_NoPlan(), pipeline=False).plan()
    res = plan.vehicles[0].subpaths[0].result
    assert res.status is Status.FEASIBLE and res.objective > 0
    assert all(ch.ok for ch in verify_plan(plan))
    proven = Composer(mission(RACK), solver="highs", pipeline=False).plan()
    best = proven.vehicles[0].subpaths[0].result
    assert best.status is Status.OPTIMAL and best.objective < res.objective
