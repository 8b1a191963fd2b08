"""Vehicles planned side by side (Composer.plan_pipelined): the same plan as the sequential
loop, and on failure the error the sequential loop would raise."""

import numpy as np
import pytest

from mtlc.compose import Composer
from mtlc.errors import NoPlanError

from conftest import MISSIONS, mission as checked

SWAP = (MISSIONS / "swap.mtl").read_text()


def mission(text):
    return checked(text, "swap.mtl")


def plans(text):
    m = mission(text)
    return [Composer(m, solver="cbc", pipeline=p).plan() for p in (False, True)]


def test_the_pipelined_plan_is_the_sequential_one():
    seq, pipe = plans(SWAP)
    assert [vp.vehicle.name for vp in pipe.vehicles] == ["a", "b"]
    for va, vb in zip(seq.vehicles, pipe.vehicles):
        assert len(va.subpaths) == len(vb.subpaths)
        for a, b in zip(va.subpaths, vb.subpaths):
            assert np.array_equal(a.states, b.states) and np.array_equal(a.du, b.du)
            assert a.result.objective == b.result.objective


def test_cbc_and_the_race_on_two_vehicles_pipeline_by_default(monkeypatch):
    """Both solve out of process; the race's second entrants then take only cores left
    free (tests/test_race.py)."""
    import mtlc.compose

    monkeypatch.setattr(mtlc.compose, "_cores", lambda: 2)
    m = mission(SWAP)
    assert Composer(m, solver="cbc").pipeline
    assert not Composer(m, solver="highs").pipeline
    assert Composer(m, solver="race").pipeline
    monkeypatch.setattr(mtlc.compose, "_cores", lambda: 1)
    assert not Composer(m, solver="cbc").pipeline


@pytest.mark.parametrize("change,who", [
    # the higher-priority vehicle fails first: the lower one, waiting on it, stops
    (("eventually [0, 6 s] in right", "eventually [0, 1 s] in right"), "a/go"),
    # the lower one fails while the higher one is fine
    (("eventually [0, 6 s] in left", "eventually [0, 1 s] in left"), "b/go"),
    # both fail, b's first sub-task beside a's second (either may fail first in time): the
    # higher one's error is the one raised, as the sequential loop would
    (("always in right  horizon 2 s", "always in right and eventually [1 s, 2 s] in left  "
      "horizon 2 s"), "a/stay"),
])
def test_a_failure_is_the_one_the_sequential_loop_reports(change, who):
    text = SWAP.replace(*change)
    if who == "a/stay":
        text = text.replace("in right until not a in left  horizon 3 s",
                            "eventually [0, 0.5 s] in left  horizon 3 s")
    assert text != SWAP
    m = mission(text)
    found = []
    for p in (False, True):
        with pytest.raises(NoPlanError) as e:
            Composer(m, solver="cbc", pipeline=p).plan()
        found.append(str(e.value))
        assert who in str(e.value)
    assert found[0] == found[1]


def test_a_pipelined_race_plans_what_cbc_plans():
    """Two vehicles raced side by side: the same optima as CBC's pipelined plan, verified."""
    from mtlc.verify import verify_plan

    m = mission(SWAP)
    cbc = Composer(m, solver="cbc", pipeline=True).plan()
    raced = Composer(m, solver="race", pipeline=True).plan()
    assert all(c.ok for c in verify_plan(raced))
    for va, vb in zip(cbc.vehicles, raced.vehicles):
        for a, b in zip(va.subpaths, vb.subpaths):
            assert b.result.objective == pytest.approx(a.result.objective, abs=a.tolerance)


def test_a_first_milp_solved_ahead_gives_the_sequential_plan(monkeypatch):
    """b's middle sub-task reads no other vehicle: side by side, its first MILP (none of
    the separation) is solved before a's plan covers its window, and it is the MILP the
    sequential loop starts from, so the plan is the same, array for array."""
    text = SWAP.replace("task go   : move { eventually [0, 6 s] in left }",
                        "task go   : move { eventually [0, 6 s] in left }\n"
                        "    task rest : move { always in left  horizon 1 s }")
    assert text != SWAP
    ahead = []
    real = Composer.first_round

    def recording(self, v, i, x0, start):
        out = real(self, v, i, x0, start)
        ahead.append((v.name, v.tasks[i].name, out is not None))
        return out

    monkeypatch.setattr(Composer, "first_round", recording)
    seq, pipe = plans(text)
    assert ("b", "go", True) in ahead  # solved ahead
    assert ("b", "rest", False) in ahead  # a last sub-task waits for a's whole plan
    for va, vb in zip(seq.vehicles, pipe.vehicles):
        for a, b in zip(va.subpaths, vb.subpaths):
            assert np.array_equal(a.states, b.states) and np.array_equal(a.du, b.du)


@pytest.fixture
def guesses(monkeypatch):
    """The guesses taken in a pipelined plan, as (start step, used); a is slowed down so
    that b waits for it (without it, whether b waits depends on the machine)."""
    import time

    import mtlc.compose as compose

    real_solve, real_take = Composer.solve_subtask, compose._Guess.take
    taken = []

    def slow(self, problem, plan, ahead=None):
        if problem.vehicle.name == "a":
            time.sleep(0.3)
        return real_solve(self, problem, plan, ahead)

    def take(self, x, step):
        out = real_take(self, x, step)
        taken.append((step, out is not None))
        return out

    monkeypatch.setattr(Composer, "solve_subtask", slow)
    monkeypatch.setattr(compose._Guess, "take", take)
    monkeypatch.setattr(compose, "_cores", lambda: 2)  # (guesses need a core per vehicle)
    return taken


def same_plans(seq, pipe):
    for va, vb in zip(seq.vehicles, pipe.vehicles):
        assert len(va.subpaths) == len(vb.subpaths)
        for a, b in zip(va.subpaths, vb.subpaths):
            assert np.array_equal(a.states, b.states) and np.array_equal(a.du, b.du)
            assert a.result.objective == b.result.objective


CORNER = SWAP.replace("region door", "region corner = box [5.2, 5.8] x [3.2, 3.8]\n"
                                     "region door").replace(
    "task go   : move { eventually [0, 6 s] in left }",
    "task go   : move { eventually [0, 3 s] in corner }\n"
    "    task rest : move { always in corner  horizon 1 s }\n"
    "    task park : move { always in corner  horizon 1 s }\n"
    "    task done : move { always in corner  horizon 1 s }")


def test_a_guess_at_the_next_sub_task_made_while_waiting_gives_the_sequential_plan(guesses):
    """While b's `rest` waits for a's plan, its next sub-task's first round is solved from
    where rest's first MILP ends (compose._Guess); rest does end there (b keeps to its
    corner, clear of a), so the guess is used, and the plan is the sequential one, array
    for array."""
    assert CORNER.count("corner") == 5
    seq, pipe = plans(CORNER)
    assert (14, True) in guesses  # b/park came from the guess made while b/rest waited
    same_plans(seq, pipe)


def test_a_guess_from_where_the_sub_task_does_not_end_is_dropped(guesses):
    """b's `go` through the door: its first MILP (none of the separation) ends elsewhere
    than its plan, which keeps clear of a, so the guess made from there is not used."""
    text = SWAP.replace("task go   : move { eventually [0, 6 s] in left }",
                        "task go   : move { eventually [0, 6 s] in left }\n"
                        "    task rest : move { always in left  horizon 1 s }\n"
                        "    task park : move { always in left  horizon 1 s }")
    seq, pipe = plans(text)
    assert guesses == [(18, False)]
    same_plans(seq, pipe)


def test_a_wait_on_another_vehicle_is_guessed_to_hold_still(guesses):
    """b's `wait` reads a's plan, so it has no first MILP to solve ahead; while it waits
    for a's plan past a's first sub-task, its next sub-task's first round is solved from
    where the wait starts (holding still is its cheapest plan). Here CBC's plan of the
    wait ends 1 mm away (a plan within the cost's tolerance of holding still), so the
    guess is dropped, and the plan is the sequential one. (The rescue's q2/D, proven from
    its witness plan, does hold still, and its guess is used: docs/performance.md.)"""
    text = SWAP.replace(
        "    task wait : move { in right until not a in left  horizon 3 s }",
        "    task hop  : move { always in right  horizon 1 s }\n"
        "    task wait : move { in right until not a in left  horizon 6 s }").replace(
        "task go   : move { eventually [0, 6 s] in left }",
        "task go   : move { eventually [0, 6 s] in left }\n"
        "    task rest : move { always in left  horizon 1 s }")
    assert text.count("task ") == SWAP.count("task ") + 2
    seq, pipe = plans(text)
    assert [step for step, _ in guesses] == [2 + 12]  # b/go, from where b/wait (2-14) starts
    same_plans(seq, pipe)


def test_a_guess_is_taken_only_from_where_it_started_and_only_proven():
    """A guess gets SearchConfig.guess_seconds, less than the loop's first round may take:
    one stopped there unproven is not the first round the loop would solve."""
    import threading
    from types import SimpleNamespace

    from mtlc.compose import _Guess
    from mtlc.solver import SolveResult, Status

    def guess(status):
        g = _Guess.__new__(_Guess)
        g.x, g.step = np.array([1.0, 2.0]), 4
        g.thread = threading.Thread(target=lambda: None)
        g.thread.start()
        g.outcome = SimpleNamespace(outcome=SimpleNamespace(
            result=SolveResult(status, 1.0, 0.1, "cbc")))
        return g

    assert guess(Status.OPTIMAL).take(np.array([1.0, 2.0]), 4) is not None
    assert guess(Status.INFEASIBLE).take(np.array([1.0, 2.0]), 4) is not None
    assert guess(Status.FEASIBLE).take(np.array([1.0, 2.0]), 4) is None  # stopped unproven
    assert guess(Status.OPTIMAL).take(np.array([1.0, 2.0 + 1e-12]), 4) is None
    assert guess(Status.OPTIMAL).take(np.array([1.0, 2.0]), 5) is None
