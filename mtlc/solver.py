"""Solvers behind one adapter: CBC (PuLP's bundled binary) and HiGHS (highspy via PuLP).

One place maps each solver's answer to mtlc's :class:`Status` and measures solve time the
same way for both (wall clock around the solve call, which includes writing the model for
CBC). PuLP 3.3 traps handled here: a time-out with an incumbent reads ``Optimal`` in
``prob.status`` and is told apart by ``prob.sol_status``; an infeasible run may leave stale
values in the variables, so values are read only for a status with a solution.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
import threading
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum

import pulp

from mtlc.config import SEARCH, SearchConfig
from mtlc.errors import SolverError


class Status(str, Enum):
    OPTIMAL = "optimal"
    FEASIBLE = "feasible"  # within the gap, or stopped at the time limit with an incumbent
    INFEASIBLE = "infeasible"
    TIMEOUT = "timeout"  # time limit without any solution
    UNBOUNDED = "unbounded"
    ERROR = "error"

    @property
    def has_solution(self) -> bool:
        return self in (Status.OPTIMAL, Status.FEASIBLE)


@dataclass(frozen=True)
class SolveResult:
    status: Status
    objective: float | None
    seconds: float
    solver: str
    bound: float | None = None  # the best proven bound (minimization: a lower bound), if known


@dataclass(frozen=True)
class SolveSettings:
    """What the user asked of every solve: a time limit per sub-task (seconds, None: none),
    a relative gap to stop at, threads, and whether to print the solver's log."""

    time_limit: float | None = None
    gap: float | None = None
    threads: int = 1
    msg: bool = False


class Solver:
    """A solver behind mtlc's adapter. Immutable: ``settings`` and ``config`` are fixed when
    it is made, and :meth:`solve` takes everything else it needs and keeps nothing of a
    run (cvxpy's ``solve_via_data``). Capabilities are class attributes."""

    name = "?"
    display = ""  # the solver's own name, in messages
    install_hint = ""
    # whether a run stopped by its time limit may report "infeasible" (CBC through PuLP,
    # stopped in its preprocessing, has: a MIP with a known feasible point, at 0.01 s)
    stops_infeasible = False
    # whether :meth:`solve` takes a ``cutoff`` (searches only below a known plan's cost)
    takes_cutoff = False

    def __init__(self, settings: SolveSettings | None = None, config: SearchConfig | None = None):
        self.settings = settings or SolveSettings()
        self.config = config or SEARCH[self.name]

    @property
    def time_limit(self) -> float | None:
        return self.settings.time_limit

    @property
    def gap(self) -> float | None:
        return self.settings.gap

    def available(self) -> bool:
        """Whether the solver can run here."""
        return True

    def require(self) -> None:
        """A SolverError with the install hint unless the solver can run here: asked
        before planning, so a missing solver is reported whether or not a sub-task needs
        it (one proven from its witness plan runs none)."""
        if not self.available():
            raise SolverError(f"the {self.display or self.name} solver is not available",
                              hint=self.install_hint)

    def crossing(self) -> "Solver":
        """The solver for an effort MILP whose plans cross a wall's free-space cells (the
        race relays there, mtlc.race.Race.crossing); this one for the others."""
        return self

    def limited(self, seconds: float | None) -> "Solver":
        """The same solver with a time limit of ``seconds`` per run (None: its own)."""
        if seconds is None:
            return self
        return type(self)(dataclasses.replace(self.settings, time_limit=seconds), self.config)

    def solve(self, prob: pulp.LpProblem, search: str = "effort",
              time_limit: float | None = None, warm_start: bool = False,
              cutoff: float | None = None) -> SolveResult:
        """Solve ``prob`` in place (its variables hold the plan found). ``search`` says what
        the objective is like, for solvers whose best settings differ: "effort" (a cost),
        "robustness" (a margin to raise) or "proof" (a small MILP to settle);
        ``time_limit`` replaces the settings' own for this run; ``warm_start``: the
        variables' values are a feasible point to start from (a MIP start); ``cutoff``
        (where :attr:`takes_cutoff`): the caller holds a plan costing less, so the search
        may leave out every node that cannot beat it (without a plan there, the run ends
        with none)."""
        return self._run(prob, (), time_limit or self.time_limit, warm_start, cutoff)

    def _run(self, prob: pulp.LpProblem, options: tuple, limit: float | None,
             warm_start: bool = False, cutoff: float | None = None) -> SolveResult:
        tolerance = cost_tolerance(prob, self.config.input_resolution)
        with self._command(options, limit, warm_start, tolerance, cutoff) as (cmd, bound_of):
            t0 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    prob.solve(cmd)
            except pulp.PulpSolverError as e:
                raise SolverError(f"{self.name} failed: {e}", hint=self.install_hint) from None
            seconds = time.perf_counter() - t0
            status = self.status(prob)
            if (status is Status.TIMEOUT and limit
                    and seconds < self.config.gave_up_fraction * limit):
                status = Status.ERROR  # "not solved" long before the limit: the solver gave up
            if status is Status.INFEASIBLE and limit and seconds >= limit and self.stops_infeasible:
                status = Status.TIMEOUT  # stopped at its limit: its "infeasible" is no proof
            obj = pulp.value(prob.objective) if status.has_solution else None
            if status.has_solution and obj is None:
                obj = 0.0  # an objective with no terms
            bound = obj if status is Status.OPTIMAL else bound_of(prob)
        return SolveResult(status, obj, seconds, self.name, bound)

    def _command(self, options: tuple, limit: float | None, warm_start: bool = False,
                 tolerance: float | None = None, cutoff: float | None = None):
        """A context giving the PuLP command for one run and a function reading the best
        bound of that run when it stopped early (None if unknown). ``tolerance``: the
        absolute gap the run proves its cost to (None: the solver's own)."""
        raise NotImplementedError

    @staticmethod
    def status(prob: pulp.LpProblem) -> Status:
        s, sol = prob.status, prob.sol_status
        if sol == pulp.LpSolutionOptimal and s == pulp.LpStatusOptimal:
            return Status.OPTIMAL
        if sol == pulp.LpSolutionIntegerFeasible:
            return Status.FEASIBLE
        if s == pulp.LpStatusInfeasible or sol == pulp.LpSolutionInfeasible:
            return Status.INFEASIBLE
        if s == pulp.LpStatusUnbounded or sol == pulp.LpSolutionUnbounded:
            return Status.UNBOUNDED
        if s == pulp.LpStatusNotSolved or sol == pulp.LpSolutionNoSolutionFound:
            return Status.TIMEOUT
        return Status.ERROR


class CBC(Solver):
    name = "cbc"
    display = "CBC"
    install_hint = ("mtlc uses the CBC binary bundled with PuLP 3.x; reinstall with "
                    "`pip install 'pulp>=3.3,<4'`")
    stops_infeasible = True
    takes_cutoff = True

    def available(self) -> bool:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return pulp.PULP_CBC_CMD(msg=False).available()

    def solve(self, prob, search: str = "effort", time_limit: float | None = None,
              warm_start: bool = False, cutoff: float | None = None):
        """Two legs (mtlc.config.CBC_LEGS): the first for at most first_leg_seconds, the
        second, from scratch, with the rest when the first ends without a verdict. The
        better plan of the two is kept: a second leg that ends unproven with a worse plan,
        or none, does not replace the first's.

        ``warm_start`` is not passed on: CBC 2.10 given a MIP start has claimed optimality
        for plans above the optimum (0.5 % on hop's `go`; the monolithic swap, started from
        its composed plan, "optimal" at 6.558 where the optimum is below 6.46). The caller
        keeps its start if CBC finds nothing better (mtlc.monolithic)."""
        cfg = self.config
        first_opts, second_opts = cfg.legs[search]
        total = time_limit or self.time_limit or float("inf")
        first = min(cfg.first_leg_seconds, total)
        r1 = self._run(prob, first_opts, first, cutoff=cutoff)
        if (r1.status in (Status.OPTIMAL, Status.INFEASIBLE, Status.ERROR)
                or r1.seconds < first * cfg.gave_up_fraction):
            return r1
        rest = total - r1.seconds
        if rest < cfg.second_leg_min_seconds:
            return r1
        # The second leg starts from scratch: warm-started from the first leg's incumbent,
        # CBC 2.10 (PuLP 3.3's) once claimed optimality for a solution 0.5 % above the
        # optimum (hop's `go` under the paper encoding; tests/test_solve.py caught it).
        kept = ((snapshot(prob), prob.status, prob.sol_status) if r1.status.has_solution
                else None)
        r2 = self._run(prob, second_opts, rest, cutoff=cutoff)
        seconds = r1.seconds + r2.seconds
        if kept is not None and r2.status is not Status.OPTIMAL and (
                not r2.status.has_solution
                or prob.sense * (r2.objective - r1.objective) > 0):
            restore(prob, kept[0])  # the first leg's plan is the better one
            prob.status, prob.sol_status = kept[1:]
            bounds = [b for b in (r1.bound, r2.bound) if b is not None]
            bound = (max(bounds) if prob.sense == pulp.LpMinimize else min(bounds)) if bounds else None
            return SolveResult(r1.status, r1.objective, seconds, self.name, bound)
        return SolveResult(r2.status, r2.objective, seconds, self.name, r2.bound)

    @contextmanager
    def _command(self, options: tuple, limit: float | None, warm_start: bool = False,
                 tolerance: float | None = None, cutoff: float | None = None):
        s = self.settings
        # `-threads 1` is not CBC's serial search but its parallel one with one worker, and
        # CBC 2.10 there once called a plan 0.16 % above the optimum optimal (q1/CF's
        # effort MILP; the serial search and HiGHS agree on the optimum). Serial unless
        # more threads are asked for.
        kw = dict(_pulp_options(s, limit, tolerance), options=list(options))
        if tolerance is not None:
            # CBC's cutoff increment (1e-5 unless set) is a second absolute gap: a plan
            # must beat the incumbent by that much, so left alone it, not `allow`, decides
            # how far from the optimum CBC's "optimal" may be
            kw["options"].append(f"increment {tolerance:.6g}")
        if cutoff is not None:  # (what a MIP start would tell it, where it takes none)
            kw["options"].append(f"cutoff {cutoff:.12g}")
        log = None
        if not s.msg:  # the log is where the best bound of an early stop is read from
            fd, log = tempfile.mkstemp(prefix="mtlc-cbc-", suffix=".log")
            os.close(fd)
            kw["logPath"] = log
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cmd = pulp.PULP_CBC_CMD(**kw)
            if not cmd.available():
                raise SolverError("the CBC solver is not available", hint=self.install_hint)
            yield cmd, lambda prob: _cbc_bound(log)
        finally:
            if log is not None and os.path.exists(log):
                os.remove(log)


def below(solver: "Solver", cost: float, tolerance: float | None) -> dict:
    """The keywords of ``solver.solve`` for a caller that holds a plan of ``cost``: a cutoff
    where the solver takes one, twice ``tolerance`` above the cost (one tolerance is CBC's
    increment), so the run itself finds a plan as good and proves it, rather than ending
    with none and the plan held unproven."""
    if not getattr(solver, "takes_cutoff", False) or not tolerance:
        return {}
    return {"cutoff": cost + 2.0 * tolerance}


def snapshot(prob: pulp.LpProblem) -> dict:
    """The values the problem's variables hold (a plan), to put back with :func:`restore`."""
    return {var.name: var.varValue for var in prob.variables()}


def restore(prob: pulp.LpProblem, values: dict) -> None:
    for var in prob.variables():
        var.varValue = values[var.name]


FIX_TOL = 1e-5  # how loosely a start plan is pinned: its solver kept rows to ~1e-6


def plan_pins(x, du, states, inputs) -> list:
    """(variable, value) pairs putting a plan's ``states`` and ``inputs`` (deviations from
    trim) into a window's state variables ``x`` and input expressions ``du`` (du = dp - dn)."""
    pins = []
    for k, row in enumerate(x):
        pins += [(var, float(states[k][j])) for j, var in enumerate(row)
                 if isinstance(var, pulp.LpVariable)]
    for k, row in enumerate(du):
        for j, expr in enumerate(row):
            pins += [(var, max(float(inputs[k][j]) * (1 if coef > 0 else -1), 0.0))
                     for var, coef in expr.items()]
    return pins


def complete_start(prob: pulp.LpProblem, pins: list, solver) -> float | None:
    """A MIP start: the variables of ``pins`` held at their values, ``solver`` fills in the
    rest (which binaries and slacks that plan takes), then the bounds are put back and every
    variable holds the start. Returns its cost, or None when the plan is no point of
    ``prob`` (then the variables hold nothing to start from)."""
    saved: dict = {}  # variable name -> (variable, its bounds): a shared one is pinned once
    for var, value in pins:
        if var.lowBound is not None and var.lowBound == var.upBound:
            continue  # fixed already (a vehicle's start)
        if var.name not in saved:
            saved[var.name] = (var, var.lowBound, var.upBound)
        lo, hi = value - FIX_TOL, value + FIX_TOL  # within the variable's own bounds
        var.lowBound = lo if var.lowBound is None else min(max(lo, var.lowBound), value)
        var.upBound = hi if var.upBound is None else max(min(hi, var.upBound), value)
    try:
        res = solver.solve(prob, "proof", 60.0)
    finally:
        for var, lo, hi in saved.values():
            var.lowBound, var.upBound = lo, hi
        if hasattr(prob, "solverModel"):
            del prob.solverModel  # HiGHS's model: it cannot travel to a race's entrants
    if not res.status.has_solution:
        return None
    return _snapped(prob, [(var, value) for var, value in pins if var.name in saved],
                    res.objective)


SNAP_TOL = 1e-7  # the solvers' feasibility tolerance: rows the start keeps to this hold


def _snapped(prob: pulp.LpProblem, pins: list, cost: float) -> float:
    """The completed start with its pinned variables put back at their values exactly
    where every row still holds to SNAP_TOL (the solver moves them within FIX_TOL to
    lower the cost: a hover held still came out 1e-5 m away, and a plan that ends where
    it started no longer did); its cost. Otherwise the solver's values stay."""
    kept = [(var, var.varValue) for var, _ in pins]
    for var, value in pins:
        var.varValue = value
    if prob.valid(SNAP_TOL):  # (every row, and every variable's bounds)
        return float(pulp.value(prob.objective))
    for var, value in kept:
        var.varValue = value
    return cost


def integer_count(variables) -> int:
    """How many of ``variables`` (a problem's ``variables()``) are integer (binaries)."""
    return sum(1 for v in variables if v.cat == pulp.const.LpInteger)


def cost_tolerance(prob: pulp.LpProblem, resolution: float) -> float | None:
    """The absolute gap a cost is proven optimal to: a plan's inputs are known to about the
    solvers' feasibility tolerance (1e-7), so a sum of weighted |du| terms is known to
    ``resolution`` times its weights (half the objective's coefficients: |du| = dp + dn).
    None for an objective of one variable (rho), which keeps the solver's own."""
    weights = [abs(c) for c in prob.objective.values() if c]
    if len(weights) < 2:
        return None
    return resolution * sum(weights) / 2


def _pulp_options(s: SolveSettings, limit: float | None, tolerance: float | None = None) -> dict:
    """The PuLP command options both solvers take: the log, threads only when more than
    one is asked for (see CBC's and HiGHS's reasons), the run's time limit, the gaps."""
    kw: dict = dict(msg=s.msg)
    if tolerance is not None:
        kw["gapAbs"] = tolerance
    if s.threads and s.threads > 1:
        kw["threads"] = s.threads
    if limit:
        kw["timeLimit"] = limit
    if s.gap is not None:
        kw["gapRel"] = s.gap
    return kw


def _cbc_bound(log: str | None) -> float | None:
    # CBC's summary ends with "Lower bound: <value>" when it stops before optimality
    if log is None:
        return None
    try:
        with open(log) as fh:
            lines = [ln for ln in fh if ln.startswith("Lower bound:")]
        return float(lines[-1].split(":", 1)[1]) if lines else None
    except (OSError, ValueError):
        return None


# whether HiGHS has run in this process (its thread pool then exists, and mtlc.race does
# not fork from it)
highs_ran_here = False


class HiGHS(Solver):
    name = "highs"
    display = "HiGHS"
    seed: int | None = None  # HiGHS's random_seed (None: its own, 0)

    def available(self) -> bool:
        return pulp.HiGHS(msg=False).available()
    install_hint = "install HiGHS's Python bindings: `pip install highspy`"

    @contextmanager
    def _command(self, options: tuple, limit: float | None, warm_start: bool = False,
                 tolerance: float | None = None, cutoff: float | None = None):
        global highs_ran_here
        highs_ran_here = True
        # HiGHS's thread pool is process-wide and made by the first run: a later run that
        # asks for another count returns "not solved" at once (seen with highspy 1.16
        # through PuLP 3.3). So every run in the process asks for the same count, the
        # mission's (1 unless the user asks for more), as mtlc.lp's LPs do: a run that
        # left it unset made a pool of HiGHS's own size, and every LP after it (the
        # deadline checks, the witness cuts) came back unsolved, a deadline "ruled out".
        s = self.settings
        kw = _pulp_options(s, limit, tolerance)
        kw["threads"] = max(1, s.threads or 1)
        if self.seed is not None:
            kw["random_seed"] = self.seed
        cmd = (_HiGHSFromStart if warm_start else pulp.HiGHS)(**kw)
        if not cmd.available():
            raise SolverError("the HiGHS solver is not available", hint=self.install_hint)
        # HiGHS reports an unbounded MILP as infeasible; mtlc's MILPs have every variable
        # bounded (workspace, mode limits), so "infeasible" can be taken at its word.
        with _silenced_stdout(not s.msg):
            yield cmd, _highs_bound


class HiGHSReseeded(HiGHS):
    """HiGHS with another random seed: the race's second entrant in a robustness search.
    On a MILP whose relaxation already sits at the optimum (stlpy's probes), finding a plan
    there is HiGHS's heuristics' luck, and one model's time spreads two-fold over seeds
    (docs/performance.md, session 23), where CBC, the other entrant before, was slower on
    every one of them. Reported as HiGHS, which it is."""

    seed = 1


class _HiGHSFromStart(pulp.HiGHS):
    """PuLP's HiGHS, handed the variables' values as its first incumbent (``setSolution``;
    PuLP 3.3 has no warm start for HiGHS)."""

    def callSolver(self, lp):
        import highspy

        sol = highspy.HighsSolution()
        values = [0.0] * lp.solverModel.getNumCol()
        for var in lp.variables():
            if var.varValue is not None:
                values[var.index] = float(var.varValue)
        sol.col_value = values
        sol.value_valid = True
        lp.solverModel.setSolution(sol)
        lp.solverModel.run()


_stdout_lock = threading.Lock()
_stdout_users = 0  # runs inside _silenced_stdout now (the pipelined plan's vehicles' threads)
_stdout_saved: int | None = None  # the real file descriptor 1 while they run


@contextmanager
def _silenced_stdout(silence: bool):
    """File descriptor 1 to /dev/null while HiGHS runs: its first run in a process prints
    a banner from C++ ("Running HiGHS ... Copyright ...") whatever `output_flag` says, and
    `mtlc solve -q` promises a quiet stdout. Counted, for runs in several threads at once:
    the first saves the real descriptor and the last puts it back (each saving and putting
    back its own could leave stdout on /dev/null for the rest of the process: the report
    of a pipelined plan went nowhere, with exit 0)."""
    global _stdout_users, _stdout_saved
    if not silence:
        yield
        return
    with _stdout_lock:
        if _stdout_users == 0:
            sys.stdout.flush()
            _stdout_saved = os.dup(1)
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
        _stdout_users += 1
    try:
        yield
    finally:
        with _stdout_lock:
            _stdout_users -= 1
            if _stdout_users == 0:
                os.dup2(_stdout_saved, 1)
                os.close(_stdout_saved)
                _stdout_saved = None


def _highs_bound(prob) -> float | None:
    try:
        return float(prob.solverModel.getInfo().mip_dual_bound)
    except Exception:  # noqa: BLE001 - the bound is a report, never a reason to fail
        return None


class SCIP(Solver):
    """SCIP through pyscipopt (in process; the wheel bundles SCIP). Single-threaded, so
    deterministic; what it adds is the search on the MILPs neither of the others proves in
    reasonable time: long crossings, until-chains, tours (docs/performance.md, session 18)."""

    name = "scip"
    display = "SCIP"
    install_hint = ("install SCIP's Python bindings (the wheel bundles SCIP): "
                    "`pip install pyscipopt`")

    def available(self) -> bool:
        import importlib.util

        return importlib.util.find_spec("pyscipopt") is not None  # (importing it: ~0.15 s)

    @contextmanager
    def _command(self, options: tuple, limit: float | None, warm_start: bool = False,
                 tolerance: float | None = None, cutoff: float | None = None):
        self.require()
        kw = _pulp_options(self.settings, limit, tolerance)
        kw.pop("threads", None)  # SCIP's search is single-threaded
        kw["warmStart"] = warm_start
        # SCIP's feasibility tolerance is 1e-6 where CBC's and HiGHS's are 1e-7: at 1e-6 a
        # plan of stlpy's EitherOr promised rho 0.5 and kept 0.499997 m (the monitor's
        # agreement is 1e-6)
        kw["options"] = [f"numerics/feastol={FEASIBILITY}"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cmd = _SCIPRun(**kw)
        yield cmd, lambda prob: cmd.bound


FEASIBILITY = 1e-7  # the rows' tolerance SCIP is asked for, CBC's and HiGHS's own


class _SCIPRun(pulp.SCIP_PY):
    """PuLP's SCIP: a stop at the gaps mtlc asks for is its proof of optimality (PuLP
    reports it as a plan only), the run's best bound is kept, and nothing of SCIP's stays
    on the problem (its model and its variables' handles cannot be pickled to a race's
    entrant, nor should they outlive the run)."""

    bound: float | None = None

    def findSolutionValues(self, lp):
        model = lp.solverModel
        status = super().findSolutionValues(lp)
        try:
            bound = float(model.getDualbound())
            self.bound = bound if abs(bound) < model.infinity() else None
        except Exception:  # noqa: BLE001 - the bound is a report, never a reason to fail
            self.bound = None
        if model.getStatus() == "gaplimit" and lp.sol_status == pulp.LpSolutionIntegerFeasible:
            lp.assignStatus(pulp.LpStatusOptimal, pulp.LpSolutionOptimal)
            status = pulp.LpStatusOptimal
        return status

    def callSolver(self, lp):
        # without the GIL, so that vehicles planned side by side (threads) solve at once
        model = lp.solverModel
        getattr(model, "optimizeNogil", model.optimize)()

    def actualSolve(self, lp):
        try:
            return super().actualSolve(lp)
        finally:
            for var in lp._variables:
                var.__dict__.pop("solverVar", None)
            for c in lp._constraints.values():
                c.__dict__.pop("solverConstraint", None)
            lp.__dict__.pop("solverModel", None)


SOLVERS = {"cbc": CBC, "highs": HiGHS, "scip": SCIP}


SOLVER_NAMES = ("cbc", "highs", "scip", "race")


def usable_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_solver() -> str:
    """The solver a mission gets when neither it nor the command line names one: the race
    on a machine with two or more cores (its entrants run side by side), else CBC."""
    return "race" if usable_cores() >= 2 else "cbc"


def make_solver(name: str | None, settings: SolveSettings | None = None,
                config: SearchConfig | None = None, **kw) -> Solver:
    """The solver called ``name`` (None: :func:`default_solver`); ``kw`` (time_limit, gap,
    threads, msg) as SolveSettings."""
    name = name or default_solver()
    if name == "race":
        from mtlc.race import Race
        cls = Race
    elif name in SOLVERS:
        cls = SOLVERS[name]
    else:
        from mtlc.errors import UsageError
        raise UsageError(f"unknown solver `{name}`", hint="use `cbc`, `highs`, `scip` or `race`")
    if kw:
        settings = SolveSettings(**{k: v for k, v in kw.items() if v is not None})
    return cls(settings, config)
