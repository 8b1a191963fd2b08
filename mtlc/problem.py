"""One sub-task's MILP factory: everything the MILP of a sub-task depends on, and ``build``.

A :class:`SubtaskProblem` is paper Problem 3 for one sub-task, with what composition fixed
around it: the start state, the other vehicles' planned positions on its window, the
hand-off its last state must meet and the separation boxes to avoid. ``build(margin)``
returns the MILP (dynamics, mode limits, formula, obstacles, separation, hand-off, cost
sum_k sum_j w_j |du_j(k)|) at a :class:`Margin`; the objective searches
(:mod:`mtlc.objectives`) build it at the margins they test, and diagnosis
(:mod:`mtlc.diagnose`) builds relaxations of it (:meth:`SubtaskProblem.relaxed`).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field

import numpy as np
import pulp

from mtlc.bound import robustness_top
from mtlc.config import SearchConfig
from mtlc.atoms import DECIDE_TOL, FreeSpace, StepMotion
from mtlc.encode import ENCODERS, FormulaEncoder
from mtlc.geometry import Polytope, Region, segment_meets
from mtlc.memo import Memo
from mtlc.milp import (add_end_rows, add_motion, add_rest, and_all, conjuncts, dynamics_axes,
                       input_variables, obstacle_formulas, state_variables, target_box,
                       union_regions)
from mtlc.model import F, Formula, Mission, Op, SubTask, Vehicle
from mtlc.reach import backward_tighten, free_space_reach, reachable_boxes
from mtlc import witness
from mtlc.solver import cost_tolerance, integer_count


@dataclass(frozen=True)
class Margin:
    """What the atoms of a sub-task's formula and obstacles must hold with:
    plain satisfaction (the default), a ``clearance`` in metres, or, ``robust``, a
    robustness variable rho >= ``rho_lo`` (epsilon when None) that the MILP maximizes, at
    most ``rho_hi`` (a level the search has proven no plan reaches; None: the bound of
    :meth:`SubtaskProblem.robustness_bound`)."""

    clearance: float | None = None
    robust: bool = False
    rho_lo: float | None = None
    rho_hi: float | None = None

    def least(self, epsilon: float) -> float:
        """The smallest margin any atom is held to: what the free-space cells shrink by."""
        if self.robust:
            return max(self.rho_lo or 0.0, epsilon)
        return max(float(self.clearance or 0.0), epsilon)


PLAIN = Margin()


@dataclass
class Handoff:
    """What the state at the sub-task's last step must satisfy (built by mtlc.compose)."""

    linear: list = field(default_factory=list)  # (G, h, label): G x[N] <= h
    formula: Formula | None = None  # e.g. the next sub-task's step-0 obligations, `end`
    rest: bool = False  # every non-position state at rest (an equilibrium)
    parked_clear: list = field(default_factory=list)  # polytopes p[N] must stay out of
    # the next sub-task's step-0 obligations and the margin they must hold with, when the
    # next sub-task keeps one (robustness: epsilon, a clearance: itself); else in `formula`
    next_start: tuple | None = None
    # segments safe: the next mode's chord deviation and the regions its first segment is
    # kept out of (obstacles, its formula's `always [0, ..] not in R`), which the last
    # step must already clear by that deviation too; None otherwise
    next_chord: np.ndarray | None = None
    next_kept_out: tuple = ()
    # the box its last position must lie in for the later sub-tasks to keep their
    # deadlines in reach (mtlc.deadlines.handoff_boxes: an EndBox); None: no limit
    within: object = None

    def end_box(self, mission, memo):
        """The box the last position must lie in: the regions it must end in
        (mtlc.milp.target_box) within :attr:`within`; None when nothing is required."""
        box = target_box(mission, [self.formula, self.next_start[0] if self.next_start else None],
                         memo)
        if self.within is None:
            return box
        d = len(self.within.lo)
        lo, hi = (mission.workspace_lo.copy(), mission.workspace_hi.copy()) if box is None else box
        lo[:d], hi[:d] = np.maximum(lo[:d], self.within.lo), np.minimum(hi[:d], self.within.hi)
        return lo, hi


@dataclass
class SubtaskMILP:
    prob: pulp.LpProblem
    x: list  # (N+1) x n variables
    du: list  # N x m expressions
    N: int
    binaries: int
    constraints: int
    variables: int
    build_seconds: float
    encoder: FormulaEncoder
    effort: object = None  # the cost expression sum w |du|
    rho: object = None  # the robustness variable, when maximizing it
    level: float | None = None  # the rho >= level it was built with (robust margins)
    # a plan to start from, (states, inputs), if one came out of the build (the witness
    # cuts' cheapest LP: mtlc.witness.Cuts), with a lower bound on the MILP's optimum
    start: tuple | None = None
    start_bound: float | None = None
    start_point: dict | None = None  # every variable's value in that plan, if it is one
    axes: tuple = ()  # the dynamics' independent parts (milp.dynamics_axes)

    @property
    def crosses(self) -> bool:
        """Whether its plans may move among the cells of an obstacle's free space that
        has three or more (around a wall, through its window): a crossing, as the race
        sees it. (A step with one possible cell has no choice to make.)"""
        return any(len(cells) >= 3 and len(labels) >= 2
                   for cells, labels in self.encoder._labels.values())

    def states(self) -> np.ndarray:
        """The state trajectory of the current solution, (N+1) x n."""
        return np.array([[var.value() for var in row] for row in self.x], float)

    def inputs(self) -> np.ndarray:
        """The input deviations from trim of the current solution, N x m."""
        return np.array([[float(e.value()) for e in row] for row in self.du],
                        float).reshape(self.N, -1)


@dataclass(frozen=True)
class SubtaskProblem:
    """Sub-task ``index`` of ``vehicle`` from state ``x0`` at mission step ``start``.

    ``others``: other vehicles' positions on the window (row k: window step k);
    ``separation``: window step k -> (polytope, label) to avoid there. ``include_formula``
    and ``drop_conjuncts`` (indices of top-level conjuncts) relax the formula (diagnosis)."""

    mission: Mission
    vehicle: Vehicle
    index: int
    x0: np.ndarray
    start: int
    others: dict
    handoff: Handoff
    separation: dict
    encoding: str
    memo: Memo
    include_formula: bool = True
    drop_conjuncts: frozenset = frozenset()
    without: frozenset = frozenset()  # regions taken out of the world (diagnosis)
    # keys of avoid_items() not kept out of in this relaxation (regions on demand), and of
    # those the steps each is kept out of all the same: ((key, first, last), ...)
    dropped: frozenset = frozenset()
    kept: tuple = ()

    @property
    def task(self) -> SubTask:
        return self.vehicle.tasks[self.index]

    @property
    def formula(self) -> Formula:
        f = _without(self.task.formula, self.without)
        if not self.drop_conjuncts and not self.dropped:
            return f
        parts = []
        for i, g in enumerate(conjuncts(f)):
            if i in self.drop_conjuncts:
                continue
            names = _avoided(g.args[0]) if g.op is Op.ALWAYS and self.dropped else None
            if names:  # only the regions on demand that are not left out
                keep = [r for r in names if ("conjunct", i, r) not in self.dropped]
                if len(keep) < len(names):
                    if keep:
                        parts.append(dataclasses.replace(g, args=(and_all(
                            [F(Op.NOT, F(Op.IN, region=r)) for r in keep]),)))
                    continue
            parts.append(g)
        parts += [_kept_out_at(key[2], a, b) for key, a, b in self.kept if key[0] == "conjunct"]
        return and_all(parts)

    def avoid_items(self) -> list[tuple[tuple, str, int, int]]:
        """What the sub-task keeps its vehicle out of, in parts that can be left out of a
        relaxation and checked on its plan (regions on demand, docs/composition.md): each
        obstacle, and each region of a top-level conjunct `always [a, b] not in R` (or
        `not (in R or in S ...)`, `not in R and not in S ...`), as (key, region, first
        step, last step)."""
        N = self.task.horizon
        items = [(("obstacle", o), o, 0, N) for o in self.mission.obstacles]
        for i, g in enumerate(conjuncts(_without(self.task.formula, self.without))):
            names = _avoided(g.args[0]) if g.op is Op.ALWAYS and g.lo <= N else None
            for r in dict.fromkeys(names or ()):
                items.append((("conjunct", i, r), r, g.lo, N if g.hi is None else min(g.hi, N)))
        return items

    def in_the_way(self) -> frozenset:
        """The avoid items whose regions the straight segment from the start position to
        a region the sub-task must reach (a top-level `eventually in R`, each region of an
        `eventually (in R or in S ...)`, the hand-off's target box) meets: a plan without them would most likely fly through them, so a
        search on demand keeps them from its first MILP (a guess about speed only: what is
        left out is checked all the same)."""
        mission, model = self.mission, self.vehicle.modes[self.task.mode].dynamics
        p0 = self.x0[list(model.position)]
        boxes = [self.memo.bounding_box(mission.regions[r], mission.workspace)
                 for g in conjuncts(self.formula) if g.op is Op.EVENTUALLY
                 for r in union_regions(g.args[0]) or ()]
        target = self.handoff.end_box(mission, self.memo)
        if target is not None:
            boxes.append(target)
        ends = [np.clip(p0, np.nan_to_num(lo, nan=-np.inf), np.nan_to_num(hi, nan=np.inf))
                for lo, hi in boxes]
        return frozenset(key for key, r, *_ in self.avoid_items()
                         if any(segment_meets(P, p0, q) for P in mission.regions[r].pieces
                                for q in ends))

    def broken_avoid(self, states: np.ndarray, near: float = 0.0) -> dict:
        """The dropped avoid items (:meth:`avoid_items`) whose rows in the whole MILP the
        window's ``states`` would break, each with the steps it breaks them at (a step k
        whose segment to k + 1 breaks them counts as k): at each of the item's steps, some
        free-space cell of each group of the region's pieces holds the position by epsilon
        (rule 4), and with `segments safe` the cell of step k holds both ends of the segment
        to k + 1 by epsilon plus how far the path may leave the chord
        (atoms.FreeSpace._segment). Where that holds, the labels the whole MILP needs exist,
        so the plan is one of its plans.
        ``near``: also the items the plan keeps out of by less than this many metres more."""
        if not self.dropped:
            return {}
        mission, mode = self.mission, self.vehicle.modes[self.task.mode]
        pidx = list(mode.dynamics.position)
        pos = states[:, pidx]
        eps = mission.settings.epsilon
        chord = self.memo.chord(mode, mission.dt) if mission.settings.segments == "safe" else None
        bounds = Polytope.box(mission.workspace_lo, mission.workspace_hi)
        broken = {}
        for key, r, lo, hi in self.avoid_items():
            if key in self.dropped:
                steps = _unkept(self.memo.outside_cells(mission.regions[r], bounds, eps), pos,
                                lo, hi, eps + near, chord)
                if steps:
                    broken[key] = steps
        return broken

    def crossed(self, key: tuple, states: np.ndarray, steps: list[int]) -> bool:
        """Whether the window's ``states`` pass through avoid item ``key``'s region from one
        side to another no step joins: for a run of the ``steps`` it is in, every free-space
        cell holding the position before the run is apart from every one holding it after
        (geometry.cells_apart), in a group of the region's cells. Such a plan can cross at
        any other step just as well (a drift through an obstacle in the middle of a long
        window), so the region comes back at every step; one that cuts a corner or an edge
        (the cells before and after meet) only where it did."""
        mission, mode = self.mission, self.vehicle.modes[self.task.mode]
        region = next(r for k, r, *_ in self.avoid_items() if k == key)
        pos = states[:, list(mode.dynamics.position)]
        eps = mission.settings.epsilon
        bounds = Polytope.box(mission.workspace_lo, mission.workspace_hi)
        step = self.memo.max_step(mode.dynamics, mode)
        runs = step_runs(steps)

        def holding(cells, k):
            return [C for C in cells if np.max(C.A @ pos[k] - C.b) <= DECIDE_TOL]

        for cells in self.memo.outside_cells(mission.regions[region], bounds, eps):
            for run in runs:
                if run[-1] + 1 >= len(pos):
                    continue
                # (with segments safe a run starts at the step whose segment enters)
                before = holding(cells, run[0]) or (
                    holding(cells, run[0] - 1) if run[0] > 0 else [])
                after = holding(cells, run[-1] + 1)
                if before and after and all(self.memo.cells_apart(P, Q, step, bounds, eps)
                                            for P in before for Q in after):
                    return True
        return False

    def without_region(self, name: str) -> "SubtaskProblem":
        """The problem in a world without region ``name``: not an obstacle, and `in name`
        false for this vehicle wherever the formula asks (so `not in name` holds)."""
        m = self.mission
        mission = dataclasses.replace(m, obstacles=tuple(o for o in m.obstacles if o != name))
        return self.relaxed(mission=mission, without=self.without | {name})

    def relaxed(self, **changes) -> "SubtaskProblem":
        """The same problem with some fields changed (e.g. ``handoff=Handoff()``)."""
        return dataclasses.replace(self, **changes)

    def broken_separation(self, states: np.ndarray) -> list[tuple[int, int]]:
        """The entries (window step k, index j into ``separation[k]``) that the window's
        ``states`` break: inside the polytope with no face cleared by epsilon, beyond the
        tolerance a face decision gets (the MILP's rows hold to the solvers' 1e-7)."""
        pidx = list(self.vehicle.modes[self.task.mode].dynamics.position)
        eps = self.mission.settings.epsilon
        return [(k, j) for k, polys in sorted(self.separation.items())
                for j, (P, _label) in enumerate(polys)
                if np.max(P.A @ states[k, pidx] - P.b) < eps - DECIDE_TOL]

    def robustness_bound(self) -> float:
        """No plan is more robust than this (mtlc.bound.robustness_top), over the boxes its
        position can reach and with the mission's obstacles."""
        return self._robustness_bound

    @functools.cached_property
    def _robustness_bound(self) -> float:
        mission, mode = self.mission, self.vehicle.modes[self.task.mode]
        model, N = mode.dynamics, self.task.horizon
        boxes = reachable_boxes(model, self.x0, mode, N, mission.workspace_lo,
                                mission.workspace_hi, self.memo.max_step(model, mode))
        pidx = list(model.position)
        obstacles = tuple(self._obstacle_formulas()) if self.include_formula else ()
        return robustness_top(self.formula, mission, N, self.others, self.memo,
                              boxes=[(lo[pidx], hi[pidx]) for lo, hi in boxes], also=obstacles)

    def build(self, margin: Margin = PLAIN, *, give_up: bool = False) -> SubtaskMILP:
        """The sub-task's MILP at ``margin``.

        ``give_up``: encode the formula before the motion rows and stop there if it is
        already impossible (``encoder.infeasible_reasons``): a test that reachability rules
        out costs a fraction of a build. The MILP is the same, its rows in another order."""
        t0 = time.perf_counter()
        mission, vehicle, task = self.mission, self.vehicle, self.task
        mode = vehicle.modes[task.mode]
        model = mode.dynamics
        N = task.horizon
        prob = pulp.LpProblem(f"{vehicle.name}_{task.name}".replace("'", "p"), pulp.LpMinimize)
        step = self.memo.max_step(model, mode)  # from step 1 on, states keep to the limits
        boxes = reachable_boxes(model, self.x0, mode, N, mission.workspace_lo,
                                mission.workspace_hi, step)
        x = state_variables(prob, boxes, first=[float(v) for v in self.x0])
        du, effort = input_variables(prob, mode, N, task.weights or mission.settings.weights)
        prob += effort
        if not give_up:
            add_motion(prob, mode, x, du, N)
        enc = self._encoder(prob, x, boxes, step, margin)
        enc.witnessed = witness.CUTS and not margin.robust
        if mission.settings.segments == "safe":  # required regions along every step too
            enc.motion = StepMotion(x, du, model, mission.dt, self.memo)
        h = self.handoff
        add_end_rows(prob, x[N], h.linear)
        if h.within is not None:  # rows as well as bounds: a plan pinned in must keep them
            for a, (i, lo, hi) in enumerate(zip(model.position, h.within.lo, h.within.hi)):
                axis = "xyz"[a] if a < 3 else f"p{a}"
                if np.isfinite(lo):
                    prob += x[N][i] >= float(lo), f"end_{axis}_min"
                if np.isfinite(hi):
                    prob += x[N][i] <= float(hi), f"end_{axis}_max"
        if h.formula is not None:  # first, so the formula can reuse what it forces
            enc.require(h.formula, N)
        if h.next_start is not None:  # where the next sub-task starts with its margin
            f, m = h.next_start
            enc.set_margin(float(m), float(m))
            enc.require(f, N)
            enc.plain()
        rho = self._margin(prob, enc, margin)
        if self.include_formula:
            enc.require_spec(self.formula, self._obstacle_formulas())
        if give_up:
            if enc.infeasible_reasons:
                return SubtaskMILP(prob, x, du, N, 0, prob.numConstraints(), 0,
                                   time.perf_counter() - t0, enc, effort, rho, margin.rho_lo)
            add_motion(prob, mode, x, du, N)
        for k, polys in self.separation.items():
            for P, label in polys:
                enc.forbid_polytope(P, k, label)
        if h.rest:
            add_rest(prob, vehicle, model, x[N])
        if h.next_chord is not None and isinstance(enc, FreeSpace):
            enc.clear_for_next(h.next_kept_out, N, h.next_chord)
        for P, label in h.parked_clear:
            enc.forbid_polytope(P, N, label)
        enc.finish()
        cuts = witness.Cuts()
        if enc.witnesses and not give_up:
            cuts = witness.add_witness_cuts(prob, effort, enc.witnesses,
                                            cost_tolerance(prob, SearchConfig.input_resolution),
                                            mission.settings.threads or 1)
        variables = prob.variables()  # (each call walks every row)
        return SubtaskMILP(prob, x, du, N, integer_count(variables), prob.numConstraints(),
                           len(variables), time.perf_counter() - t0, enc, effort, rho,
                           margin.rho_lo,
                           start=_plan_of(cuts.plan, x, du), start_bound=cuts.bound,
                           start_point=cuts.point, axes=dynamics_axes(model))

    def _obstacle_formulas(self) -> list[Formula]:
        return [f for f in obstacle_formulas(self.mission)
                if ("obstacle", f.args[0].args[0].region) not in self.dropped] + [
            _kept_out_at(key[1], a, b) for key, a, b in self.kept if key[0] == "obstacle"]

    def _encoder(self, prob, x, boxes, step, margin: Margin) -> FormulaEncoder:
        """The formula encoder on the window's positions, whose boxes are tightened backwards
        from where the window must end and through the obstacles' free space; the state
        variables' bounds from step 1 on are set from the same boxes."""
        mission, model = self.mission, self.vehicle.modes[self.task.mode].dynamics
        N, n, pidx = self.task.horizon, model.n, list(model.position)
        pos = [[x[k][i] for i in pidx] for k in range(N + 1)]
        pos_boxes = [(b[0][pidx], b[1][pidx]) for b in boxes]
        target = self.handoff.end_box(mission, self.memo)
        if target is not None:  # backward reachability from where the sub-task must end
            pos_boxes = backward_tighten(pos_boxes, target, step)
        pos_boxes = self._kept_inside(pos_boxes)
        boxes = [(lo.copy(), hi.copy()) for lo, hi in boxes]
        for (lo, hi), (plo, phi) in zip(boxes, pos_boxes):
            lo[pidx], hi[pidx] = plo, phi
        cls = ENCODERS[self.encoding]
        hints = {}
        if cls.USES_CELL_HINTS and mission.obstacles:
            boxes, hints = free_space_boxes(mission, self.vehicle.modes[self.task.mode], boxes,
                                            step, margin.least(mission.settings.epsilon),
                                            self.memo)
            pos_boxes = [(lo[pidx], hi[pidx]) for lo, hi in boxes]
        for k in range(1, N + 1):
            for i in range(n):
                lo, hi = boxes[k][0][i], boxes[k][1][i]
                if lo > hi + 1e-9:
                    lo = hi = (lo + hi) / 2  # empty: the MILP is infeasible anyway
                x[k][i].lowBound = float(lo) if np.isfinite(lo) else None
                x[k][i].upBound = float(max(hi, lo)) if np.isfinite(hi) else None
        s = mission.settings
        enc = cls(prob, pos, pos_boxes, mission.regions, self.others, memo=self.memo,
                  big_m=s.big_m, epsilon=s.epsilon,
                  workspace=(mission.workspace_lo, mission.workspace_hi),
                  steps=[None] + [step] * (N - 1))
        enc.cell_hints = hints
        if s.segments == "safe":  # for obstacles and every `not in` the formula asks for
            enc.chord = self.memo.chord(self.vehicle.modes[self.task.mode], mission.dt)
        return enc

    def _kept_inside(self, pos_boxes: list) -> list:
        """The position boxes of steps 1..N cut to the bounding box of each region a
        top-level conjunct `always [a, b] in R` keeps the vehicle in at those steps: no
        plan is outside it there, and an obstacle the box then stays clear of needs no
        labels (a grasp inside F, beside the wall)."""
        N = self.task.horizon
        out = list(pos_boxes)
        if not self.include_formula:  # (mtlc.diagnose's test of the limits alone)
            return out
        for f in conjuncts(self.formula):
            g = f.args[0] if f.op is Op.ALWAYS else None
            if g is None or g.op is not Op.IN or g.vehicle is not None:
                continue
            rlo, rhi = self.memo.bounding_box(self.mission.regions[g.region],
                                              self.mission.workspace)
            rlo, rhi = np.nan_to_num(rlo, nan=-np.inf), np.nan_to_num(rhi, nan=np.inf)
            last = N if f.hi is None else min(f.hi, N)
            for k in range(max(f.lo, 1), last + 1):
                lo, hi = out[k]
                out[k] = (np.maximum(lo, rlo), np.minimum(hi, rhi))
        return out

    def _margin(self, prob, enc: FormulaEncoder, margin: Margin):
        """Set the encoder's margins; for a robust margin add rho (its objective) and
        return it."""
        if margin.robust:
            clear = margin.least(self.mission.settings.epsilon)
            hi = self.robustness_bound()
            if margin.rho_hi is not None:  # every big-M sized by rho's bound shrinks too
                hi = min(hi, margin.rho_hi)
            rho = prob.add_variable("rho", min(clear, hi), hi)
            enc.set_margin(rho, hi, min(clear, hi))
            prob.setObjective(-1.0 * rho)
            return rho
        if margin.clearance is not None:
            enc.set_margin(float(margin.clearance), float(margin.clearance))
        return None


def _plan_of(values: dict | None, x, du) -> tuple | None:
    """(states, inputs) of a window from its variables' ``values`` by name, or None."""
    if values is None:
        return None
    states = np.array([[values[v.name] if isinstance(v, pulp.LpVariable) else float(v)
                        for v in row] for row in x], float)
    inputs = np.array([[sum(c * values[v.name] for v, c in e.items()) for e in row]
                       for row in du], float).reshape(len(du), -1)
    return states, inputs


def _without(f: Formula, names: frozenset) -> Formula:
    if not names:
        return f
    if f.op is Op.IN and f.vehicle is None and f.region in names:
        return F(Op.FALSE, span=f.span)
    if not f.args:
        return f
    return dataclasses.replace(f, args=tuple(_without(a, names) for a in f.args))


def _avoided(f: Formula) -> tuple[str, ...] | None:
    """The regions ``f`` keeps the vehicle out of when it is `not in R`, `not (in R or in
    S ...)` or a conjunction of those; None for any other formula."""
    if f.op is Op.AND:
        parts = [_avoided(a) for a in f.args]
        return None if any(p is None for p in parts) else tuple(r for p in parts for r in p)
    if f.op is not Op.NOT:
        return None
    names = union_regions(f.args[0])
    return None if names is None else tuple(names)


def _unkept(groups, pos: np.ndarray, lo: int, hi: int, eps: float, chord) -> list[int]:
    """The steps of ``lo..hi`` whose positions ``pos`` are not outside a region by ``eps``
    as rule 4 keeps them: in a cell of each group of its free-space cells (``groups``); with
    ``chord`` (per-axis deviation, segments safe), the same cell also holding the next
    step's position, both by eps plus the deviation along the cell's faces."""
    out = set()
    for cells in groups:
        for k in range(lo, hi + 1):
            ends = pos[k:k + 2] if chord is not None and k < hi else pos[k:k + 1]
            if not any(np.max(ends @ C.A.T - C.b + eps + (np.abs(C.A) @ chord if len(ends) > 1
                                                            else 0.0)) <= DECIDE_TOL
                       for C in cells):
                out.add(k)
    return sorted(out)


def step_runs(steps) -> list[list[int]]:
    """``steps`` (distinct step numbers) as runs of consecutive ones, in order."""
    runs: list[list[int]] = []
    for k in sorted(steps):
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    return runs


def _kept_out_at(region: str, first: int, last: int) -> Formula:
    """`always [first, last] not in region`: an avoid item kept at some steps only."""
    return F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=region)), lo=first, hi=last)


def free_space_boxes(mission: Mission, mode, boxes, step, margin: float, memo: Memo):
    """Tighten the state boxes by reachability through the free space of each obstacle
    (reach.free_space_reach, one group of cells at a time: each pass is sound on its own,
    so their composition is). Returns the boxes and the hints for the encoder:
    {(obstacle, margin): [per group, per step, the cells the vehicle can be in]}."""
    bounds = Polytope.box(mission.workspace_lo, mission.workspace_hi)
    hints = {}
    for name in mission.obstacles:
        per_group = []
        for cells in memo.outside_cells(mission.regions[name], bounds, margin):
            shrunk = [memo.bounding_box(Region.convex(Polytope(C.A, C.b - margin)), bounds)
                      for C in cells]
            shrunk = [(np.nan_to_num(lo, nan=np.inf), np.nan_to_num(hi, nan=-np.inf))
                      for lo, hi in shrunk]

            def apart(i, j, k, cells=cells):
                return k > 0 and memo.cells_apart(cells[i], cells[j], step, bounds, margin)

            boxes, possible = free_space_reach(mode.dynamics, mode, boxes, cells, shrunk,
                                               apart, step)
            per_group.append(possible)
        hints[(name, margin)] = per_group
    return boxes, hints
