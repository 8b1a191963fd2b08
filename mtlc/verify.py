"""Check a composed plan against the whole specification before mtlc reports success.

Each sub-task's formula on its own window, and, on the whole mission clock: workspace,
obstacles, minimum separation, exclusive regions, state continuity at every hand-off, the
mode dynamics and limits, and the guards of every switch. Formulas are judged by
:mod:`mtlc.monitor`; nothing here reads the MILP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtlc import monitor
from mtlc.errors import InternalError
from mtlc.model import F, Op

ATOL = 1e-5


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    detail: str = ""
    required: bool = True  # False: reported, but the plan was not made to pass it


def mission_positions(plan) -> dict:
    """Every vehicle's positions over the whole mission clock (held after it finishes)."""
    T = plan.steps + 1
    out = {}
    for vp in plan.vehicles:
        p = vp.positions()
        if len(p) < T:
            p = np.vstack([p, np.repeat(p[-1:], T - len(p), axis=0)])
        out[vp.vehicle.name] = p
    return out


def verify_plan(plan) -> list[Check]:
    m = plan.mission
    regions = monitor.regions_of(m)
    traj = mission_positions(plan)
    checks: list[Check] = []
    for vp in plan.vehicles:
        v = vp.vehicle
        for sp in vp.subpaths:
            window = {n: p[sp.start_step:sp.end_step + 1] for n, p in traj.items() if n != v.name}
            tr = monitor.Trace(traj[v.name][sp.start_step:sp.end_step + 1], regions, window)
            verdict = monitor.evaluate(sp.task.formula, tr)
            sp.verdict = verdict
            checks.append(Check(f"{v.name}/{sp.task.name}: formula", verdict.holds,
                                f"robustness {verdict.robustness:.4g} m"))
            if sp.task.end is not None:
                ok = monitor.holds(sp.task.end, tr, tr.N)
                checks.append(Check(f"{v.name}/{sp.task.name}: end condition", ok))
        checks += _vehicle_checks(m, vp)
        p = traj[v.name]
        inside = bool(np.all(p >= m.workspace_lo - ATOL) and np.all(p <= m.workspace_hi + ATOL))
        checks.append(Check(f"{v.name}: inside the workspace", inside))
        for o in m.obstacles:
            tr = monitor.Trace(p, regions)
            ok = monitor.holds(F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))), tr)
            worst = max(tr.margin(o, q) for q in p)
            checks.append(Check(f"{v.name}: never in obstacle {o}", ok,
                                f"closest approach {-worst:.4g} m"))
        inner = {id(sp): in_step_points(m, vp, sp) for sp in vp.subpaths}
        safe = m.settings.segments == "safe" and plan.encoding == "fast"
        depth, where = between_samples(m, vp, inner)
        if depth > -np.inf:
            checks.append(Check(f"{v.name}: clear of obstacles between samples", depth <= monitor.TOL,
                                (f"deepest {depth:.4g} m into {where}" if depth > monitor.TOL
                                 else f"closest {-depth:.4g} m")
                                + ("" if safe else " (planned at the samples only)"), required=safe))
        for planned in (True, False):
            out, where = regions_between_samples(m, vp, inner, planned if safe else None)
            if out == -np.inf:
                continue
            name = f"{v.name}: inside required regions between samples"
            note = ("" if planned and safe else " (planned at the samples only)" if not safe
                    else " (not planned for: a region with a difference in it, or motion "
                         "too stiff for a short series)")
            checks.append(Check(name if planned or not safe else name + ", unplanned",
                                out <= monitor.TOL,
                                (f"leaves {where} by {out:.4g} m" if out > monitor.TOL
                                 else f"closest {max(-out, 0.0):.4g} m inside") + note,
                                required=planned and safe))
            if not safe:
                break
    names = list(traj)
    traces = {n: monitor.Trace(p, regions) for n, p in traj.items()}
    d = m.settings.min_separation
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            gap = np.max(np.abs(traj[a] - traj[b]), axis=1)
            if d > 0:
                k = int(np.argmin(gap))
                checks.append(Check(f"{a}-{b}: separation >= {d:g} m", bool(gap[k] >= d - ATOL),
                                    f"closest {gap[k]:.4g} m (inf-norm) at step {k}"))
            for e in m.exclusive:
                both = [k for k in range(len(gap))
                        if traces[a].margin(e, traj[a][k]) >= -monitor.TOL
                        and traces[b].margin(e, traj[b][k]) >= -monitor.TOL]
                checks.append(Check(f"{a}-{b}: never together in {e}", not both,
                                    f"both at steps {both[:5]}" if both else ""))
    return checks


SUBSTEPS = 16  # samples of the plan's own motion inside each step, beyond the straight chord


def segment_penetration(A: np.ndarray, b: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
    """How deep the straight segment p-q goes into the convex piece {A x <= b}: the largest
    over the segment of min_i (b_i - a_i . x) (negative: it stays outside by that much).
    The function is concave and piecewise linear in the segment's parameter, so its maximum
    is at an end or where two rows cross."""
    return float(segment_penetrations(A, b, np.asarray(p, float)[None], np.asarray(q, float)[None])[0])


def segment_penetrations(A: np.ndarray, b: np.ndarray, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """:func:`segment_penetration` of each segment P[k]-Q[k] (rows of positions) at once."""
    ap, aq = b - P @ A.T, b - Q @ A.T  # margins of each row at both ends, segment x row
    d = aq - ap
    best = np.maximum(ap.min(axis=1), aq.min(axis=1))
    i, j = np.triu_indices(len(b), k=1)  # every pair of rows may cross inside
    if len(i):
        den = d[:, i] - d[:, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (ap[:, j] - ap[:, i]) / den
        ok = (np.abs(den) > 1e-15) & (lam > 0.0) & (lam < 1.0)
        lam = np.where(ok, lam, 0.0)
        at = np.min(ap[:, None, :] + lam[:, :, None] * d[:, None, :], axis=2)
        best = np.maximum(best, np.max(np.where(ok, at, -np.inf), axis=1))
    return best


def in_step_points(m, vp, sp) -> list[np.ndarray]:
    """Per step of a sub-path, positions inside it: :data:`SUBSTEPS` - 1 points of the mode's
    continuous motion, or of the chord for a discrete ``linear`` model."""
    from mtlc.dynamics import zoh

    pos = list(vp.vehicle.position)
    model = vp.vehicle.modes[sp.task.mode].dynamics
    X = sp.states
    fractions = [j / SUBSTEPS for j in range(1, SUBSTEPS)]
    if model.A is None:
        return [np.array([(1 - f) * X[i, pos] + f * X[i + 1, pos] for f in fractions])
                for i in range(len(X) - 1)]
    flows = [zoh(model.A, model.B, model.c, m.dt * f) for f in fractions]
    du = np.asarray(sp.du, float).reshape(len(sp.du), -1)
    # per fraction, every step at once: (step, state), positions kept
    at = np.stack([(X[:-1] @ Ad.T + du @ Bd.T + cd)[:, pos] for Ad, Bd, cd in flows], axis=1)
    return list(at)


def between_samples(m, vp, inner: dict) -> tuple[float, str]:
    """The deepest a vehicle's plan goes, between two consecutive samples, into a region it
    must stay out of there: a declared obstacle (every step), or a sub-task's top-level
    ``always ... not in R`` (its steps). On the straight chord exactly, and on the plan's own
    motion (``inner``: :func:`in_step_points` per sub-path). Returns (depth in metres, where)."""
    pos = list(vp.vehicle.position)
    worst, where = -np.inf, ""
    for sp in vp.subpaths:
        X = sp.states
        avoid = [(o, 0, sp.task.horizon) for o in m.obstacles]
        avoid += [(r, a, sp.task.horizon if b is None else min(b, sp.task.horizon))
                  for r, a, b, inside in _always(sp.task.formula) if not inside]
        for name, a, b in avoid:
            if b <= a:
                continue
            pieces = m.regions[name].pieces
            if not pieces:
                continue
            inside = np.array(inner[id(sp)][a:b])  # step x point x axis
            # depth[i, j]: piece j, step a + i, on the chord or the motion, whichever is deeper
            depth = np.stack([np.maximum(
                segment_penetrations(P.A, P.b, X[a:b][:, pos], X[a + 1:b + 1][:, pos]),
                np.max(np.min(P.b - inside @ P.A.T, axis=2), axis=1)) for P in pieces], axis=1)
            k = int(np.argmax(depth))  # the first deepest, in the order steps then pieces
            if depth.flat[k] > worst:
                i = a + k // len(pieces)
                worst, where = float(depth.flat[k]), (
                    f"{name} between steps {sp.start_step + i} and {sp.start_step + i + 1}")
    return worst, where


def _always(f) -> list[tuple[str, int, int | None, bool]]:
    """A sub-task's top-level ``always [a, b] in R`` (inside True) and ``always [a, b] not
    in R`` (False) requirements on its own vehicle, as (R, a, b, inside)."""
    if f.op is Op.AND:
        return [r for a in f.args for r in _always(a)]
    if f.op is not Op.ALWAYS:
        return []
    g, inside = f.args[0], True
    if g.op is Op.NOT:
        g, inside = g.args[0], False
    if g.op is Op.IN and g.vehicle is None:
        return [(g.region, f.lo, f.hi, inside)]
    return []


def regions_between_samples(m, vp, inner: dict, planned: bool | None = None) -> tuple[float, str]:
    """How far the plan leaves a region it must always be in between two samples where it is
    in it (each sub-task's top-level ``always ... in R``): on the mode's motion inside the
    step. ``planned``: only the requirements the encoding keeps along each step (True: a
    region written as convex polytopes joined by `|`, under a mode whose in-step series is short,
    docs/encoding.md "Between samples"), only the others (False), or all (None)."""
    worst, where = -np.inf, ""
    regions = monitor.regions_of(m)
    for sp in vp.subpaths:
        needs = [(r, a, b) for r, a, b, inside in _always(sp.task.formula) if inside]
        if planned is not None:
            model = vp.vehicle.modes[sp.task.mode].dynamics
            needs = [n for n in needs if _keeps_between(m.regions[n[0]], model, m.dt) == planned]
        if not needs:
            continue
        for name, a, b in needs:
            hi = sp.task.horizon if b is None else min(b, sp.task.horizon)
            for i in range(a, hi):
                out = -float(np.min(_margins(regions[name], inner[id(sp)][i])))
                if out > worst:
                    worst, where = out, (f"{name} between steps {sp.start_step + i} and "
                                         f"{sp.start_step + i + 1} ({sp.task.name})")
    return worst, where


def _margins(pieces, Q: np.ndarray) -> np.ndarray:
    """monitor.Trace.margin of each point (row) of ``Q`` in the region of ``pieces``
    ((A, b) each): the best piece's least face margin."""
    best = np.full(len(Q), -np.inf)
    for A, b in pieces:
        m = (np.asarray(b, float) - Q @ np.asarray(A, float).T).min(axis=1) if len(b) else np.inf
        best = np.maximum(best, m)
    return best


def _keeps_between(region, model, dt: float) -> bool:
    """Whether the encoding keeps the motion inside ``region`` along a step where it is
    required at both samples (mtlc.atoms.AtomEncoder._hold_between)."""
    from mtlc.atoms import is_union_of_pieces
    from mtlc.milp import face_control_points

    if not is_union_of_pieces(region.expr):
        return False
    return all(face_control_points(model, dt, a) is not None
               for P in region.pieces for a in P.A)


def _vehicle_checks(m, vp) -> list[Check]:
    v = vp.vehicle
    out = []
    cont, dyn_err, lim_err, guard_err = 0.0, 0.0, 0.0, 0.0
    prev = None
    for i, sp in enumerate(vp.subpaths):
        mode = v.modes[sp.task.mode]
        model = mode.dynamics
        x, du = sp.states, sp.du
        start = v.x0 if prev is None else prev.states[-1]
        cont = max(cont, float(np.max(np.abs(x[0] - start))))
        for k in range(len(du)):
            dyn_err = max(dyn_err, float(np.max(np.abs(x[k + 1] - model.step(x[k], du[k])))))
        lim_err = max(lim_err, _limit_violation(mode, x, du))
        nxt = vp.subpaths[i + 1] if i + 1 < len(vp.subpaths) else None
        if nxt is not None:
            G, h = v.automaton.guards.get((sp.task.mode, nxt.task.mode), (None, None))
            if G is not None and len(h):
                guard_err = max(guard_err, float(np.max(G @ x[-1] - h)))
        prev = sp
    out.append(Check(f"{v.name}: continuous at every hand-off", cont <= ATOL, f"max jump {cont:.2g}"))
    out.append(Check(f"{v.name}: follows each mode's dynamics", dyn_err <= 1e-4,
                     f"max residual {dyn_err:.2g}"))
    out.append(Check(f"{v.name}: within each mode's limits", lim_err <= 1e-4,
                     f"max excess {lim_err:.2g}"))
    out.append(Check(f"{v.name}: meets every switch guard", guard_err <= 1e-4,
                     f"max excess {max(guard_err, 0):.2g}"))
    return out


def _limit_violation(mode, x, du) -> float:
    worst = 0.0
    if len(du):
        worst = max(worst, float(np.max(du - mode.du_hi)), float(np.max(mode.du_lo - du)))
    if len(mode.phases) == 1:
        G, h = mode.phases[0]
        if len(h):
            worst = max(worst, float(np.max(x[1:] @ G.T - h)))
        return worst
    # phases in order: find the best split point (descend on [1, s), climb on [s, N])
    (G0, h0), (G1, h1) = mode.phases
    e0 = np.max(x[1:] @ G0.T - h0, axis=1)
    e1 = np.max(x[1:] @ G1.T - h1, axis=1)
    best = min(max(np.max(e0[:s], initial=-np.inf), np.max(e1[s:], initial=-np.inf))
               for s in range(len(e0) + 1))
    return max(worst, float(best))


def require_verified(plan, checks: list[Check]) -> None:
    bad = [c for c in checks if not c.ok and c.required]
    if bad:
        lines = "; ".join(f"{c.name} ({c.detail})" if c.detail else c.name for c in bad)
        raise InternalError(f"the independent check rejects the plan: {lines}",
                            hint="this is a bug in mtlc's encoding; please report the mission file",
                            source=plan.mission.source)
