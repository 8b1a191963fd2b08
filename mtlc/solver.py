"""Solvers behind one adapter: CBC (PuLP's bundled binary) and HiGHS (highspy via PuLP).

One place maps each solver's answer to mtlc's :class:`Status` and measures solve time the
same way for both (wall clock around the solve call, which includes writing the model for
CBC). PuLP 3.3 traps handled here: a time-out with an incumbent reads ``Optimal`` in
``prob.status`` and is told apart by ``prob.sol_status``; an infeasible run may leave stale
values in the variables, so values are read only for a status with a solution.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from enum import Enum

import pulp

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


class Solver:
    """Capabilities as class attributes; ``make`` builds the PuLP solver command."""

    name = "?"
    supports_threads = True
    # Seconds per round of the robustness search (Composer.maximize_robustness); None:
    # one round with the whole time limit.
    robustness_round: float | None = None

    def __init__(self, time_limit: float | None = None, gap: float | None = None,
                 threads: int = 1, msg: bool = False):
        self.time_limit, self.gap, self.threads, self.msg = time_limit, gap, threads, msg
        self._limit = time_limit

    def make(self):
        raise NotImplementedError

    def solve(self, prob: pulp.LpProblem, search: str = "effort",
              time_limit: float | None = None) -> SolveResult:
        """Solve ``prob`` in place. ``search`` says what the objective is like, for solvers
        whose best settings differ: "effort" (a cost) or "robustness" (a margin to raise);
        ``time_limit`` overrides the solver's own for this run."""
        self._limit = time_limit or self.time_limit
        return self._run(prob)

    def _run(self, prob: pulp.LpProblem) -> SolveResult:
        cmd = self.make()
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                prob.solve(cmd)
        except pulp.PulpSolverError as e:
            raise SolverError(f"{self.name} failed: {e}",
                              hint=self.install_hint) from None
        seconds = time.perf_counter() - t0
        status = self.status(prob)
        limit = self._limit  # this run's limit (CBC: this leg's)
        if status is Status.TIMEOUT and limit and seconds < 0.5 * limit:
            status = Status.ERROR  # "not solved" long before the limit: the solver gave up
        obj = pulp.value(prob.objective) if status.has_solution else None
        if status.has_solution and obj is None:
            obj = 0.0  # an objective with no terms
        bound = obj if status is Status.OPTIMAL else self.bound(prob)
        return SolveResult(status, obj, seconds, self.name, bound)

    def bound(self, prob: pulp.LpProblem) -> float | None:
        """The best bound of the last run, when it stopped early (None if unknown)."""
        return None

    install_hint = ""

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
    install_hint = ("mtlc uses the CBC binary bundled with PuLP 3.x; reinstall with "
                    "`pip install 'pulp>=3.3,<4'`")
    # Measured on the exported sub-task MILPs of the rescue's window crossings, reach-avoid
    # and the narrow passage (docs/performance.md). Cut generation and CBC's heuristics cost
    # more than they give here (the root bound is ~0.1 % of the optimum whatever the cuts);
    # a few strong-branching candidates make the search robust: 13.5 s for six hard MILPs,
    # against 310 s with strong branching off and 38 s with root cuts; trusting the
    # pseudo-costs after one strong branch per variable: 11.1 s against 17.1 s in the same
    # run. A second leg with root cuts covers the rest.
    #
    # Maximizing robustness is the other way round: the LP bound is often the optimum
    # already (how deep the goal can be entered), and what takes time is a plan that reaches
    # it. CBC's feasibility pump often finds one at the root (q1/CF: 2.1 s against 15 s
    # with the heuristics off) but can also settle on a poor one (q2/DG: rho 0.034 after
    # 40 s, where the search without heuristics reaches the optimum 0.4), so the second
    # leg is that search.
    #
    # A descent's tests (compose.Composer.maximize_robustness) are small MILPs whose LP
    # bound is the ceiling; a plain enumeration settles them: q1/FH1's tests at 0.2-0.34 m,
    # three seeds each, took 0.15-1.3 s with preprocessing and strong branching off against
    # 0.3-3.6 s with them (docs/performance.md).
    _effort = ("cuts off", "strong 5", "trust 1", "heur off", "node fewest")
    portfolios = {
        "effort": (_effort, ("cuts root", "strong 5", "trust 1", "heur off", "node fewest")),
        "robustness": (("cuts off", "strong 5", "trust 1", "node fewest"), _effort),
        "proof": (("cuts off", "heur off", "preprocess off", "strong 0", "node fewest"), _effort),
    }
    first_try_seconds = 10.0
    second_try_min_seconds = 0.2
    # Rounds of 1 s after the probe, each MILP rebuilt with the rho found as a bound (the
    # rescue with --objective robustness: docs/performance.md)
    robustness_round = 1.0

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._options = self.portfolios["effort"][0]

    def make(self):
        kw = dict(msg=self.msg, options=list(self._options))
        # `-threads 1` is not CBC's serial search but its parallel one with one worker, and
        # CBC 2.10 there once called a plan 0.16 % above the optimum optimal (q1/CF's
        # effort MILP; the serial search and HiGHS agree on the optimum). Serial unless
        # more threads are asked for.
        if self.threads and self.threads > 1:
            kw["threads"] = self.threads
        if self._limit:
            kw["timeLimit"] = self._limit
        if self.gap is not None:
            kw["gapRel"] = self.gap
        if not self.msg:  # the log is where the best bound of an early stop is read from
            kw["logPath"] = self._log_path()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cmd = pulp.PULP_CBC_CMD(**kw)
        if not cmd.available():
            raise SolverError("the CBC solver is not available", hint=self.install_hint)
        return cmd

    def _log_path(self) -> str:
        if not hasattr(self, "_log"):
            import atexit
            import os
            import tempfile
            fd, self._log = tempfile.mkstemp(prefix="mtlc-cbc-", suffix=".log")
            os.close(fd)
            atexit.register(lambda p=self._log: os.path.exists(p) and os.remove(p))
        return self._log

    def bound(self, prob):
        # CBC's summary ends with "Lower bound: <value>" when it stops before optimality
        try:
            with open(self._log_path()) as fh:
                lines = [ln for ln in fh if ln.startswith("Lower bound:")]
            return float(lines[-1].split(":", 1)[1]) if lines else None
        except (OSError, ValueError):
            return None

    def solve(self, prob, search: str = "effort", time_limit: float | None = None):
        portfolio = self.portfolios[search]
        total = time_limit or self.time_limit or float("inf")
        first = min(self.first_try_seconds, total)
        self._options, self._limit = portfolio[0], first
        r1 = self._run(prob)
        if r1.status in (Status.OPTIMAL, Status.INFEASIBLE, Status.ERROR) or r1.seconds < first * 0.5:
            return r1
        rest = total - r1.seconds
        if rest < self.second_try_min_seconds:  # CBC's start alone takes about this long
            return r1
        # The second run starts from scratch: warm-started from the first run's incumbent,
        # CBC 2.10 (PuLP 3.3's) once claimed optimality for a solution 0.5 % above the
        # optimum (hop's `go` under the paper encoding; tests/test_solve.py caught it).
        self._options, self._limit = portfolio[1], rest
        r2 = self._run(prob)
        return SolveResult(r2.status, r2.objective, r1.seconds + r2.seconds, self.name, r2.bound)


class HiGHS(Solver):
    name = "highs"
    install_hint = "install HiGHS's Python bindings: `pip install highspy`"

    def bound(self, prob):
        try:
            return float(prob.solverModel.getInfo().mip_dual_bound)
        except Exception:  # noqa: BLE001 - the bound is a report, never a reason to fail
            return None

    def make(self):
        # HiGHS's thread pool is process-wide: setting `threads` once it exists makes every
        # later run return "not solved" at once (seen with highspy 1.16 through PuLP 3.3).
        # So the option is passed only when the user asks for more than one thread.
        kw = dict(msg=self.msg)
        if self.threads and self.threads > 1:
            kw["threads"] = self.threads
        if self._limit:
            kw["timeLimit"] = self._limit
        if self.gap is not None:
            kw["gapRel"] = self.gap
        cmd = pulp.HiGHS(**kw)
        if not cmd.available():
            raise SolverError("the HiGHS solver is not available", hint=self.install_hint)
        # HiGHS reports an unbounded MILP as infeasible; mtlc's MILPs have every variable
        # bounded (workspace, mode limits), so "infeasible" can be taken at its word.
        return cmd


SOLVERS = {"cbc": CBC, "highs": HiGHS}


def make_solver(name: str, **kw) -> Solver:
    try:
        return SOLVERS[name](**kw)
    except KeyError:
        from mtlc.errors import UsageError
        raise UsageError(f"unknown solver `{name}`", hint="use `cbc` or `highs`") from None
