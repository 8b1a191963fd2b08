"""The pieces of a window's MILP that every assembler shares (docs/encoding.md).

A window is one sub-task's stretch of steps 0..N in one mode. The sub-task problem
(:mod:`mtlc.problem`) puts one window in a MILP; the monolithic baseline
(:mod:`mtlc.monolithic`) chains every window of every vehicle in one. Both build each
window from these functions: its state and input variables, the mode's dynamics and
limits, the rows its last state must meet (the switch's guard and the next mode's limits,
or the mission's end), rest at the end, and the backward tightening of its position boxes
from where it must end.
"""

from __future__ import annotations

from math import comb

import numpy as np
import pulp

from mtlc.dynamics import augmented
from mtlc.model import F, Formula, Mission, Op, Vehicle


def state_variables(prob, boxes, first=None, prefix: str = "x") -> list:
    """State variables x[k][i] for k = 0..N, bounded by the reachable ``boxes``. ``first``:
    the given start state (constants, as bounds) or the previous window's last variables."""
    x = []
    for k, (blo, bhi) in enumerate(boxes):
        if k == 0 and first is not None and not isinstance(first[0], (int, float)):
            x.append(list(first))
            continue
        row = []
        for i in range(len(blo)):
            if k == 0 and first is not None:
                lo = hi = float(first[i])
            else:
                lo = float(blo[i]) if np.isfinite(blo[i]) else None
                hi = float(bhi[i]) if np.isfinite(bhi[i]) else None
            row.append(prob.add_variable(f"{prefix}_{k}_{i}", lo, hi))
        x.append(row)
    return x


def input_variables(prob, mode, N: int, weights=None, prefix: str = "u"):
    """Input deviations du[k][j] from the mode's trim and the cost sum_k sum_j w_j |du_j(k)|.

    |du| is split as du = dp - dn with dp, dn >= 0: minimizing w (dp + dn) makes one zero."""
    m = len(mode.du_lo)
    if weights is None or len(weights) != m:
        weights = (1.0,) * m
    du, cost = [], []
    for k in range(N):
        row = []
        for j in range(m):
            hi = float(max(mode.du_hi[j], 0.0)) if np.isfinite(mode.du_hi[j]) else None
            lo = float(max(-mode.du_lo[j], 0.0)) if np.isfinite(mode.du_lo[j]) else None
            dp = prob.add_variable(f"{prefix}p_{k}_{j}", 0, hi)
            dn = prob.add_variable(f"{prefix}n_{k}_{j}", 0, lo)
            row.append(dp - dn)
            if weights[j]:
                cost += [weights[j] * dp, weights[j] * dn]
        du.append(row)
    return du, pulp.lpSum(cost)


def add_row(prob, terms, sense: int, rhs: float) -> None:
    """Add sum(coef * var for var, coef in terms) <sense> rhs. Built as one dict, not by
    PuLP's operators, which copy the expression at every term (a third of the build time
    of a sub-task went there). Repeated variables add up; zero terms are left out."""
    coeffs: dict = {}
    for var, coef in terms:
        coeffs[var] = coeffs.get(var, 0.0) + coef
    coeffs = {var: c for var, c in coeffs.items() if c != 0}
    prob.addConstraint(pulp.LpConstraint(pulp.LpAffineExpression(coeffs), sense, rhs=rhs))


def add_dynamics(prob, model, x, du) -> None:
    """x[k+1] = Ad x[k] + Bd du[k] + cd (the mode's ZOH discretization, docs/dynamics.md)."""
    n, m = model.n, model.m
    Ad = [[(j, float(model.Ad[i, j])) for j in range(n) if abs(model.Ad[i, j]) > 1e-14]
          for i in range(n)]
    Bd = [[(j, float(model.Bd[i, j])) for j in range(m) if abs(model.Bd[i, j]) > 1e-14]
          for i in range(n)]
    for k in range(len(du)):
        for i in range(n):
            terms = [(x[k + 1][i], 1.0)]
            terms += [(x[k][j], -a) for j, a in Ad[i]]
            terms += [(var, -b * c) for j, b in Bd[i] for var, c in du[k][j].items()]
            add_row(prob, terms, pulp.LpConstraintEQ, float(model.cd[i]))


def dynamics_axes(model) -> tuple:
    """The model's independent parts: ((state indices, input indices), ...), the connected
    components of its discrete dynamics (state i and j joined where Ad[i, j] or Ad[j, i]
    is nonzero, state i and input j where Bd[i, j] is). A quadrotor about hover is three
    such parts (thrust moves z; roll torque y; pitch torque x) and yaw."""
    n, m = model.n, model.m
    parent = list(range(n + m))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i in range(n):
        for j in range(n):
            if abs(model.Ad[i, j]) > 1e-14:
                parent[root(i)] = root(j)
        for j in range(m):
            if abs(model.Bd[i, j]) > 1e-14:
                parent[root(i)] = root(n + j)
    parts: dict = {}
    for a in range(n + m):
        parts.setdefault(root(a), ([], []))[0 if a < n else 1].append(a if a < n else a - n)
    return tuple((tuple(s), tuple(u)) for s, u in parts.values())


def mode_invariant(prob, mode, x, N, prefix: str = "phase"):
    """G x[k] <= h for k = 1..N; for grasp, phases in order with one binary per step."""
    n = len(x[0])

    def lin(row, k):
        return [(x[k][j], float(row[j])) for j in range(n) if row[j]]

    LE = pulp.LpConstraintLE
    if len(mode.phases) == 1:
        G, h = mode.phases[0]
        for k in range(1, N + 1):
            for row, rhs in zip(G, h):
                add_row(prob, lin(row, k), LE, float(rhs))
        return
    (G0, h0), (G1, h1) = mode.phases
    hmax = np.maximum(h0, h1)
    sigma = [None] + [prob.add_variable(f"{prefix}_{k}", 0, 1, cat="Binary") for k in range(1, N + 1)]
    for k in range(1, N + 1):
        if k < N:
            prob += sigma[k] <= sigma[k + 1]  # descend first, then climb: no way back
        for r in range(len(h0)):
            e = lin(G0[r], k)
            if h0[r] == h1[r]:
                add_row(prob, e, LE, float(h0[r]))
                continue
            # phase 0 rows relax by (hmax - h0) once sigma = 1, phase 1 rows while sigma = 0
            add_row(prob, e + [(sigma[k], -float(hmax[r] - h0[r]))], LE, float(h0[r]))
            add_row(prob, e + [(sigma[k], float(hmax[r] - h1[r]))], LE, float(hmax[r]))


def add_motion(prob, mode, x, du, N: int, prefix: str = "phase") -> None:
    """The window's dynamics and its mode's limits."""
    add_dynamics(prob, mode.dynamics, x, du)
    mode_invariant(prob, mode, x, N, prefix=prefix)


def end_rows(vehicle: Vehicle, i: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(G, h, label): what the state ending sub-task ``i`` must meet, G x <= h: the guard
    of the switch to the next mode and that mode's limits, or, after the last sub-task,
    where its mode ends the mission (land: on the ground)."""
    task = vehicle.tasks[i]
    if i + 1 < len(vehicle.tasks):
        nxt = vehicle.tasks[i + 1]
        rows = []
        if (task.mode, nxt.mode) in vehicle.automaton.guards:
            G, h = vehicle.automaton.guards[(task.mode, nxt.mode)]
            rows.append((G, h, f"guard {task.mode} -> {nxt.mode}"))
        G, h = vehicle.modes[nxt.mode].phases[0]
        rows.append((G, h, f"limits of mode {nxt.mode}"))
        return rows
    final = vehicle.automaton.final.get(task.mode)
    return [(*final, f"{task.mode} ends on the ground")] if final is not None else []


def ends_at_rest(mission: Mission, vehicle: Vehicle, i: int) -> bool:
    """Whether sub-task ``i`` of ``vehicle`` must end at rest (docs/composition.md, "The
    hand-off rule"): every switch happens at hover rest; the last sub-task ends at rest when
    its mode ends on the ground (land) or when other vehicles are planned around it, which
    then see it parked at its last position for the rest of the mission. A vehicle alone
    ends its last sub-task free: its plan ends there, and nothing is claimed after it."""
    if i + 1 < len(vehicle.tasks):
        return True
    return vehicle.tasks[i].mode in vehicle.automaton.final or len(mission.vehicles) > 1


def add_end_rows(prob, x_end, rows) -> None:
    """G x_end <= h for each (G, h, label) of :func:`end_rows`."""
    for G, h, _label in rows:
        for row, rhs in zip(G, h):
            if np.any(row):
                prob += pulp.lpSum(float(row[j]) * x_end[j] for j in range(len(row))
                                   if row[j]) <= float(rhs)


def add_rest(prob, vehicle: Vehicle, model, x_end) -> None:
    """Hover / standstill: every state but the position zero (level, no body rates) for
    vehicles that have one (quadrotors, double integrators)."""
    if vehicle.kind not in ("quadrotor", "double_integrator"):
        return
    for i in range(model.n):
        if i not in model.position:
            prob += x_end[i] == 0.0


def required_regions(formulas) -> list[str]:
    """Regions the vehicle must be in where the ``formulas`` are required (their conjunct
    atoms)."""
    return [c.region for f in formulas if f is not None for c in conjuncts(f)
            if c.op is Op.IN and c.vehicle is None]


def target_box(mission: Mission, formulas, memo):
    """The box the window's last position must lie in for ``formulas`` to hold there (the
    hull of each required region, intersected), or None when nothing is required."""
    names = required_regions(formulas)
    if not names:
        return None
    lo, hi = mission.workspace_lo.copy(), mission.workspace_hi.copy()
    for name in names:
        rlo, rhi = memo.bounding_box(mission.regions[name], mission.workspace)
        lo, hi = np.maximum(lo, rlo), np.minimum(hi, rhi)
    return lo, hi


def union_regions(f: Formula) -> list[str] | None:
    """The regions of `in R` or `in R1 or in R2 ...` (this vehicle's), None for another
    formula."""
    if f.op is Op.IN and f.vehicle is None:
        return [f.region]
    if f.op is Op.OR:
        parts = [union_regions(a) for a in f.args]
        return None if any(p is None for p in parts) else [r for p in parts for r in p]
    return None


def kept_out_from_start(f: Formula) -> tuple[str, ...]:
    """The regions a formula keeps this vehicle out of at its steps 0 and 1 both: the `not
    in R` and `not (in R or in S ...)` conjuncts of a top-level `always [0, b]` (b >= 1, or
    to the end), whose first segment an encoding safe between samples keeps out of them."""
    out = []
    for g in conjuncts(f):
        if g.op is Op.ALWAYS and g.lo == 0 and (g.hi is None or g.hi >= 1):
            for a in conjuncts(g.args[0]):
                if a.op is Op.NOT:
                    out += union_regions(a.args[0]) or []
    return tuple(dict.fromkeys(out))


def step0_obligation(f: Formula) -> Formula:
    """A state-only formula implied by ``f`` holding at step 0 (docs/composition.md, rule c).

    Evaluated at the previous sub-task's last step, it keeps that sub-task from handing over
    a state from which the next formula is already lost (e.g. `always in F` needs x in F)."""
    op = f.op
    if op in (Op.TRUE, Op.FALSE, Op.IN):
        return f
    if op in (Op.NOT, Op.AND, Op.OR, Op.IMPLIES) and state_only(f):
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


def state_only(f: Formula) -> bool:
    """Whether ``f`` reads the state at its own step only (no temporal operator)."""
    return all(n.op not in (Op.NEXT, Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL) for n in f.walk())


def conjuncts(f: Formula) -> list[Formula]:
    """Top-level conjuncts of f (for explaining infeasibility part by part)."""
    if f.op is Op.AND:
        return [c for a in f.args for c in conjuncts(a)]
    return [f]


def and_all(parts: list[Formula]) -> Formula:
    if not parts:
        return F(Op.TRUE)
    out = parts[0]
    for p in parts[1:]:
        out = F(Op.AND, out, p)
    return out


def obstacle_formulas(mission: Mission) -> list[Formula]:
    """`always not in O` for each obstacle O of the mission."""
    return [F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))) for o in mission.obstacles]


def chord_deviation(mode, dt: float) -> np.ndarray | None:
    """Per axis, how far a step's path under the mode's continuous model can leave the
    straight chord between its two samples: dt^2 / 8 times the largest |p''| the mode's
    limits allow (the error bound of linear interpolation). ``p'' = C A (A x + B du + c)``
    is linear in the state and the input, so each bound is a linear program over the mode's
    phases and input box. A discrete-time model moves on the chord (zeros); None when a
    bound is unbounded (no limits to read one from)."""
    from scipy.optimize import linprog

    model = mode.dynamics
    if model.A is None:
        return np.zeros(len(model.position))
    A, B, c = model.A, model.B, model.c
    n, m = B.shape
    rows = (A @ A)[list(model.position)], (A @ B)[list(model.position)], (A @ c)[list(model.position)]
    out = np.zeros(len(model.position))
    for phase in mode.phases:
        G, h = phase
        A_ub = np.c_[G, np.zeros((len(h), m))] if len(h) else None
        finite = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
        bounds = [(None, None)] * n + [(finite(lo), finite(hi))
                                       for lo, hi in zip(mode.du_lo, mode.du_hi)]
        for i in range(len(model.position)):
            obj = np.r_[rows[0][i], rows[1][i]]
            for sign in (1.0, -1.0):
                r = linprog(-sign * obj, A_ub=A_ub, b_ub=h if len(h) else None, bounds=bounds,
                            method="highs")
                if r.status != 0:
                    return None
                out[i] = max(out[i], sign * (-r.fun) + sign * rows[2][i])
    return out * dt * dt / 8


# The in-step series is cut where its terms fall below this share of its largest one, and
# given up (the motion then not planned between samples) past this degree.
SERIES_TOL = 1e-12
SERIES_MAX_DEGREE = 24


def face_control_points(model, dt: float, a) -> list[np.ndarray] | None:
    """Inside a step the plan moves by its mode's continuous model with the input held, so
    ``a . p`` along a face's normal is ``sum_j c_j s^j`` in the step's fraction s, with
    ``c_j = a C M^j dt^j / j!`` on z = (state at the step, input, 1), M the model's
    augmented matrix. The polynomial stays in [min, max] of its Bernstein coefficients
    (convex hull), and the first and last of those are the samples: the interior ones, each
    a row on z, are returned. M is nilpotent for models without drag and the series ends;
    otherwise it is cut at the least degree whose tail (bounded by the sum of its terms'
    magnitudes) is below SERIES_TOL of the largest term. Returns [] when the path is the
    straight chord (a discrete model, or a face along which the motion is linear); None
    when no degree up to SERIES_MAX_DEGREE gets there (the motion is then not planned
    between samples)."""
    if model.A is None:
        return []
    M = augmented(model.A, model.B, model.c)
    row = np.zeros(len(M))
    row[list(model.position)] = np.asarray(a, float)
    terms = [row]
    for j in range(1, SERIES_MAX_DEGREE + 40):
        terms.append(terms[-1] @ M * dt / j)
        if not terms[-1].any():
            break  # nilpotent: the series has ended
    scale = max(float(np.max(np.abs(t))) for t in terms) or 1.0
    # the tail after degree D, bounded term by term (s <= 1): sum_{j > D} |c_j|
    tails = np.cumsum([np.abs(t) for t in terms[::-1]], axis=0)[::-1]
    D = next((d for d in range(min(SERIES_MAX_DEGREE, len(terms) - 1) + 1)
              if d + 1 >= len(terms) or np.max(tails[d + 1]) <= SERIES_TOL * scale), None)
    if D is None:
        return None
    coeffs = terms[:D + 1]
    return [sum(comb(i, j) / comb(D, j) * coeffs[j] for j in range(i + 1)) for i in range(1, D)]
