"""The monolithic baseline: the whole mission as one MILP (docs/composition.md, "Baseline").

Every vehicle's sub-task windows lie back to back on the shared mission clock, exactly as in
the composed plan, and each window has its own mode's dynamics. What differs is the
hand-off: the state where window i meets window i + 1 is one set of variables shared by
both (continuity), constrained only by the switch's guard and the next mode's limits. The
composed rule of switching at hover rest is dropped; only the mission's end is at rest, as
in the composed plan. Safety is the same, with both vehicles' positions now variables:
obstacles, minimum separation between every pair, exclusive regions, and the formulas'
references to other vehicles (``q1 in C``). The cost is the sum of every window's effort,
so the optimum is a lower bound on the composed plan's cost: the reference for its gap.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pulp

from mtlc.atoms import DECIDE_TOL, StepMotion
from mtlc.compose import Plan, SubPath, VehiclePlan, step0_obligation
from mtlc.conflicts import required_conflicts
from mtlc.encode import ENCODERS, FormulaEncoder, VehicleView
from mtlc.errors import NoPlanError, SolverError, UsageError
from mtlc.memo import Memo
from mtlc.milp import (add_end_rows, add_motion, add_rest, end_rows, ends_at_rest,
                       input_variables, obstacle_formulas, state_variables, target_box)
from mtlc.model import Mission
from mtlc.reach import backward_tighten, invariant_box, reachable_boxes
from mtlc.solver import (SolveResult, Status, complete_start, integer_count, make_solver,
                         plan_pins)


@dataclass
class Window:
    """One sub-task's stretch of the monolithic MILP."""

    vehicle: int
    index: int
    start: int
    x: list  # (N+1) x n variables; x[0] is the previous window's x[N]
    du: list
    effort: object
    encoder: FormulaEncoder


@dataclass
class MonolithicMILP:
    prob: pulp.LpProblem
    windows: list[Window]
    binaries: int
    constraints: int
    variables: int
    build_seconds: float


@dataclass(frozen=True)
class MonolithicInfo:
    """What the report says about the single solve (the per-sub-task rows have none)."""

    result: SolveResult
    binaries: int
    constraints: int
    variables: int
    build_seconds: float
    start_objective: float | None = None  # the composed plan's cost, the MIP start's
    start_seconds: float = 0.0  # composing and completing the start




def start_from(milp: MonolithicMILP, mission: Mission, composed: Plan, solver) -> float | None:
    """Put the composed plan into ``milp``'s variables as a MIP start
    (:func:`mtlc.solver.complete_start`). Returns the start's cost, or None when it could not
    be completed (then nothing is started from)."""
    by = {(vp.vehicle.name, i): sp for vp in composed.vehicles for i, sp in enumerate(vp.subpaths)}
    pins = []
    for w in milp.windows:
        sp = by.get((mission.vehicles[w.vehicle].name, w.index))
        if sp is None:
            return None
        pins += plan_pins(w.x, w.du, sp.states, sp.du)
    return complete_start(milp.prob, pins, solver)


def _vehicle_boxes(mission: Mission, v, memo: Memo) -> list[list]:
    """Reachable state boxes per window: forward from the start, each hand-off box cut to
    the next mode's limits and, backwards, to the regions the hand-off must lie in."""
    out = []
    start = v.x0
    for i, task in enumerate(v.tasks):
        mode = v.modes[task.mode]
        model = mode.dynamics
        step = memo.max_step(model, mode)
        boxes = reachable_boxes(model, start, mode, task.horizon,
                                mission.workspace_lo, mission.workspace_hi, step)
        nxt = v.tasks[i + 1] if i + 1 < len(v.tasks) else None
        target = target_box(mission, [task.end, step0_obligation(nxt.formula) if nxt else None],
                            memo)
        pos = list(model.position)
        if target is not None:
            tight = backward_tighten([(b[0][pos], b[1][pos]) for b in boxes], target, step)
            for k in range(1, len(boxes)):
                lo, hi = boxes[k][0].copy(), boxes[k][1].copy()
                lo[pos], hi[pos] = tight[k]
                boxes[k] = (lo, np.maximum(hi, lo))
        if nxt is not None:
            nlo, nhi = invariant_box(v.modes[nxt.mode], model.n)
            lo = np.fmax(boxes[-1][0], nlo)
            hi = np.fmin(boxes[-1][1], nhi)
            boxes[-1] = (lo, np.maximum(hi, lo))
        out.append(boxes)
        start = boxes[-1]
    return out


def supported(mission: Mission, encoding=None, objective=None, clearance=None) -> None:
    """Raise a UsageError for what the baseline does not do: the robustness objective, and
    clearances under the paper encoding."""
    s = mission.settings
    if (objective or s.objective) == "robustness" or any(
            t.objective == "robustness" for v in mission.vehicles for t in v.tasks):
        raise UsageError("the monolithic baseline minimizes effort (with an optional clearance)",
                         hint="drop `--objective robustness`, or drop `--monolithic`")
    if (encoding or s.encoding) == "paper" and (clearance or s.clearance):
        raise UsageError("clearances need the fast encoding", hint="drop `--encoding paper`")


def build_monolithic(mission: Mission, *, encoding: str | None = None,
                     clearance: float | None = None) -> MonolithicMILP:
    """One MILP for the whole mission (module docstring); ``clearance`` as in the composer."""
    supported(mission, encoding, None, clearance)
    t0 = time.perf_counter()
    memo = Memo()
    prob = pulp.LpProblem(f"{mission.name}_monolithic", pulp.LpMinimize)
    track = _chain_windows(prob, mission, memo)
    genc = _encode(prob, mission, track, ENCODERS[encoding or mission.settings.encoding],
                   clearance, memo)
    _couple(prob, mission, track, genc)
    for e in genc + [w.encoder for w in track.windows]:
        e.finish()
    prob += pulp.lpSum(w.effort for w in track.windows)
    variables = prob.variables()  # (each call walks every row)
    return MonolithicMILP(prob, track.windows, integer_count(variables), prob.numConstraints(),
                          len(variables), time.perf_counter() - t0)


@dataclass
class _Track:
    """Every vehicle's windows back to back, and per vehicle and mission step g its
    position variables, their box and a bound on |p(g+1) - p(g)| (None: unknown)."""

    windows: list
    pos: list
    box: list
    step: list


def _chain_windows(prob, mission: Mission, memo: Memo) -> _Track:
    """Each window's variables, dynamics, mode limits, end rows and (last) rest; window
    i + 1 starts from window i's last state variables."""
    s = mission.settings
    track = _Track([], [], [], [])
    for vi, v in enumerate(mission.vehicles):
        pos = list(v.position)
        prev_last = None
        p_g, b_g, s_g = [], [], []
        step = 0
        for i, (task, boxes) in enumerate(zip(v.tasks, _vehicle_boxes(mission, v, memo))):
            mode = v.modes[task.mode]
            model, N = mode.dynamics, task.horizon
            first = [float(a) for a in v.x0] if prev_last is None else prev_last
            x = state_variables(prob, boxes, first=first, prefix=f"v{vi}w{i}_x")
            du, effort = input_variables(prob, mode, N, task.weights or s.weights,
                                         prefix=f"v{vi}w{i}_u")
            add_motion(prob, mode, x, du, N, prefix=f"v{vi}w{i}_phase")
            add_end_rows(prob, x[N], end_rows(v, i))
            if i + 1 == len(v.tasks) and ends_at_rest(mission, v, i):  # as composed
                add_rest(prob, v, model, x[N])
            k0 = 0 if i == 0 else 1
            p_g += [[x[k][j] for j in pos] for k in range(k0, N + 1)]
            b_g += [(boxes[k][0][pos], boxes[k][1][pos]) for k in range(k0, N + 1)]
            # from a hand-off on, states keep to this window's mode limits; the very first
            # state is the vehicle's start
            ms = memo.max_step(model, mode)
            s_g += [ms if step + k > 0 else None for k in range(N)]
            track.windows.append(Window(vi, i, step, x, du, effort, None))
            step += N
            prev_last = x[N]
        track.pos.append(p_g)
        track.box.append(b_g)
        track.step.append(s_g + [None])
    return track


def _encode(prob, mission: Mission, track: _Track, cls, clearance, memo: Memo) -> list:
    """Per vehicle an encoder on its whole track (obstacles, and the atoms other vehicles'
    formulas and the exclusive regions read), and per window one for its formula."""
    s = mission.settings
    ws = (mission.workspace_lo, mission.workspace_hi)
    kw = dict(memo=memo, big_m=s.big_m, epsilon=s.epsilon, workspace=ws)
    genc = [cls(prob, track.pos[vi], track.box[vi], mission.regions, {}, prefix=f"g{vi}_",
                steps=track.step[vi], **kw) for vi in range(len(mission.vehicles))]
    safe = s.segments == "safe"
    for v, e in zip(mission.vehicles, genc):
        if clearance is not None:
            e.set_margin(float(clearance), float(clearance))
        if safe:  # a track runs through every mode of its vehicle: each step its own
            e.chord = [memo.chord(v.modes[t.mode], mission.dt) for t in v.tasks
                       for _ in range(t.horizon)]
    names = [v.name for v in mission.vehicles]
    for w in track.windows:
        task = mission.vehicles[w.vehicle].tasks[w.index]
        window = slice(w.start, w.start + task.horizon + 1)
        views = {names[o]: VehicleView(genc[o], w.start) for o in range(len(names))
                 if o != w.vehicle}
        enc = cls(prob, track.pos[w.vehicle][window], track.box[w.vehicle][window],
                  mission.regions, views, prefix=f"v{w.vehicle}w{w.index}_k",
                  steps=track.step[w.vehicle][window], **kw)
        if clearance is not None:
            enc.set_margin(float(clearance), float(clearance))
        if safe:
            mode = mission.vehicles[w.vehicle].modes[task.mode]
            enc.chord = memo.chord(mode, mission.dt)
            enc.motion = StepMotion(w.x, w.du, mode.dynamics, mission.dt, memo)
        enc.require(task.formula, 0)
        if task.end is not None:
            enc.require(task.end, task.horizon)
        w.encoder = enc
    for e in genc:
        for o in obstacle_formulas(mission):
            e.require(o, 0)
    return genc


def _couple(prob, mission: Mission, track: _Track, genc: list) -> None:
    """Minimum separation between every pair of vehicles at every step, and at most one of
    them in each exclusive region."""
    names = [v.name for v in mission.vehicles]
    gpos, gbox = track.pos, track.box
    T = max(len(p) for p in gpos) - 1
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            for g in range(1, T + 1):
                ka, kb = min(g, len(gpos[a]) - 1), min(g, len(gpos[b]) - 1)
                if ka < g and kb < g:
                    break  # both parked: the same constraint as the step before
                _separate(prob, gpos[a][ka], gbox[a][ka], gpos[b][kb], gbox[b][kb],
                          mission.settings.min_separation, f"sep{a}_{b}_{g}", genc[a])
                for region in mission.exclusive:
                    Ka = genc[a].indicator(genc[a].atom(region), ka, -1)
                    Kb = genc[b].indicator(genc[b].atom(region), kb, -1)
                    if isinstance(Ka, int) and isinstance(Kb, int):
                        if Ka + Kb > 1:
                            genc[a].impossible(f"{names[a]} and {names[b]} both in {region}")
                        continue
                    prob += Ka + Kb <= 1


def _separate(prob, pa, box_a, pb, box_b, d: float, name: str, enc: FormulaEncoder) -> None:
    """||pa - pb||_inf >= d: one binary per axis and side on which they can be that far
    apart (big-M from both reachable boxes); nothing when the boxes already are."""
    if d <= 0:
        return
    lo = box_a[0] - box_b[1]  # bounds of pa - pb per axis
    hi = box_a[1] - box_b[0]
    if np.any(lo >= d - DECIDE_TOL) or np.any(hi <= -d + DECIDE_TOL):
        return  # apart on some axis whatever the two do
    terms = []
    for j in range(len(lo)):
        diff = pa[j] - pb[j]
        if hi[j] >= d:  # pa_j - pb_j >= d possible
            beta = prob.add_variable(f"{name}_{j}p", 0, 1, cat="Binary")
            prob += diff >= d - float(d - lo[j]) * (1 - beta)
            terms.append(beta)
        if lo[j] <= -d:  # pb_j - pa_j >= d possible
            beta = prob.add_variable(f"{name}_{j}n", 0, 1, cat="Binary")
            prob += -diff >= d - float(d + hi[j]) * (1 - beta)
            terms.append(beta)
    if not terms:
        enc.impossible(f"the vehicles cannot keep {d:g} m apart ({name})")
        return
    prob += pulp.lpSum(terms) >= 1


def _against_start(res: SolveResult, prob, values: dict, start_cost: float, name: str,
                   mission: Mission) -> SolveResult:
    """The solve's answer held against its known feasible start: "infeasible" is the solver's
    error; no solution, or one worse than the start, gives back the start."""
    if res.status is Status.INFEASIBLE:
        raise SolverError(f"{name} calls the monolithic MILP infeasible, but the composed plan "
                          "is a feasible point of it", hint="a solver error: try another "
                          "`--solver`", source=mission.source)
    if res.status.has_solution and res.objective is not None and res.objective <= start_cost + 1e-9:
        return res
    for var in prob.variables():
        var.varValue = values[var.name]
    return SolveResult(Status.FEASIBLE, start_cost, res.seconds, name, res.bound)


def plan_monolithic(mission: Mission, *, encoding: str | None = None, solver: str | None = None,
                    time_limit: float | None = None, gap: float | None = None,
                    threads: int | None = None, objective: str | None = None,
                    clearance: float | None = None, progress=None,
                    segments: str | None = None, start: bool = True) -> Plan:
    """Build and solve the monolithic MILP, and return it as a :class:`Plan` (one sub-path
    per window) for the same report, JSON and independent checks as the composed plan.

    ``time_limit`` is the whole solve's limit; by default the per-sub-task limit times the
    number of sub-tasks, the budget the composed plan has. With ``start`` the mission is
    composed first and the solve starts from that plan (a MIP start): it has an incumbent no
    worse than composition from its first second, and "infeasible" is then a solver error."""
    t0 = time.perf_counter()
    if segments is not None:
        mission = dataclasses.replace(mission, settings=dataclasses.replace(
            mission.settings, segments=segments))
    s = mission.settings
    supported(mission, encoding, objective, clearance)
    # what no plan can meet, composed or not: its windows are the composition's (the
    # deadlines' proofs are not, they assume composition's hand-offs at rest)
    conflicts = required_conflicts(mission)
    if conflicts:
        raise NoPlanError(conflicts[0].message, source=mission.source, diagnostics=conflicts)
    tasks = sum(len(v.tasks) for v in mission.vehicles)
    limit = time_limit if time_limit is not None else s.time_limit * tasks
    slv = make_solver(solver or s.solver, time_limit=limit,
                      gap=gap if gap is not None else s.gap, threads=threads or s.threads)
    milp = build_monolithic(mission, encoding=encoding,
                            clearance=clearance if clearance is not None else s.clearance)
    start_cost, start_seconds, values = None, 0.0, None
    if start:
        from mtlc.compose import plan_mission

        t1 = time.perf_counter()
        try:
            # composed with the mission's own solver: --solver is the one MILP's choice
            composed = plan_mission(mission, encoding=encoding, gap=gap, threads=threads,
                                    clearance=clearance)
        except NoPlanError:  # composition's rules (rest, priorities) can fail where one MILP
            composed = None  # does not: then the solve starts from nothing
        if composed is not None:
            start_cost = start_from(milp, mission, composed, make_solver("highs", time_limit=60.0))
        values = ({v.name: v.varValue for v in milp.prob.variables()}
                  if start_cost is not None else None)
        start_seconds = time.perf_counter() - t1
    if progress is not None:  # e.g. the CLI's spinner: the MILP is built, solving starts
        progress(milp)
    res = slv.solve(milp.prob, warm_start=values is not None)
    if values is not None:
        res = _against_start(res, milp.prob, values, start_cost, slv.name, mission)
    if res.status is Status.ERROR:
        raise SolverError(f"{slv.name} returned no answer for the monolithic MILP",
                          hint="try `--solver cbc` or `--solver highs`", source=mission.source)
    plan = Plan(mission, [], encoding or s.encoding, slv.name)
    plan.monolithic = MonolithicInfo(res, milp.binaries, milp.constraints, milp.variables,
                                     milp.build_seconds, start_cost, start_seconds)
    if not res.status.has_solution:
        what = ("is infeasible" if res.status is Status.INFEASIBLE else
                f"found no solution within {limit:g} s" if res.status is Status.TIMEOUT
                else f"failed ({res.status.value})")
        hint = ("solve without `--monolithic`: the composed plan names the sub-task that "
                "cannot be met" if res.status is Status.INFEASIBLE else "raise `--time-limit`")
        raise NoPlanError(f"the monolithic MILP of mission {mission.name} {what}", None, hint,
                          partial=plan, source=mission.source)
    for vi, v in enumerate(mission.vehicles):
        vp = VehiclePlan(v)
        plan.vehicles.append(vp)
        for w in (w for w in milp.windows if w.vehicle == vi):
            task = v.tasks[w.index]
            model = v.modes[task.mode].dynamics
            states = np.array([[var.value() for var in row] for row in w.x], float)
            du = np.array([[float(e.value()) for e in row] for row in w.du],
                          float).reshape(task.horizon, -1)
            cost = float(pulp.value(w.effort) or 0.0)
            sp = SubPath(task, w.start, states, du + model.u_trim, du,
                         SolveResult(res.status, cost, 0.0, slv.name), w.encoder.counts.binaries,
                         0, 0, 0.0)
            vp.subpaths.append(sp)  # its verdict: mtlc.verify, with the others' positions
    plan.wall_seconds = time.perf_counter() - t0
    return plan
