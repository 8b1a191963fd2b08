"""The monitor's word on one sub-path before the Composer accepts it (docs/encoding.md).

:func:`measure` judges a sub-task's states with :mod:`mtlc.monitor` alone; :func:`check_margin`
holds the MILP to what it promised: the robustness it maximized, or the clearance it kept.
A disagreement is a bug in the encoding, reported as an internal error.
"""

from __future__ import annotations

from mtlc import monitor
from mtlc.errors import InternalError
from mtlc.model import F, Op


def measure(problem, states, regions: dict):
    """The formula's verdict on the sub-task's states, and the robustness of the formula
    with the obstacles (what rho measures); ``regions``: monitor.regions_of(mission)."""
    model = problem.vehicle.modes[problem.task.mode].dynamics
    trace = monitor.Trace(states[:, list(model.position)], regions, problem.others)
    spec = problem.task.formula
    for o in problem.mission.obstacles:
        spec = F(Op.AND, spec, F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))))
    return monitor.evaluate(problem.task.formula, trace), monitor.robustness(spec, trace)


def check_margin(problem, kind: str, margin, rho, measured: float, exact: bool,
                 below: float = 0.0) -> None:
    """The MILP's rho and the monitor's robustness must agree: to 1e-6 (the solvers' row
    tolerance) for a robustness solve proven optimal with no gap (``exact``; below, a plan
    may be more robust than its rho says); for the least-effort plan, which is held only to
    rho minus ``below`` (the robustness floor), within that and 1e-6 below rho; a clearance
    is kept."""
    if kind == "clearance":
        ok = measured >= margin - 1e-6
    else:
        ok = measured >= rho - below - 1e-6 and (not exact or measured <= rho + 1e-6)
    if not ok:
        v, task = problem.vehicle, problem.task
        want = f"clearance {margin:g} m" if kind == "clearance" else f"robustness {rho:.6g} m"
        raise InternalError(
            f"the monitor measures robustness {measured:.6g} m for {v.name}/{task.name}, "
            f"but the MILP promised {want}", task.span,
            "this is a bug in mtlc's encoding; please report the mission file",
            source=problem.mission.source)
