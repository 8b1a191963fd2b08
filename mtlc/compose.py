"""Composition: solve each vehicle's sub-tasks in order and chain them into the mission plan.

The hand-off rule (docs/composition.md): sub-task i of a vehicle owns the window
[s_i, s_i + N_i] of the shared mission clock, s_{i+1} = s_i + N_i. Its MILP must end, at its
last step, in a state that (a) satisfies the guard of the switch to the next mode, (b) lies
within the next mode's limits, (c) meets the ``end`` condition and the next sub-task's
step-0 obligations, and, after the last sub-task, (d) is at rest. Sub-task i+1 starts from
exactly that state. Vehicles are planned in priority order; a lower-priority vehicle treats
every higher-priority vehicle's planned positions as moving obstacles (minimum separation)
and as occupants of exclusive regions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pulp

from mtlc import monitor
from mtlc.encode import Handoff, build_subtask, conjuncts, robustness_top
from mtlc.errors import InternalError, NoPlanError
from mtlc.geometry import Polytope
from mtlc.model import F, Formula, Mission, Op, SubTask, Vehicle
from mtlc.reach import max_step
from mtlc.solver import SolveResult, Status, make_solver


@dataclass
class SubPath:
    task: SubTask
    start_step: int
    states: np.ndarray  # (N+1, n)
    inputs: np.ndarray  # (N, m) absolute inputs
    du: np.ndarray  # (N, m) deviations from trim (what the cost charges)
    result: SolveResult
    binaries: int
    constraints: int
    variables: int
    build_seconds: float
    verdict: monitor.Verdict | None = None
    objective_kind: str = "effort"
    milp_robustness: float | None = None  # the MILP's rho (robustness objective)
    spec_robustness: float | None = None  # the monitor's rho of formula and obstacles
    clearance: float | None = None  # metres: the required clearance (objective "clearance")

    @property
    def end_step(self) -> int:
        return self.start_step + self.task.horizon


@dataclass
class VehiclePlan:
    vehicle: Vehicle
    subpaths: list[SubPath] = field(default_factory=list)

    def positions(self) -> np.ndarray:
        """Positions at every mission step this vehicle has planned (hand-offs counted once)."""
        if not self.subpaths:
            return np.zeros((0, len(self.vehicle.position)))
        pos = list(self.vehicle.position)
        rows = [self.subpaths[0].states[0, pos]]
        for sp in self.subpaths:
            rows.extend(sp.states[1:, pos])
        return np.array(rows)

    @property
    def end_step(self) -> int:
        return self.subpaths[-1].end_step if self.subpaths else 0


@dataclass
class Plan:
    mission: Mission
    vehicles: list[VehiclePlan]
    encoding: str
    solver: str
    wall_seconds: float = 0.0
    monolithic: object = None  # mtlc.monolithic.MonolithicInfo: one MILP for the mission

    @property
    def steps(self) -> int:
        return max((vp.end_step for vp in self.vehicles), default=0)


def step0_obligation(f: Formula) -> Formula:
    """A state-only formula implied by ``f`` holding at step 0 (docs/composition.md, rule c).

    Evaluated at the previous sub-task's last step, it keeps that sub-task from handing over
    a state from which the next formula is already lost (e.g. `always in F` needs x in F)."""
    op = f.op
    if op in (Op.TRUE, Op.FALSE, Op.IN):
        return f
    if op in (Op.NOT, Op.AND, Op.OR, Op.IMPLIES) and _state_only(f):
        return f
    if op is Op.AND:
        return F(Op.AND, *(step0_obligation(a) for a in f.args))
    if op is Op.OR:
        return F(Op.OR, *(step0_obligation(a) for a in f.args))
    if op is Op.ALWAYS and f.lo == 0:
        return step0_obligation(f.args[0])
    if op is Op.EVENTUALLY and f.lo == 0 and f.hi == 0:
        return step0_obligation(f.args[0])
    if op is Op.UNTIL:
        left, right = f.args
        if f.lo == 0:
            return F(Op.OR, step0_obligation(left), step0_obligation(right))
        return step0_obligation(left)
    return F(Op.TRUE)


# An integer variable this close to a whole number is one: times a big-M of 10 m, 1e-8 m
# of slack, far inside the 1e-6 of the agreement check (Composer.settle)
INTEGRAL = 1e-9


def _state_only(f: Formula) -> bool:
    return all(n.op not in (Op.NEXT, Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL) for n in f.walk())


def _window(others: dict, start: int, task: SubTask) -> dict:
    """Other vehicles' positions on a sub-task's window of steps (row k: window step k)."""
    return {n: traj[start:start + task.horizon + 1] for n, traj in others.items()}


def _extend(arr: np.ndarray, length: int) -> np.ndarray:
    """Positions held at their last value after a vehicle's mission ends (it is at rest)."""
    if len(arr) >= length:
        return arr[:length]
    return np.vstack([arr, np.repeat(arr[-1:], length - len(arr), axis=0)])


class Composer:
    def __init__(self, mission: Mission, *, encoding: str | None = None, solver: str | None = None,
                 time_limit: float | None = None, gap: float | None = None,
                 threads: int | None = None, progress=None, on_build=None,
                 objective: str | None = None, clearance: float | None = None):
        import dataclasses
        if objective is not None or clearance is not None:
            changes = {k: v for k, v in (("objective", objective), ("clearance", clearance))
                       if v is not None}
            mission = dataclasses.replace(mission, settings=dataclasses.replace(mission.settings, **changes))
        s = mission.settings
        self.mission = mission
        self.encoding = encoding or s.encoding
        self.solver = make_solver(solver or s.solver,
                                  time_limit=time_limit if time_limit is not None else s.time_limit,
                                  gap=gap if gap is not None else s.gap,
                                  threads=threads or s.threads)
        self.progress = progress or (lambda *a: None)
        self.on_build = on_build or (lambda *a: None)  # (vehicle, task, milp): e.g. LP export
        self.exporting = on_build is not None
        self.horizon_cap = max(sum(t.horizon for t in v.tasks) for v in mission.vehicles) + 1
        self.regions = monitor.regions_of(mission)
        # Each mode's one-step bound (a few dozen small LPs, cached) is the mission's, not a
        # sub-task's: computed here, it does not eat into the first sub-task in that mode's
        # time (the robustness objective's least-effort stage gets what is left of a second)
        for v in mission.vehicles:
            for task in v.tasks:
                mode = v.modes[task.mode]
                max_step(mode.dynamics, mode)

    def plan(self) -> Plan:
        t0 = time.perf_counter()
        plan = Plan(self.mission, [], self.encoding, self.solver.name)
        for v in self.mission.vehicles:
            vp = VehiclePlan(v)
            plan.vehicles.append(vp)
            others = {o.vehicle.name: _extend(o.positions(), self.horizon_cap)
                      for o in plan.vehicles[:-1]}
            x = v.x0
            step = 0
            for i, task in enumerate(v.tasks):
                self.progress(v, task, i)
                sp = self.solve_subtask(v, i, x, step, others, plan)
                vp.subpaths.append(sp)
                x = sp.states[-1]
                step = sp.end_step
        plan.wall_seconds = time.perf_counter() - t0
        return plan

    # ------------------------------------------------------------ one sub-task
    def handoff(self, v: Vehicle, i: int, start: int, others: dict) -> Handoff:
        task = v.tasks[i]
        nxt = v.tasks[i + 1] if i + 1 < len(v.tasks) else None
        # every switch happens in hover (the paper: hover "is involved in switching between
        # modes"): at rest, the next sub-task can hold any region its start is in
        h = Handoff(rest=True)
        parts = []
        if task.end is not None:
            parts.append(task.end)
        if nxt is not None:
            key = (task.mode, nxt.mode)
            if key in v.automaton.guards:
                G, hh = v.automaton.guards[key]
                h.linear.append((G, hh, f"guard {task.mode} -> {nxt.mode}"))
            G, hh = v.modes[nxt.mode].phases[0]
            h.linear.append((G, hh, f"limits of mode {nxt.mode}"))
            kind, margin = self.objective_of(nxt)
            need = {"robustness": self.mission.settings.epsilon, "clearance": margin}.get(kind)
            if need:  # the next sub-task's start must already keep its margin
                h.next_start = (step0_obligation(nxt.formula), need)
            else:
                parts.append(step0_obligation(nxt.formula))
        else:
            final = v.automaton.final.get(task.mode)
            if final is not None:
                h.linear.append((*final, f"{task.mode} ends on the ground"))
            h.parked_clear = self.parked_clear(v, start + task.horizon, others)
        if parts:
            f = parts[0]
            for p in parts[1:]:
                f = F(Op.AND, f, p)
            h.formula = f
        return h

    def separation_obstacles(self, v: Vehicle, start: int, N: int, others: dict) -> dict:
        """Window step k -> polytopes to avoid: boxes around higher-priority vehicles, and
        exclusive regions they occupy."""
        d = self.mission.settings.min_separation
        out: dict[int, list] = {}
        for name, traj in others.items():
            for k in range(1, N + 1):
                q = traj[min(start + k, len(traj) - 1)]
                polys = out.setdefault(k, [])
                if d > 0:
                    polys.append((Polytope.box(q - d, q + d), f"separation from {name}"))
                for e in self.mission.exclusive:
                    if self.mission.regions[e].contains(q):
                        polys += [(P, f"exclusive region {e} (occupied by {name})")
                                  for P in self.mission.regions[e].pieces]
        return out

    def parked_clear(self, v: Vehicle, end: int, others: dict) -> list:
        d = self.mission.settings.min_separation
        out = []
        for name, traj in others.items():
            for k in range(end + 1, len(traj)):
                q = traj[k]
                if d > 0:
                    out.append((Polytope.box(q - d, q + d), f"separation from {name} (parked)"))
                for e in self.mission.exclusive:
                    if self.mission.regions[e].contains(q):
                        out += [(P, f"exclusive region {e}") for P in self.mission.regions[e].pieces]
        return out

    def build(self, v, i, x0, start, others, **kw):
        task = v.tasks[i]
        return build_subtask(self.mission, v, task, x0, _window(others, start, task),
                             kw.pop("handoff", None) or self.handoff(v, i, start, others),
                             start_step=start, encoding=self.encoding,
                             extra_obstacles=kw.pop("extra", None)
                             if "extra" in kw else self.separation_obstacles(v, start, task.horizon, others),
                             **kw)

    def objective_of(self, task: SubTask):
        """("effort" | "robustness" | "clearance", margin argument for build_subtask)."""
        s = self.mission.settings
        clearance = task.clearance if task.clearance is not None else s.clearance
        kind = task.objective or ("effort" if clearance is not None else s.objective)
        if (kind == "robustness" or clearance is not None) and self.encoding == "paper":
            from mtlc.errors import UsageError
            raise UsageError("the robustness objective and clearances need the fast encoding",
                             hint="drop `--encoding paper` (the fast encoding is exact)")
        if kind == "robustness":
            return "robustness", "robustness"
        if clearance is not None:
            return "clearance", clearance
        return "effort", None

    def solve_subtask(self, v: Vehicle, i: int, x0, start: int, others: dict, plan: Plan) -> SubPath:
        task = v.tasks[i]
        kind, margin = self.objective_of(task)
        milp = None
        if kind != "robustness" or self.exporting:  # the robustness search builds its own
            milp = self.build(v, i, x0, start, others, margin=margin)
            self.on_build(v, task, milp)
        rho = None
        if kind == "robustness":
            milp, res = self.maximize_robustness(v, i, x0, start, others, milp)
            if res.status.has_solution:
                rho = float(milp.rho.value())
                self.check_margin(v, task, kind, None, rho,
                                  self.measure(v, task, _states(milp), start, others)[1],
                                  exact=res.status is Status.OPTIMAL)
                res = self.least_effort(milp, rho, res)
        else:
            res = self.solver.solve(milp.prob)
            if kind == "clearance" and res.status.has_solution:
                res = self.settle(milp.prob, res)
        if res.status is Status.ERROR:
            from mtlc.errors import SolverError
            raise SolverError(f"{self.solver.name} returned no answer for {v.name}/{task.name}",
                              task.span, "try `--solver cbc` or `--solver highs`, and check "
                              "the solver's installation", source=self.mission.source)
        if not res.status.has_solution:
            if kind == "clearance" and res.status is Status.INFEASIBLE:
                raise self.explain_clearance(v, i, x0, start, others, margin, plan)
            raise self.explain(v, i, x0, start, others, res, plan)
        states = _states(milp)
        du = np.array([[float(e.value()) for e in row] for row in milp.du], float).reshape(task.horizon, -1)
        model = v.modes[task.mode].dynamics
        sp = SubPath(task, start, states, du + model.u_trim, du, res, milp.binaries,
                     milp.constraints, milp.variables, milp.build_seconds)
        sp.verdict, measured = self.measure(v, task, states, start, others)
        sp.objective_kind, sp.milp_robustness = kind, rho
        sp.clearance = margin if kind == "clearance" else None
        if kind != "effort":
            sp.spec_robustness = measured
            self.check_margin(v, task, kind, margin, rho, measured, exact=False)
        if not sp.verdict.holds:
            raise InternalError(
                f"the monitor rejects the solver's plan for {v.name}/{task.name}: "
                f"`{task.text}` does not hold on its window",
                task.span, "this is a bug in mtlc's encoding; please report the mission file",
                source=self.mission.source)
        return sp

    # The robustness search (docs/encoding.md, "Robustness") tests levels: the MILP
    # rebuilt with rho >= level, which reachability (reach.free_space_reach) shrinks to
    # the cells and steps a plan that robust can use, and which the solver maximizes rho
    # in for a round.
    #
    # It descends first: the top level is the upper bound r̄ on rho less PROBE_SLACK.
    # Often r̄ (how deep the goal can be entered) is the optimum, and this probe finds and
    # proves it at once (9 of the rescue's 13 sub-tasks). Where no plan meets a level
    # (reachability rules it out while building, or the solver proves it), that level is
    # a new ceiling and the next test is DESCENT of the way from epsilon up to it: the
    # MILPs high up are small and their LP bound sits at the ceiling, so the solver
    # settles them in a fraction of a second (q1/FH1: the probe at 0.4 ruled out while
    # building, 0.32 proven out in 0.07 s, 0.256 gives the optimum 0.26, proven in 0.44 s;
    # with 0.75 of the way, 0.225 took 1 s: its MILP keeps 39 binaries, not 28).
    #
    # A test that ends with a plan it has not proven is followed by a climb: the MILP
    # rebuilt with that rho as a lower bound, smaller again, with the same search. A
    # round that finds no better plan is followed by one twice as long with the other
    # search. A test that ends without a plan or a proof ends the descent: the search
    # goes to the MILP at rho >= epsilon, where plans are easiest to find.
    #
    # CBC's two searches for it (Solver.portfolios): "robustness", whose feasibility pump finds
    # plans at the root (the probes), and "proof", a plain enumeration that settles the
    # small MILPs of a descent and the last round of a climb. HiGHS, whose presolve and
    # probing do much of this work, is better left to run in one round after the
    # descent's tests, each of at most PROBE_SECONDS (q1/CF: 5.1 s against 7.9 s from
    # epsilon; q2/DG 2.7 s against 9.3 s).
    ROUND_SLACK = 1e-4  # a climb's bound sits this far below the rho found
    PROBE_SLACK = 1e-4  # the probe asks for rho within this of the upper bound (None: no descent)
    PROBE_SECONDS = 10.0  # a test's time with a solver that runs in one round (HiGHS)
    DESCENT = 0.8  # the next test of a descent: this far from epsilon up to the ceiling
    DESCENT_TESTS = 8  # at most this many tests the solver runs in a descent
    DESCENT_FLOOR = 0.1  # nor any below this fraction of the bound (the bottom is as good)

    def maximize_robustness(self, v: Vehicle, i: int, x0, start: int, others: dict,
                            milp=None):
        """Maximize rho over tests and rounds; returns the MILP whose variables hold the
        best plan (settled) and the result: OPTIMAL when the round that found it proved it.
        ``milp``: the sub-task's MILP at rho >= epsilon if already built."""
        total = self.solver.time_limit or float("inf")
        spent, built = 0.0, {}  # id -> (every MILP built or solved here, its level)
        best = None  # (milp, result, rho, its variables' values)
        first = self.solver.robustness_round or total
        eps = self.mission.settings.epsilon
        task = v.tasks[i]
        top = robustness_top(task.formula, self.mission, task.horizon,
                             _window(others, start, task))  # no plan is more robust

        def at(level, give_up=False):  # the sub-task's MILP at rho >= level (None: epsilon)
            nonlocal milp
            if level is None:
                milp = milp or self.build(v, i, x0, start, others, margin="robustness")
                m = milp
            else:
                m = self.build(v, i, x0, start, others, margin="robustness", rho_lo=level,
                               give_up=give_up)
            built[id(m)] = (m, eps if level is None else level)
            return m

        def run(m, search, limit):
            nonlocal spent
            if total - spent <= 0:  # (a limit of 0 would be read as none)
                return SolveResult(Status.TIMEOUT, None, 0.0, self.solver.name)
            r = self.solver.solve(m.prob, search=search, time_limit=min(limit, total - spent))
            spent += r.seconds
            return r

        # The descent, while no test has a plan. `held`: a test that ran out of time
        # without one (the narrow passage's probe under CBC).
        held, current, res = None, None, None
        level = top - self.PROBE_SLACK if self.PROBE_SLACK is not None else eps
        search, limit = "robustness", self.solver.robustness_round or self.PROBE_SECONDS
        floor, runs = eps + self.DESCENT_FLOOR * (level - eps), 0
        while level > floor and runs < self.DESCENT_TESTS and spent < total:
            m = at(level, give_up=True)
            if not m.encoder.infeasible_reasons:  # else: ruled out while building
                r, runs = run(m, search, limit), runs + 1
                if r.status.has_solution or r.status is Status.ERROR:
                    current, res = m, r
                    break
                if r.status is Status.TIMEOUT or r.seconds >= 0.9 * limit:
                    held = m  # neither a plan nor a proof in its time: too hard up here
                    break
            # no plan reaches this level: the next test is below it
            level, search = eps + self.DESCENT * (level - eps), "proof"
        if current is None:  # from the bottom, in rounds
            current, search, limit = at(None), "robustness", first
            res = run(current, search, limit)
        held_used = False
        while True:
            improved = False
            if res.status.has_solution:
                rho = float(current.rho.value())
                improved = best is None or rho > best[2] + 1e-6
                if improved or res.status is Status.OPTIMAL:
                    best = (current, res, rho, self._values(current.prob))
            if res.status is Status.INFEASIBLE and best is not None:
                # a rebuilt MILP has a plan (the best one, above its bound): a solver
                # stopped in its presolve says so at a short limit; another round
                res = SolveResult(Status.TIMEOUT, None, res.seconds, res.solver)
            if res.status in (Status.OPTIMAL, Status.INFEASIBLE, Status.ERROR) or spent >= total:
                break
            if improved and best[2] - self.ROUND_SLACK > built[id(current)][1] + self.ROUND_SLACK:
                # a smaller MILP for the next round, with the search that found the plan
                current = at(best[2] - self.ROUND_SLACK)
                limit = first
            elif best is None and held is not None and not held_used:
                # no plan at all yet, from the top or the bottom: half the rest, once, to
                # the held test's MILP, whose plans are the most robust (the probe's are
                # optimal: the narrow passage's 0.5 m)
                current, held_used = held, True
                search, limit = "robustness", (total - spent) / 2
            elif best is None:  # no plan at all yet: no restarts, the solver's whole
                search, limit = "robustness", total - spent  # portfolio for the rest
            else:  # the other search, for twice as long
                search = "proof" if search == "robustness" else "robustness"
                limit *= 2
            res = run(current, search, limit)
        build = sum(m.build_seconds for m, _ in built.values())
        if best is None:
            current.build_seconds = build
            return current, SolveResult(res.status, res.objective, spent, res.solver, res.bound)
        # A later round that finds nothing (its MILP has a plan that meets its bound) leaves
        # the plan found standing, with that round's status: not proven optimal.
        chosen, chosen_res, _, values = best
        for var in chosen.prob.variables():  # a later run on the same MILP may have left others
            var.varValue = values[var.name]
        chosen.build_seconds = build  # every round's
        settled = self.settle(chosen.prob, chosen_res)
        spent += settled.seconds - chosen_res.seconds
        return chosen, SolveResult(settled.status, settled.objective, spent, settled.solver,
                                   settled.bound)

    # The least-effort stage of the robustness objective is a refinement, not the goal: the
    # LP over the plan's own choices always runs (0.1-0.2 s); the MILP over all choices
    # gets what is left of SUBTASK_SECONDS after the search (its solves and builds), that LP
    # and the OVERRUN a solver takes past its limit (CBC: ~0.2 s, its start and the model's
    # files), at most EFFORT_STAGE_SECONDS, and is skipped with less than
    # EFFORT_STAGE_MIN_SECONDS left (a CBC start alone takes ~0.15 s). It runs CBC's plain
    # enumeration ("proof"), which reaches q1/FF''s 0.69 (the LP's: 2.5) in 0.19 s where the
    # effort settings take 0.4 s: with the search, the LP and the builds before it, FF' has
    # ~0.3 s left, and whether it got its better plan was a matter of the machine's speed
    # (q1/FH1's optimum from there is 0.26 m, from the LP's plan 0.21 m). On the crossings
    # it seldom finds a better plan in its time. The least effort at the robustness found,
    # over all plans, is `--clearance rho`.
    SUBTASK_SECONDS = 1.0
    EFFORT_STAGE_SECONDS = 0.5
    EFFORT_STAGE_MIN_SECONDS = 0.2
    OVERRUN = 0.2
    # How far below the robustness found the least-effort plan may be: inside the 1e-6 of
    # the agreement check, with room for the solvers' 1e-7 feasibility tolerance.
    ROBUSTNESS_FLOOR = 5e-7

    def least_effort(self, milp, rho: float, res: SolveResult) -> SolveResult:
        """Among plans as robust as the one found, one with little effort (docs/encoding.md,
        "Robustness"). With rho held at the value found, first an LP over the plan's own
        discrete choices (its binaries fixed), then, with time left (see SUBTASK_SECONDS),
        the MILP over all of them; the plan with less effort wins. The result's status is
        the first stage's: whether rho is optimal."""
        prob = milp.prob
        prob += milp.rho >= rho - self.ROBUSTNESS_FLOOR, "robustness_floor"
        prob.setObjective(milp.effort)
        spent = res.seconds
        best = self._values(prob)
        lp = self.settle(prob, None)
        spent += lp.seconds
        if lp.status.has_solution:
            best = self._values(prob)
        effort = lp.objective if lp.status.has_solution else None
        budget = min(self.SUBTASK_SECONDS - spent - milp.build_seconds - self.OVERRUN,
                     self.EFFORT_STAGE_SECONDS)
        if self.solver.time_limit:
            budget = min(budget, self.solver.time_limit)
        if effort is not None and effort <= 1e-9:  # no effort at all: nothing to improve
            mip = SolveResult(Status.OPTIMAL, effort, 0.0, lp.solver, effort)
        elif budget < self.EFFORT_STAGE_MIN_SECONDS:
            mip = SolveResult(Status.TIMEOUT, None, 0.0, lp.solver)
        else:
            mip = self.solver.solve(prob, search="proof", time_limit=budget)
            if mip.status.has_solution:
                mip = self.settle(prob, mip)
        spent += mip.seconds
        if mip.status.has_solution and (effort is None or mip.objective <= effort):
            best, effort = self._values(prob), mip.objective
        for var in prob.variables():  # a run that ends without a better plan leaves junk
            var.varValue = best[var.name]
        if effort is None:
            effort = float(milp.effort.value())
        return SolveResult(res.status, effort, spent, res.solver,
                           effort if res.status is Status.OPTIMAL and mip.status is Status.OPTIMAL
                           else None)

    def settle(self, prob, res: SolveResult | None) -> SolveResult:
        """Re-solve ``prob`` as an LP with its integer variables fixed at their rounded
        values, and keep that plan: the one whose rho and clearance the monitor checks.

        A MILP solver accepts an integer within its integrality tolerance (1e-6 for CBC and
        HiGHS) of a whole number, and a big-M of M metres turns that into up to M * 1e-6 of
        slack: q2/DG under HiGHS ended 1.4e-6 m short of the rho it reported. With the
        choices fixed, the plan meets every constraint to the LP's feasibility tolerance.
        A plan whose integers are already whole (to INTEGRAL, CBC's usual answer) is kept
        as it is, without the LP.
        ``res``: the MILP run whose plan is settled (its status is kept, the time added), or
        None to fix the values the variables hold. If the LP finds no solution, the MILP's
        values stay and the LP's status is returned for ``res=None``."""
        fixed = [(var, var.lowBound, var.upBound) for var in prob.variables()
                 if var.cat == pulp.const.LpInteger]
        if res is not None and all(var.varValue is not None and
                                   abs(var.varValue - round(var.varValue)) <= INTEGRAL
                                   for var, _, _ in fixed):
            return res  # whole numbers already: nothing to settle
        before = self._values(prob)
        for var, _, _ in fixed:
            var.lowBound = var.upBound = round(var.varValue)
        try:
            lp = self.solver.solve(prob)
        finally:
            for var, lo, hi in fixed:
                var.lowBound, var.upBound = lo, hi
        if not lp.status.has_solution:
            for var in prob.variables():
                var.varValue = before[var.name]
        if res is None:
            return lp
        objective = lp.objective if lp.status.has_solution else res.objective
        return SolveResult(res.status, objective, res.seconds + lp.seconds, res.solver,
                           res.bound)

    @staticmethod
    def _values(prob) -> dict:
        return {var.name: var.varValue for var in prob.variables()}

    def measure(self, v: Vehicle, task: SubTask, states, start: int, others: dict):
        """The monitor on a sub-task's states: the formula's verdict, and the robustness of
        the formula with the obstacles (what rho measures)."""
        model = v.modes[task.mode].dynamics
        trace = monitor.Trace(states[:, list(model.position)], self.regions,
                              _window(others, start, task))
        spec = task.formula
        for o in self.mission.obstacles:
            spec = F(Op.AND, spec, F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))))
        return monitor.evaluate(task.formula, trace), monitor.robustness(spec, trace)

    def check_margin(self, v, task, kind, margin, rho, measured, exact: bool):
        """The MILP's rho and the monitor's robustness must agree (docs/encoding.md): to
        1e-6 for the robustness solve when it is optimal (``exact``; below, a plan may be
        more robust than its rho says), within 1e-6 below rho for the least-effort plan."""
        gap = self.solver.gap or 0.0
        if kind == "clearance":
            ok = measured >= margin - 1e-6
        else:
            ok = measured >= rho - 1e-6 and (not exact or gap > 0 or measured <= rho + 1e-6)
        if not ok:
            want = f"clearance {margin:g} m" if kind == "clearance" else f"robustness {rho:.6g} m"
            raise InternalError(
                f"the monitor measures robustness {measured:.6g} m for {v.name}/{task.name}, "
                f"but the MILP promised {want}", task.span,
                "this is a bug in mtlc's encoding; please report the mission file",
                source=self.mission.source)

    def explain_clearance(self, v, i, x0, start, others, clearance, plan) -> NoPlanError:
        task = v.tasks[i]
        best = None
        milp = self.build(v, i, x0, start, others, margin="robustness")
        res = self.solver.solve(milp.prob, search="robustness")
        if res.status.has_solution:
            best = float(milp.rho.value())
        hint = (f"the best achievable robustness is {best:.3g} m" if best is not None else
                "even the smallest margin (epsilon) cannot be met; see the sub-task without "
                "a clearance")
        return NoPlanError(f"{v.name}/{task.name} ({task.mode}) cannot keep a clearance of "
                           f"{clearance:g} m", task.span, hint, partial=plan,
                           source=self.mission.source)

    # ------------------------------------------------------------ failure
    def explain(self, v, i, x0, start, others, res: SolveResult, plan: Plan) -> NoPlanError:
        """Name the vehicle, sub-task and the part that cannot be met, re-solving relaxations."""
        task = v.tasks[i]
        what = "is infeasible" if res.status is Status.INFEASIBLE else (
            "found no solution within the time limit" if res.status is Status.TIMEOUT
            else f"failed ({res.status.value})")
        reason, hint = None, None
        if res.status is Status.INFEASIBLE:
            reason, hint = self._culprit(v, i, x0, start, others)
        msg = f"{v.name}/{task.name} ({task.mode}) {what}"
        if reason:
            msg += f": {reason}"
        if res.status is Status.TIMEOUT:
            hint = "raise `time_limit` or shorten the sub-task's horizon"
        return NoPlanError(msg, task.span, hint, partial=plan, source=self.mission.source)

    def _feasible(self, v, i, x0, start, others, **kw) -> bool:
        milp = self.build(v, i, x0, start, others, **kw)
        return self.solver.solve(milp.prob).status.has_solution

    def _culprit(self, v, i, x0, start, others):
        task = v.tasks[i]
        empty = Handoff(rest=False)
        core_ok = self._feasible(v, i, x0, start, others, handoff=empty, extra={})
        if core_ok:
            if not self._feasible(v, i, x0, start, others, extra={}):
                return ("it cannot end in a state that the next sub-task can start from "
                        "(mode-switch guard, next mode's limits or next formula)",
                        "lengthen this sub-task or relax the next one's requirements at its start")
            names = ", ".join(others) or "other vehicles"
            return (f"it conflicts with the plan of higher-priority {names} "
                    "(minimum separation or an exclusive region)",
                    "give this sub-task more time (a longer interval or a waiting sub-task)")
        parts = conjuncts(task.formula)
        if not self._feasible(v, i, x0, start, others, handoff=empty, extra={}, include_formula=False):
            return ("even without its formula, the mode's limits and the obstacles leave no "
                    "trajectory", "check the start state against the mode's limits")
        for j, part in enumerate(parts):
            if len(parts) > 1 and self._feasible(v, i, x0, start, others, handoff=empty, extra={},
                                                 drop_conjunct=j):
                text = _part_text(part, self.mission)
                return (f"`{text}` cannot be met", _deadline_hint(self.mission, v, task, part, x0))
        return (f"`{task.text or _part_text(task.formula, self.mission)}` cannot be met", _deadline_hint(self.mission, v, task, task.formula, x0))


def _part_text(part: Formula, mission: Mission) -> str:
    """The part as the user wrote it, or printed from the model when there is no source."""
    if mission.source is not None and part.span is not None and part.span.line:
        from mtlc.checker import _source_text
        text = _source_text(mission.source.text, part.span)
        if text:
            return text
    return part_str(part, mission.dt)


def part_str(f: Formula, dt: float) -> str:
    op = f.op
    if op is Op.IN:
        return f"in {f.region}" if f.vehicle is None else f"{f.vehicle} in {f.region}"
    if op in (Op.TRUE, Op.FALSE):
        return op.value
    iv = ""
    if op in (Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL) and not (f.lo == 0 and f.hi is None):
        hi = "inf" if f.hi is None else f"{f.hi * dt:g}"
        iv = f"[{f.lo * dt:g}, {hi} s] "
    args = [part_str(a, dt) for a in f.args]
    args = [f"({a})" if " " in a and not a.startswith("in ") else a for a in args]
    if op in (Op.NOT, Op.NEXT):
        return f"{op.value} {args[0]}"
    if op in (Op.EVENTUALLY, Op.ALWAYS):
        return f"{op.value} {iv}{args[0]}"
    if op is Op.UNTIL:
        return f"{args[0]} until {iv}{args[1]}"
    return f" {op.value} ".join(args)


def _deadline_hint(mission: Mission, v: Vehicle, task: SubTask, part: Formula, x0) -> str | None:
    """For `eventually [a, b] in R`: how long reaching R takes at the mode's top speed."""
    f = part
    if f.op is not Op.EVENTUALLY or f.args[0].op is not Op.IN or f.args[0].vehicle is not None:
        return None
    region = mission.regions[f.args[0].region]
    mode = v.modes[task.mode]
    speed = mode.limits.get("max_speed")
    if not speed:
        return None
    p0 = x0[list(mode.dynamics.position)]
    dist = _distance_to(region, p0, mission)
    if dist is None or dist <= 0:
        return None
    need = dist / speed
    have = (f.hi if f.hi is not None else task.horizon) * mission.dt
    return (f"{f.args[0].region} is {dist:.2f} m away; at the {task.mode} mode's "
            f"{speed:g} m/s limit that takes at least {need:.1f} s, the deadline is {have:g} s")


def _distance_to(region, p, mission) -> float | None:
    from scipy.optimize import minimize  # small QP per piece; only on the failure path
    best = None
    for P in region.pieces:
        cons = [{"type": "ineq", "fun": (lambda q, a=a, b=b: b - a @ q)} for a, b in zip(P.A, P.b)]
        r = minimize(lambda q: float(np.sum((q - p) ** 2)), p, constraints=cons, method="SLSQP")
        if r.success:
            d = float(np.sqrt(r.fun))
            best = d if best is None else min(best, d)
    return best


def _states(milp) -> np.ndarray:
    """The state trajectory of the MILP's current solution, (N+1) x n."""
    return np.array([[var.value() for var in row] for row in milp.x], float)


def plan_mission(mission: Mission, **kw) -> Plan:
    """Solve every sub-task of every vehicle and compose the mission plan (no global checks;
    see :func:`mtlc.verify.verify_plan`)."""
    return Composer(mission, **kw).plan()
