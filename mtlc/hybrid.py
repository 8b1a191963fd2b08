"""The hybrid quadrotor model: five linear modes and the transition graph between them.

Each mode is the Newton-Euler model linearized about its own operating point
(:mod:`mtlc.dynamics`) together with the linear bounds that keep the trajectory where that
linearization is honest. The graph (which switches exist, and the guard each needs) is
data: the checker uses it to validate mode sequences, the composer to constrain hand-offs.
"""

from __future__ import annotations

import math

import numpy as np

from mtlc import dynamics as dyn
from mtlc.model import Automaton, ModeSpec

MODE_KINDS = ("takeoff", "land", "hover", "steer", "grasp")
DEG = math.pi / 180

# Default limits per mode for the standard automaton (SI units; docs/dynamics.md says why).
DEFAULT_LIMITS: dict[str, dict] = {
    "hover": dict(max_speed=0.25, max_climb=0.25, max_descent=0.25, max_tilt=5 * DEG,
                  max_rate=30 * DEG),
    "takeoff": dict(max_speed=0.1, max_climb=0.75, max_descent=0.05, max_tilt=5 * DEG,
                    max_rate=30 * DEG, climb_rate=0.5),
    "land": dict(max_speed=0.1, max_climb=0.05, max_descent=0.6, max_tilt=5 * DEG,
                 max_rate=30 * DEG, climb_rate=-0.4),
    "steer": dict(max_speed=0.5, max_climb=0.3, max_descent=0.3, max_tilt=15 * DEG,
                  max_rate=60 * DEG, cruise=(0.0, 0.0)),
    "grasp": dict(max_speed=0.1, max_climb=0.5, max_descent=0.5, max_tilt=5 * DEG,
                  max_rate=30 * DEG),
}

STANDARD_EDGES = frozenset({
    ("takeoff", "takeoff"), ("takeoff", "hover"), ("takeoff", "steer"), ("takeoff", "land"),
    ("hover", "hover"), ("hover", "steer"), ("hover", "land"), ("hover", "grasp"),
    ("steer", "steer"), ("steer", "hover"), ("steer", "land"), ("steer", "grasp"),
    ("grasp", "grasp"), ("grasp", "hover"), ("grasp", "steer"),
    ("land", "takeoff"),
})

# Guards: conditions on the state at the switch, beyond the next mode's own limits.
STANDARD_GUARDS: dict[tuple[str, str], dict] = {
    **{(m, "land"): dict(max_speed=0.1) for m in ("takeoff", "hover", "steer")},
    **{(m, "grasp"): dict(max_speed=0.1, max_vertical_speed=0.1) for m in ("hover", "steer", "grasp")},
    ("land", "takeoff"): dict(max_altitude=0.05, max_speed=0.05, max_vertical_speed=0.05),
    ("takeoff", "steer"): dict(min_altitude=0.3),
    ("takeoff", "hover"): dict(min_altitude=0.3),
}

LANDED = dict(max_altitude=0.0)  # a mission that ends in `land` ends on the floor

# Indices in the reduced quadrotor state (mtlc.dynamics.QUAD_KEEP_STATES).
_Z, _VX, _VY, _VZ, _ROLL, _PITCH, _P, _Q = 2, 3, 4, 5, 6, 7, 8, 9


def _row(n, i, s=1.0):
    r = np.zeros(n); r[i] = s
    return r


def speed_rows(n: int, ix: int, iy: int, s: float) -> list[tuple[np.ndarray, float]]:
    """|(vx, vy)| <= s by the inscribed regular octagon (exact at its 8 vertices)."""
    a = s * math.cos(math.pi / 8)
    rows = []
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        r = np.zeros(n); r[ix], r[iy] = sx, sy
        rows.append((r, a))
    for sx in (1, -1):
        for sy in (1, -1):
            r = np.zeros(n); r[ix], r[iy] = sx, sy
            rows.append((r, math.sqrt(2) * a))
    return rows


def _stack(rows):
    if not rows:
        return np.zeros((0, 0)), np.zeros(0)
    return np.array([r for r, _ in rows]), np.array([h for _, h in rows])


def quadrotor_invariant(limits: dict, trim: dyn.Trim, vz_range: tuple[float, float]):
    """(G, h) with G x <= h for the mode's honest region of the reduced 10-state."""
    n = len(dyn.QUAD_KEEP_STATES)
    rows = speed_rows(n, _VX, _VY, limits["max_speed"])
    rows += [(_row(n, _VZ), vz_range[1]), (_row(n, _VZ, -1), -vz_range[0])]
    for i, full in ((_ROLL, 6), (_PITCH, 7)):
        rows += [(_row(n, i), trim.x[full] + limits["max_tilt"]),
                 (_row(n, i, -1), -(trim.x[full] - limits["max_tilt"]))]
    for i in (_P, _Q):
        rows += [(_row(n, i), limits["max_rate"]), (_row(n, i, -1), limits["max_rate"])]
    return _stack(rows)


def quadrotor_mode(kind: str, P: dyn.QuadrotorParams, limits: dict, dt: float) -> ModeSpec:
    """Build one mode: operating point, affine ZOH model, invariant phases, input bounds."""
    if kind in ("takeoff", "land"):
        trim = dyn.vertical_trim(P, limits.get("climb_rate", 0.0))
    elif kind == "steer":
        vx, vy = limits.get("cruise", (0.0, 0.0))
        trim = dyn.cruise_trim(P, vx, vy)
    else:  # hover, and grasp, which switches between hover, land and take-off dynamics
        trim = dyn.hover_trim(P)
    model = dyn.linearize_quadrotor(P, trim, dt)
    vz = (-limits["max_descent"], limits["max_climb"])
    if kind == "grasp":
        # descend onto the object (land dynamics), grasp instantly, climb back (take off)
        phases = (quadrotor_invariant(limits, trim, (vz[0], 0.0)),
                  quadrotor_invariant(limits, trim, (0.0, vz[1])))
    else:
        phases = (quadrotor_invariant(limits, trim, vz),)
    u_lo = np.array([P.min_thrust, *(-P.max_torque[:2])])
    u_hi = np.array([P.max_thrust, *P.max_torque[:2]])
    return ModeSpec(kind, kind, model, phases, u_lo - model.u_trim, u_hi - model.u_trim,
                    dict(limits, trim_thrust=float(trim.u[0])))


def quadrotor_guard(guard: dict, floor: float):
    n = len(dyn.QUAD_KEEP_STATES)
    rows = []
    if "max_speed" in guard:
        rows += speed_rows(n, _VX, _VY, guard["max_speed"])
    if "max_vertical_speed" in guard:
        s = guard["max_vertical_speed"]
        rows += [(_row(n, _VZ), s), (_row(n, _VZ, -1), s)]
    if "min_altitude" in guard:
        rows.append((_row(n, _Z, -1), -(floor + guard["min_altitude"])))
    if "max_altitude" in guard:
        rows.append((_row(n, _Z), floor + guard["max_altitude"]))
    return _stack(rows) if rows else (np.zeros((0, n)), np.zeros(0))


def quadrotor_automaton(name: str, edges, guards: dict, floor: float) -> Automaton:
    return Automaton(
        name=name,
        modes=MODE_KINDS,
        edges=frozenset(edges),
        guards={k: quadrotor_guard(g, floor) for k, g in guards.items()},
        initial_ground=("takeoff",),
        initial_air=("hover", "steer", "land", "grasp"),
        final={"land": quadrotor_guard(LANDED, floor)},
    )


def linear_mode(model: dyn.AffineModel, state_rows, du_lo, du_hi, limits: dict) -> ModeSpec:
    n = model.n
    G, h = _stack(state_rows) if state_rows else (np.zeros((0, n)), np.zeros(0))
    return ModeSpec("move", "move", model, ((G, h),), np.asarray(du_lo, float),
                    np.asarray(du_hi, float), limits)


def single_mode_automaton() -> Automaton:
    return Automaton("single", ("move",), frozenset({("move", "move")}), {}, ("move",), ("move",))
