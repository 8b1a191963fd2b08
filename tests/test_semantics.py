"""How a vehicle's last sub-task ends (docs/composition.md) and state bounds on `linear`
models (docs/language.md), on small missions solved for real."""

import re

import numpy as np

import pytest

from mtlc.checker import check
from mtlc.compose import plan_mission
from mtlc.errors import MtlcError, NoPlanError
from mtlc.parser import parse
from mtlc.verify import verify_plan

from conftest import mission

# stlpy's reach-avoid scenario, judged at the samples as stlpy does: its plans cross the
# obstacle's corner between samples (docs/encoding.md, "Between samples")
PLANE = """
workspace [0, 10] x [0, 10]
timestep 1 s
settings { segments samples }
region obstacle = box [3, 5] x [4, 6]
region goal     = box [7, 8] x [8, 9]
region home     = box [0, 2] x [0, 3]
"""
DI = "model di = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }\n"
STLPY_DI = """
model di = linear {
    A [[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]]
    B [[0, 0], [0, 0], [1, 0], [0, 1]]
    position (0, 1)  max_input (0.5, 0.5)
    min_state (0, 0, -VMAX, -VMAX)  max_state (10, 10, VMAX, VMAX)
}
"""
REACH = "always [0, 10 s] not in obstacle and eventually [0, 10 s] in goal"


def solved(text: str, **kw):
    plan = plan_mission(mission(text), **kw)
    checks = verify_plan(plan)  # what mtlc requires of a plan (samples-only: the warning aside)
    assert all(c.ok for c in checks if c.required), [c for c in checks if not c.ok]
    return plan


def test_a_vehicle_alone_ends_its_last_sub_task_free():
    """stlpy's reach-avoid with |v| <= 1 per axis: the goal is reachable in 10 s but not
    with a stop there, and nothing in the file asks for one."""
    plan = solved(PLANE + DI + f"vehicle r : di {{ start (1, 2)  task reach : move {{ {REACH} }} }}")
    end = plan.vehicles[0].subpaths[-1].states[-1]
    assert np.abs(end[2:]).max() > 0.1  # still moving: the plan ends there


def test_an_end_condition_is_honoured_and_named_when_it_fails():
    ok = solved(PLANE + DI + "vehicle r : di { start (1, 2)  task t : move { "
                "eventually [0, 10 s] in goal  end in goal } }")
    assert ok.mission.regions["goal"].contains(ok.vehicles[0].subpaths[-1].states[-1][:2])
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(PLANE + DI + "vehicle r : di { start (1, 2)  task t : move { "
                             f"{REACH}  end in home }} }}"))
    msg = str(e.value)
    assert "last sub-task" in msg and "end in home" in msg
    assert "next sub-task" not in msg


def test_switches_and_a_fleet_still_end_at_rest():
    """Between sub-tasks the vehicle switches at rest; with another vehicle in the mission,
    the last sub-task ends at rest too (it stays parked while the other flies)."""
    two = (PLANE + DI + "vehicle a : di { start (1, 2)  task go : move { eventually [0, 10 s] "
           "in goal }  task back : move { eventually [0, 12 s] in home } }\n"
           "vehicle b : di { start (9, 1)  task go : move { eventually [0, 10 s] in goal } }\n")
    plan = solved(two)
    for vp in plan.vehicles:
        for sp in vp.subpaths:
            assert np.abs(sp.states[-1][2:]).max() < 1e-6, (vp.vehicle.name, sp.task.name)


def test_land_ends_on_the_ground_at_rest():
    text = """
workspace [0, 4] x [0, 4] x [0, 2]
timestep 0.2 s
region pad = box [0.5, 1.5] x [0.5, 1.5]
model quad = quadrotor { mass 0.5 kg }
vehicle q : quad {
    start (1, 1, 1)
    task down : land { always in pad  horizon 5 s }
}
"""
    end = solved(text).vehicles[0].subpaths[-1].states[-1]
    assert end[2] == pytest.approx(0.0, abs=1e-6)
    assert np.abs(end[3:]).max() < 1e-6


@pytest.mark.parametrize("vmax", [0.4, 0.9])
def test_a_plan_never_leaves_the_state_bounds(vmax):
    text = (PLANE + STLPY_DI.replace("VMAX", str(vmax)) +
            f"vehicle r : di {{ state (1, 2, 0, 0)  task t : move {{ {REACH} }} }}")
    if vmax < 0.5:  # 9 m to go at 0.4 m/s: out of reach in 10 steps
        with pytest.raises(NoPlanError):
            plan_mission(mission(text))
        return
    x = solved(text).vehicles[0].subpaths[0].states
    assert np.abs(x[:, 2:]).max() <= vmax + 1e-7
    assert np.abs(x[:, 2:]).max() > 0.95 * vmax  # the bound is what limits the plan


def test_inf_bounds_leave_a_state_free():
    text = (PLANE + STLPY_DI.replace("-VMAX, -VMAX", "-inf, -inf").replace("VMAX, VMAX", "inf, inf")
            + f"vehicle r : di {{ state (1, 2, 0, 0)  task t : move {{ {REACH} }} }}")
    m = mission(text)
    G, h = m.vehicles[0].modes["move"].phases[0]
    assert len(h) == 4  # the positions' four bounds, nothing on the velocities
    solved(text)


def test_a_double_integrator_starts_with_the_given_velocity():
    plan = solved(PLANE + DI + "vehicle r : di { start (1, 2)  velocity (0.5, 0.5)  "
                  f"task reach : move {{ {REACH} }} }}")
    assert plan.vehicles[0].subpaths[0].states[0][2:] == pytest.approx([0.5, 0.5])


def test_state_bounds_print_and_parse_back():
    from mtlc.printer import print_mission
    text = PLANE + STLPY_DI.replace("-VMAX, -VMAX", "-inf, -1").replace("VMAX, VMAX", "inf, 1") + \
        "vehicle r : di { state (1, 2, 0, 0)  task t : move { eventually [0, 10 s] in goal } }"
    tree = parse(text, "t.mtl")
    again = parse(print_mission(tree), "t.mtl")
    assert print_mission(again) == print_mission(tree)
    with pytest.raises(MtlcError):
        check(parse(text.replace("max_input (0.5, 0.5)", "max_input (0.5, -inf)"), "t.mtl"))


# ------------------------------------------------------------ "no plan" is confirmed
class Liar:
    """CBC's name and settings, but every answer is "infeasible"."""

    def __init__(self):
        from mtlc.solver import CBC
        real = CBC()
        self.name, self.config, self.settings = real.name, real.config, real.settings
        self.time_limit, self.gap, self.calls = None, None, 0

    def require(self):
        pass

    def crossing(self):
        return self  # (the race's relief is not what these test)

    def limited(self, seconds):
        return self

    def solve(self, prob, search="effort", time_limit=None):
        from mtlc.solver import SolveResult, Status
        self.calls += 1
        return SolveResult(Status.INFEASIBLE, None, 0.0, "cbc")


def test_an_infeasible_verdict_the_other_solver_refutes_is_a_solver_error():
    from mtlc.errors import SolverError
    text = PLANE + DI + f"vehicle r : di {{ start (1, 2)  task reach : move {{ {REACH} }} }}"
    with pytest.raises(SolverError) as e:
        plan_mission(mission(text), solver=Liar())
    assert e.value.exit_code == 4
    msg = str(e.value)
    assert "cbc proves it infeasible" in msg
    assert "highs finds a plan" in msg or "scip finds a plan" in msg


def test_an_agreed_infeasible_verdict_says_so():
    """The goal is reachable in time (so no bound rules it out before the MILP), but the
    formula asks for the goal and, in a form the check pass does not read (`always not in
    goal` it reports itself, tests/test_conflicts.py), forbids it: the solvers must say so,
    and agree."""
    text = PLANE + DI + ("vehicle r : di { start (1, 2)  task reach : move { "
                         "eventually [0, 10 s] in goal and always (not in goal or in home) } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="cbc")
    assert re.search(r"cbc and (scip|highs) agree", str(e.value))


def test_parts_that_fail_only_together_are_named_together_and_only_they():
    """B by 6 s, not in C before, and C by 8 s: each holds in some plan, not both (B to C
    is 3.5 m); the third conjunct is not part of it. Before, the first part whose dropping
    gave a plan was named alone, as if it "cannot be met"."""
    text = """
workspace [0, 8] x [0, 8]
timestep 0.5 s
region B = box [5, 6] x [5, 6]
region C = box [5, 6] x [0.5, 1.5]
region F = box [0.5, 1.5] x [6, 7]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle r : di { start (1, 1)
    task t : move { always [0, 2 s] not in F and (not in C until [0, 6 s] in B)
                    and eventually [0, 8 s] in C } }
"""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="highs")
    (d,) = e.value.diagnostics
    msg, hint = d.message, d.hint
    assert ("`not in C until [0, 6 s] in B` and `eventually [0, 8 s] in C` cannot be met "
            "together") in msg, msg
    assert "not in F" not in msg and "no plan meets them all at once" in hint
    # with the window a second longer it plans: the verdict was about the two together
    plan_mission(mission(text.replace("[0, 8 s] in C", "[0, 9 s] in C")), solver="highs")


def test_a_recurrence_too_fast_to_fly_names_what_recurs():
    """home and goal are at least 5 s apart at the mode's speed, but both must be visited
    within every 4 s: confirmed infeasible, and the hint says what must recur, how often,
    and what to loosen."""
    text = PLANE + DI + ("vehicle r : di { start (1, 2)  task patrol : move { "
                         "always [0, 6 s] (eventually [0, 4 s] in home and eventually "
                         "[0, 4 s] in goal) and always not in obstacle } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="highs")
    msg, hint = str(e.value), e.value.diagnostics[0].hint
    assert re.search(r"highs and (scip|cbc) agree", msg) and "always [0, 6 s]" in msg
    assert "within 4 s" in hint and "home and goal" in hint and "lengthen" in hint


def test_an_until_whose_regions_no_step_joins_says_so():
    """`in lane until in goal` with goal 3 m beyond lane, where the mode moves about 1 m a
    step: lane must hold up to the step before goal does, so no plan; the hint names the
    gap and the step."""
    text = PLANE + "region lane = box [0, 10] x [0, 5]\n" + DI + (
        "vehicle r : di { start (1, 2)  task go : move { in lane until [0, 12 s] in goal } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="highs")
    hint = e.value.diagnostics[0].hint
    assert "from lane into goal" in hint and "3.00 m apart along y" in hint
    assert "touch or overlap" in hint


def test_a_landing_kept_aloft_by_its_region_says_so():
    """`always in pad'` (1-1.5 m up) in a land sub-task, which must end on the ground: no
    plan, and the hint says the region keeps it aloft, not that it needs more time."""
    text = """
workspace [0, 4] x [0, 4] x [0, 3]
timestep 5 Hz
region pad = box [1, 2] x [1, 2]
region pad' = pad at altitude [1, 1.5]
model quad = quadrotor { mass 0.5 kg  inertia (0.0023, 0.0023, 0.004) kg*m^2 }
vehicle q : quad {
    start (1.5, 1.5, 0)
    task up   : takeoff { always in pad and eventually [0, 3 s] in pad' }
    task down : land { always in pad'  horizon 3 s }
}"""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="highs")
    msg, hint = str(e.value), e.value.diagnostics[0].hint
    assert "on the ground" in msg and "other vehicles" not in msg  # q flies alone
    assert "at least 1 m above the ground" in hint and "lengthen" not in hint


def test_the_second_opinion_is_asked_of_the_milp_proven_infeasible(monkeypatch):
    """a parks in the exclusive goal for good, so b cannot reach it: the round of b's
    search that keeps clear of a is what CBC proves infeasible, and the two other solvers
    are asked about that MILP, raced, as a feasibility question (no objective), as are the
    diagnosis's relaxations."""
    from mtlc import diagnose, race
    from mtlc.solver import CBC
    calls, asked = [], []

    def recorded(self, prob, search="effort", time_limit=None, _solve=CBC.solve, **kw):
        res = _solve(self, prob, search, time_limit, **kw)
        calls.append((self.name, search, len(prob.constraints), res.status))
        return res

    def raced(prob, entrants, search, limit, *a, _race=race.race, **kw):
        terms = [c for c in prob.objective.values() if c]
        asked.append(([s.name for s in entrants], search, len(prob.constraints), len(terms)))
        return _race(prob, entrants, search, limit, *a, **kw)

    monkeypatch.setattr(CBC, "solve", recorded)
    monkeypatch.setattr(race, "race", raced)
    text = PLANE + "exclusive goal\n" + DI + """
vehicle a : di { start (8, 2)  task park : move { eventually [0, 8 s] in goal } }
vehicle b : di { start (1, 2)  task reach : move { eventually [0, 12 s] in goal } }
priority a > b"""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver="cbc")
    assert re.search(r"cbc and (scip|highs) agree", str(e.value))
    assert "higher-priority a" in str(e.value)
    assert "--monolithic" in e.value.diagnostics[0].hint
    at = next(i for i, c in enumerate(calls) if c[3].value == "infeasible")
    proven = calls[at]
    assert all(c[1] == "feasibility" for c in calls[at + 1:])
    assert asked == [(list(diagnose.CONFIRMERS["cbc"]), "feasibility", proven[2], 0)]


def test_a_deadline_the_modes_limits_rule_out_is_reported_without_a_solver():
    """goal is 7.8 m away at 1 m/s per axis (and 0.5 m/s² from rest): 3 s is out of reach
    by a relaxation of the MILP, so no solver runs, and the hint gives the least time."""
    liar = Liar()
    text = PLANE + DI + ("vehicle r : di { start (1, 2)  task reach : move { "
                         "eventually [0, 3 s] in goal } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver=liar)
    assert liar.calls == 0
    assert "mode's limits rule it out" in str(e.value) and "`eventually [0, 3 s] in goal`" in str(e.value)
    assert "takes at least" in e.value.diagnostics[0].hint
    assert e.value.exit_code == 3


def test_a_per_axis_speed_limit_is_not_blamed_for_a_diagonal_the_wall_blocks():
    """A double integrator's `max_speed` is per axis, so a diagonal goes at √2 times it:
    goal, 17 m away as the crow flies, is 12 m per axis, reachable in 6.5 s of the 8; what
    fails is the wall across every fast path, and the hint must say that, not the distance."""
    text = """
workspace [0, 20] x [0, 20]
timestep 0.5 s
region goal = box [14, 16] x [14, 16]
region wall = box [6, 10] x [4, 16]
model cart = double_integrator { max_accel 1 m/s^2  max_speed 2 m/s }
vehicle c1 : cart {
  start (2, 2)
  task go : move { eventually [0, 8 s] in goal and always not in wall }
}"""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    hint = e.value.diagnostics[0].hint
    assert "takes at least" not in hint
    assert "rule out reaching it sooner than 6.5 s, within the 8 s deadline" in hint
    assert "enters wall" in hint
    solved(text.replace(" and always not in wall", ""))  # and without the wall it flies


ROOMS = """
workspace [0, 12] x [0, 6]
timestep 0.5 s
region east = box [9.5, 11.5] x [2, 4]
region wallN = box [5, 7] x [3.5, 6]
region wallS = box [5, 7] x [0, 2.5]
obstacle wallN, wallS
model bot = double_integrator { max_accel 1 m/s^2  max_speed 1.5 m/s }
vehicle a : bot { start (1.5, 3)  task go : move { eventually [0, 15 s] in east } }
"""


def test_a_deadline_its_bound_fits_but_speeding_up_does_not_is_blamed_on_the_time():
    """8 m at 1.5 m/s: the limits' bound (top speed from the first step) is 6 s, and the
    deadline 6 s; speeding up at 1 m/s^2 takes longer, so no plan exists even with no wall
    at all. The hint must not say the distance is not what fails, nor blame a wall."""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(ROOMS.replace("[0, 15 s]", "[0, 6 s]")))
    hint = e.value.diagnostics[0].hint
    assert "sooner than 6.0 s, within the 6 s deadline" in hint
    assert "even alone, with nothing in the way" in hint and "give it more time" in hint
    assert "not what fails" not in hint and "wall" not in hint
    solved(ROOMS.replace("[0, 15 s]", "[0, 7 s]"))


def test_under_cbc_the_diagnosis_asks_highs_first(monkeypatch):
    """The diagnosis's questions (has this relaxation any plan?) go to HiGHS first, briefly,
    when the mission's solver is CBC: CBC took seconds for each where HiGHS takes
    hundredths. The verdict, its hint and its confirmation are unchanged."""
    import mtlc.solver
    asked = []
    real = mtlc.solver.CBC.solve

    def recorded(self, prob, search="effort", *a, **k):
        asked.append(search)
        return real(self, prob, search, *a, **k)

    monkeypatch.setattr(mtlc.solver.CBC, "solve", recorded)
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(ROOMS.replace("[0, 15 s]", "[0, 6 s]")), solver="cbc")
    assert "even alone, with nothing in the way" in e.value.diagnostics[0].hint
    assert asked and "feasibility" not in asked, asked


def test_a_passage_closed_by_several_regions_names_them_all():
    """A plug in the gap between two walls: removing any one of the three opens a way, so
    the hint names the three together, not the first it tried."""
    text = ROOMS.replace("obstacle wallN, wallS", "region plug = box [5.5, 6.5] x [2, 4]\n"
                         "obstacle wallN, wallS, plug")
    with pytest.raises(NoPlanError) as e:  # (CBC takes half a minute to prove it: HiGHS)
        plan_mission(mission(text), solver="highs")
    hint = e.value.diagnostics[0].hint
    assert "wallN, wallS and plug together cut off every path" in hint, hint
    solved(ROOMS)


def test_a_tour_no_order_of_which_fits_is_reported_without_a_solver():
    """Three waypoints 5-7 m apart, all within 6 s at 1 m/s per axis: no order fits (the
    quickest needs 18 s, and with 18 s the mission plans), known from the limits alone;
    the hint names the quickest order and its least time."""
    liar = Liar()
    text = PLANE + DI + ("region a = box [1, 2] x [8, 9]\nregion b = box [8, 9] x [1, 2]\n"
                         "vehicle r : di { start (1, 2)  task tour : move { "
                         "eventually [0, 6 s] in goal and eventually [0, 6 s] in a and "
                         "eventually [0, 6 s] in b } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver=liar)
    assert liar.calls == 0
    assert "no order of visiting goal, a and b meets their deadlines" in str(e.value)
    hint = e.value.diagnostics[0].hint
    assert hint.startswith("from its start (1, 2), the quickest order, ")
    assert "takes at least 18.0 s" in hint
    assert "the deadline is 6 s" in hint
    solved(text.replace("6 s", "18 s"))


def test_a_start_that_breaks_step_0_is_reported_without_a_solver():
    liar = Liar()
    text = PLANE + DI + f"vehicle r : di {{ start (4, 5)  task reach : move {{ {REACH} }} }}"
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text), solver=liar)
    assert liar.calls == 0
    assert "cannot start" in str(e.value) and "not in obstacle" in str(e.value)
    # shown at the formula's part that is false, the hint pointing at the start's line
    (d,) = e.value.diagnostics
    line = text.splitlines()[d.span.line - 1]
    assert line[d.span.column - 1:].startswith("always [0, 10 s] not in obstacle"), line
    assert f"move the vehicle's start (line {d.span.line})" in d.hint
    declared = text.replace("region home", "obstacle obstacle\nregion home")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(declared.replace(REACH, "eventually [0, 10 s] in goal")), solver=liar)
    assert liar.calls == 0 and "inside obstacle obstacle" in str(e.value)
    (d,) = e.value.diagnostics  # at the start itself
    line = declared.splitlines()[d.span.line - 1]
    assert line[d.span.column - 1:].startswith("(4, 5)"), line


def test_a_closed_window_is_blamed_on_the_wall_not_the_deadline():
    """`region O = W` closes the rescue's window: q1/CF is rightly infeasible, and the
    straight line to F fits in its deadline, so the hint names what cuts every path."""
    from conftest import MISSIONS
    text = (MISSIONS / "rescue.mtl").read_text().replace("region O  = W - E", "region O  = W")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    msg, hint = str(e.value), e.value.diagnostics[0].hint
    assert "q1/CF" in msg and "in F" in msg
    assert "within the 10 s deadline" in hint and "enters O" in hint
    assert "takes at least" not in hint


def test_a_wait_too_short_for_the_other_vehicle_is_blamed_on_its_plan():
    """q2 hovers at D until q1 has left C; with a 1 s horizon q1 is still in C when the
    wait must end: the hint reads q1's plan, not q2's own motion."""
    from conftest import MISSIONS
    text = (MISSIONS / "rescue.mtl").read_text().replace("horizon 8 s", "horizon 1 s")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    msg, hint = str(e.value), e.value.diagnostics[0].hint
    assert "q2/D" in msg and "until not q1 in C" in msg
    assert "on q1's plan, `not q1 in C` holds at no step" in hint
    assert "10–11 s of the mission" in hint


def test_a_short_deadline_is_still_blamed_on_the_distance():
    text = PLANE + DI + ("vehicle r : di { start (1, 2)  task reach : move { "
                         "eventually [0, 3 s] in goal } }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    assert "takes at least" in e.value.diagnostics[0].hint


# ------------------------------------------------------------ how good a stopped plan is
def test_a_stopped_sub_task_reports_its_bound_gap_and_the_count():
    """A sub-task stopped at its limit (status feasible) shows its best bound and gap in
    the table and the JSON, and the mission line counts the unproven sub-tasks."""
    import dataclasses
    import io

    from rich.console import Console

    from mtlc.report import plan_to_json, print_plan
    from mtlc.solver import Status

    plan = solved(PLANE + DI + f"vehicle r : di {{ start (1, 2)  task reach : move {{ {REACH} }} }}")
    sp = plan.vehicles[0].subpaths[0]
    assert plan_to_json(plan)["unproven"] == 0
    cost = sp.result.objective
    sp.result = dataclasses.replace(sp.result, status=Status.FEASIBLE, bound=cost * 0.75)
    data = plan_to_json(plan)
    t = data["vehicles"][0]["subtasks"][0]
    assert data["unproven"] == 1
    assert t["bound"] == pytest.approx(cost * 0.75) and t["gap"] == pytest.approx(0.25)
    out = io.StringIO()
    print_plan(plan, [], Console(file=out, width=250))
    text = out.getvalue()
    assert "gap 25.0%" in text and "1 of 1 sub-tasks stopped at the time limit" in text


END_TOO_LATE = """
workspace [0, 10] x [0, 10]
timestep 0.5 s
region home = box [0, 2] x [0, 2]
region C = box [4, 5] x [0, 3]
model di = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }
vehicle r : di {
  start (1, 1)
  task a : move { eventually [0, 4 s] in C }
  task b : move { not in C until [0, 5 s] in home }
}
"""


def test_a_hand_off_that_cannot_be_met_names_what_the_next_sub_task_asks():
    """C is reached at 4 s at the earliest, still at speed: `a` cannot also end at rest
    outside C, as `b`'s `not in C until ...` needs at its start. The message says which
    sub-task must start and every requirement, the formula's in its own words."""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(END_TOO_LATE))
    msg = str(e.value)
    assert "r/a (move) is infeasible" in msg and "it cannot end as r/b must start: at rest" in msg
    assert "with `(not in C) or in home` (what `not in C until [0, 5 s] in home` asks" in msg
    assert "later deadline" in e.value.diagnostics[0].hint


def test_a_clearance_on_a_sub_task_with_no_plan_at_all_says_why():
    """With a clearance, when not even epsilon can be kept, the sub-task has no plan with or
    without one: the error is the plain verdict's, not 'cannot keep a clearance'."""
    text = END_TOO_LATE.replace("eventually [0, 4 s] in C }",
                                "eventually [0, 4 s] in C  clearance 0.1 m }")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    msg = str(e.value)
    assert "r/a (move) is infeasible, with or without a clearance: it cannot end as r/b" in msg


PARKED = """
workspace [0, 10] x [0, 6]
timestep 0.5 s
settings { min_separation 0.8 m }
region dock = box [4.7, 5.3] x [2.7, 3.3]
region R = box [8, 9] x [2.5, 3.5]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle a : di { start (1.5, 3)  task go : move { eventually [0, 8 s] in dock } }
vehicle b : di { start (8.5, 3)
    task wait : move { always in R  horizon 10 s }
    task go : move { eventually [0, 8 s] in dock } }
"""


def test_a_conflict_with_a_vehicle_parked_where_its_plan_ended_names_what_helps():
    """a's cheapest plan ends in the small dock and a stays there, so b, planned after it,
    never gets in: more time cannot help, a priority the other way does (the first the
    hint names)."""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(PARKED), solver="highs")
    (d,) = e.value.diagnostics
    assert "conflicts with the plan of higher-priority a" in d.message
    assert d.hint.startswith("a's plan is fixed when this one is made, and each vehicle "
                             "stays where its plan ends: put this vehicle first in `priority`")
    plan_mission(mission(PARKED + "priority b > a\n"), solver="highs")
