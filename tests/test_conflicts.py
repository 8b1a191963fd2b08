"""Vehicles the mission itself puts in each other's way (mtlc.conflicts): reported before
anything is solved (and never for a mission that plans: tests/test_deadlines.py runs the
shipped missions and fixtures through both passes)."""

import pytest
from typer.testing import CliRunner

from mtlc.cli import app
from mtlc.compose import plan_mission
from mtlc.conflicts import required_conflicts
from mtlc.errors import NoPlanError

from conftest import mission
from test_deadlines import NoSolver


def _door(a_window: str, b_window: str, extra: str = "", size: str = "[4.5, 5.5] x [2.5, 3.5]",
          exclusive: bool = True) -> str:
    return f"""
workspace [0, 10] x [0, 6]
timestep 1 s
{extra}
region doorway = box {size}
{"exclusive doorway" if exclusive else ""}
region L = box [2.5, 3.5] x [2.5, 3.5]
region R = box [6.5, 7.5] x [2.5, 3.5]
model di = double_integrator {{ max_accel 1 m/s^2  max_speed 1 m/s }}
vehicle a : di {{ start (3, 3)
    task t : move {{ eventually [8 s, 12 s] in R and always {a_window} in doorway }} }}
vehicle b : di {{ start (7, 3)
    task w : move {{ always [0, 2 s] in R }}
    task t : move {{ eventually [6 s, 10 s] in L and always {b_window} in doorway }} }}
"""


def test_an_exclusive_region_both_must_hold_at_once_is_reported_before_any_solver():
    """a in the doorway at 4-6 s; b's second sub-task starts at 2 s, so its [3 s, 5 s] is
    5-7 s of the mission: they overlap at 5-6 s, at b's formula (the lower priority)."""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(_door("[4 s, 6 s]", "[3 s, 5 s]")), solver=NoSolver())
    (d,) = e.value.diagnostics
    assert d.message.startswith("b/t and a/t must both be in doorway at 5–6 s of the mission")
    assert "exclusive region doorway admits one vehicle at a time" in d.message
    assert d.span.line == 14 and "(a, line 11)" in d.hint


def test_windows_that_only_touch_the_mission_clock_apart_are_not_a_conflict():
    m = mission(_door("[4 s, 6 s]", "[5 s, 7 s]"))  # b's 7-9 s of the mission
    assert required_conflicts(m) == []


def _pad(b_first: bool = False, b_leaves: bool = False) -> str:
    """a lands on the exclusive pad at 0-4 s and stays; b is there later (or first)."""
    wait_a = "task w : move { always [0, 6 s] in L }" if b_first else ""
    wait_b = "" if b_first else "task w : move { always [0, 6 s] in R }"
    leave_b = "task off : move { eventually [0, 4 s] in R and always [4 s, 4 s] in R }" if b_leaves else ""
    return f"""
workspace [0, 10] x [0, 6]
timestep 1 s
region pad = box [4.5, 5.5] x [2.5, 3.5]
exclusive pad
region L = box [2.5, 3.5] x [2.5, 3.5]
region R = box [6.5, 7.5] x [2.5, 3.5]
model di = double_integrator {{ max_accel 1 m/s^2  max_speed 1 m/s }}
vehicle a : di {{ start (3, 3)
    {wait_a}
    task t : move {{ eventually [0, 3 s] in pad and always [3 s, 4 s] in pad }} }}
vehicle b : di {{ start (7, 3)
    {wait_b}
    task t : move {{ eventually [0, 3 s] in pad and always [3 s, 4 s] in pad }}
    {leave_b} }}
"""


def test_a_vehicle_parked_in_an_exclusive_region_keeps_the_others_out_to_the_end():
    """A vehicle stays where its plan ends (docs/composition.md): a ends in the pad at 4 s,
    and b is required there at 9-10 s; the message says a stays, the hint that no window
    or priority helps. The same with b parked first and a there later."""
    (d,) = required_conflicts(mission(_pad()))
    assert d.message.startswith("b/t and a/t must both be in pad at 9–10 s of the mission")
    assert "and a stays in it after its last sub-task" in d.message
    assert "let a end outside pad" in d.hint and "whatever the plan or the priority" in d.hint
    assert "move one of the windows" not in d.hint
    (d,) = required_conflicts(mission(_pad(b_first=True)))
    assert "b stays in it after its last sub-task" in d.message and "9–10 s" in d.message
    # b leaving the pad before a comes is no conflict; only b parked after a's end is
    assert required_conflicts(mission(_pad(b_first=True, b_leaves=True))) == []


def test_a_region_too_small_for_the_separation_is_a_conflict_only_below_it():
    small = "[4.8, 5.2] x [2.8, 3.2]"  # 0.4 m a side
    for sep, found in (("0.5 m", 1), ("0.4 m", 0)):
        text = _door("[4 s, 6 s]", "[3 s, 5 s]", f"settings {{ min_separation {sep} }}",
                     size=small, exclusive=False)
        diags = required_conflicts(mission(text))
        assert len(diags) == found, sep
    assert "too small for two vehicles kept 0.5 m apart" in required_conflicts(mission(
        _door("[4 s, 6 s]", "[3 s, 5 s]", "settings { min_separation 0.5 m }", size=small,
              exclusive=False)))[0].message


def test_a_region_at_every_altitude_leaves_room_above_and_below():
    text = _door("[4 s, 6 s]", "[3 s, 5 s]", "settings { min_separation 0.5 m }",
                 size="[4.8, 5.2] x [2.8, 3.2]", exclusive=False)
    text = text.replace("workspace [0, 10] x [0, 6]", "workspace [0, 10] x [0, 6] x [0, 3]")
    text = text.replace("start (3, 3)", "start (3, 3, 1)").replace("start (7, 3)", "start (7, 3, 1)")
    assert required_conflicts(mission(text)) == []


def test_check_exits_3_on_a_conflict(tmp_path):
    path = tmp_path / "door.mtl"
    path.write_text(_door("[4 s, 6 s]", "[3 s, 5 s]"))
    res = CliRunner().invoke(app, ["check", str(path)])
    assert res.exit_code == 3 and "must both be in doorway" in res.output
    assert "Traceback" not in res.output


APART = """
workspace [0, 10] x [0, 6]
timestep 1 s
region A = box [1, 2] x [1, 2]
region B = box [6, 7] x [1, 2]
region AB = box [1.5, 6.5] x [1, 2]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle a : di { start (1.5, 1.5)
  task t : move { always [0, 5 s] in A and always [3 s, 8 s] in B } }
"""


def test_one_vehicle_in_two_regions_that_do_not_meet_is_reported_at_the_later_formula():
    (d,) = required_conflicts(mission(APART))
    assert d.message == ("a/t must be in A and in B at 3–5 s of the mission: A and B do not "
                         "meet")
    assert d.span.line == 9 and d.span.column == 44 and "(line 9)" in d.hint
    # regions that meet are no conflict (the plan then has to be in both)
    assert required_conflicts(mission(APART.replace("in B }", "in AB }"))) == []


def test_a_handoff_between_regions_that_do_not_meet_names_both_sub_tasks():
    text = APART.replace(
        "task t : move { always [0, 5 s] in A and always [3 s, 8 s] in B } }",
        "task t : move { eventually [0, 5 s] in A  end in A }\n"
        "  task u : move { always in B  horizon 5 s } }")
    (d,) = required_conflicts(mission(text))
    assert d.message.startswith("a (a/t, then a/u) must be in A and in B at 5 s of the mission")
    assert "`end in A` (line 9)" in d.hint and d.span.line == 10


def test_the_mode_alone_is_not_held_to_the_formula_s_regions():
    """mtlc.diagnose asks whether the mode's limits alone leave a trajectory (the formula
    left out); the position boxes an `always [a, b] in R` cuts were kept then, and a
    formula that could not be met was reported as "even without its formula, the mode's
    limits ... leave no trajectory"."""
    from mtlc.compose import Composer
    from mtlc.problem import PLAIN
    from mtlc.solver import HiGHS

    m = mission(APART.replace("always [0, 5 s] in A and always [3 s, 8 s] in B",
                              "always [2 s, 4 s] in B"))
    v = m.vehicles[0]
    problem = Composer(m, solver="highs", pipeline=False).problem(v, 0, v.x0, 0, {})
    alone = problem.relaxed(include_formula=False)
    assert HiGHS().solve(alone.build(PLAIN).prob).status.has_solution
    assert not HiGHS().solve(problem.build(PLAIN).prob).status.has_solution


INWALL = """
workspace [0, 10] x [0, 6]
timestep 1 s
region wall = box [4, 6] x [0, 6]
obstacle wall
region goal = box [4.5, 5.5] x [2, 3]
region edge = box [3.5, 4.5] x [2, 3]
region home = box [1, 2] x [1, 2]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle a : di { start (1.5, 1.5)
  task t : move { eventually [0, 10 s] in goal }
  task u : move { always [0, 2 s] in home and always [1 s, 3 s] not in home } }
"""


def test_a_goal_inside_an_obstacle_and_a_region_required_and_kept_out_of_are_reported():
    diags = required_conflicts(mission(INWALL))
    assert [d.span.line for d in diags] == [11, 12]
    assert diags[0].message == ("a/t: `eventually [0, 10 s] in goal` cannot be met: at 0–10 s "
                                "of the mission goal lies inside the obstacle wall")
    assert "`region wall' = wall - goal`" in diags[0].hint
    assert diags[1].message.endswith(
        "at 11–12 s of the mission `always [1 s, 3 s] not in home` (line 12) keeps a out of home")


def test_a_goal_partly_outside_the_obstacle_is_no_conflict():
    text = INWALL.replace("in goal }", "in edge }").replace(
        "and always [1 s, 3 s] not in home", "")
    assert required_conflicts(mission(text)) == []


def test_the_monolithic_baseline_stops_on_a_conflict_before_its_milp(monkeypatch):
    """One MILP has the composition's windows too: it was built, solved and called
    infeasible."""
    import mtlc.monolithic

    def no_milp(*a, **k):
        raise AssertionError("the monolithic MILP was built")

    monkeypatch.setattr(mtlc.monolithic, "build_monolithic", no_milp)
    with pytest.raises(NoPlanError) as e:
        mtlc.monolithic.plan_monolithic(mission(_door("[4 s, 6 s]", "[3 s, 5 s]")))
    assert "must both be in doorway at 5–6 s" in e.value.message


@pytest.mark.parametrize("b_start,sep,found", [
    ("(3.3, 3.4)", "0.5 m", "b starts 0.4 m from a"),   # 0.4 m apart along y: too close
    ("(3.6, 3.4)", "0.5 m", None),                      # 0.6 m along x: the inf-norm's apart
    ("(3.3, 3.4)", "0.3 m", None),
])
def test_vehicles_that_start_closer_than_the_separation_are_reported_at_the_start(
        b_start, sep, found):
    text = _door("[4 s, 6 s]", "[5 s, 7 s]", f"settings {{ min_separation {sep} }}")
    text = text.replace("start (7, 3)", f"start {b_start}")
    diags = [d for d in required_conflicts(mission(text))
             if "start" in d.message and "cannot start" not in d.message]
    if found is None:
        assert diags == []
        return
    (d,) = diags
    assert d.message.startswith(found) and "closer than `min_separation` 0.5 m" in d.message
    assert (d.span.line, d.span.column) == (12, 24) and "at least 0.5 m away" in d.hint


def test_vehicles_that_start_in_one_exclusive_region_are_reported():
    text = _door("[4 s, 6 s]", "[5 s, 7 s]").replace("start (3, 3)", "start (5, 3)")
    text = text.replace("start (7, 3)", "start (5.2, 3.2)")
    (d,) = [d for d in required_conflicts(mission(text))
            if "start" in d.message and "cannot start" not in d.message]
    assert d.message == ("b and a both start in the exclusive region doorway, which admits "
                         "one vehicle at a time")
    assert (d.span.line, d.span.column) == (12, 24) and d.hint == "start one of them outside doorway"


def test_a_start_that_breaks_the_first_formula_is_reported_by_check(tmp_path):
    """The start is known before anything is solved: a first sub-task whose formula is
    already false there (`always not in ramp`, started on the ramp) is `check`'s exit 3,
    at the part that is false."""
    text = _door("[4 s, 6 s]", "[5 s, 7 s]", "region ramp = box [2, 4] x [2, 4]")
    text = text.replace("always [4 s, 6 s] in doorway", "always [4 s, 6 s] in doorway and always not in ramp")
    f = tmp_path / "ramp.mtl"
    f.write_text(text)
    res = CliRunner().invoke(app, ["check", str(f)])
    assert res.exit_code == 3, res.output
    assert "a/t (move) cannot start: `always not in ramp` is already false at its start (3, 3)" in res.output
    assert "move the vehicle's start (line 10)" in res.output


@pytest.mark.parametrize("formula,message,hint", [
    ("false  horizon 2 s", "`false` is already false wherever it starts",
     "it holds at no start: change the formula"),
    ("not q1 in A and eventually [0, 8 s] in B",
     "`not q1 in A` is already false at the first step, where q1 starts at (1.5, 1.5)",
     "at the first step it depends on where q1 starts, not q2: move its start, or change the formula"),
])
def test_a_first_step_no_start_of_this_vehicle_can_mend_says_so(formula, message, hint):
    """The hint of a first step already broken names what decides it: a constant, or
    where another vehicle starts, not this vehicle's start."""
    text = f"""workspace [0, 10] x [0, 10]
timestep 0.5 s
region A = box [1, 2] x [1, 2]
region B = box [6, 7] x [6, 7]
model di = double_integrator {{ max_accel 1 m/s^2  max_speed 1 m/s }}
vehicle q1 : di {{ start (1.5, 1.5)  task t : move {{ eventually [0, 8 s] in B }} }}
vehicle q2 : di {{ start (8, 1.5)  task t : move {{ {formula} }} }}
priority q1 > q2
"""
    (d,) = required_conflicts(mission(text))
    assert d.message == f"q2/t (move) cannot start: {message}" and d.hint == hint


def test_a_goal_declared_an_obstacle_itself_says_so():
    """`eventually in G` with `obstacle G`: the hint told the user to cut G out of G."""
    text = _door("[4 s, 6 s]", "[5 s, 7 s]", "", exclusive=False) + "obstacle R\n"
    diags = [d for d in required_conflicts(mission(text)) if "in R" in d.message]
    assert diags and diags[0].message.endswith(
        "cannot be met: R is declared an obstacle (`obstacle R`)"), diags[0].message
    assert "remove `obstacle R`" in diags[0].hint and "R - R" not in diags[0].hint
