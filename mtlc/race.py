"""Racing solvers: one MILP solved by CBC and HiGHS at once, the first proven answer wins.

Neither solver wins everywhere on mtlc's MILPs (docs/performance.md, "Racing"): CBC with
mtlc's option legs is the faster one on the rescue's small crossings, HiGHS proves stlpy's
benchmarks in seconds where CBC finds no plan in minutes. :class:`Race` is a
:class:`mtlc.solver.Solver` like the others, so every search and diagnosis runs on it
unchanged; each of its runs forks one process per entrant.

Several races may run at once (composition plans vehicles side by side, each in a thread
with its priority rank: :func:`planning_rank`): they share the machine's cores
(:class:`Cores`). The race of the highest-priority vehicle solving runs every entrant,
since the others wait for its plans; any other race's first entrant runs, and a further
one only on a core no other entrant holds, stopped when a higher-priority race needs the
core. So a lone race is a race, and the lower-priority vehicle's MILPs beside it are
solved by CBC alone, rather than four solvers on two cores.

Each entrant runs in its own process group (CBC is a child binary of its process), so the
loser is stopped with everything it started, on a win, on a time-out, on Ctrl-C and on any
error in the parent. The entrants write their temporary files into one directory that the
race removes afterwards. The winner's variable values are copied into the caller's problem,
which then reads as if it had been solved in place.
"""

from __future__ import annotations

import atexit
import importlib
import math
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from multiprocessing.connection import wait

import pulp

from mtlc import lp as lp_mod
from mtlc.config import SearchConfig
from mtlc import solver as solver_mod
from mtlc.solver import SOLVERS, SolveResult, Solver, SolveSettings, Status, integer_count

PROVEN = (Status.OPTIMAL, Status.INFEASIBLE, Status.UNBOUNDED)
# how long past its own time limit an entrant may take to answer before it is stopped (CBC
# writes and reads its model's files after the limit, a second leg starts afresh)
GRACE_SECONDS = 5.0


class Race(Solver):
    """CBC and HiGHS on every MILP, each in a process of its own; the first proven answer
    (optimal or infeasible) wins and the other entrant is stopped. With no proof from
    either, the better plan found (or the more informative failure) is the answer. The
    :class:`SolveResult` names the entrant that answered."""

    name = "race"
    install_hint = "`--solver race` needs both CBC (PuLP 3.x) and HiGHS (highspy)"
    entrant_names = ("cbc", "highs")
    takes_cutoff = True  # (handed to the entrants that take one)

    def __init__(self, settings: SolveSettings | None = None, config: SearchConfig | None = None):
        super().__init__(settings, config)
        self.entrants = tuple(SOLVERS[n](self.settings) for n in self.entrant_names)
        scip = SOLVERS["scip"](self.settings)
        # the entrants of a large effort MILP (SCIP_BINARIES), None without SCIP; SCIP
        # first, the one that usually answers there, and the one a lower-priority race
        # without a free core then runs alone (the rescue with every deadline x3 under the
        # race, two interleaved pairs: 33.5 / 41.9 s with CBC first, 28.8 / 27.9 s)
        self.large = (scip, self.entrants[0]) if scip.available() else None
        # the entrants of a robustness search: HiGHS twice, in two seeds
        self.margins = (solver_mod.HiGHS(self.settings), solver_mod.HiGHSReseeded(self.settings))
        # a crossing's relief (Race.crossing): SCIP, in place of HiGHS after relay_seconds
        self.relief = None

    def limited(self, seconds: float | None) -> "Race":
        out = super().limited(seconds)
        out.relief = self.relief
        return out

    def crossing(self) -> "Race":
        """The race for a crossing's effort MILP below SCIP_BINARIES: CBC and HiGHS, and
        when neither has proven it after the config's relay_seconds, SCIP in HiGHS's place
        (HiGHS's unproven plan, if it had one, goes with it: CBC's and SCIP's remain).
        On such MILPs CBC answers the short ones (the rescue's, in under half a second)
        and SCIP the long ones, where HiGHS takes about three times as long (a 12 s
        crossing of one gate: SCIP 2.1 s, HiGHS 5.9 s, CBC 25 s; docs/performance.md,
        session 24)."""
        if self.large is None or self.relief is not None:
            return self
        out = type(self)(self.settings, self.config)
        out.relief = self.large[0]
        return out

    def solve(self, prob: pulp.LpProblem, search: str = "effort",
              time_limit: float | None = None, warm_start: bool = False,
              cutoff: float | None = None) -> SolveResult:
        variables = prob.variables()  # (each call walks every row)
        if not any(v.cat == pulp.const.LpInteger and v.lowBound != v.upBound
                   for v in variables):
            # an LP (no binaries, or all fixed: a plan being settled) has nothing to race,
            # and two processes cost more than its solve
            lp = solve_lp(prob, self.settings.threads)
            if lp is not None:
                return lp
        entrants = self.entrants
        if (search == "effort" and self.large is not None
                and integer_count(variables) >= SCIP_BINARIES):
            entrants = self.large
        elif search in ("robustness", "proof"):
            entrants = self.margins
        # side by side with other vehicles' searches, the cores are theirs already: the
        # first entrant runs alone for the config's hedge (SearchConfig.hedge_seconds);
        # not in a CBC+SCIP race, where SCIP is the one that usually answers
        hedge = (self.config.hedge_seconds.get(search, 0.0)
                 if entrants is self.entrants and getattr(_rank, "side_by_side", False)
                 else 0.0)
        relief = None
        if entrants is self.entrants and search == "effort" and self.relief is not None:
            relief = (self.relief, self.config.relay_seconds)
        return race(prob, entrants, search, time_limit or self.time_limit, warm_start, hedge,
                    relief, cutoff)


# An effort MILP with at least this many binaries is raced by CBC and SCIP (when
# pyscipopt is installed), not CBC and HiGHS: there SCIP proved every MILP measured but
# one sooner than HiGHS (the rescue's crossings with doubled deadlines, 214 binaries: 3 s
# against 11-14 s, CBC 25-34 s; stlpy's DoorPuzzle and NarrowPassage), below it HiGHS did
# (stlpy's SteppingStones, 158: 0.9 s against 2.7 s). A third entrant instead of a swap
# slowed the other two more than it won, on two cores. Robustness searches are HiGHS's,
# which proves stlpy's probes first (docs/performance.md, session 18), raced against
# itself in another seed (solver.HiGHSReseeded).
SCIP_BINARIES = 200


class Cores:
    """The cores of the machine as the races of one process hold them (see the module
    docstring): ``first``, the priority ranks of the races running (0 highest), each with
    its first entrant; ``extra``, (rank, process) of their further entrants, in the order
    they started; ``preempted``, the pids of those stopped to make room, whose silence is
    no answer."""

    def __init__(self, total: int):
        self.total = total
        self.lock = threading.Lock()
        self.first: list = []
        self.extra: list = []
        self.preempted: set = set()

    def enter(self, rank: int, wanted: int) -> int:
        """A race of priority ``rank`` starts (its first entrant): make room, stopping the
        latest extra entrants of lower-priority races while the cores are over-held; return
        how many of its ``wanted`` extra entrants it may start. Call with ``lock`` held."""
        self.first.append(rank)
        return self.room(rank, wanted)

    def room(self, rank: int, wanted: int) -> int:
        """How many of ``wanted`` extra entrants a race of ``rank`` already running (its
        first entrant counted in ``first``) may start now, after making room as
        :meth:`enter` does. Call with ``lock`` held."""
        while len(self.first) + len(self.extra) > self.total:
            lower = [e for e in self.extra if e[0] > rank]
            if not lower:
                break
            self.extra.remove(lower[-1])
            self.preempted.add(lower[-1][1].pid)
            _stop(lower[-1][1])
        if rank <= min(self.first):  # the one the others wait for
            return wanted
        return min(wanted, max(self.total - len(self.first) - len(self.extra), 0))

    def leave(self, rank: int, procs) -> None:
        """A race is over: its cores are free again."""
        with self.lock:
            self.first.remove(rank)
            self.extra = [e for e in self.extra if e[1] not in procs]
            self.preempted -= {p.pid for p in procs}


_rank = threading.local()


class _Live:
    """Every race's entrants and temporary directory while it runs, in any thread. A race
    stops its own when it ends; at exit, whatever is left is stopped and removed here: a
    Ctrl-C in a pipelined plan ends the process with the vehicles' threads (daemons)
    still inside their races, whose `finally` never runs, and an entrant's CBC binary (in
    the entrant's process group, which ignores SIGINT) would outlive mtlc. Once closing,
    no race starts an entrant."""

    def __init__(self):
        self.lock = threading.Lock()
        self.procs: set = set()
        self.tmps: set = set()
        self.closing = False

    def close(self) -> None:
        with self.lock:
            self.closing = True
            procs, tmps = list(self.procs), list(self.tmps)
        for p in procs:
            _stop(p)
        for tmp in tmps:
            shutil.rmtree(tmp, ignore_errors=True)


LIVE = _Live()
atexit.register(LIVE.close)  # (after multiprocessing's import: atexit runs it first)


def planning_rank(rank: int, side_by_side: bool = False) -> None:
    """The calling thread plans the vehicle of priority ``rank`` (0 the highest; a thread
    that never says is 0): its races hold the cores by it (:class:`Cores`).
    ``side_by_side``: other vehicles are planned at the same time (their races hedge:
    :class:`Race`)."""
    _rank.value, _rank.side_by_side = rank, side_by_side


CORES = Cores(solver_mod.usable_cores())


def race(prob: pulp.LpProblem, entrants, search: str, limit: float | None,
         warm_start: bool = False, hedge: float = 0.0, relief=None,
         cutoff: float | None = None) -> SolveResult:
    """Solve ``prob`` with the solvers of ``entrants`` at once, the first always and the
    others on the cores free (see :class:`Race` and :class:`Cores`). ``hedge``: seconds
    the first runs alone before the others join (0: they start with it); they join at
    once if it answers unproven sooner. ``relief``: (solver, seconds): the second entrant,
    if still running then, is stopped after that long and the solver takes its core.
    ``cutoff``: :meth:`Solver.solve`'s, for the entrants that take one."""
    t0 = time.perf_counter()
    # Forking is the cheap start (the problem is not copied), but HiGHS's thread pool does
    # not survive a fork: once HiGHS has run in this process, a HiGHS entrant comes from a
    # fork server started clean, and the problem is pickled to it. The others never call
    # HiGHS and are forked (a fork server's start, ~0.4 s of imports, is then paid only if
    # HiGHS enters). Other threads (races side by side) are no reason not to fork: an
    # entrant takes no lock another thread may hold (its temporary files go to its own
    # directory, set before any is made; logging re-arms its locks at a fork), and CORES'
    # lock, held while forking, it never takes.
    def context(solver: Solver):
        if solver_mod.highs_ran_here and solver.name == "highs":
            return _forkserver()
        return multiprocessing.get_context("fork")

    if any(s.name == "scip" for s in (*entrants, *(relief or ())[:1])):
        # once here (~0.15 s), not in every forked entrant
        importlib.import_module("pyscipopt")
    tmp = tempfile.mkdtemp(prefix="mtlc-race-")
    with LIVE.lock:
        LIVE.tmps.add(tmp)
    running: dict = {}  # connection -> (process, solver)
    procs, answers = [], []
    entered = False
    rank, cores = getattr(_rank, "value", 0), CORES

    relay_at = math.inf  # when the relief takes the second entrant's core

    def launch(i: int, solver: Solver, left: float | None) -> None:  # (cores.lock held)
        nonlocal relay_at
        if relief is not None and i == 1 and solver is entrants[1]:
            relay_at = time.monotonic() + relief[1]  # counted from its own start
        ctx = context(solver)
        recv, send = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_entrant, args=(send, solver, prob, search, left, tmp,
                                               warm_start, cutoff), daemon=True)
        with LIVE.lock:
            if LIVE.closing:  # the process is exiting: no new entrant
                raise KeyboardInterrupt
            with _main_unseen(ctx):
                p.start()
            LIVE.procs.add(p)
        procs.append(p)
        send.close()
        _own_group(p.pid)
        _same_niceness(p.pid)
        running[recv] = (p, solver)
        if i > 0:
            cores.extra.append((rank, p))

    try:
        # the others join at once, or (hedge) once the first has run that long unproven
        later = list(enumerate(entrants))[1:]
        with cores.lock:
            room = cores.enter(rank, 0 if hedge > 0 else len(later))
            entered = True
            launch(0, entrants[0], limit)
            for i, solver in later[:room]:
                launch(i, solver, limit)
            later = [] if hedge <= 0 else later  # (no room now: the first runs alone)
        started = time.monotonic()
        deadline = started + (limit + GRACE_SECONDS if limit else math.inf)
        join_at = started + hedge if later and hedge > 0 else math.inf
        while running or later:
            now = time.monotonic()
            if now >= relay_at:
                relay_at = math.inf
                left = None if limit is None else limit - (now - started)
                with cores.lock:
                    # (not one stopped or never started to make room: that core is taken)
                    second = [(c, p) for c, (p, solver) in running.items()
                              if solver is entrants[1] and (rank, p) in cores.extra]
                    if second and (left is None or left > 0):
                        conn, p = second[0]
                        running.pop(conn)
                        conn.close()
                        cores.extra.remove((rank, p))
                        _stop(p)
                        launch(1, relief[0], left)
            if later and (now >= join_at or not running):
                left = None if limit is None else limit - (now - started)
                if left is not None and left <= 0:
                    break
                with cores.lock:
                    room = cores.room(rank, len(later))
                    for i, solver in later[:room]:
                        launch(i, solver, left)
                later, join_at = [], math.inf
                if not running:
                    break
            left = min(deadline, join_at, relay_at) - now
            ready = wait(list(running), timeout=None if math.isinf(left) else max(left, 0))
            if not ready:
                if time.monotonic() >= deadline:
                    break  # past every entrant's limit and grace: stopped below
                continue
            for conn in ready:
                p, solver = running.pop(conn)
                answer = _answer(conn, solver)
                conn.close()
                with cores.lock:
                    if p.pid not in cores.preempted:  # stopped for another race: no answer
                        answers.append(answer)
            if any(a[0].status in PROVEN for a in answers):
                break
    finally:
        for conn in running:
            conn.close()
        for p in procs:  # every entrant still running, also one started just before an error
            if p.is_alive():
                _stop(p)
            p.join()
        if entered:
            cores.leave(rank, procs)
        shutil.rmtree(tmp, ignore_errors=True)
        with LIVE.lock:
            LIVE.procs.difference_update(procs)
            LIVE.tmps.discard(tmp)
    res, values, status = _choose(answers, prob.sense)
    bound = _best_bound(answers, prob.sense)
    if values is not None:
        for var in prob.variables():
            var.varValue = values.get(var.name)
    if status is not None:
        prob.status, prob.sol_status = status
    if res.status is Status.OPTIMAL:
        bound = res.bound
    return SolveResult(res.status, res.objective, time.perf_counter() - t0, res.solver, bound)


def solve_lp(prob: pulp.LpProblem, threads: int = 1) -> SolveResult | None:
    """``prob`` with no integer left free, solved as an LP by HiGHS in process (mtlc.lp,
    which leaves the race's fork start intact); its values are put in ``prob``. None when
    HiGHS settles it neither way (the race then runs as for any MILP)."""
    t0 = time.perf_counter()
    h, column = lp_mod.relaxation(prob, threads)
    status, value = lp_mod.outcome(h)
    if status == lp_mod.INFEASIBLE:
        prob.status, prob.sol_status = pulp.LpStatusInfeasible, pulp.LpSolutionInfeasible
        return SolveResult(Status.INFEASIBLE, None, time.perf_counter() - t0, "highs")
    if status != lp_mod.OPTIMAL:
        return None
    x = h.getSolution().col_value
    for var in prob.variables():
        var.varValue = x[column[var.name]]
    prob.status, prob.sol_status = pulp.LpStatusOptimal, pulp.LpSolutionOptimal
    return SolveResult(Status.OPTIMAL, value, time.perf_counter() - t0, "highs", value)


def _forkserver():
    """The fork-server context, its server started with mtlc's solvers imported, so that
    an entrant forked from it starts at once."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["mtlc.race", "mtlc.solver", "pulp", "highspy"])
    return ctx


@contextmanager
def _main_unseen(ctx):
    """Start a fork-server entrant without the caller's main module: multiprocessing would
    re-run a script's top level in the child (a script without a main guard would plan its
    mission again there). The entrant needs nothing of it: its code is mtlc's."""
    main = sys.modules.get("__main__")
    if ctx.get_start_method() != "forkserver" or main is None:
        yield
        return
    saved = {k: getattr(main, k) for k in ("__file__", "__spec__") if hasattr(main, k)}
    try:
        main.__spec__ = None
        if "__file__" in saved:
            del main.__file__
        yield
    finally:
        for k, v in saved.items():
            setattr(main, k, v)


def _entrant(conn, solver: Solver, prob: pulp.LpProblem, search: str, limit, tmp: str,
             warm_start: bool = False, cutoff: float | None = None) -> None:
    """One entrant's process: solve, send (result, values, PuLP statuses) back."""
    try:
        os.setpgid(0, 0)
    except OSError:
        pass  # the parent set it already
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when it stops
    tempfile.tempdir = tmp
    os.environ["TMPDIR"] = tmp
    try:
        kw = ({"cutoff": cutoff} if cutoff is not None and getattr(solver, "takes_cutoff", False)
              else {})
        res = (solver.solve(prob, search, limit, warm_start, **kw) if warm_start or kw
               else solver.solve(prob, search, limit))
        values = ({v.name: v.varValue for v in prob.variables()} if res.status.has_solution
                  else None)
        answer = (res, values, (prob.status, prob.sol_status), None)
    except BaseException as e:  # noqa: BLE001 - reported to the parent as this entrant's error
        answer = (SolveResult(Status.ERROR, None, 0.0, solver.name), None, None,
                  f"{type(e).__name__}: {e}")
    try:
        conn.send(answer)
    except OSError:  # the race is over (the parent no longer listens): nothing to say
        pass
    finally:
        conn.close()


def _own_group(pid: int) -> None:
    try:
        os.setpgid(pid, pid)
    except OSError:
        pass  # the child set it itself first, or has exited


def _same_niceness(pid: int) -> None:
    """The entrant at the calling thread's CPU niceness (a guess's race runs lower: mtlc.
    compose._Guess); one started from the fork server would otherwise have the server's."""
    try:
        mine = os.getpriority(os.PRIO_PROCESS, 0)  # (Linux: the calling thread's)
        if mine > os.getpriority(os.PRIO_PROCESS, pid):
            os.setpriority(os.PRIO_PROCESS, pid, mine)
    except (AttributeError, OSError):  # not Linux, or the entrant has exited
        pass


def _stop(p) -> None:
    """Stop an entrant and everything it started (its CBC binary)."""
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):  # not yet in a group of its own
        p.kill()


def _answer(conn, solver: Solver):
    try:
        return conn.recv()
    except (EOFError, OSError):  # the entrant died without answering
        return (SolveResult(Status.ERROR, None, 0.0, solver.name), None, None,
                f"{solver.name} stopped without an answer")


_FAILURE_RANK = {Status.TIMEOUT: 0, Status.ERROR: 1}


def _choose(answers: list, sense: int):
    """(result, values, PuLP statuses) of the answer to report: the first proven one; else
    the best plan; else a time-out before an error (a time-out says more)."""
    if not answers:
        return SolveResult(Status.TIMEOUT, None, 0.0, "race"), None, None
    for a in answers:
        if a[0].status in PROVEN:
            return a[:3]
    plans = [a for a in answers if a[0].status.has_solution]
    if plans:
        best = min(plans, key=lambda a: sense * (a[0].objective or 0.0))
        return best[:3]
    a = min(answers, key=lambda a: _FAILURE_RANK.get(a[0].status, 2))
    return a[:3]


def _best_bound(answers: list, sense: int) -> float | None:
    """The tightest bound any entrant proved (both bound the same optimum)."""
    bounds = [a[0].bound for a in answers if a[0].bound is not None]
    if not bounds:
        return None
    return max(bounds) if sense == pulp.LpMinimize else min(bounds)
