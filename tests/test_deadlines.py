"""Deadlines the modes' limits rule out before anything is solved (mtlc.deadlines): every
one reported, from where each sub-task is known to start, and none for missions that plan."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mtlc.checker import load
from mtlc.compose import Composer, plan_mission
from mtlc.config import SEARCH
from mtlc.conflicts import required_conflicts
from mtlc.deadlines import handoff_boxes, unmeetable
from mtlc.errors import NoPlanError
from mtlc.reach import max_shift
from mtlc.verify import verify_plan

from conftest import MISSIONS, ROOT, mission


SHIPPED = sorted(MISSIONS.glob("*.mtl")) + sorted((MISSIONS / "stlpy").glob("*.mtl"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_no_shipped_mission_is_ruled_out(path: Path):
    """Each of these plans (the suite and the benchmarks solve them): a bound that flagged
    one would be wrong."""
    m = load(path)
    assert unmeetable(m) == [] and required_conflicts(m) == []


def test_every_fixture_that_checks_is_not_ruled_out():
    for path in sorted((ROOT / "tests" / "fixtures").rglob("*.mtl")):
        try:
            m = load(path)
        except Exception:  # noqa: BLE001 - fixtures of errors the checker reports
            continue
        assert unmeetable(m) == [] and required_conflicts(m) == [], path


class NoSolver:
    """A solver that must not be asked."""

    name, time_limit, gap = "cbc", None, None

    def __init__(self):
        from mtlc.solver import CBC
        real = CBC()
        self.config, self.settings = real.config, real.settings

    def require(self):
        pass  # (asking whether it is installed runs nothing)

    def crossing(self):
        return self  # (the race's relief is not what these test)

    def limited(self, seconds):
        return self

    def solve(self, *a, **k):
        raise AssertionError("a solver ran")


CARTS = """
workspace [0, 20] x [0, 20]
timestep 0.5 s
region dock = box [1, 2] x [1, 2]
region far = box [17, 18] x [17, 18]
region mid = box [9, 10] x [1, 2]
model cart = double_integrator { max_accel 1 m/s^2  max_speed 2 m/s }
vehicle c : cart {
  start (1.5, 1.5)
  task out : move { eventually [0, 3 s] in mid }
  task stay : move { always [0, 1 s] in mid }
  task on : move { eventually [0, 4 s] in far }
}
"""


def test_every_ruled_out_deadline_is_reported_before_any_solver():
    """`out`: 7.5 m at 2 m/s from rest does not fit 3 s; `on` starts at rest in mid
    (`stay` keeps to it), 15 m along y from far: not in 4 s. Both at once, at their
    formulas, and no solver asked."""
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(CARTS), solver=NoSolver())
    diags = e.value.diagnostics
    assert [d.message.split(" ")[0] for d in diags] == ["c/out", "c/on"]
    assert all("its mode's limits rule it out" in d.message for d in diags)
    assert diags[0].span.line == 10 and diags[1].span.line == 12
    assert "from its start (1.5, 1.5)" not in diags[0].hint  # the first: its distance
    assert "m away" in diags[0].hint
    assert diags[1].hint.startswith("from mid, where c/stay hands over at rest, reaching far")
    assert e.value.exit_code == 3


@pytest.mark.parametrize("speed, stuck", [("5", True), ("2.4", False)])
def test_a_start_no_input_brings_within_the_mode_s_limits_is_reported_at_the_start(
        speed, stuck):
    """At 5 m/s under a 2 m/s `max_speed` and 1 m/s² a 0.5 s step cannot get back within
    it (the deadlines after it were blamed instead: "no trajectory within the move mode's
    limits reaches it"); at 2.4 m/s one step can, and the mission plans as before."""
    text = CARTS.replace("start (1.5, 1.5)", f"start (1.5, 1.5)  velocity ({speed}, 0)")
    diags = unmeetable(mission(text))
    if not stuck:
        assert not any("cannot start" in d.message for d in diags)
        return
    (d,) = diags
    assert d.message == ("c/out (move) cannot start: from its start velocity (5, 0) m/s, no "
                         "input of the move mode keeps it within the mode's limits at the "
                         "first step")
    assert d.span.line == 9 and "max_speed 2 m/s" in d.hint  # at `start`


def test_a_start_known_only_as_a_region_is_bounded_from_its_best_point():
    """From the best point of mid, far is 15 m along y: 8 s at least with the
    acceleration, so 10 s is not ruled out and 4 s is; a start no region pins is not
    bounded."""
    ok = CARTS.replace("eventually [0, 3 s] in mid", "eventually [0, 9 s] in mid")
    assert [d.message.split(" ")[0] for d in unmeetable(mission(ok))] == ["c/on"]
    assert unmeetable(mission(ok.replace("[0, 4 s] in far", "[0, 10 s] in far"))) == []
    free = ok.replace("task stay : move { always [0, 1 s] in mid }",
                      "task stay : move { eventually [0, 1 s] in mid }")
    assert unmeetable(mission(free)) == []  # `stay` may end anywhere within reach


def test_a_start_bounded_by_where_the_sub_task_before_can_end():
    """The patrol's tour follows a take-off that may end anywhere it can reach in 4 s
    (mtlc.reach's boxes, chained from the start): given 12 s for visits that need at least
    12.6 s from there, it is ruled out by `mtlc check`, with no region pinning its start.
    The patrol as written (25 s) is not."""
    text = (MISSIONS / "patrol.mtl").read_text()
    assert unmeetable(mission(text)) == []
    (d,) = unmeetable(mission(text.replace("[0, 25 s]", "[0, 12 s]")))
    assert d.message.startswith("u1/tour (steer) is infeasible (its mode's limits rule it out)")
    assert d.hint.startswith("from where u1/up can end, at rest, the quickest order")


HANDOFF = """
workspace [0, 20] x [0, 20]
timestep 0.5 s
region C = box [4, 5] x [1, 2]
region F = box [15, 16] x [15, 16]
model cart = double_integrator { max_accel 1 m/s^2  max_speed 2 m/s }
vehicle c : cart {
  start (1.5, 1.5)
  task go : move { eventually [0, 5 s] in C }
  task grab : move { always [0, 2 s] in F }
}
"""


def test_a_hand_off_region_out_of_reach_in_the_window_is_reported(monkeypatch):
    """`grab` must start in F, so `go` must end there: 13.5 m per axis at 2 m/s needs at
    least 7.5 s of its 5 s window. Reported by the check pass, and, where it knows no
    start (here made to know none), before the sub-task's MILP from its exact start."""
    (d,) = unmeetable(mission(HANDOFF))
    assert d.message == ("c/go (move) is infeasible (its mode's limits rule it out): it "
                         "cannot end in F, where c/grab must start")
    assert "reaching F takes at least 7.5 s" in d.hint and "window is 5 s" in d.hint
    assert unmeetable(mission(HANDOFF.replace("[0, 5 s] in C", "[0, 9 s] in C"))) == []
    import mtlc.compose
    monkeypatch.setattr(mtlc.compose, "unmeetable", lambda m, memo=None: [])
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(HANDOFF), solver=NoSolver())
    assert e.value.message == d.message
    assert e.value.diagnostics[0].hint.startswith("from where it starts (1.5, 1.5), reaching F")


LANDING = """
workspace [0, 10] x [0, 10] x [0, 6]
timestep 4 Hz
region pad = box [2, 3] x [2, 3]
region high = pad at altitude [4, 5]
model quad = quadrotor { mass 1.5 kg }
vehicle p : quad {
  start (2.5, 2.5, 0)
  task rise : takeoff { always in pad and eventually [0, 12 s] in high }
  task hold : hover { always in high  horizon 1 s }
  task down : land { always in pad  horizon 5 s }
}
"""


def test_a_landing_the_window_is_too_short_for_is_reported(monkeypatch):
    """The last sub-task lands, so it must reach the floor: from 4 m at the land mode's
    0.6 m/s it needs more than 6.7 s of its 5 s. Reported by the check pass (from the
    lowest point of where `hold` hands over), and before its MILP from its exact start,
    where the solver once ran to "cannot end as the vehicle's last sub-task must"."""
    (d,) = unmeetable(mission(LANDING))
    assert d.message == ("p/down (land) is infeasible (its mode's limits rule it out): it "
                         "cannot touch down within its window, as the vehicle's last "
                         "sub-task must")
    assert "reaching the ground takes at least" in d.hint and "window is 5 s" in d.hint
    assert unmeetable(mission(LANDING.replace("horizon 5 s", "horizon 12 s"))) == []
    import mtlc.compose
    monkeypatch.setattr(mtlc.compose, "unmeetable", lambda m, memo=None: [])
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(LANDING))  # (rise and hold are solved: down's start is known)
    assert e.value.message == d.message
    assert e.value.diagnostics[0].hint.startswith("from where it starts (")


DESCENT = """
workspace [0, 10] x [0, 10] x [0, 8]
timestep 4 Hz
region pad = box [2, 3] x [2, 3]
region up = pad at altitude [6, 7]
region low = pad at altitude [4, 5]
model quad = quadrotor { mass 1.5 kg }
vehicle p : quad {
  start (2.5, 2.5, 0)
  task rise : takeoff { always in pad and eventually [0, 12 s] in up }
  task lower : steer { eventually [0, 8 s] in low  end in low }
  task down : land { always in pad }
}
"""


def test_a_sub_task_before_a_landing_ends_low_enough_to_come_down_in_time(monkeypatch):
    """`lower` is cheapest ending at the top of `low` (5 m), from where the land mode's
    0.6 m/s cannot reach the ground in the default 7.5 s window, though from 4 m it can:
    greedy for its own effort, it left `down` no plan. Held to the touchdown ceiling (the
    most the land mode can descend in its window, from the floor up), it ends lower and
    the mission plans. Each ceiling lies within the region its sub-task hands over in:
    `rise`'s in `up` (what `lower` can come down from in 8 s, then `down` in 7.5 s)."""
    m = mission(DESCENT)
    boxes = handoff_boxes(m, m.vehicles[0])
    ceilings = [None if b is None else b.hi[2] for b in boxes]
    assert 6.0 < ceilings[0] < 7.0 and 4.0 < ceilings[1] < 5.0 and boxes[2] is None
    assert all(np.all(b.hi[:2] == np.inf) for b in boxes[:2])  # (nothing asks x, y of them)
    plan = plan_mission(m)
    lower, down = plan.vehicles[0].subpaths[1:]
    assert lower.states[-1][2] <= ceilings[1] + 1e-6
    assert down.result.status.has_solution and down.states[-1][2] <= 1e-6
    import mtlc.compose
    monkeypatch.setattr(mtlc.compose, "handoff_boxes", lambda m, v, *a: [None] * len(v.tasks))
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(DESCENT))
    assert e.value.message.startswith("p/down (land) is infeasible")


def test_a_sub_task_held_under_its_ceiling_says_the_landing_is_what_to_lengthen():
    """`rise` must reach 6 m; from there `lower` (2 s) and `down` (5 s) cannot come down,
    so under its 3.37 m ceiling `rise` has no plan, though it has one without: the hint
    says which windows to lengthen, the landing's first, not `rise`'s."""
    text = DESCENT.replace("low = pad at altitude [4, 5]", "low = pad at altitude [2, 5]").replace(
        "eventually [0, 8 s] in low", "eventually [0, 2 s] in low").replace(
        "task down : land { always in pad }", "task down : land { always in pad  horizon 5 s }")
    assert unmeetable(mission(text)) == []  # (check cannot tell)
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(text))
    assert e.value.message.startswith("p/rise (takeoff) is infeasible")
    assert "m up, for p/down to touch down within its window" in e.value.message
    assert e.value.diagnostics[0].hint.startswith(
        "it could end higher, but from there p/lower to p/down cannot come down")


def test_a_ceiling_below_where_the_sub_task_must_end_is_left_to_the_landing_check():
    """From `high`'s bottom (4 m) the 5 s land window is too short whatever comes before,
    so no ceiling is set (it would make `rise` the one blamed): the check names `down`."""
    m = mission(LANDING)
    assert handoff_boxes(m, m.vehicles[0]) == [None, None, None]


HOP = (MISSIONS / "hop.mtl").read_text()


def test_reach_and_stay_is_ruled_out_by_when_it_must_first_be_in_the_region():
    """`eventually [0, b] always [c, d] in R` must reach R by b + c: from the pad, goal
    takes the steer mode at least 3.2 s, so 1 s is out before any solver, and 1 s with
    6 s before its `always` is not (it plans)."""
    late = HOP.replace("eventually [0, 8 s] always [0, 1 s] in goal",
                       "eventually [0, 1 s] always [0, 1 s] in goal")
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(late), solver=NoSolver())
    (d,) = e.value.diagnostics
    assert d.message.startswith("q/go (steer) is infeasible (its mode's limits rule it out)")
    assert d.span.line == 16
    assert "reaching goal takes at least 3.2 s" in d.hint and "the deadline is 1 s" in d.hint
    delayed = late.replace("always [0, 1 s] in goal", "always [6, 7 s] in goal")
    assert unmeetable(mission(delayed)) == []
    assert plan_mission(mission(delayed)).vehicles[0].subpaths[-1].result.status.has_solution


def test_a_delayed_stay_is_worded_as_the_formula_sets_it():
    late = HOP.replace("eventually [0, 8 s] always [0, 1 s] in goal",
                       "eventually [0, 1 s] always [1, 2 s] in goal")
    (d,) = unmeetable(mission(late))
    assert "it must be there by 2 s (the `eventually`'s 1 s, then 1 s to its `always`)" in d.hint


def test_a_stay_that_starts_before_its_region_can_be_reached_is_ruled_out():
    text = CARTS.replace("task out : move { eventually [0, 3 s] in mid }",
                         "task out : move { always [2 s, 3 s] in mid }")
    diags = unmeetable(mission(text))
    assert diags and "`always [2 s, 3 s] in mid` cannot be met" in diags[0].message
    assert "it must be there from 2 s on" in diags[0].hint


HALL = """
workspace [0, 30] x [0, 10] x [0, 5]
timestep 5 Hz
region pad = box [1, 3] x [4, 6]
region padup = pad at altitude [2, 3]
region hall = box [2, 20] x [4, 6] x [2, 3]
region door = box [22, 24] x [4, 6] x [2, 3]
model q = quadrotor { mass 1.0 kg  mode steer { max_speed 2 m/s  max_tilt 20 deg } }
vehicle d : q {
  start (2, 5, 0)
  task up : takeoff { always in pad and eventually [0, 6 s] in padup }
  task scan : steer { eventually [0, 15 s] in hall }
  task exit : steer { eventually [0, 4 s] in door }
}
"""


def test_a_sub_task_ends_where_the_next_ones_deadline_stays_in_reach(monkeypatch):
    """`scan` holds at once (the hall starts at the pad), greedy for its effort, and from
    there the door is 20 m off, out of `exit`'s 4 s. Its end box (the most the steer mode
    moves it in 4 s from rest, back from the door) sends it down the hall first; without
    it the mission has no plan, as before such boxes."""
    m = mission(HALL)
    boxes = handoff_boxes(m, m.vehicles[0])
    assert boxes[0] is None and boxes[2] is None
    scan = boxes[1]
    assert 14.0 < scan.lo[0] < 17.0 and scan.hi[0] == np.inf
    assert scan.needs(m.vehicles[0])[0].startswith("x at least ")
    assert scan.needs(m.vehicles[0])[0].endswith(", for d/exit to reach door within 4 s")
    plan = plan_mission(m)
    assert all(ch.ok for ch in verify_plan(plan))
    end = plan.vehicles[0].subpaths[1].states[-1]
    assert end[0] >= scan.lo[0] - 1e-6
    import mtlc.compose
    monkeypatch.setattr(mtlc.compose, "handoff_boxes", lambda m, v, *a: [None] * len(v.tasks))
    with pytest.raises(NoPlanError) as e:
        plan_mission(mission(HALL))
    assert e.value.message.startswith("d/exit (steer) is infeasible")


def test_a_box_it_cannot_keep_with_its_reserve_is_kept_whole():
    """With 90 % of the steer mode's reach held in reserve, `scan`'s 10 s cannot take it
    far enough down the hall; the box as the reach alone sets it can be kept, and is."""
    text = HALL.replace("eventually [0, 15 s] in hall", "eventually [0, 10 s] in hall")
    m = mission(text)
    whole = handoff_boxes(m, m.vehicles[0])[1]
    held = handoff_boxes(m, m.vehicles[0], reserve=0.9)[1]
    assert held.whole().lo[0] == pytest.approx(whole.lo[0]) and held.lo[0] > 21.0
    config = dataclasses.replace(SEARCH["highs"], reach_reserve=0.9)
    plan = Composer(m, solver="highs", pipeline=False, config=config).plan()
    assert all(ch.ok for ch in verify_plan(plan))
    assert whole.lo[0] - 1e-6 <= plan.vehicles[0].subpaths[1].states[-1][0] < held.lo[0]


def test_the_corridor_scan_ends_where_the_exit_can_pass_the_door_and_stop():
    """missions/corridor.mtl: `exit` must pass the fire door within 4 s *and* be at rest at
    its end. The scan's box counts both (the reach by the deadline, stopping after), so
    the scan ends far enough down the corridor; from the box of the reach alone, with no
    stop after it, the exit had no plan."""
    m = load(MISSIONS / "corridor.mtl")
    d = m.vehicles[0]
    scan = handoff_boxes(m, d)[1]
    steer = d.modes["steer"]
    free = max_shift(steer.dynamics, steer, 20, False)[0, 1]
    stop = max_shift(steer.dynamics, steer, 20, True, by=20)[0, 1]
    assert scan.lo[0] == pytest.approx(21.5 - stop) and stop < free - 0.5  # (the door: 21.5)
    plan = plan_mission(m)
    assert all(ch.ok for ch in verify_plan(plan))
    assert plan.vehicles[0].subpaths[1].states[-1][0] >= scan.lo[0] - 1e-6



ROWS = """
workspace [0, 40] x [0, 20] x [0, 6]
timestep 5 Hz
region barn = box [1, 3] x [1, 3]
region barnup = barn at altitude [2, 3]
region row1w = box [5, 6] x [5, 6] x [1.5, 2.5]
region row1e = box [30, 31] x [5, 6] x [1.5, 2.5]
region row2e = box [30, 31] x [10, 11] x [1.5, 2.5]
model quad = quadrotor { mass 1.2 kg  mode steer { max_speed 4 m/s  max_tilt 25 deg } }
vehicle d : quad {
  start (2, 2, 0)
  task up   : takeoff { always in barn and eventually [0, 6 s] in barnup }
  task to1  : steer { eventually [0, 10 s] in row1w }
  task row1 : steer { eventually [0, 8 s] in row1e }
  task to2  : steer { eventually [0, 10 s] in row2e }
}
"""


def test_the_reserve_covers_what_the_relaxed_reach_leaves_out():
    """A crop sprayer's `to1` must end at x >= 3.9 for `row1` to be at row1e, 25 m on,
    within 8 s and at rest then: so says the reach's relaxation, but from row1w itself
    (x <= 6, where `to1` ends without the reserve) `row1` has no plan. With the reserve
    (x >= 9.1) up front the mission plans: the reserve is kept wherever it leaves room,
    not only where a plan would end on the box's face."""
    m = mission(ROWS)
    d = m.vehicles[0]
    config = SEARCH["highs"]
    whole = handoff_boxes(m, d)[1]
    held = handoff_boxes(m, d, reserve=config.reach_reserve)[1]
    assert whole.lo[0] < 5.0 < 6.0 < held.lo[0]
    plan = Composer(m, solver="highs", pipeline=False).plan()
    assert all(ch.ok for ch in verify_plan(plan))
    assert plan.vehicles[0].subpaths[1].states[-1][0] >= held.lo[0] - 1e-6
    with pytest.raises(NoPlanError) as e:
        Composer(m, solver="highs", pipeline=False,
                 config=dataclasses.replace(config, reach_reserve=0.0)).plan()
    assert e.value.message.startswith("d/row1 (steer) is infeasible")
