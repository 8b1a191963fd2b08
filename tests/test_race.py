"""`--solver race`: CBC and HiGHS on one MILP at once, the first proven answer wins."""

import multiprocessing
import os
import time

import pulp
import pytest

from mtlc.checker import load
from mtlc.compose import plan_mission
from mtlc.race import Cores, Race, race
from mtlc.solver import CBC, HiGHS, SolveResult, Solver, Status, make_solver

from conftest import MISSIONS


def knapsack(n: int = 12) -> pulp.LpProblem:
    prob = pulp.LpProblem("knap", pulp.LpMaximize)
    x = [prob.add_variable(f"x{i}", 0, 1, cat="Binary") for i in range(n)]
    prob += pulp.lpSum((i % 5 + 3) * x[i] for i in range(n))
    prob += pulp.lpSum((i % 7 + 2) * x[i] for i in range(n)) <= 3 * n
    return prob


def values(prob):
    return {v.name: v.varValue for v in prob.variables()}


class Sleeper(Solver):
    """An entrant that never answers in time: it marks its pid, then sleeps."""

    name = "sleeper"

    def __init__(self, mark):
        super().__init__(config=CBC().config)
        self.mark = mark

    def solve(self, prob, search="effort", time_limit=None):
        self.mark.write_text(str(os.getpid()))
        time.sleep(60)
        return SolveResult(Status.TIMEOUT, None, 60.0, self.name)


class Late(CBC):
    """CBC, once the other entrant has marked that it runs (however slow its start)."""

    def __init__(self, mark):
        super().__init__()
        self.mark = mark

    def solve(self, prob, search="effort", time_limit=None):
        deadline = time.monotonic() + 20
        while not self.mark.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        return super().solve(prob, search, time_limit)


class Broken(Solver):
    name = "broken"

    def __init__(self):
        super().__init__(config=CBC().config)

    def solve(self, prob, search="effort", time_limit=None):
        raise RuntimeError("no solver here")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is not running
        return fh.read().split()[2] != "Z"


def test_the_race_answers_what_each_solver_answers_alone():
    for cls in (CBC, HiGHS):
        alone = knapsack()
        res = cls().solve(alone)
        raced = knapsack()
        r = Race().solve(raced)
        assert r.status is res.status is Status.OPTIMAL
        assert r.objective == pytest.approx(res.objective)
        assert r.solver in ("cbc", "highs")
        assert pulp.value(raced.objective) == pytest.approx(r.objective)


def test_a_robustness_search_is_raced_by_highs_in_two_seeds():
    """Both entrants are HiGHS, the second with another random_seed; the answer is HiGHS's
    alone."""
    from mtlc.solver import HiGHSReseeded
    race = Race()
    assert [type(e) for e in race.margins] == [HiGHS, HiGHSReseeded]
    with HiGHSReseeded()._command((), None) as (cmd, _):
        assert cmd.optionsDict.get("random_seed") == 1
    with HiGHS()._command((), None) as (cmd, _):
        assert "random_seed" not in cmd.optionsDict
    alone = HiGHS().solve(knapsack(), search="robustness")
    raced = knapsack()
    r = race.solve(raced, search="robustness")
    assert r.status is alone.status is Status.OPTIMAL and r.solver == "highs"
    assert r.objective == pytest.approx(alone.objective)
    assert pulp.value(raced.objective) == pytest.approx(r.objective)


def test_an_infeasible_milp_is_infeasible_in_the_race():
    prob = knapsack()
    prob += pulp.lpSum(prob.variables()) >= 13
    assert Race().solve(prob).status is Status.INFEASIBLE


def test_an_lp_is_solved_in_process_not_raced(monkeypatch):
    """A problem with no integer left free (a plan being settled: its binaries fixed) is
    an LP: HiGHS in this process answers it, with no entrant started, the optimum CBC
    finds, the values in the problem; and an infeasible one is infeasible."""
    import mtlc.race

    def no_race(*a, **k):
        raise AssertionError("an LP was raced")

    monkeypatch.setattr(mtlc.race, "race", no_race)
    prob, alone = knapsack(), knapsack()
    for p in (prob, alone):
        for i, v in enumerate(p.variables()):
            v.lowBound = v.upBound = i % 2
    res = CBC().solve(alone)
    r = Race().solve(prob)
    assert r.status is res.status is Status.OPTIMAL and r.solver == "highs"
    assert r.objective == pytest.approx(res.objective) == pytest.approx(pulp.value(prob.objective))
    assert values(prob) == pytest.approx(values(alone))
    prob += pulp.lpSum(prob.variables()) >= 13
    assert Race().solve(prob).status is Status.INFEASIBLE


def test_the_loser_is_stopped(tmp_path):
    mark = tmp_path / "pid"
    t0 = time.perf_counter()
    r = race(knapsack(), (Late(mark), Sleeper(mark)), "effort", 40)
    assert r.status is Status.OPTIMAL and r.solver == "cbc"
    assert time.perf_counter() - t0 < 30
    assert mark.exists() and not _alive(int(mark.read_text()))
    assert not list(tmp_path.glob("mtlc-race-*"))


def test_a_time_limit_stops_every_entrant(tmp_path, monkeypatch):
    import mtlc.race

    monkeypatch.setattr(mtlc.race, "GRACE_SECONDS", 0.5)  # the sleeper never reports anyway
    mark = tmp_path / "pid"
    r = race(knapsack(), (Sleeper(mark),), "effort", 0.5)
    assert r.status is Status.TIMEOUT
    assert not multiprocessing.active_children()
    # a slow machine may stop the sleeper before it marked its pid
    assert not mark.exists() or not _alive(int(mark.read_text()))


def test_one_entrant_failing_still_gives_the_others_answer():
    r = race(knapsack(), (Broken(), HiGHS()), "effort", 30)
    assert r.status is Status.OPTIMAL and r.solver == "highs"
    assert race(knapsack(), (Broken(),), "effort", 30).status is Status.ERROR


def test_a_raced_mission_names_who_answered_and_keeps_its_optima():
    m = load(MISSIONS / "hop.mtl")
    raced = plan_mission(m, solver="race")
    alone = plan_mission(m, solver="highs")
    assert raced.solver == "race"
    for a, b in zip(raced.vehicles[0].subpaths, alone.vehicles[0].subpaths):
        assert a.result.solver in ("cbc", "highs")
        assert a.result.objective == pytest.approx(b.result.objective, rel=1e-6, abs=1e-9)


def test_after_highs_ran_in_process_the_race_still_works():
    """HiGHS's thread pool does not survive a fork: the race then uses a fork server."""
    HiGHS().solve(knapsack())
    r = Race().solve(knapsack())
    assert r.status is Status.OPTIMAL


_AFTER_AN_LP = """
import pulp, sys
from mtlc import lp
from mtlc.solver import HiGHS, SolveSettings, Status
from mtlc.race import race
assert lp.minimize([1.0, 1.0], [[-1.0, -1.0]], [-1.0], threads=int(sys.argv[1]))[0] == lp.OPTIMAL
prob = pulp.LpProblem("knap", pulp.LpMaximize)
x = [prob.add_variable(f"x{i}", 0, 1, cat="Binary") for i in range(12)]
prob += pulp.lpSum((i % 5 + 3) * x[i] for i in range(12))
prob += pulp.lpSum((i % 7 + 2) * x[i] for i in range(12)) <= 36
highs = HiGHS(SolveSettings(threads=int(sys.argv[1])))
print((race(prob, (highs,), "effort", 60.0) if sys.argv[1] == "1" else highs.solve(prob)).status.value)
"""


@pytest.mark.parametrize("threads", [1, 2])
def test_an_lp_in_process_leaves_the_race_and_highs_threads_working(threads):
    """mtlc.lp runs HiGHS in the main process before any MILP (the deadline bound): its
    thread pool must not break a forked race entrant (a race after it once never
    answered) nor a later HiGHS run asking for the user's thread count. A fresh process:
    the pool is made once per process. The race has HiGHS alone, so only HiGHS can answer."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", _AFTER_AN_LP, str(threads)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == "optimal", out.stdout


_LP_AFTER_A_MILP = """
import pulp
from mtlc import lp
from mtlc.solver import HiGHS, SolveSettings, Status
prob = pulp.LpProblem("knap", pulp.LpMaximize)
x = [prob.add_variable(f"x{i}", 0, 1, cat="Binary") for i in range(12)]
prob += pulp.lpSum((i % 5 + 3) * x[i] for i in range(12))
prob += pulp.lpSum((i % 7 + 2) * x[i] for i in range(12)) <= 36
assert HiGHS(SolveSettings()).solve(prob).status is Status.OPTIMAL
print(lp.minimize([1.0, 1.0], [[-1.0, -1.0]], [-1.0])[0])
"""


def test_an_lp_after_a_highs_milp_in_process_is_solved():
    """The other order: a MILP through PuLP's HiGHS first (it makes the thread pool), then
    mtlc.lp's LPs (deadline checks, witness cuts) with the mission's thread count. They
    came back unsolved when the MILP left the count unset, and a deadline the LPs could
    not bound was reported as ruled out (tests/test_race.py's raced hop after HiGHS)."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", _LP_AFTER_A_MILP], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == "optimal", out.stdout


_RACE_AFTER_A_MILP = """
import multiprocessing, pulp, sys
from mtlc import race as R
from mtlc.solver import CBC, HiGHS, SolveSettings, Status
def knap():
    prob = pulp.LpProblem("knap", pulp.LpMaximize)
    x = [prob.add_variable(f"x{i}", 0, 1, cat="Binary") for i in range(12)]
    prob += pulp.lpSum((i % 5 + 3) * x[i] for i in range(12))
    prob += pulp.lpSum((i % 7 + 2) * x[i] for i in range(12)) <= 36
    return prob
settings = SolveSettings(threads=int(sys.argv[1]))
assert HiGHS(settings).solve(knap()).status is Status.OPTIMAL  # the pool exists now
started = []
real = multiprocessing.get_context
def watched(method=None):
    started.append(method)
    return real(method)
R.multiprocessing.get_context = watched
assert R.race(knap(), (CBC(settings),), "effort", 60.0).status is Status.OPTIMAL
assert R.race(knap(), (HiGHS(settings),), "effort", 60.0).status is Status.OPTIMAL
print(started)
"""


@pytest.mark.parametrize("threads", [1, 2])
def test_after_a_highs_milp_in_process_cbc_is_forked_and_highs_comes_from_the_server(threads):
    """Only a HiGHS entrant needs a process without this one's HiGHS thread pool: a CBC
    entrant is still forked (no fork server to start for it), and both answer."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", _RACE_AFTER_A_MILP, str(threads)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == "['fork', 'forkserver']", out.stdout


def test_make_solver_knows_the_race():
    assert make_solver("race").name == "race"


@pytest.mark.parametrize("source,args", [
    ("stlpy/random_multitarget.mtl", ["--objective", "effort"]),
    # two vehicles, each in a thread of its own (pipelined): Ctrl-C ends the process with
    # both threads inside their races, whose `finally` never runs (mtlc.race.LIVE)
    ("hall.mtl", []),
])
def test_ctrl_c_leaves_no_solver_behind(tmp_path, source, args):
    """Ctrl-C on `mtlc solve --solver race` stops both entrants and CBC's binary: nothing
    that names the race's temporary files or the mission outlives the command."""
    import shutil
    import signal
    import subprocess
    import sys
    from pathlib import Path

    mission = tmp_path / "long_race.mtl"
    shutil.copy(MISSIONS / source, mission)
    exe = Path(sys.executable).parent / "mtlc"
    # its own temporary directory: what this run's entrants and CBC name, and nothing else's
    # (another mtlc racing on the machine must not count)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = subprocess.Popen([str(exe), "solve", str(mission), "--solver", "race", "-q", *args],
                         env={**os.environ, "TMPDIR": str(tmp)},
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         # a suite run in the background (`pytest &`) ignores SIGINT, and
                         # its children with it: Ctrl-C is the terminal's, give it back
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not _running(str(tmp), p.pid):
        time.sleep(0.1)  # until an entrant runs (CBC names the race's files; entrants
        # started from the race's fork server do not name the mission)
    assert _running(str(tmp), p.pid), "no entrant started"
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    p.wait(timeout=60)
    time.sleep(0.3)
    assert not _running(str(mission), p.pid) and not _running(str(tmp), p.pid)
    assert not list(tmp.glob("mtlc-race-*"))  # the race's files are gone too


def _running(needle: str, parent: int) -> list[int]:
    """Live processes other than ``parent`` whose command line contains ``needle``."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == parent:
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
            if needle in cmd and _alive(int(d)):
                out.append(int(d))
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return out


def test_the_race_is_the_default_on_two_cores_and_cbc_on_one(monkeypatch):
    import mtlc.solver

    monkeypatch.undo()  # the suite's own pin to CBC (conftest)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert mtlc.solver.default_solver() == "race" and make_solver(None).name == "race"
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert mtlc.solver.default_solver() == "cbc" and make_solver(None).name == "cbc"


def test_the_json_names_who_answered_each_sub_task(rescue_result):
    _res, data, _out = rescue_result
    assert data["solver"] in ("race", "cbc")
    assert all(t["solver"] in ("cbc", "highs") for v in data["vehicles"] for t in v["subtasks"])


def test_cbc_keeps_the_first_legs_plan_when_the_second_does_worse(monkeypatch):
    """CBC's second leg starts from scratch; stopped unproven with a worse plan, or with
    none, it must not replace the plan the first leg found."""
    from mtlc.solver import CBC

    for second in ((Status.FEASIBLE, 30.0), (Status.TIMEOUT, None)):
        prob = knapsack()
        runs = iter([(Status.FEASIBLE, 40.0, 1.0), (*second, 2.0)])

        def fake_run(self, p, options, limit, warm_start=False, cutoff=None):
            status, obj, mark = next(runs)
            for v in p.variables():
                v.varValue = mark  # which leg set the values
            return SolveResult(status, obj, 10.0, "cbc", 50.0 if mark == 1.0 else 45.0)

        monkeypatch.setattr(CBC, "_run", fake_run)
        r = CBC().solve(prob, "effort", 60)
        assert r.status is Status.FEASIBLE and r.objective == 40.0 and r.seconds == 20.0
        assert all(v.varValue == 1.0 for v in prob.variables())
        assert r.bound == 45.0  # the knapsack maximizes: the tighter of both legs' bounds


def test_an_entrant_that_answers_after_the_race_is_over_exits_quietly(tmp_path, capfd):
    """The parent stops listening as soon as one entrant has proven its answer: a loser
    that answers in that moment must not print a traceback into the user's terminal."""
    from mtlc.race import _entrant

    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    recv.close()  # the race is over
    p = ctx.Process(target=_entrant, args=(send, CBC(), knapsack(), "effort", 10, str(tmp_path)))
    p.start()
    send.close()
    p.join(30)
    assert p.exitcode == 0
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Process" not in err, err


def test_a_race_on_one_free_core_runs_its_first_entrant_alone(tmp_path, monkeypatch):
    """A lower-priority race beside one holding the other core. (With no such race, the
    vehicle the others wait for races on every core: a lone race on one core used to pass
    here only when its sleeper was stopped before it could mark that it ran.)"""
    import mtlc.race
    from mtlc.race import planning_rank

    cores = Cores(2)
    cores.first.append(0)  # a higher-priority race holds one core
    monkeypatch.setattr(mtlc.race, "CORES", cores)
    mark = tmp_path / "pid"
    planning_rank(1)
    try:
        r = race(knapsack(), (CBC(), Sleeper(mark)), "effort", 30)
    finally:
        planning_rank(0)
    assert r.status is Status.OPTIMAL and r.solver == "cbc"
    assert not mark.exists()  # the sleeper never started
    assert (cores.first, cores.extra) == ([0], [])


def _race_in_thread(got, key, rank, *args):
    import threading

    from mtlc.race import planning_rank

    def run():
        planning_rank(rank)
        got[key] = race(*args)

    t = threading.Thread(target=run)
    t.start()
    return t


def _wait_for(path, seconds=20):
    """Whether ``path`` holds a pid within ``seconds`` (it exists before it is written)."""
    deadline = time.monotonic() + seconds
    while not (path.exists() and path.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    return path.exists() and bool(path.read_text())


def test_a_higher_priority_race_takes_a_lower_ones_extra_core(tmp_path, monkeypatch):
    """Two races at once on two cores (two vehicles side by side): the higher-priority
    one's start stops the lower one's second entrant and runs all of its own; each race
    answers with its first entrant; a stopped entrant is no answer (not an error)."""
    import mtlc.race

    cores = Cores(2)
    monkeypatch.setattr(mtlc.race, "CORES", cores)
    go, low_mark, high_mark = tmp_path / "go", tmp_path / "low", tmp_path / "high"
    got = {}
    low = _race_in_thread(got, "low", 1, knapsack(), (Late(go), Sleeper(low_mark)), "effort", 40)
    assert _wait_for(low_mark)  # alone, the lower one races on both cores
    high = race(knapsack(), (Late(high_mark), Sleeper(high_mark)), "effort", 30)  # rank 0
    assert high.status is Status.OPTIMAL and high.solver == "cbc"
    assert high_mark.exists()  # the vehicle the others wait for always races
    assert not _alive(int(low_mark.read_text()))  # stopped to make room
    go.write_text("")
    low.join(60)
    assert got["low"].status is Status.OPTIMAL and got["low"].solver == "cbc"
    assert (cores.first, cores.extra, cores.preempted) == ([], [], set())


def test_a_lower_priority_race_beside_a_racing_one_runs_its_first_entrant_alone(
        tmp_path, monkeypatch):
    import mtlc.race

    cores = Cores(2)
    monkeypatch.setattr(mtlc.race, "CORES", cores)
    go, high_mark, low_mark = tmp_path / "go", tmp_path / "high", tmp_path / "low"
    got = {}
    high = _race_in_thread(got, "high", 0, knapsack(), (Late(go), Sleeper(high_mark)),
                           "effort", 40)
    assert _wait_for(high_mark)
    low = _race_in_thread(got, "low", 1, knapsack(), (CBC(), Sleeper(low_mark)), "effort", 30)
    low.join(60)
    assert got["low"].status is Status.OPTIMAL and got["low"].solver == "cbc"
    assert not low_mark.exists()  # no core was free for it
    assert _alive(int(high_mark.read_text()))  # and it took none from the higher one
    go.write_text("")
    high.join(60)
    assert got["high"].status is Status.OPTIMAL
    assert (cores.first, cores.extra, cores.preempted) == ([], [], set())


class Slow(CBC):
    """CBC, after ``seconds`` asleep: a first entrant the hedge gives up waiting for."""

    def __init__(self, seconds):
        super().__init__()
        self.seconds = seconds

    def solve(self, prob, search="effort", time_limit=None):
        time.sleep(self.seconds)
        return super().solve(prob, search, time_limit)


def test_a_hedged_race_that_the_first_entrant_wins_in_time_never_starts_the_other(tmp_path):
    mark = tmp_path / "pid"
    r = race(knapsack(), (CBC(), Sleeper(mark)), "effort", 30, hedge=20.0)
    assert r.status is Status.OPTIMAL and r.solver == "cbc"
    assert not mark.exists()  # the hedge never ran out: the sleeper never started


def test_the_others_join_a_hedged_race_once_the_first_has_run_that_long():
    t0 = time.perf_counter()
    r = race(knapsack(), (Slow(40), HiGHS()), "effort", 60, hedge=0.5)
    assert r.status is Status.OPTIMAL and r.solver == "highs"
    assert time.perf_counter() - t0 < 30  # the slow one was stopped, not waited for
    assert not multiprocessing.active_children()


def test_a_first_entrant_failing_before_its_hedge_lets_the_others_start_at_once():
    t0 = time.perf_counter()
    r = race(knapsack(), (Broken(), HiGHS()), "effort", 60, hedge=40.0)
    assert r.status is Status.OPTIMAL and r.solver == "highs"
    assert time.perf_counter() - t0 < 30


def test_a_race_beside_other_vehicles_hedges_as_its_config_says(tmp_path):
    from mtlc.config import SearchConfig
    from mtlc.race import planning_rank

    def entered(config, side_by_side, first=Late):
        mark = tmp_path / f"pid-{len(list(tmp_path.iterdir()))}"
        racer = Race(config=config)
        racer.entrants = (first(mark), Sleeper(mark))
        planning_rank(0, side_by_side=side_by_side)
        try:
            assert racer.solve(knapsack()).solver == "cbc"
        finally:
            planning_rank(0)
        return mark.exists()  # whether the second entrant started

    hedged = SearchConfig(hedge_seconds={"effort": 20.0})
    assert not entered(hedged, True, first=lambda mark: CBC())
    assert entered(hedged, False)  # a vehicle alone: both at once
    assert entered(SearchConfig(hedge_seconds={"robustness": 20.0}), True)  # not this search


def test_a_relief_takes_the_second_entrants_core_once_it_has_run_that_long(tmp_path):
    mark = tmp_path / "pid"
    t0 = time.perf_counter()
    r = race(knapsack(), (Slow(40), Sleeper(mark)), "effort", 60, relief=(HiGHS(), 0.5))
    assert r.status is Status.OPTIMAL and r.solver == "highs"
    assert time.perf_counter() - t0 < 30  # neither the slow one nor the sleeper waited for
    assert mark.exists() and not _alive(int(mark.read_text()))
    assert not multiprocessing.active_children()


def test_a_second_entrant_that_answers_in_time_is_not_relieved(tmp_path):
    mark = tmp_path / "pid"
    r = race(knapsack(), (Slow(40), HiGHS()), "effort", 60, relief=(Sleeper(mark), 20.0))
    assert r.status is Status.OPTIMAL and r.solver == "highs"
    assert not mark.exists()


def test_a_crossing_is_raced_with_scip_as_highs_relief():
    racer = Race()
    crossing = racer.crossing()
    assert racer.relief is None and crossing.relief.name == "scip"
    assert crossing.limited(5.0).relief is crossing.relief  # kept when limited
    assert crossing.crossing() is crossing and CBC().crossing().name == "cbc"
    # a crossing's effort MILP is one: its plans move among a wall's free-space cells
    from mtlc.compose import Composer
    from mtlc.problem import PLAIN

    m = load(MISSIONS / "rescue.mtl")
    q1 = m.vehicles[0]
    composer = Composer(m, solver="highs", pipeline=False)
    at_c = q1.x0.copy()
    at_c[:3] = (3.9, 4.2, 1.5)  # in C, in front of the window
    cf = composer.problem(q1, 2, at_c, 0, {}).build(PLAIN)
    takeoff = composer.problem(q1, 0, q1.x0, 0, {}).build(PLAIN)
    assert cf.crosses and not takeoff.crosses
