"""Human-readable output: the check summary and the per-sub-task solve tables (rich)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rich.console import Console
from rich.table import Table

from mtlc.model import Mission
from mtlc.monitor import TOL


def print_summary(m: Mission, console: Console) -> None:
    """One screen: workspace, regions, and every vehicle's sub-tasks with modes and horizons."""
    ws = " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(m.workspace_lo, m.workspace_hi))
    console.print(f"[bold]{m.name}[/]: ok — workspace {ws} m, dt {m.dt:g} s "
                  f"({1 / m.dt:g} Hz), {len(m.regions)} regions"
                  + (f", obstacles {', '.join(m.obstacles)}" if m.obstacles else "")
                  + (f", exclusive {', '.join(m.exclusive)}" if m.exclusive else ""))
    if m.origin is not None:
        o = m.origin
        console.print(f"origin {abs(o.lat):.7g}° {'N' if o.lat >= 0 else 'S'}, "
                      f"{abs(o.lon):.7g}° {'E' if o.lon >= 0 else 'W'}, {o.alt:g} m "
                      f"(x east, y north, z up)")
    for rank, v in enumerate(m.vehicles, 1):
        t = Table(title=f"{v.name} ({v.kind}, priority {rank})", title_justify="left")
        for col in ("sub-task", "mode", "formula", "steps", "seconds"):
            t.add_column(col, justify="right" if col in ("steps", "seconds") else "left")
        for task in v.tasks:
            t.add_row(task.name, task.mode, task.text, str(task.horizon),
                      f"{task.horizon * m.dt:g}")
        total = sum(task.horizon for task in v.tasks)
        t.add_row("total", "", "", str(total), f"{total * m.dt:g}", style="bold")
        console.print(t)


def _fmt_rho(r) -> str:
    if r is None:
        return "-"
    if r == float("inf"):
        return "+inf"
    if r == float("-inf"):
        return "-inf"
    if abs(r) < TOL:  # within the monitor's tolerance: on a region's face, not past it
        return "0.000"
    if abs(r) < 5e-4:  # would print as ±0.000: show how far, with its sign
        return f"{r:+.1e}"
    return f"{r:+.3f}"


def print_plan(plan, checks, console: Console) -> None:
    """The paper's Table I, per vehicle: one row per sub-task, totals, then the checks."""
    m = plan.mission
    mono = plan.monolithic
    grand_solve = grand_bin = 0
    for vp in plan.vehicles:
        how = "one monolithic MILP" if mono else f"{plan.encoding} encoding"
        count = len(vp.subpaths)
        t = Table(title=f"{vp.vehicle.name}: {count} sub-task{'' if count == 1 else 's'} "
                        f"({plan.solver}, {how})", title_justify="left")
        # in a race, which entrant answered each sub-task's deciding run
        raced = plan.solver == "race" and not mono
        cols = ("sub-task", "mode", "formula", "steps", "binaries", "constraints", "status",
                *(("solver",) if raced else ()), "cost", "solve s", "monitor", "rho m")
        for col in cols:
            t.add_column(col, justify="left" if col in ("sub-task", "mode", "formula", "status",
                                                         "solver", "monitor") else "right",
                         # the two long texts wrap and share what the others leave
                         # (a minimum width would crop the table's right edge instead)
                         no_wrap=col not in ("formula", "status"),
                         max_width=46 if col == "formula" else None)
        solve = 0.0
        for sp in vp.subpaths:
            verdict = sp.verdict
            t.add_row(sp.task.name, sp.task.mode, sp.task.text,
                      f"{sp.start_step}-{sp.end_step}", str(sp.binaries),
                      "-" if mono else str(sp.constraints),
                      _status_cell(sp), *((sp.result.solver,) if raced else ()),
                      f"{sp.result.objective:.4g}",
                      "-" if mono else f"{sp.result.seconds:.2f}",
                      ("[green]holds[/]" if verdict.holds else "[red]fails[/]") if verdict else "-",
                      _fmt_rho(verdict.robustness if verdict else None))
            solve += sp.result.seconds
            grand_bin += sp.binaries
        grand_solve += solve
        cost = sum(sp.result.objective for sp in vp.subpaths)
        t.add_row("total", "", "", f"{vp.end_step} steps",
                  "-" if mono else str(sum(s.binaries for s in vp.subpaths)),
                  "-" if mono else str(sum(s.constraints for s in vp.subpaths)), "",
                  *(("",) if raced else ()), f"{cost:.4g}", "-" if mono else f"{solve:.2f}", "", "", style="bold")
        console.print(t)
    ok = all(c.ok for c in checks if c.required)
    if mono:
        r = mono.result
        bound = "" if r.bound is None or r.status.value == "optimal" else f", best bound {r.bound:.4g}"
        started = ("" if mono.start_objective is None else
                   f"; started from the composed plan, cost {mono.start_objective:.4g} "
                   f"({mono.start_seconds:.1f} s to compose and complete)")
        console.print(f"monolithic MILP: {mono.binaries} binaries, {mono.constraints} constraints, "
                      f"{r.status.value}, cost {r.objective:.4g}{bound}{started}")
        grand_bin, grand_solve = mono.binaries, r.seconds
    stopped = "" if mono else unproven(plan)
    console.print(f"mission: {plan.steps} steps ({plan.steps * m.dt:g} s), {grand_bin} binaries, "
                  f"solver time {grand_solve:.2f} s, wall time {plan.wall_seconds:.2f} s"
                  + (f"; [yellow]{stopped} of {sum(len(vp.subpaths) for vp in plan.vehicles)} "
                     "sub-tasks stopped at the time limit, not proven optimal[/]"
                     if stopped else ""))
    failed = [c for c in checks if not c.ok and c.required]
    global_checks = [c for c in checks if "/" not in c.name]
    console.print(f"independent monitor: {sum(c.ok for c in checks)}/{len(checks)} checks pass"
                  + ("" if ok else " — [red]FAILED: " + "; ".join(c.name for c in failed) + "[/]"))
    for c in global_checks:
        mark = "[green]✓[/]" if c.ok else "[red]✗[/]" if c.required else "[yellow]⚠[/]"
        console.print(f"  {mark} {c.name}" + (f"  [dim]{c.detail}[/]" if c.detail else ""))


def print_simulation(sim: dict, console: Console, advise: bool = True) -> None:
    """The flown plan, per vehicle: tracking error, tilt, saturation and the monitor's verdict
    on the flown path per sub-task, and whether the plan's margin covers the error. With
    ``advise``, a flown path that fails ends with how to plan one that holds (not said where
    ``--clearance auto`` already ran: it reports its own rounds)."""
    d = sim["disturbances"]
    parts = [f"wind ({', '.join(f'{w:g}' for w in d['wind'])}) m/s" if any(d["wind"]) else "",
             f"gusts {d['gust']:g} m/s" if d["gust"] else "",
             f"mass {d['mass_error']:+g} %" if d["mass_error"] else "",
             f"position noise {d['noise']:g} m" if d["noise"] else ""]
    what = ", ".join(p for p in parts if p) or "no disturbance"
    console.print(f"[bold]simulation[/]: Newton–Euler plant, SE(3) tracking, RK4 at "
                  f"{sim['rate_hz']:g} Hz; {what} (seed {d['seed']})")
    for v in sim["vehicles"]:
        g = v["gains"]
        t = Table(title=f"{v['name']} flown (loops {g['position_rad_s']:.2f} / "
                        f"{g['attitude_rad_s']:.1f} rad/s)", title_justify="left")
        for col in ("sub-task", "mode", "max err m", "inf m", "rms m", "tilt °", "at limit s",
                    "flown", "rho m", "plan rho m", "covered"):
            t.add_column(col, justify="left" if col in ("sub-task", "mode", "flown", "covered")
                         else "right", no_wrap=True)
        for st in v["subtasks"]:
            t.add_row(st["name"], st["mode"], f"{st['max_error']:.4f}", f"{st['max_error_inf']:.4f}",
                      f"{st['rms_error']:.4f}", f"{st['max_tilt_deg']:.1f}",
                      f"{st['saturated_seconds']:.2f}",
                      "[green]holds[/]" if st["verified"] else "[red]fails[/]",
                      _fmt_rho(st["robustness"]), _fmt_rho(st["planned_robustness"]),
                      "[green]yes[/]" if st["covered"] else "[yellow]no[/]")
        t.add_row("total", "", f"{v['max_error']:.4f}", f"{v['max_error_inf']:.4f}",
                  f"{v['rms_error']:.4f}", f"{v['max_tilt_deg']:.1f}",
                  f"{v['saturated_seconds']:.2f}", "", "", "", "", style="bold")
        console.print(t)
    for sep in sim["separation"]:
        a, b = sep["pair"]
        mark = "[green]✓[/]" if sep["ok"] else "[red]✗[/]"
        console.print(f"  {mark} flown {a}-{b}: closest {sep['min']:.4g} m (inf-norm) at "
                      f"t = {sep['t']:.2f} s, required {sep['required']:g} m")
    if sim["exact"]:
        console.print(f"  {', '.join(sim['exact'])}: no nonlinear model; the plan is exact for "
                      f"{'it' if len(sim['exact']) == 1 else 'them'}")
    subs = [st for v in sim["vehicles"] for st in v["subtasks"]]
    console.print(f"flown path: {sum(st['verified'] for st in subs)}/{len(subs)} sub-tasks hold, "
                  f"{sum(st['covered'] for st in subs)}/{len(subs)} covered by their plan's margin")
    if advise and not all(st["verified"] for st in subs):
        console.print("  [dim]hint: the tracking error is more than the plan's margin; "
                      "`mtlc solve MISSION --clearance auto` plans, flies and re-plans with "
                      "margins the flown error fits in (docs/simulation.md)[/]")


def _status_cell(sp) -> str:
    bound, gap = cost_gap(sp)
    if gap is None:
        return sp.result.status.value
    # the absolute gap too: where a long window's effort is all but nil, "gap 100%" is a
    # bound of 0 against a plan of a few thousandths
    above = max((sp.result.objective or 0.0) - bound, 0.0)
    return f"{sp.result.status.value}, gap {gap:.1%} ({above:.2g} above its bound)"


def plan_to_json(plan, checks=None, status: str = "solved", error: str | None = None) -> dict:
    """The result for other programs (schema: docs/json.md)."""
    m = plan.mission

    T = plan.steps
    out = {
        "mission": m.name,
        "status": status,
        "origin": m.origin.to_json() if m.origin is not None else None,
        "error": error,
        "dt": m.dt,
        "workspace": {"min": m.workspace_lo.tolist(), "max": m.workspace_hi.tolist()},
        "min_separation": m.settings.min_separation,
        "regions": {name: r.to_json() for name, r in m.regions.items()},
        "obstacles": list(m.obstacles),
        "exclusive": list(m.exclusive),
        "encoding": plan.encoding,
        "solver": plan.solver,
        "wall_seconds": plan.wall_seconds,
        "unproven": None if plan.monolithic else unproven(plan),
        "monolithic": _monolithic_json(plan.monolithic),
        "checks": [{"name": c.name, "ok": c.ok, "detail": c.detail, "required": c.required}
                   for c in (checks or [])],
        "vehicles": [],
    }
    for rank, vp in enumerate(plan.vehicles, 1):
        v = vp.vehicle
        subtasks = []
        for sp in vp.subpaths:
            bound, gap = cost_gap(sp)
            subtasks.append({
                "name": sp.task.name, "mode": sp.task.mode, "formula": sp.task.text,
                "tree": sp.task.formula.to_json(), "start_step": sp.start_step,
                "end_step": sp.end_step, "status": sp.result.status.value,
                "solver": sp.result.solver,
                "objective": sp.result.objective,
                "bound": bound, "gap": gap, "tolerance": sp.tolerance,
                "solve_seconds": None if plan.monolithic else sp.result.seconds,
                "build_seconds": sp.build_seconds, "binaries": sp.binaries,
                "constraints": sp.constraints, "variables": sp.variables,
                "verified": sp.verdict.holds if sp.verdict else None,
                "robustness": _finite(sp.verdict.robustness) if sp.verdict else None,
                "objective_kind": sp.objective_kind,
                "clearance": sp.clearance,
                "milp_robustness": sp.milp_robustness,
                "spec_robustness": _finite(sp.spec_robustness),
            })
        out["vehicles"].append({"name": v.name, "priority": rank, "kind": v.kind,
                                "state_names": list(next(iter(v.modes.values())).dynamics.state_names),
                                "position_index": list(v.position),
                                "dynamics": {name: _dynamics_json(spec.dynamics)
                                             for name, spec in v.modes.items()},
                                "physics": _physics_json(v),
                                "subtasks": subtasks, "trajectory": _trajectory(m, vp, T)})
    return out


_WRITE_ONE = "write one with `mtlc solve MISSION --json FILE`"


def read_result(path) -> dict:
    """A result document written by :func:`plan_to_json` (``mtlc solve --json``), read back;
    :class:`UsageError` when the file is missing or is not one."""
    import json

    from mtlc.errors import UsageError, missing_file
    from mtlc.schema import problem

    what = f"{path} is not a result file written by `mtlc solve --json`"
    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise missing_file(path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UsageError(f"{what}: {e}", hint=_WRITE_ONE) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("vehicles"), list) or "regions" not in doc:
        raise UsageError(what, hint=_WRITE_ONE)
    found = problem(doc)
    if found is not None:
        raise UsageError(f"{what}: {found}", hint=_WRITE_ONE)
    return doc


def _physics_json(v) -> dict | None:
    """A quadrotor's Newton-Euler parameters (SI) and its modes' tilt limits; None for the
    linear vehicles, which have no nonlinear plant."""
    P = v.physics
    if P is None:
        return None
    return {"mass": P.mass, "inertia": np.asarray(P.inertia).tolist(), "gravity": P.gravity,
            "drag": np.asarray(P.drag).tolist(), "max_thrust": _finite(P.max_thrust),
            "min_thrust": P.min_thrust, "max_torque": [_finite(t) for t in P.max_torque],
            "max_tilt": max(spec.limits["max_tilt"] for spec in v.modes.values())}


def _dynamics_json(model) -> dict:
    """A mode's model in the absolute input ``u`` the trajectory lists: continuous-time
    ``x' = A x + B u + c`` where the mode has one (quadrotor, double integrator), else the
    discrete ``x+ = Ad x + Bd u + cd`` it was given as (``linear``)."""
    if model.A is not None:
        return {"time": "continuous", "A": model.A.tolist(), "B": model.B.tolist(),
                "c": (model.c - model.B @ model.u_trim).tolist()}
    return {"time": "discrete", "Ad": model.Ad.tolist(), "Bd": model.Bd.tolist(),
            "cd": (model.cd - model.Bd @ model.u_trim).tolist()}


def _monolithic_json(info) -> dict | None:
    if info is None:
        return None
    r = info.result
    gap = (None if r.bound is None or r.objective is None else
           max(r.objective - r.bound, 0.0) / max(abs(r.objective), 1e-9))
    return {"status": r.status.value, "objective": r.objective, "bound": r.bound, "gap": gap,
            "solve_seconds": r.seconds, "build_seconds": info.build_seconds,
            "binaries": info.binaries, "constraints": info.constraints,
            "variables": info.variables, "start_objective": info.start_objective,
            "start_seconds": info.start_seconds}


def cost_gap(sp) -> tuple[float | None, float | None]:
    """(best bound, relative gap) of a sub-task's cost when its solve stopped before
    proving the plan optimal (status feasible), else (None, None). The robustness search's
    status is about rho, whose bound it does not carry: None there too."""
    r = sp.result
    if r.status.value != "feasible" or r.bound is None or sp.objective_kind == "robustness":
        return None, None
    obj = r.objective or 0.0
    return r.bound, max(obj - r.bound, 0.0) / max(abs(obj), 1e-9)


def unproven(plan) -> int:
    """How many of the plan's sub-tasks stopped with a plan not proven optimal."""
    return sum(sp.result.status.value == "feasible" for vp in plan.vehicles for sp in vp.subpaths)


def _finite(x):
    return None if x is None or x != x or abs(x) == float("inf") else x


def _trajectory(m, vp, T: int) -> list[dict]:
    rows = []
    if not vp.subpaths:
        return rows
    pos = list(vp.vehicle.position)

    def row(sp, k, u):
        step = sp.start_step + k
        x = sp.states[k]
        return {"step": step, "t": step * m.dt, "position": x[pos].tolist(), "state": x.tolist(),
                "input": u, "mode": sp.task.mode, "subtask": sp.task.name}

    # a step belongs to the sub-task whose input acts over [step, step + 1]
    for sp in vp.subpaths:
        rows += [row(sp, k, sp.inputs[k].tolist()) for k in range(sp.task.horizon)]
    rows.append(row(vp.subpaths[-1], vp.subpaths[-1].task.horizon, None))
    last = rows[-1]
    for step in range(last["step"] + 1, T + 1):  # parked at rest after its last sub-task
        rows.append({**last, "step": step, "t": step * m.dt, "input": None, "subtask": None})
    return rows
