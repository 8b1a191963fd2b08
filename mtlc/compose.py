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

import dataclasses
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from mtlc import detour, monitor
from mtlc.accept import check_margin, measure
from mtlc.conflicts import required_conflicts
from mtlc.deadlines import handoff_boxes, out_of_reach, unmeetable
from mtlc.diagnose import (disagreement, explain, explain_clearance, second_opinion,
                            start_violation)
from mtlc.errors import InternalError, MtlcError, NoPlanError, SolverError
from mtlc.geometry import Polytope
from mtlc.legs import legs as legs_of
from mtlc.memo import Memo
from mtlc.milp import end_rows, ends_at_rest, kept_out_from_start, step0_obligation
from mtlc.model import F, Mission, Op, SubTask, Vehicle
from mtlc.objectives import Clearance, Effort, Outcome, objective_for, solve_from
from mtlc.problem import Handoff, SubtaskProblem, step_runs
from mtlc.race import Race, planning_rank
from mtlc.solver import CBC, SolveResult, Status, cost_tolerance, make_solver, usable_cores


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
    tolerance: float | None = None  # the absolute gap its cost is proven optimal to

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


def _cores() -> int:
    return usable_cores()


def _extend(arr: np.ndarray, length: int) -> np.ndarray:
    """Positions held at their last value after a vehicle's mission ends (it is at rest)."""
    if len(arr) >= length:
        return arr[:length]
    return np.vstack([arr, np.repeat(arr[-1:], length - len(arr), axis=0)])


class Composer:
    """The priority and hand-off loop (module docstring): per vehicle in priority order, per
    sub-task in order, the sub-task's problem, its objective's search, and the monitor's
    check of the sub-path before the next sub-task starts from its last state.

    ``solver``: a solver's name or a :class:`mtlc.solver.Solver`; ``config``: the
    :class:`mtlc.config.SearchConfig` to drive a named one with (default: its own)."""

    def __init__(self, mission: Mission, *, encoding: str | None = None, solver=None,
                 time_limit: float | None = None, gap: float | None = None,
                 threads: int | None = None, progress=None, on_build=None,
                 objective: str | None = None, clearance: float | None = None, config=None,
                 segments: str | None = None, pipeline: bool | None = None):
        if any(a is not None for a in (objective, clearance, segments, threads)):
            # the mission's settings are what the run uses (threads: mtlc.lp.minimize too)
            changes = {k: v for k, v in (("objective", objective), ("clearance", clearance),
                                         ("segments", segments), ("threads", threads))
                       if v is not None}
            mission = dataclasses.replace(
                mission, settings=dataclasses.replace(mission.settings, **changes))
        s = mission.settings
        self.mission = mission
        self.encoding = encoding or s.encoding
        if solver is not None and not isinstance(solver, str):  # e.g. a recording solver
            self.solver = solver
        else:
            self.solver = make_solver(
                solver or s.solver, config=config,
                time_limit=time_limit if time_limit is not None else s.time_limit,
                gap=gap if gap is not None else s.gap, threads=threads or s.threads)
        # Two vehicles' sub-tasks solved side by side (plan_pipelined): by default when the
        # solver runs out of process (CBC; the race, whose second entrants then run only on
        # cores left free: mtlc.race.Cores) and there are two cores and two vehicles
        self.pipeline = (pipeline if pipeline is not None else
                         type(self.solver) in (CBC, Race) and len(mission.vehicles) > 1
                         and _cores() > 1)
        self.progress = progress or (lambda *a: None)
        self.on_build = on_build  # (vehicle, task, milp): e.g. LP export
        self.horizon_cap = max(sum(t.horizon for t in v.tasks) for v in mission.vehicles) + 1
        self.regions = monitor.regions_of(mission)
        self.memo = Memo()  # the mission's geometry and reachability answers
        # Each mode's one-step bound (a few dozen small LPs) is the mission's, not a
        # sub-task's: computed here, it does not eat into the first sub-task in that mode's
        # time (the robustness objective's least-effort stage gets what is left of a second)
        for v in mission.vehicles:
            for task in v.tasks:
                mode = v.modes[task.mode]
                self.memo.max_step(mode.dynamics, mode)
        reserve = self.solver.config.reach_reserve
        self.end_boxes = {v.name: handoff_boxes(mission, v, self.memo, reserve)
                          for v in mission.vehicles}

    def plan(self) -> Plan:
        self.solver.require()
        self.check_deadlines()
        if self.pipeline:
            return self.plan_pipelined()
        t0 = time.perf_counter()
        plan = Plan(self.mission, [], self.encoding, self.solver.name)
        for v in self.mission.vehicles:
            vp = VehiclePlan(v)
            plan.vehicles.append(vp)
            others = {o.vehicle.name: _extend(o.positions(), self.horizon_cap)
                      for o in plan.vehicles[:-1]}
            x, step = v.x0, 0
            for i, task in enumerate(v.tasks):
                self.progress(v, task, i)
                sp = self.solve_subtask(self.problem(v, i, x, step, others), plan)
                vp.subpaths.append(sp)
                x, step = sp.states[-1], sp.end_step
        plan.wall_seconds = time.perf_counter() - t0
        return plan

    def check_deadlines(self) -> None:
        """Stop before any MILP on every deadline the modes' limits rule out from where its
        sub-task is known to start (mtlc.deadlines): a NoPlanError naming all of them, with
        nothing planned."""
        errors = unmeetable(self.mission, self.memo) + required_conflicts(self.mission)
        if errors:
            empty = Plan(self.mission, [VehiclePlan(v) for v in self.mission.vehicles],
                         self.encoding, self.solver.name)
            raise NoPlanError(errors[0].message, partial=empty, source=self.mission.source,
                              diagnostics=errors)

    def plan_pipelined(self) -> Plan:
        """:meth:`plan`, each vehicle in a thread of its own: a sub-task starts as soon as
        every higher-priority vehicle's plan covers its window (all of it, for a last
        sub-task, which must stay clear of where they go after it), so it is given exactly
        what the sequential loop gives it and the plan is the same. While a vehicle waits,
        its next sub-task's first round is solved from where the first MILP of the one it
        waits for ends (:class:`_Guess`), used if that sub-task does end there. On a failure
        the highest-priority vehicle's error is raised, as the sequential loop would, with
        the plan as far as it got up to that vehicle."""
        t0 = time.perf_counter()
        vehicles = self.mission.vehicles
        plan = Plan(self.mission, [VehiclePlan(v) for v in vehicles], self.encoding,
                    self.solver.name)
        turn = threading.Condition()
        finished = [False] * len(vehicles)  # planned, or stopped by a failure
        guesses: list = []  # every _Guess made (each vehicle's thread appends its own)
        # a guess runs on the core its waiting vehicle leaves idle: not when the vehicles
        # already outnumber the cores (it would slow the ones solving)
        may_guess = len(vehicles) <= _cores()
        errors: list = [None] * len(vehicles)

        def ready(i: int, need: int | None) -> bool:
            return all(finished[h] or (need is not None and plan.vehicles[h].subpaths
                                       and plan.vehicles[h].end_step >= need)
                       for h in range(i))

        def fly(i: int) -> None:
            v, vp = vehicles[i], plan.vehicles[i]
            planning_rank(i, side_by_side=True)  # a race holds the cores by its priority
            try:
                x, step, guess = v.x0, 0, None
                for j, task in enumerate(v.tasks):
                    last = j + 1 == len(v.tasks)
                    need = None if last else step + task.horizon
                    ahead = guess.take(x, step) if guess is not None else None
                    if ahead is None and i > 0:
                        ahead = self.first_round(v, j, x, step)
                    with turn:
                        waiting = not ready(i, need)
                    # while it waits, the next sub-task's first round from where this one's
                    # ends if its first MILP is its plan (the usual case: nothing to keep
                    # clear of); the same call the loop makes next, so it is used only
                    # when this sub-task does end there (a last one has no first round)
                    guess = None
                    if may_guess and waiting and i > 0 and j + 2 < len(v.tasks):
                        guess = _Guess.of(self, v, j, ahead, x, step, len(vehicles) + i)
                    if guess is not None:
                        guesses.append(guess)
                    with turn:
                        turn.wait_for(lambda: ready(i, need))
                        if any(errors[:i]):
                            return
                        others = {o.vehicle.name: _extend(o.positions(), self.horizon_cap)
                                  for o in plan.vehicles[:i]}
                    self.progress(v, task, j)
                    sp = self.solve_subtask(self.problem(v, j, x, step, others), plan, ahead)
                    with turn:
                        vp.subpaths.append(sp)
                        turn.notify_all()
                    x, step = sp.states[-1], sp.end_step
            except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
                errors[i] = e
            finally:
                with turn:
                    finished[i] = True
                    turn.notify_all()

        threads = [threading.Thread(target=fly, args=(i,), daemon=True,
                                    name=f"mtlc-{v.name}") for i, v in enumerate(vehicles)]
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():
                t.join(0.1)  # in slices, so Ctrl-C reaches this thread
        for g in guesses:  # one not used may still be solving: no solver outlives the plan
            while g.thread.is_alive():
                g.thread.join(0.1)
        first = next((i for i, e in enumerate(errors) if e is not None), None)
        if first is not None:
            del plan.vehicles[first + 1:]
            raise errors[first]
        plan.wall_seconds = time.perf_counter() - t0
        return plan

    # ------------------------------------------------------------ one sub-task's problem
    def objective(self, task: SubTask) -> Effort:
        return objective_for(task, self.mission.settings, self.encoding)

    def problem(self, v: Vehicle, i: int, x0, start: int, others: dict) -> SubtaskProblem:
        """Sub-task ``i`` of ``v`` from ``x0`` at mission step ``start``, with the plans of
        the higher-priority vehicles ``others`` (name -> positions on the mission clock)."""
        task = v.tasks[i]
        window = {n: traj[start:start + task.horizon + 1] for n, traj in others.items()}
        return SubtaskProblem(self.mission, v, i, np.asarray(x0, float), start, window,
                              self.handoff(v, i, start, others),
                              self.separation_obstacles(start, task.horizon, others),
                              self.encoding, self.memo)

    def handoff(self, v: Vehicle, i: int, start: int, others: dict) -> Handoff:
        task = v.tasks[i]
        nxt = v.tasks[i + 1] if i + 1 < len(v.tasks) else None
        # every switch happens in hover (the paper: hover "is involved in switching between
        # modes"): at rest, the next sub-task can hold any region its start is in
        h = Handoff(linear=end_rows(v, i), rest=ends_at_rest(self.mission, v, i))
        h.within = self.end_boxes[v.name][i]
        parts = [task.end] if task.end is not None else []
        if nxt is not None:
            if self.mission.settings.segments == "safe":
                h.next_chord = self.memo.chord(v.modes[nxt.mode], self.mission.dt)
                h.next_kept_out = (*self.mission.obstacles, *kept_out_from_start(nxt.formula))
            need = self.objective(nxt).margin
            if need:  # the next sub-task's start must already keep its margin
                h.next_start = (step0_obligation(nxt.formula), need)
            else:
                parts.append(step0_obligation(nxt.formula))
        else:
            h.parked_clear = self.parked_clear(start + task.horizon, others)
        if parts:
            f = parts[0]
            for p in parts[1:]:
                f = F(Op.AND, f, p)
            h.formula = f
        return h

    def _occupied(self, name: str, q) -> list:
        """The exclusive regions' pieces that another vehicle at ``q`` occupies."""
        return [(P, e) for e in self.mission.exclusive if self.mission.regions[e].contains(q)
                for P in self.mission.regions[e].pieces]

    def separation_obstacles(self, start: int, N: int, others: dict) -> dict:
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
                polys += [(P, f"exclusive region {e} (occupied by {name})")
                          for P, e in self._occupied(name, q)]
        return out

    def parked_clear(self, end: int, others: dict) -> list:
        """What the vehicle, parked at its last position after ``end``, must stay out of."""
        d = self.mission.settings.min_separation
        out = []
        for name, traj in others.items():
            for k in range(end + 1, len(traj)):
                q = traj[k]
                if d > 0:
                    out.append((Polytope.box(q - d, q + d), f"separation from {name} (parked)"))
                out += [(P, f"exclusive region {e}") for P, e in self._occupied(name, q)]
        return out

    def first_round(self, v: Vehicle, i: int, x0, start: int,
                    seconds: float | None = None) -> "_Ahead | None":
        """Sub-task ``i``'s first MILP of separation on demand, solved before the
        higher-priority plans over its window are known (plan_pipelined): where nothing but
        the separation depends on them, that MILP is the one :meth:`search` starts from,
        row for row, so its outcome is the one the sequential loop would get. None where it
        is not (a first sub-task, which is checked against their start positions first; a
        last one, which must stay clear of where they go; a formula or hand-off that reads
        another vehicle), or where anything goes wrong: :meth:`search` then solves it.
        ``seconds``: at most this long (a guess's budget), instead of its share of the
        sub-task's limit."""
        tasks = v.tasks
        if i == 0 or i + 1 == len(tasks):
            return None
        if _reads_others(tasks[i].formula, tasks[i].end, tasks[i + 1].formula):
            return None
        if self.on_build is not None:  # (exports solve the sequential way)
            return None
        limit = self.solver.time_limit
        share = None if limit is None else self.solver.config.separation_share * limit
        if seconds is not None:
            share = seconds if share is None else min(share, seconds)
        try:
            objective = self.objective(tasks[i])
            problem = self.problem(v, i, x0, start, {})
            problem = problem.relaxed(dropped=self.on_demand(problem, objective))
            return _Ahead(problem, objective.solve(problem, self.solver.limited(share), None))
        except Exception:  # noqa: BLE001 - the sequential way will meet it and report it
            return None

    # ------------------------------------------------------------ one sub-task's search
    def solve_subtask(self, problem: SubtaskProblem, plan: Plan,
                      ahead: "_Ahead | None" = None) -> SubPath:
        """The objective's search on ``problem``, then the monitor's checks of its plan.
        ``ahead``: its first MILP's outcome, solved beforehand (:meth:`first_round`)."""
        v, task = problem.vehicle, problem.task
        objective = self.objective(task)
        if problem.index == 0 and (err := start_violation(problem, plan)) is not None:
            raise err
        if (err := out_of_reach(problem, plan)) is not None:
            raise err
        milp = None
        if self.on_build is not None:
            milp = objective.model(problem)
            self.on_build(v, task, milp)
        out = self.search(problem, objective, milp, ahead)
        box = problem.handoff.within
        if (out.result.status is Status.INFEASIBLE and box is not None
                and box.whole() is not box):  # the box's reserve may be what it cannot keep
            problem = problem.relaxed(handoff=dataclasses.replace(problem.handoff,
                                                                  within=box.whole()))
            out = self.search(problem, objective)
        res = out.result
        if res.status is Status.ERROR:
            raise SolverError(f"{self.solver.name} returned no answer for {v.name}/{task.name}",
                              task.span, "try `--solver cbc` or `--solver highs`, and check "
                              "the solver's installation", source=self.mission.source)
        if not res.status.has_solution:
            confirmed = None
            if res.status is Status.INFEASIBLE:  # one solver's word is not a proof
                confirmed = second_opinion(out.milp, self.solver, res)
                if confirmed is not None and confirmed.status is not Status.INFEASIBLE and (
                        confirmed.status.has_solution or confirmed.status is Status.ERROR):
                    raise disagreement(problem, res, confirmed)
            if isinstance(objective, Clearance) and res.status is Status.INFEASIBLE:
                raise explain_clearance(problem, self.solver, objective.clearance, plan)
            raise explain(problem, self.solver, res, plan, confirmed)
        return self.accept(problem, objective, out)

    def search(self, problem: SubtaskProblem, objective: Effort, milp=None,
               ahead: "_Ahead | None" = None, limit: float | None = None) -> Outcome:
        """:meth:`_search`; for a sub-task that may take a detour (:meth:`detour_goal`)
        and whose search ends with no plan (stopped, not infeasible), the detour's plan
        (:meth:`detour_start`), unproven, with the search's bound. Its seconds come on top
        of the time limit: a sub-task without a plan would end the mission."""
        out = self._search(problem, objective, milp, ahead, limit)
        res = out.result
        if res.status.has_solution or res.status in (Status.INFEASIBLE, Status.ERROR):
            return out
        if (ahead is not None and ahead.fits(problem)) or self.tour_legs(problem,
                                                                          objective) is not None:
            return out
        goal = self.detour_goal(problem, objective)
        fallback = None if goal is None else self.detour_start(problem, objective, goal)
        if fallback is None:
            return out
        fallback.result = dataclasses.replace(
            fallback.result, seconds=res.seconds + fallback.result.seconds, bound=res.bound)
        return fallback

    def _search(self, problem: SubtaskProblem, objective: Effort, milp=None,
                ahead: "_Ahead | None" = None, limit: float | None = None) -> Outcome:
        """The objective's search, with the separation from higher-priority vehicles and
        the regions kept out of added as plans break them (docs/composition.md, "On
        demand"), in three stages: a first MILP with none of the separation and, for the
        effort objective, none of the obstacles and `always not in R` conjuncts
        (:meth:`on_demand`; a tour's from the plan of its legs, :meth:`tour_start`); rounds
        that add the broken separation steps with their neighbours and the regions entered,
        until a plan keeps all of it (:meth:`_rounds`); and, when they end without a
        verdict, the whole MILP with the time left (:meth:`_whole`). Each MILP of the
        rounds is a relaxation of the sub-task's, so the first plan that keeps everything
        is optimal for it (and a stopped one's bound holds for it).
        ``milp``: the sub-task's whole MILP if it is already built (e.g. for export);
        ``ahead``: the outcome of the first MILP (none of either), if solved already;
        ``limit``: seconds in all, instead of the solver's time limit."""
        first = ahead.outcome if ahead is not None and ahead.fits(problem) else None
        limit = self.solver.time_limit if limit is None else limit
        dropped = self.on_demand(problem, objective)
        clock = _Clock()
        toured = first is None and self.tour_legs(problem, objective) is not None
        start = self.tour_start(problem, objective, limit) if toured else None
        tally = _Tally(seconds=clock.elapsed())  # a tour's legs, whether or not they gave a start
        if not problem.separation and not dropped and start is None:
            # nothing to leave out: the whole MILP (one solved ahead had half the time), in
            # what a tour's legs without a plan left of the limit
            if first is not None and first.result.status in (Status.OPTIMAL, Status.INFEASIBLE):
                return first
            if toured and limit is not None:
                limit = max(limit - tally.seconds, min(limit, 1.0))
            solver = self.solver if limit == self.solver.time_limit else self.solver.limited(limit)
            return tally.onto(objective.solve(problem, solver, milp))
        rounds = self._rounds(problem, objective, dropped, first, start, limit, clock, tally)
        if rounds.final is not None:
            return tally.onto(rounds.final)
        # what is left, but never less than a second (nor more than the limit itself); after
        # a plan that keeps everything, what is left of the whole limit, counted from a first
        # MILP solved ahead (side by side) too
        used = clock.elapsed()
        if rounds.clean is not None and first is not None:
            used += first.result.seconds
        left = None if limit is None else max(limit - used, min(limit, 1.0))
        return tally.onto(self._whole(problem, objective, milp, rounds.clean, left, tally,
                                      start))

    def _rounds(self, problem: SubtaskProblem, objective: Effort, dropped: frozenset,
                first: Outcome | None, start, limit: float | None, clock: "_Clock",
                tally: "_Tally") -> "_Rounds":
        """The search's relaxations, within the config's rounds (one more per region left
        out) and its share of ``limit``: the first is ``first`` if solved already, or solved
        from ``start``; each next one keeps what the last plan broke. Every outcome not
        returned is counted in ``tally``."""
        full, cfg = problem.separation, self.solver.config
        share = None if limit is None else cfg.separation_share * limit
        kept: set = set()
        steps: dict = {}  # a dropped avoid item -> the steps it is kept out of all the same
        spans = {key: (lo, hi) for key, _r, lo, hi in problem.avoid_items()}
        entries = sum(len(polys) for polys in full.values())
        for r in range(cfg.separation_rounds + cfg.avoid_rounds * len(dropped)):
            left = None if share is None else share - clock.elapsed()
            if left is not None and left <= 0:
                break
            if r > 0 and not dropped and not problem.dropped and len(kept) == entries:
                # everything is back: this relaxation is the whole MILP, which gets all the
                # time left (search's _whole), not the rounds' share and then again
                return _Rounds()
            if r == 0 and first is not None:
                out = first
            elif r == 0 and start is not None:
                # the legs' plan to fall back on, not a MIP start: SCIP started from it
                # stays near it, with a plan far dearer than it finds from none, and CBC
                # ignores a start anyway (docs/performance.md, session 23)
                out = self._from_start(problem.relaxed(dropped=dropped), objective, start, left,
                                       warm=False)
            else:
                trial = problem.relaxed(separation=_entries(full, kept), dropped=dropped,
                                        kept=_ranges(steps, dropped))
                out = objective.solve(trial, self.solver.limited(left), None)
            if not out.result.status.has_solution:
                if out.result.status is Status.INFEASIBLE:
                    return _Rounds(final=out)  # the relaxation has no plan, nor has the sub-task
                tally.add(out)
                break
            states = out.milp.states()
            broken = problem.broken_separation(states)
            entered = problem.relaxed(dropped=dropped).broken_avoid(states)
            if not broken and not entered:
                if out.result.status is Status.OPTIMAL or objective.kind == "robustness":
                    return _Rounds(final=out)
                # a plan of the sub-task; the rest of the time may find a better one
                return _Rounds(clean=out)
            tally.add(out)
            if out.result.status is not Status.OPTIMAL:
                break  # stopped unproven: the rest of the time is the whole MILP's
            kept |= _neighbours(full, broken, cfg.separation_reach)
            if broken and dropped:  # pushed off the others, the plan moves by about the
                # separation: what it passed that close to comes back as well
                near = problem.relaxed(dropped=dropped).broken_avoid(
                    states, near=self.mission.settings.min_separation)
                entered = {key: sorted({*near[key], *entered.get(key, ())}) for key in near}
            for key, at in entered.items():  # the steps it entered at, and their neighbours
                lo, hi = spans[key]
                if problem.crossed(key, states, at):
                    dropped = dropped - {key}  # it can cross at any other time as well
                    continue
                steps.setdefault(key, set()).update(
                    s for k in at for s in range(max(lo, k - cfg.avoid_reach),
                                                 min(hi, k + 1 + cfg.avoid_reach) + 1))
                if len(steps[key]) == hi - lo + 1:  # every step: back as a whole
                    dropped = dropped - {key}
        return _Rounds()

    def _whole(self, problem: SubtaskProblem, objective: Effort, milp, clean: Outcome | None,
               left: float | None, tally: "_Tally", start=None) -> Outcome:
        """The sub-task's whole MILP in ``left`` seconds; after a plan that keeps everything
        (``clean``, from a relaxation stopped unproven), from that plan (a MIP start), and
        the better plan of the two with the better bound (both hold for the sub-task).
        Without one, with the search's ``start`` (a tour's legs' plan) to fall back on."""
        if clean is None:
            if start is not None and milp is None:
                return self._from_start(problem, objective, start, left, warm=False)
            return objective.solve(problem, self.solver.limited(left), milp)
        if milp is None:
            whole = self._from_start(problem, objective,
                                     (clean.milp.states(), clean.milp.inputs()), left)
        else:
            whole = objective.solve(problem, self.solver.limited(left), milp)
        better = (whole.result.status.has_solution
                  and whole.result.objective <= clean.result.objective)
        chosen, other = (whole, clean) if better else (clean, whole)
        tally.add(other)
        bounds = [b for b in (whole.result.bound, clean.result.bound) if b is not None]
        if whole.result.status is Status.OPTIMAL:
            status = Status.OPTIMAL  # what it proves, the one no worse than it has too
        else:
            status = chosen.result.status
        bound = min(max(bounds), chosen.result.objective) if bounds else None
        chosen.result = dataclasses.replace(chosen.result, status=status, bound=bound)
        return chosen

    def tour_start(self, problem: SubtaskProblem, objective: Effort,
                   limit: float | None) -> tuple[np.ndarray, np.ndarray] | None:
        """For a tour (:func:`mtlc.legs.tour`) under effort or clearance, a plan of it from
        its legs, each solved as a sub-task of its own (with its own search), within
        ``tour_share`` of ``limit``: (states, inputs) on the window, or None when the
        sub-task is no tour or a leg has no plan."""
        found = self.tour_legs(problem, objective)
        if found is None:
            return None
        vehicle, tasks = found
        budget = None if limit is None else self.solver.config.tour_share * limit
        t0 = time.perf_counter()
        # the legs hand over moving, as the tour flies on; where a leg then has no plan (its
        # predecessor left it a state it cannot recover from: the third leg of a
        # three-waypoint sequence), once more with every leg ending at hover rest
        for rest in (False, True):
            left = None if budget is None else budget - (time.perf_counter() - t0)
            if left is not None and left <= 0:
                return None
            found = self._legs_plan(problem, vehicle, tasks, left, rest)
            if found is not None:
                return found
        return None

    def detour_goal(self, problem: SubtaskProblem, objective: Effort):
        """:func:`mtlc.detour.goal` with the search's settings."""
        if self.encoding != "fast":
            return None
        return detour.goal(problem, objective, self.solver.config, self.memo)

    def detour_start(self, problem: SubtaskProblem, objective: Effort, goal) -> Outcome | None:
        """:func:`mtlc.detour.plan` with the search's settings."""
        return detour.plan(problem, objective, goal, self.solver.config, self.memo,
                           self.solver.settings.threads)

    def tour_legs(self, problem: SubtaskProblem, objective: Effort) -> tuple | None:
        """(the vehicle with the legs in the sub-task's place, the legs) of a tour
        (:func:`mtlc.legs.legs`) that :meth:`tour_start` plans, or None."""
        if (objective.kind == "robustness" or self.encoding != "fast"
                or not self.solver.config.tour_share):
            return None
        mission, v, i = self.mission, problem.vehicle, problem.index
        model = v.modes[problem.task.mode].dynamics
        pidx = list(model.position)

        def centre(region):
            lo, hi = self.memo.bounding_box(mission.regions[region], mission.workspace)
            lo = np.where(np.isfinite(lo), lo, mission.workspace_lo)
            hi = np.where(np.isfinite(hi), hi, mission.workspace_hi)
            return (lo + hi) / 2

        tasks = legs_of(problem.task, problem.x0[pidx], centre)
        if tasks is None:
            return None
        return dataclasses.replace(v, tasks=v.tasks[:i] + tuple(tasks) + v.tasks[i + 1:]), tasks

    def _legs_plan(self, problem: SubtaskProblem, vehicle: Vehicle, tasks: list,
                   budget: float | None, rest: bool):
        """:meth:`tour_start`'s plan from ``tasks``, the legs, each searched in its share of
        ``budget``, every one but the last ending at rest when ``rest``; None when a leg has
        no plan."""
        mission, i = self.mission, problem.index
        t0, x, begin, states, inputs = time.perf_counter(), problem.x0, 0, [], []
        for j, task in enumerate(tasks):
            T, last = task.horizon, j + 1 == len(tasks)
            leg = SubtaskProblem(
                mission, vehicle, i + j, np.asarray(x, float), problem.start + begin,
                {n: traj[begin:begin + T + 1] for n, traj in problem.others.items()},
                problem.handoff if last else Handoff(rest=rest),
                {k - begin: polys for k, polys in problem.separation.items()
                 if begin < k <= begin + T}, self.encoding, self.memo)
            # its share of what is left, but never less than a second (nor more than the
            # budget): a leg's search without a plan has a detour on top of its limit
            # (mtlc.detour), and the one after it must still get its turn, as every
            # sub-task gets one (search's _whole)
            left = (None if budget is None
                    else max((budget - (time.perf_counter() - t0)) / (len(tasks) - j),
                             min(budget, 1.0)))
            try:
                out = self.search(leg, self.objective(task), limit=left)
            except MtlcError:
                return None
            if not out.result.status.has_solution:
                return None
            leg_states = out.milp.states()
            states.append(leg_states if j == 0 else leg_states[1:])
            inputs.append(out.milp.inputs())
            x, begin = leg_states[-1], begin + T
        return np.vstack(states), np.vstack(inputs)

    def _from_start(self, problem: SubtaskProblem, objective: Effort, start, left,
                    warm: bool = True) -> Outcome:
        """``problem``'s MILP solved from the plan ``start`` (states, inputs) as a MIP start
        (mtlc.objectives.solve_from; ``warm`` False: the plan only to fall back on)."""
        milp = objective.model(problem)
        return Outcome(milp, solve_from(milp, self.solver, start, None, left, warm=warm))

    def on_demand(self, problem: SubtaskProblem, objective: Effort) -> frozenset:
        """The avoid items (:meth:`SubtaskProblem.avoid_items`) the search starts without:
        under the effort objective in the fast encoding, where a plan's effort is exact
        whatever rows are left out, all but those in the straight way to the sub-task's
        goals (:meth:`SubtaskProblem.in_the_way`); none for robustness and clearance
        (their margins move with the search) or the paper encoding."""
        if (objective.kind != "effort" or self.encoding != "fast"
                or not self.solver.config.regions_on_demand):
            return frozenset()
        return frozenset(key for key, *_ in problem.avoid_items()) - problem.in_the_way()

    def accept(self, problem: SubtaskProblem, objective: Effort, out: Outcome) -> SubPath:
        """The sub-path of a plan the monitor accepts: its formula holds on the window, and
        its robustness is what the MILP promised (docs/encoding.md)."""
        v, task, milp = problem.vehicle, problem.task, out.milp
        gap = self.solver.gap or 0.0
        if out.robust_states is not None:
            # Held between samples, the plan's samples keep rho plus how far the path can
            # leave the chord (docs/encoding.md), so they measure more than rho: then rho
            # is a floor only.
            check_margin(problem, objective.kind, None, out.rho,
                         measure(problem, out.robust_states, self.regions)[1],
                         exact=(out.rho_optimal and gap == 0
                                and self.mission.settings.segments == "samples"))
        states, du = milp.states(), milp.inputs()
        model = v.modes[task.mode].dynamics
        sp = SubPath(task, problem.start, states, du + model.u_trim, du, out.result,
                     milp.binaries, milp.constraints, milp.variables, milp.build_seconds)
        sp.verdict, measured = measure(problem, states, self.regions)
        sp.objective_kind, sp.milp_robustness = objective.kind, out.rho
        sp.clearance = objective.clearance if isinstance(objective, Clearance) else None
        if objective.kind != "robustness":  # (there the status is about rho)
            sp.tolerance = cost_tolerance(milp.prob, self.solver.config.input_resolution)
        if objective.kind != "effort":
            sp.spec_robustness = measured
            check_margin(problem, objective.kind, sp.clearance, out.rho, measured, exact=False,
                         below=self.solver.config.robustness_floor)
        if not sp.verdict.holds:
            raise InternalError(
                f"the monitor rejects the solver's plan for {v.name}/{task.name}: "
                f"`{task.text}` does not hold on its window",
                task.span, "this is a bug in mtlc's encoding; please report the mission file",
                source=self.mission.source)
        return sp


@dataclass
class _Ahead:
    """A first MILP solved ahead (:meth:`Composer.first_round`) and its outcome."""

    problem: SubtaskProblem
    outcome: Outcome

    def fits(self, problem: SubtaskProblem) -> bool:
        """Whether it is ``problem``'s first MILP: the same sub-task from the same state at
        the same step (its hand-off, not a last one's, reads no other vehicle)."""
        a = self.problem
        return (a.vehicle is problem.vehicle and a.index == problem.index
                and a.start == problem.start and np.array_equal(a.x0, problem.x0))


class _Guess:
    """The first round of sub-task ``j`` of ``v`` (:meth:`Composer.first_round`) from ``x``
    at ``step``, solved in a thread of its own while the vehicle waits for the
    higher-priority plans (:meth:`Composer.plan_pipelined`): within the config's
    guess_seconds, at a low CPU priority (the solvers it starts inherit it), with the race
    rank ``rank``, below every vehicle's, so that it takes only what the vehicles leave."""

    NICE = 10  # added to the thread's CPU niceness (Linux: per thread, inherited by children)

    def __init__(self, composer: Composer, v: Vehicle, j: int, x, step: int, rank: int):
        self.x, self.step, self.outcome = x, step, None
        self.thread = threading.Thread(target=self._run, args=(composer, v, j, rank),
                                       daemon=True, name=f"mtlc-{v.name}-guess")
        self.thread.start()

    @classmethod
    def of(cls, composer: Composer, v: Vehicle, j: int, ahead: "_Ahead | None", x, step: int,
           rank: int) -> "_Guess | None":
        """A guess at where sub-task ``j`` (from ``x`` at ``step``) ends, for the next
        one: where its first MILP ``ahead`` ends, if that is optimal (it is the plan when
        nothing higher-priority is in the way); or, for one that waits on another vehicle
        (no first MILP: it reads the other's plan), where it starts, a wait's cheapest plan
        being to hold still. None when there is no guess, and for a next sub-task under
        the robustness objective, whose search is budgeted in seconds all through (a guess
        with less time would not be the search the loop makes)."""
        if composer.objective(v.tasks[j + 1]).kind == "robustness":
            return None
        if ahead is not None:
            if ahead.outcome.result.status is not Status.OPTIMAL:
                return None
            end = ahead.outcome.milp.states()[-1]
        elif j > 0 and _reads_others(v.tasks[j].formula, v.tasks[j].end):
            end = x
        else:
            return None
        return cls(composer, v, j + 1, end, step + v.tasks[j].horizon, rank)

    def _run(self, composer: Composer, v: Vehicle, j: int, rank: int) -> None:
        planning_rank(rank, side_by_side=True)
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(),
                           os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) + self.NICE)
        except (AttributeError, OSError):  # not Linux: the guess runs at the usual priority
            pass
        self.outcome = composer.first_round(v, j, self.x, self.step,
                                            seconds=composer.solver.config.guess_seconds)

    def take(self, x, step: int) -> "_Ahead | None":
        """The first round, when the sub-task does start from ``x`` at ``step`` and the
        guess proved its answer (one stopped at its shorter limit is not the first round
        the loop would solve)."""
        if step != self.step or not np.array_equal(x, self.x):
            return None
        self.thread.join()
        out = self.outcome
        if out is None or out.outcome.result.status not in (Status.OPTIMAL, Status.INFEASIBLE):
            return None
        return out


def _reads_others(*formulas) -> bool:
    """Whether any of ``formulas`` (None: none) reads another vehicle's position."""
    return any(g.op is Op.IN and g.vehicle is not None
               for f in formulas if f is not None for g in f.walk())


class _Clock:
    """Seconds since the search began (wall clock: the budget is the user's time)."""

    def __init__(self):
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


@dataclass
class _Tally:
    """The solve and build seconds of a search's MILPs other than the one it returns:
    a sub-task's times are all of its MILPs'."""

    seconds: float = 0.0
    built: float = 0.0

    def add(self, out: Outcome) -> None:
        self.seconds += out.result.seconds
        self.built += out.milp.build_seconds

    def onto(self, out: Outcome) -> Outcome:
        out.result = dataclasses.replace(out.result, seconds=out.result.seconds + self.seconds)
        out.milp.build_seconds += self.built
        return out


@dataclass
class _Rounds:
    """How the rounds of a search ended: ``final``, its outcome (a proven plan, or no plan
    of a relaxation); ``clean``, a plan that keeps everything but is unproven; neither:
    no verdict (out of rounds or time, or a relaxation stopped without one)."""

    final: Outcome | None = None
    clean: Outcome | None = None


def _entries(separation: dict, kept: set) -> dict:
    """The entries ``kept`` ((step, index) pairs) of ``separation``, in its own order."""
    out: dict = {}
    for k, j in sorted(kept):
        out.setdefault(k, []).append(separation[k][j])
    return out


def _ranges(steps: dict, dropped: frozenset) -> tuple:
    """((key, first, last), ...): the runs of consecutive steps each dropped avoid item is
    kept out of all the same."""
    return tuple((key, run[0], run[-1]) for key in sorted(steps, key=repr) if key in dropped
                 for run in step_runs(steps[key]))


def _neighbours(separation: dict, broken: list, reach: int) -> set:
    """The broken entries, and every entry of the same label (the same vehicle, the same
    occupied region) within ``reach`` steps of one: a plan pushed off one step would
    otherwise break the next one, a MILP at a time."""
    out = set()
    for k, j in broken:
        label = separation[k][j][1]
        for s in range(k - reach, k + reach + 1):
            out.update((s, i) for i, (_P, lab) in enumerate(separation.get(s, ()))
                       if lab == label)
    return out


def plan_mission(mission: Mission, **kw) -> Plan:
    """Solve every sub-task of every vehicle and compose the mission plan (no global checks;
    see :func:`mtlc.verify.verify_plan`)."""
    return Composer(mission, **kw).plan()
