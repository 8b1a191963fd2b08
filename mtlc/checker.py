"""The checker: one pass over the AST that resolves names, converts units and validates the
mission, reporting every problem it finds (not just the first), each at its source span.

Input: :class:`mtlc.ast.MissionFile`. Output: a :class:`mtlc.model.Mission`, or a
:class:`CheckError` holding all diagnostics.
"""

from __future__ import annotations

import math

import numpy as np

from mtlc import ast
from mtlc import dynamics as dyn
from mtlc import hybrid
from mtlc.errors import CheckError, Diagnostic, Source, Span
from mtlc.geometry import Polytope, Region
from mtlc.geo import Origin, origin_problem
from mtlc.model import F, Formula, Mission, Op, Settings, SubTask, Vehicle

MAX_COORD = 1e5  # metres; beyond this big-M constants make the MILP numerically unsafe
MIN_DT = 1e-3  # seconds
MAX_STEPS = 5000  # per sub-task
MAX_DEPTH = 60  # formula nesting

# dimension -> accepted units and their factor to SI; a missing unit means SI.
UNITS = {
    "length": {"m": 1.0},
    "speed": {"m/s": 1.0},
    "accel": {"m/s^2": 1.0},
    "angle": {"deg": math.pi / 180, "rad": 1.0},
    "rate": {"deg/s": math.pi / 180, "rad/s": 1.0},
    "mass": {"kg": 1.0},
    "inertia": {"kg*m^2": 1.0},
    "force": {"N": 1.0},
    "torque": {"N*m": 1.0},
    "seconds": {"s": 1.0},
    "number": {},
}

SETTINGS = {"horizon": "duration", "solver": {"cbc", "highs", "scip", "race"}, "time_limit": "seconds",
            "gap": "number", "threads": "number", "big_m": "length", "epsilon": "length",
            "encoding": {"fast", "paper"}, "min_separation": "length", "weights": "vector",
            "objective": {"effort", "robustness"}, "clearance": "length",
            "segments": {"safe", "samples"}}
QUAD_PARAMS = {"automaton": {"standard"}, "mass": "mass", "inertia": "inertia", "gravity": "accel",
               "drag": "number", "max_thrust": "force", "min_thrust": "force",
               "max_torque": "torque"}
MODE_PARAMS = {"max_speed": "speed", "max_climb": "speed", "max_descent": "speed",
               "max_tilt": "angle", "max_rate": "rate", "climb_rate": "speed", "cruise": "speed"}
GUARD_PARAMS = {"max_speed": "speed", "max_vertical_speed": "speed", "min_altitude": "length",
                "max_altitude": "length"}
DI_PARAMS = {"dims": "number", "max_accel": "accel", "max_speed": "speed"}
LINEAR_PARAMS = {"A": "matrix", "B": "matrix", "position": "vector", "max_input": "vector",
                 "min_state": "vector", "max_state": "vector"}
VEHICLE_PARAMS = {"start": "length", "velocity": "speed", "state": "vector"}
MODEL_KINDS = ("quadrotor", "double_integrator", "linear")
# the mode parameters that set a mode's operating point, and the modes that have one
OPERATING_POINTS = {"climb_rate": ("takeoff", "land"), "cruise": ("steer",)}


class Checker:
    def __init__(self, tree: ast.MissionFile, source: Source | None = None):
        self.tree = tree
        self.source = source
        self.diags: list[Diagnostic] = []
        self.dt: float | None = None
        self.dim = 3
        self.ws_lo = self.ws_hi = None
        self.regions: dict[str, Region] = {}
        self.models: dict[str, dict] = {}
        self.first: dict[tuple[str, str, str], Span] = {}  # (what, scope, name) -> its span

    # ------------------------------------------------------------ reporting
    def error(self, message: str, span: Span | None, hint: str) -> None:
        """Report ``message`` at ``span``. The hint is required: every error says what to
        write instead (docs/cli.md, "Errors")."""
        self.diags.append(Diagnostic(message, span if span and span.line else None, hint))

    def defined_twice(self, what: str, name: str, span: Span, scope: str = "") -> None:
        first = self.first[(what, scope, name)]
        self.error(f"{what} `{name}` is defined twice" + (f" in {scope}" if scope else ""),
                   span, f"the first is on line {first.line}; rename one of them")

    # ------------------------------------------------------------ values
    def quantity(self, p: ast.Param | ast.Quantity, dim: str, what: str):
        """A scalar in SI units, or None after reporting why not."""
        v = p.value if isinstance(p, ast.Param) else p
        if not isinstance(v, ast.Quantity):
            self.error(f"`{what}` takes a single number", v.span,
                       f"write e.g. `{what} 1`, with a unit where it has one")
            return None
        return self._scale(v.value, v.unit, dim, what, v.span)

    def _scale(self, value, unit, dim, what, span):
        units = UNITS[dim]
        if unit is None:
            return value
        if unit not in units:
            ok = ", ".join(f"`{u}`" for u in units) or "no unit"
            self.error(f"`{what}` does not take the unit `{unit}`", span, f"use {ok}")
            return None
        return value * units[unit]

    def vector(self, p: ast.Param, dim: str, what: str, length: int | None = None,
               allow_inf: bool = False, why: str | None = None):
        """The components in SI units, or None after reporting why not. ``inf`` is a
        component only where ``allow_inf`` (a bound that may be absent); ``why``: the hint
        when the length is wrong (where the length comes from)."""
        v = p.value
        if isinstance(v, ast.Quantity):
            items, unit = (v.value,), v.unit
        elif isinstance(v, ast.Vector):
            items, unit = v.items, v.unit
        else:
            self.error(f"`{what}` takes a vector such as `(1, 2, 3)`", v.span,
                       "write its components in parentheses, separated by commas")
            return None
        if length is not None and len(items) != length:
            self.error(f"`{what}` needs {length} components, got {len(items)}", v.span, why)
            return None
        if not allow_inf and not all(np.isfinite(items)):
            self.error(f"`{what}` takes finite numbers", v.span,
                       "`inf` is allowed in `max_input`, `min_state` and `max_state` only")
            return None
        scale = self._scale(1.0, unit, dim, what, v.span) if dim != "vector" else 1.0
        if scale is None:
            return None
        return np.array(items, float) * scale

    def params(self, params, allowed: dict, context: str) -> dict:
        """Validate a parameter list against ``allowed``; returns name -> Param."""
        seen: dict[str, ast.Param] = {}
        for p in params:
            if p.name not in allowed:
                known = ", ".join(f"`{k}`" for k in allowed)
                self.error(f"unknown parameter `{p.name}` in {context}", p.span, f"known: {known}")
                continue
            if p.name in seen:
                self.error(f"`{p.name}` is given twice in {context}", p.span,
                           f"the first is on line {seen[p.name].span.line}; keep one")
                continue
            spec = allowed[p.name]
            if isinstance(spec, set):
                if not isinstance(p.value, ast.Ident) or p.value.name not in spec:
                    opts = ", ".join(f"`{s}`" for s in sorted(spec))
                    self.error(f"`{p.name}` must be one of {opts}", p.value.span,
                               f"write e.g. `{p.name} {sorted(spec)[0]}`")
                    continue
            seen[p.name] = p
        return seen

    def steps(self, value: float, unit: str | None, span, what: str) -> int | None:
        if unit is None:
            self.error(f"{what} needs a unit", span, "write seconds (`5 s`) or steps (`25 steps`)")
            return None
        if unit in ("step", "steps"):
            k = value
        elif unit == "s":
            k = value / self.dt if self.dt else None
            if k is None:
                return None
        else:
            self.error(f"{what} must be in seconds or steps, not `{unit}`", span,
                       "write seconds (`5 s`) or steps (`25 steps`)")
            return None
        if value < 0:
            self.error(f"{what} is negative", span,
                       "times count from the start of the sub-task (or of the operator): "
                       "use 0 or more")
            return None
        if abs(k - round(k)) > 1e-6 * max(1.0, abs(k)):
            self.error(f"{what} {value:g} {unit} is not a whole number of time steps",
                       span, f"the time step is {self.dt:g} s; use a multiple of it")
            return None
        return int(round(k))

    # ------------------------------------------------------------ the pass
    def run(self) -> Mission:
        decls = self.tree.decls
        single = {}
        for d in decls:
            key = type(d)
            if key in (ast.MissionName, ast.Workspace, ast.Timestep, ast.Origin, ast.Settings):
                if key in single:
                    word = {ast.MissionName: "mission", ast.Workspace: "workspace",
                            ast.Timestep: "timestep", ast.Origin: "origin",
                            ast.Settings: "settings"}[key]
                    self.error(f"`{word}` is declared twice", d.span,
                               f"the first is on line {single[key].span.line}")
                else:
                    single[key] = d
        name = single[ast.MissionName].name if ast.MissionName in single else "mission"
        self.check_timestep(single.get(ast.Timestep))
        self.check_workspace(single.get(ast.Workspace))
        origin = self.check_origin(single.get(ast.Origin))
        settings = self.check_settings(single.get(ast.Settings))
        for d in decls:
            if isinstance(d, ast.RegionDecl):
                self.check_region(d)
        obstacles = self.region_names(decls, ast.ObstacleDecl, "obstacle")
        exclusive = self.region_names(decls, ast.ExclusiveDecl, "exclusive")
        for d in decls:
            if isinstance(d, ast.ModelDecl):
                self.check_model(d)
        vdecls = [d for d in decls if isinstance(d, ast.VehicleDecl)]
        order = self.check_priority(decls, vdecls)
        vehicles = []
        for rank, vd in enumerate(order):
            v = self.check_vehicle(vd, [o.name for o in order[:rank]],
                                   [o.name for o in order[rank + 1:]], settings)
            if v is not None:
                vehicles.append(v)
        if not vdecls and not self.diags:
            self.error("the mission declares no vehicle", None,
                       "add `vehicle NAME : MODEL { start (x, y, z) task ... }`")
        if self.diags:
            # in the order of the file, as the reader meets them (the passes run by kind:
            # regions and obstacle lists before the vehicles that use them); what has no
            # place in it (a missing `timestep`) first
            diags = sorted(self.diags, key=lambda d: (d.span.line, d.span.column)
                           if d.span else (0, 0))
            raise CheckError(diags[0].message, diagnostics=diags, source=self.source)
        return Mission(name, self.dt, self.ws_lo, self.ws_hi, self.regions, obstacles, exclusive,
                       tuple(vehicles), settings, self.source, origin=origin)

    def check_origin(self, d: ast.Origin | None) -> Origin | None:
        if d is None:
            return None
        parts = (d.lat, d.lon, d.alt)
        ok = True
        for q, unit, what in zip(parts, ("deg", "deg", "m"), ("latitude", "longitude", "altitude")):
            if q.unit not in (None, unit):
                self.error(f"the origin's {what} takes {unit}, not {q.unit}", q.span,
                           "write `origin LAT, LON, ALT` in degrees, degrees and metres")
                ok = False
        if not ok:
            return None
        problem = origin_problem(*(q.value for q in parts))
        if problem is not None:
            self.error(problem[1], parts[problem[0]].span,
                       "write `origin LAT, LON, ALT`: latitude, longitude in degrees "
                       "(WGS-84), the ground's altitude in metres")
            return None
        return Origin(*(q.value for q in parts))

    def check_timestep(self, d: ast.Timestep | None):
        if d is None:
            self.error("the mission has no `timestep`", None, "add e.g. `timestep 0.2 s` (5 Hz)")
            self.dt = 0.2
            return
        q = d.value
        if q.unit == "Hz":
            if q.value <= 0:
                self.error("the rate must be positive", q.span,
                           "write e.g. `timestep 5 Hz` or `timestep 0.2 s`")
                return
            self.dt = 1.0 / q.value
        elif q.unit == "s":
            self.dt = q.value
        else:
            self.error("`timestep` takes seconds (`0.2 s`) or a rate (`5 Hz`)", q.span,
                       f"write `timestep {q.value:g} s` or `timestep {q.value:g} Hz`")
            return
        if self.dt <= 0:
            self.error("the time step must be positive", q.span,
                       "write e.g. `timestep 0.2 s` (5 Hz)")
            self.dt = None
        elif self.dt < MIN_DT:
            self.error(f"a time step of {self.dt:g} s is too small to plan with", q.span,
                       f"use at least {MIN_DT:g} s; sub-tasks of a few seconds would need "
                       f"{int(5 / self.dt)} steps each")
            self.dt = None

    def check_workspace(self, d: ast.Workspace | None):
        if d is None:
            self.error("the mission has no `workspace`", None,
                       "add e.g. `workspace [0, 10] x [0, 10] x [0, 3]`")
            self.ws_lo, self.ws_hi = np.zeros(3), np.full(3, 10.0)
            return
        if len(d.ranges) not in (2, 3):
            self.error(f"the workspace must be 2-D or 3-D, not {len(d.ranges)}-D", d.span,
                       "write `workspace [x0, x1] x [y0, y1]` or add `x [z0, z1]`")
        self.dim = min(max(len(d.ranges), 2), 3)
        lo, hi = [], []
        for r in d.ranges[:self.dim]:
            self.check_range(r, "the workspace")
            lo.append(r.lo); hi.append(r.hi)
        while len(lo) < self.dim:  # an axis it lacks holds everything: one error, not one per region
            lo.append(-MAX_COORD); hi.append(MAX_COORD)
        self.ws_lo, self.ws_hi = np.array(lo), np.array(hi)

    def check_range(self, r: ast.Range, what: str) -> bool:
        ok = True
        if max(abs(r.lo), abs(r.hi)) > MAX_COORD:
            self.error(f"coordinate {max(abs(r.lo), abs(r.hi)):g} m in {what} is too large",
                       r.span, f"keep coordinates within ±{MAX_COORD:g} m: big-M constants "
                       "grow with them and the MILP loses precision")
            ok = False
        if r.lo > r.hi:
            self.error(f"empty range in {what}: {r.lo:g} > {r.hi:g}", r.span,
                       f"write the lower end first: [{r.hi:g}, {r.lo:g}]")
            ok = False
        elif r.lo == r.hi:
            self.error(f"degenerate range in {what}: [{r.lo:g}, {r.hi:g}] has no width", r.span,
                       "a region needs an interior: give the range some width (a vehicle "
                       "never sits exactly on a plane)")
            ok = False
        return ok

    def check_settings(self, d: ast.Settings | None) -> Settings:
        if d is None:
            return Settings()
        ps = self.params(d.params, SETTINGS, "settings")
        kw = {}
        if "horizon" in ps:
            q = ps["horizon"].value
            if isinstance(q, ast.Quantity):
                k = self.steps(q.value, q.unit, q.span, "the horizon")
                if k is not None:
                    kw["horizon"] = k
        for key in ("solver", "encoding", "objective", "segments"):
            if key in ps:
                kw[key] = ps[key].value.name
        for key, dim in (("time_limit", "seconds"), ("gap", "number"), ("big_m", "length"),
                         ("epsilon", "length"), ("min_separation", "length"), ("clearance", "length"),
                         ("threads", "number")):
            if key in ps:
                v = self.quantity(ps[key], dim, key)
                if v is not None:
                    if v < 0 or (key in ("time_limit", "big_m", "epsilon", "threads") and v <= 0):
                        self.error(f"`{key}` must be positive", ps[key].value.span,
                                   f"remove `{key}` for its default (docs/language.md)"
                                   if key != "min_separation" else
                                   "remove `min_separation` to let vehicles pass at any distance")
                    else:
                        kw[key] = int(v) if key == "threads" else v
        if "weights" in ps:
            w = self.vector(ps["weights"], "vector", "weights")
            if w is not None:
                kw["weights"] = tuple(w)
        return Settings(**kw)

    # ------------------------------------------------------------ regions
    def check_region(self, d: ast.RegionDecl):
        if d.name in self.regions:
            self.defined_twice("region", d.name, d.name_span)
            return
        self.first[("region", "", d.name)] = d.name_span
        region = self.region_expr(d.expr)
        if region is None:
            self.regions[d.name] = Region((), ("empty",))
            return
        ws = Polytope.box(self.ws_lo, self.ws_hi)
        simple = region.simplified(ws)
        if not simple.pieces:
            self.error(f"region `{d.name}` is empty or lies outside the workspace", d.expr.span,
                       f"the workspace is {_box_text(self.ws_lo, self.ws_hi)}")
        self.regions[d.name] = simple

    def region_expr(self, e) -> Region | None:
        ws = Polytope.box(self.ws_lo, self.ws_hi)
        if isinstance(e, ast.Box):
            if len(e.ranges) > self.dim or len(e.ranges) < 2:
                self.error(f"a box in a {self.dim}-D workspace takes "
                           + ("2 or 3 ranges" if self.dim == 3 else "2 ranges")
                           + f", not {len(e.ranges)}", e.span,
                           "write `box [x0, x1] x [y0, y1]`"
                           + (" (all altitudes) or add `x [z0, z1]`" if self.dim == 3 else ""))
                return None
            if not all(self.check_range(r, "the box") for r in e.ranges):
                return None
            lo = [r.lo for r in e.ranges] + [-np.inf] * (self.dim - len(e.ranges))
            hi = [r.hi for r in e.ranges] + [np.inf] * (self.dim - len(e.ranges))
            return Region.convex(Polytope.box(lo, hi))
        if isinstance(e, ast.Polytope):
            rows, rhs = [], []
            for h in e.halfspaces:
                row, b, ok = self.halfspace(h)
                if ok:
                    rows.append(row); rhs.append(b)
            if len(rows) != len(e.halfspaces):
                return None
            P = Polytope.from_halfspaces(rows, rhs)
            r, _ = P.chebyshev(ws)
            if r == -np.inf or r < -1e-9:
                self.error("this polytope is empty inside the workspace", e.span,
                           "check the direction of each `<=` / `>=`")
                return None
            if r <= 1e-7:
                self.error("this polytope is degenerate (it has no interior)", e.span,
                           "its halfspaces meet in a plane or a point; loosen one of them")
                return None
            return Region.convex(P)
        if isinstance(e, ast.RegionRef):
            if e.name not in self.regions:
                self.error(f"undefined region `{e.name}`", e.span,
                           "regions must be defined before they are used")
                return None
            return self.regions[e.name]
        if isinstance(e, ast.Band):
            base = self.region_expr(e.base)
            if self.dim != 3:
                self.error("`at altitude` needs a 3-D workspace", e.span,
                           "add an altitude range to the workspace: `x [0, 3]`")
                return None
            if base is None or not self.check_range(e.altitude, "the altitude band"):
                return None
            band = Polytope.box([-np.inf, -np.inf, e.altitude.lo], [np.inf, np.inf, e.altitude.hi])
            return base.intersect(band)
        if isinstance(e, (ast.Union_, ast.Difference)):
            a, b = self.region_expr(e.left), self.region_expr(e.right)
            if a is None or b is None:
                return None
            return a.union(b) if isinstance(e, ast.Union_) else a.difference(b)
        raise AssertionError(f"unknown region expression {type(e).__name__}")

    def halfspace(self, h: ast.Halfspace):
        row = np.zeros(self.dim)
        const = 0.0
        ok = True
        for sign, side in ((1.0, h.lhs), (-1.0, h.rhs)):
            for coef, coord in side:
                if abs(coef) > MAX_COORD:
                    self.error(f"coefficient {coef:g} is too large", h.span,
                               f"keep coefficients within ±{MAX_COORD:g}; scale the "
                               "halfspace down")
                    ok = False
                if coord is None:
                    const += sign * coef
                else:
                    i = "xyz".index(coord)
                    if i >= self.dim:
                        self.error(f"`{coord}` is not a coordinate of a {self.dim}-D workspace",
                                   h.span, "use x and y; give the workspace an altitude "
                                   "range for z")
                        ok = False
                        continue
                    row[i] += sign * coef
        # row . p + const (op) 0
        if h.op == ">=":
            row, const = -row, -const
        if ok and not np.any(row):
            self.error("this halfspace does not mention x, y or z", h.span,
                       "write it as e.g. `x + 2 y <= 3`")
            ok = False
        return row, -const, ok

    def region_names(self, decls, cls, word) -> tuple[str, ...]:
        names = []
        for d in decls:
            if isinstance(d, cls):
                for n in d.names:
                    if n.name not in self.regions:
                        self.error(f"`{word}` names undefined region `{n.name}`", n.span,
                                   _suggest(n.name, self.regions))
                    elif n.name not in names:
                        names.append(n.name)
        return tuple(names)

    # ------------------------------------------------------------ models
    def check_model(self, d: ast.ModelDecl):
        if d.name in self.models:
            self.defined_twice("model", d.name, d.name_span)
            return
        self.first[("model", "", d.name)] = d.name_span
        kind = d.kind.name
        if kind not in MODEL_KINDS:
            self.error(f"unknown model kind `{kind}`", d.kind.span,
                       "use " + ", ".join(f"`{k}`" for k in MODEL_KINDS))
            self.models[d.name] = None
            return
        builder = {"quadrotor": self.quadrotor_model, "double_integrator": self.di_model,
                   "linear": self.linear_model}[kind]
        self.models[d.name] = builder(d)

    def quadrotor_model(self, d: ast.ModelDecl):
        if self.dim != 3:
            self.error(f"a quadrotor flies in 3-D, but the workspace is {self.dim}-D", d.kind.span,
                       "give the workspace an altitude range, or use `double_integrator`")
            return None
        ps = self.params(d.params, QUAD_PARAMS, f"quadrotor model `{d.name}`")
        ok = True
        mass = self.quantity(ps["mass"], "mass", "mass") if "mass" in ps else 0.5
        if mass is None or mass <= 0:
            if mass is not None:
                self.error(f"mass must be positive, got {mass:g} kg", ps["mass"].value.span,
                           "the vehicle's take-off mass, e.g. `mass 0.5 kg`")
            ok = False
        inertia = np.diag([0.0023, 0.0023, 0.004])
        if "inertia" in ps:
            inertia = self.inertia(ps["inertia"])
            ok = ok and inertia is not None
        gravity = self.quantity(ps["gravity"], "accel", "gravity") if "gravity" in ps else 9.81
        if gravity is None or gravity <= 0:
            if gravity is not None:
                self.error("gravity must be positive", ps["gravity"].value.span,
                           "it is the magnitude of g, pointing down: `gravity 9.81 m/s^2`")
            ok = False
        drag = np.zeros(3)
        if "drag" in ps:
            drag = self.vector(ps["drag"], "number", "drag")
            if drag is not None and len(drag) == 1:
                drag = np.full(3, drag[0])
            if drag is None or len(drag) != 3 or np.any(drag < 0):
                self.error("drag takes one or three non-negative coefficients (N per m/s)",
                           ps["drag"].value.span, "write `drag 0.1` or `drag (0.1, 0.1, 0.2)`")
                ok = False
        weight = (mass or 0.5) * (gravity or 9.81)
        max_thrust = self.quantity(ps["max_thrust"], "force", "max_thrust") if "max_thrust" in ps else 2.0 * weight
        min_thrust = self.quantity(ps["min_thrust"], "force", "min_thrust") if "min_thrust" in ps else 0.0
        torque = np.full(3, 0.1)
        if "max_torque" in ps:
            t = self.vector(ps["max_torque"], "torque", "max_torque")
            if t is not None:
                torque = np.full(3, t[0]) if len(t) == 1 else t
                if len(torque) != 3 or np.any(torque <= 0):
                    self.error("max_torque takes one or three positive values",
                               ps["max_torque"].value.span,
                               "write `max_torque 0.1 N*m` or `max_torque (0.1, 0.1, 0.05) N*m`")
                    ok = False
        if max_thrust is None or min_thrust is None:
            ok = False
        elif ok and min_thrust > max_thrust:  # (a bad mass or gravity: reported already)
            spans = [ps[k].value.span for k in ("min_thrust", "max_thrust") if k in ps]
            self.error(f"min_thrust {min_thrust:g} N is above max_thrust {max_thrust:g} N",
                       spans[0] if spans else d.name_span,
                       "the rotors' thrust ranges from min_thrust up to max_thrust"
                       + ("" if "max_thrust" in ps else
                          f" (2 m g = {max_thrust:g} N when not written)"))
            ok = False
        if not ok:
            return None
        P = dyn.QuadrotorParams(mass, inertia, gravity, drag, max_thrust, min_thrust, torque)
        limits = {k: dict(v) for k, v in hybrid.DEFAULT_LIMITS.items()}
        mode_spans = {}
        written = {}  # (mode, parameter) -> where it is written
        for mb in d.modes:
            if mb.name in mode_spans:
                self.error(f"mode `{mb.name}` is configured twice in model `{d.name}`", mb.span,
                           f"the first is on line {mode_spans[mb.name].line}; merge the two")
                continue
            if mb.name not in hybrid.MODE_KINDS:
                self.error(f"unknown mode `{mb.name}`", mb.span,
                           "the quadrotor modes are " + ", ".join(hybrid.MODE_KINDS))
                continue
            mps = self.params(mb.params, MODE_PARAMS, f"mode `{mb.name}`")
            mode_spans[mb.name] = mb.span
            for k, p in mps.items():
                owners = OPERATING_POINTS.get(k)
                if owners is not None and mb.name not in owners:
                    self.error(f"`{k}` sets the operating point of {' and '.join(owners)} "
                               f"only, not of {mb.name}", p.span,
                               f"remove it from mode {mb.name}: " + (
                                   "only steer is linearized about a cruise" if k == "cruise"
                                   else "only take-off and land are linearized about a climb"))
                    continue
                if k == "cruise":
                    v = self.vector(p, "speed", "cruise", 2)
                    if v is not None:
                        limits[mb.name]["cruise"] = tuple(v)
                        written[(mb.name, k)] = p.value.span
                    continue
                v = self.quantity(p, MODE_PARAMS[k], k)
                if v is None:
                    continue
                if k != "climb_rate" and v < 0:
                    self.error(f"`{k}` must not be negative", p.value.span,
                               f"a limit is a magnitude; write `{k} {abs(v):g}`")
                    continue
                if k == "max_tilt" and v >= np.pi / 2 - 1e-9:
                    self.error("`max_tilt` must be below 90 deg: tilted that far, the rotors "
                               "hold no height at all", p.value.span,
                               "the modes are linearized about hover, accurate to a few "
                               "degrees of tilt (docs/dynamics.md); steer's default is 15 deg")
                    continue
                limits[mb.name][k] = v
                written[(mb.name, k)] = p.value.span
        if not self.operating_points(limits, written):
            return None
        edges = set(hybrid.STANDARD_EDGES)
        for e in d.edges:
            bad = [n for n in (e.source, e.target) if n.name not in hybrid.MODE_KINDS]
            for n in bad:
                self.error(f"unknown mode `{n.name}` in edge", n.span,
                           "the quadrotor modes are " + ", ".join(hybrid.MODE_KINDS))
            if not bad:
                (edges.discard if e.remove else edges.add)((e.source.name, e.target.name))
        guards = {k: dict(v) for k, v in hybrid.STANDARD_GUARDS.items()}
        for g in d.guards:
            gps = self.params(g.params, GUARD_PARAMS, f"guard `{g.source.name} -> {g.target.name}`")
            key = (g.source.name, g.target.name)
            if key not in edges:
                self.error(f"guard on `{key[0]} -> {key[1]}`, which is not an edge of the model",
                           g.span, "add it with `edge` first")
                continue
            guards[key] = {k: self.quantity(p, GUARD_PARAMS[k], k) for k, p in gps.items()}
        floor = float(self.ws_lo[2]) if self.dim == 3 else 0.0
        modes = {}
        for kind in hybrid.MODE_KINDS:
            spec = hybrid.quadrotor_mode(kind, P, limits[kind], self.dt or 0.2)
            trim = spec.limits["trim_thrust"]
            if trim > max_thrust or trim < min_thrust:
                span = ps["max_thrust"].value.span if "max_thrust" in ps else (
                    ps["mass"].value.span if "mass" in ps else d.name_span)
                self.error(f"the {kind} mode needs {trim:.3g} N of thrust to stay level, outside "
                           f"[{min_thrust:g}, {max_thrust:g}] N", span,
                           "raise max_thrust, or lower the mass or the drag")
                return None
            modes[kind] = spec
        automaton = hybrid.quadrotor_automaton("standard", edges, guards, floor)
        return dict(kind="quadrotor", modes=modes, automaton=automaton, params=P)

    def inertia(self, p: ast.Param):
        v = p.value
        if isinstance(v, ast.Vector) and len(v.items) == 3:
            J = np.diag(v.items)
        elif isinstance(v, ast.Matrix) and len(v.rows) == 3 and all(len(r) == 3 for r in v.rows):
            J = np.array(v.rows, float)
        else:
            self.error("inertia takes a diagonal `(Jxx, Jyy, Jzz)` or a 3x3 matrix", v.span,
                       "write e.g. `inertia (0.0023, 0.0023, 0.004) kg*m^2`")
            return None
        if not np.allclose(J, J.T, atol=1e-12):
            self.error("the inertia matrix is not symmetric", v.span,
                       "an inertia tensor has J[i][j] = J[j][i]; check the off-diagonal entries")
            return None
        if np.min(np.linalg.eigvalsh(J)) <= 0:
            self.error("the inertia matrix is not positive definite", v.span,
                       "every principal moment of inertia must be > 0")
            return None
        return J

    def di_model(self, d: ast.ModelDecl):
        ps = self.params(d.params, DI_PARAMS, f"double integrator `{d.name}`")
        self.no_modes(d)
        dims = int(self.quantity(ps["dims"], "number", "dims") or 0) if "dims" in ps else self.dim
        if dims != self.dim:
            self.error(f"a {dims}-D vehicle cannot fly in a {self.dim}-D workspace",
                       ps["dims"].value.span if "dims" in ps else d.name_span,
                       f"remove `dims`: the model takes the workspace's {self.dim} axes")
            return None
        acc = self.quantity(ps["max_accel"], "accel", "max_accel") if "max_accel" in ps else 0.5
        spd = self.quantity(ps["max_speed"], "speed", "max_speed") if "max_speed" in ps else 1.0
        if acc is None or spd is None or acc <= 0 or spd <= 0:
            if acc is not None and spd is not None:
                self.error("max_accel and max_speed must be positive", d.name_span,
                           "write e.g. `max_accel 0.5 m/s^2  max_speed 1 m/s`")
            return None
        model = dyn.double_integrator(dims, self.dt or 0.2)
        n = model.n
        rows = []
        for i in range(dims, 2 * dims):
            rows += [(hybrid._row(n, i), spd), (hybrid._row(n, i, -1), spd)]
        mode = hybrid.linear_mode(model, rows, -np.full(dims, acc), np.full(dims, acc),
                                  dict(max_accel=acc, max_speed=spd))
        return dict(kind="double_integrator", modes={"move": mode},
                    automaton=hybrid.single_mode_automaton())

    def linear_model(self, d: ast.ModelDecl):
        ps = self.params(d.params, LINEAR_PARAMS, f"linear model `{d.name}`")
        self.no_modes(d)
        mats = {}
        for k in ("A", "B"):
            if k not in ps:
                self.error(f"linear model `{d.name}` needs `{k}`", d.name_span,
                           "a linear model is x+ = A x + B u: give `A [[..], ..]` and "
                           "`B [[..], ..]` (docs/language.md)")
                return None
            v = ps[k].value
            if not isinstance(v, ast.Matrix) or len({len(r) for r in v.rows}) != 1:
                self.error(f"`{k}` must be a matrix `[[..], [..]]` with rows of equal length",
                           v.span, "write one bracketed row per state, e.g. `[[1, 0.2], [0, 1]]`")
                return None
            mats[k] = np.array(v.rows, float)
        A, B = mats["A"], mats["B"]
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n:
            self.error(f"A is {A.shape[0]}x{A.shape[1]} and B is {B.shape[0]}x{B.shape[1]}: "
                       "A must be square with as many rows as B", ps["B"].value.span,
                       "A is n x n for n states; B is n x m for m inputs")
            return None
        pos = tuple(range(self.dim))
        if "position" in ps:
            pv = self.vector(ps["position"], "vector", "position", self.dim)
            if pv is None:
                return None
            pos = tuple(int(i) for i in pv)
            if any(i < 0 or i >= n for i in pos):
                self.error(f"position indices must be between 0 and {n - 1}",
                           ps["position"].value.span,
                           f"they name the states that are x{', y' if self.dim > 1 else ''}"
                           f"{', z' if self.dim == 3 else ''}, counted from 0")
                return None
        elif n < self.dim:
            self.error(f"the model has {n} states, fewer than the workspace's {self.dim} axes",
                       d.name_span, "its position needs one state per axis; add states to A "
                       "and B, or use a smaller workspace")
            return None
        umax = np.full(B.shape[1], np.inf)
        if "max_input" in ps:
            umax = self.vector(ps["max_input"], "vector", "max_input", B.shape[1], allow_inf=True)
            if umax is None:
                return None
            if np.any(umax <= 0):
                self.error("`max_input` must be positive", ps["max_input"].value.span,
                           "it bounds |u_j| on both sides; `inf` leaves an input unbounded")
                return None
        bounds = self.state_bounds(ps, n)
        if bounds is None:
            return None
        lo, hi = bounds
        rows = [(hybrid._row(n, i), hi[i]) for i in range(n) if np.isfinite(hi[i])]
        rows += [(hybrid._row(n, i, -1), -lo[i]) for i in range(n) if np.isfinite(lo[i])]
        limits = dict(max_input=tuple(umax), min_state=tuple(lo), max_state=tuple(hi))
        model = dyn.discrete_linear(A, B, pos)
        mode = hybrid.linear_mode(model, rows, -umax, umax, limits)
        return dict(kind="linear", modes={"move": mode}, automaton=hybrid.single_mode_automaton(),
                    state_bounds=(lo, hi, ps.get("min_state"), ps.get("max_state")))

    def state_bounds(self, ps: dict, n: int):
        """(lo, hi) per state from `min_state` / `max_state` (unbounded where absent or
        `inf`), or None after reporting why not."""
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        for key, into in (("min_state", lo), ("max_state", hi)):
            if key in ps:
                v = self.vector(ps[key], "vector", key, n, allow_inf=True)
                if v is None:
                    return None
                into[:] = v
        bad = [i for i in range(n) if lo[i] > hi[i]]
        if bad:
            i = bad[0]
            self.error(f"state {i} has min_state {lo[i]:g} above its max_state {hi[i]:g}",
                       ps["max_state"].value.span,
                       "check the order of the components; `inf` / `-inf` leave a side open")
            return None
        return lo, hi

    def no_modes(self, d: ast.ModelDecl):
        for x in (*d.modes, *d.edges, *d.guards):
            self.error(f"a `{d.kind.name}` model has the single mode `move`; it takes no "
                       "mode, edge or guard blocks", x.span,
                       "remove the block; bounds go in `max_accel`/`max_speed` or, for "
                       "`linear`, `max_input` and `min_state`/`max_state`")

    # ------------------------------------------------------------ vehicles
    def check_priority(self, decls, vdecls):
        by_name = {}
        for vd in vdecls:
            if vd.name in by_name:
                self.defined_twice("vehicle", vd.name, vd.name_span)
            else:
                by_name[vd.name] = vd
                self.first[("vehicle", "", vd.name)] = vd.name_span
        order = []
        for d in decls:
            if isinstance(d, ast.PriorityDecl):
                for n in d.names:
                    if n.name not in by_name:
                        self.error(f"`priority` names undefined vehicle `{n.name}`", n.span,
                                   _suggest(n.name, by_name, "vehicle"))
                    elif n.name in order:
                        self.error(f"vehicle `{n.name}` appears twice in the priority order",
                                   n.span, "name each vehicle once, highest priority first: "
                                   "`priority q1 > q2 > q3`")
                    else:
                        order.append(n.name)
        order += [n for n in by_name if n not in order]
        return [by_name[n] for n in order]

    def check_vehicle(self, vd: ast.VehicleDecl, higher: list[str], lower: list[str],
                      settings: Settings) -> Vehicle | None:
        ps = self.params(vd.params, VEHICLE_PARAMS, f"vehicle `{vd.name}`")
        if vd.model.name not in self.models:
            self.error(f"undefined model `{vd.model.name}`", vd.model.span,
                       "define it with `model NAME = quadrotor { ... }`")
            model = None
        else:
            model = self.models[vd.model.name]
        x0, on_ground = None, False
        if model is not None:
            x0, on_ground = self.initial_state(vd, ps, model)
        tasks, names = [], set()
        for td in vd.tasks:
            if td.name in names:
                self.defined_twice("sub-task", td.name, td.name_span, f"vehicle `{vd.name}`")
                continue
            names.add(td.name)
            self.first[("sub-task", f"vehicle `{vd.name}`", td.name)] = td.name_span
            t = self.check_task(td, vd.name, higher, lower, settings, model)
            if t is not None:
                tasks.append(t)
        if not vd.tasks:
            self.error(f"vehicle `{vd.name}` has no sub-task", vd.name_span,
                       "add `task NAME : MODE { formula }`")
        if model is None or x0 is None or len(tasks) != len(vd.tasks):
            return None
        self.check_mode_sequence(vd, model["automaton"], on_ground)
        start = ps.get("state" if model["kind"] == "linear" else "start")
        return Vehicle(vd.name, model["kind"], model["modes"], model["automaton"], x0, on_ground,
                       tuple(tasks), vd.name_span, physics=model.get("params"),
                       start_span=start.value.span if start is not None else None)

    def operating_points(self, limits: dict, written: dict) -> bool:
        """Whether each mode's operating point (take-off's and land's `climb_rate`, steer's
        `cruise`) lies within the mode's own limits: its linearization is about that
        state, and a mode that can never be there is linearized about nothing it flies."""
        ok = True
        for kind, lim in limits.items():
            if "climb_rate" in lim and not -lim["max_descent"] <= lim["climb_rate"] <= lim["max_climb"]:
                at = written.get((kind, "climb_rate")) or written.get((kind, "max_climb")) \
                    or written.get((kind, "max_descent"))
                self.error(f"the {kind} mode's `climb_rate` {lim['climb_rate']:g} m/s lies "
                           f"outside its vertical limits [-{lim['max_descent']:g}, "
                           f"{lim['max_climb']:g}] m/s", at,
                           "the mode is linearized about that climb (positive up): keep it "
                           "within `max_descent` and `max_climb`, or widen them")
                ok = False
            speed = float(np.hypot(*lim.get("cruise", (0.0, 0.0))))
            if speed > lim["max_speed"] + 1e-9:
                at = written.get((kind, "cruise")) or written.get((kind, "max_speed"))
                self.error(f"the {kind} mode's `cruise` speed {speed:g} m/s is above its "
                           f"`max_speed` {lim['max_speed']:g} m/s", at,
                           "the mode is linearized about cruising at that velocity: keep it "
                           "within `max_speed`, or raise `max_speed`")
                ok = False
        return ok

    def initial_state(self, vd, ps, model):
        any_mode = next(iter(model["modes"].values()))
        dyn_model = any_mode.dynamics
        if model["kind"] == "linear":
            if "state" not in ps:
                self.error(f"vehicle `{vd.name}` needs its initial `state`", vd.name_span,
                           f"a `linear` vehicle starts from a full state: add `state (..)` with "
                           f"{dyn_model.n} components")
                return None, False
            x0 = self.vector(ps["state"], "vector", "state", dyn_model.n,
                             why=f"the model has {dyn_model.n} states (its `A` is "
                                 f"{dyn_model.n}x{dyn_model.n})")
            if x0 is not None and not self.within_state_bounds(x0, model, ps["state"].value.span):
                return None, False
            return x0, False
        if "start" not in ps:
            self.error(f"vehicle `{vd.name}` needs a `start` position", vd.name_span,
                       "add e.g. `start (1, 2, 0)`")
            return None, False
        axes = "x, y, z" if self.dim == 3 else "x, y"
        pos = self.vector(ps["start"], "length", "start", self.dim,
                          why=f"the workspace is {self.dim}-D: write `start ({axes})` in metres")
        if pos is None:
            return None, False
        if np.any(pos < self.ws_lo - 1e-9) or np.any(pos > self.ws_hi + 1e-9):
            self.error(f"vehicle `{vd.name}` starts outside the workspace "
                       f"{_box_text(self.ws_lo, self.ws_hi)}", ps["start"].value.span,
                       "move the start inside, or widen the workspace")
            return None, False
        x0 = dyn_model.x_trim.copy()
        x0[list(dyn_model.position)] = pos
        if model["kind"] == "quadrotor":
            x0[3:6] = 0.0  # at rest, level
            x0[6:] = 0.0
        if "velocity" in ps:
            v = self.vector(ps["velocity"], "speed", "velocity", self.dim,
                            why=f"the workspace is {self.dim}-D: one speed per axis, m/s")
            if v is None:
                return None, False
            # velocity follows the position in both state layouts: (x, y, z, vx, vy, vz, ...)
            # for the quadrotor, (x, [y, [z]], vx, [vy, [vz]]) for the double integrator
            x0[self.dim:2 * self.dim] = v
        on_ground = model["kind"] == "quadrotor" and pos[2] <= self.ws_lo[2] + 0.05
        if on_ground and "velocity" in ps and np.any(x0[3:6] != 0):
            self.error("a vehicle on the ground must start at rest", ps["velocity"].value.span,
                       "remove `velocity`, or start the vehicle in the air (above 0.05 m)")
        return x0, on_ground

    def within_state_bounds(self, x0, model, span) -> bool:
        lo, hi, lo_p, hi_p = model["state_bounds"]
        for i, v in enumerate(x0):
            if v < lo[i] - 1e-9 or v > hi[i] + 1e-9:
                where, side, b, p = (("below", "min_state", lo[i], lo_p) if v < lo[i]
                                     else ("above", "max_state", hi[i], hi_p))
                self.error(f"state[{i}] starts at {v:g}, {where} the model's {side} {b:g}",
                           span, f"the model (line {p.span.line}) allows state[{i}] in "
                           f"[{lo[i]:g}, {hi[i]:g}] (states counted from 0, as `position` "
                           "counts them)")
                return False
        return True

    def check_task(self, td, vname, higher, lower, settings, model) -> SubTask | None:
        if model is not None and td.mode.name not in model["modes"]:
            modes = ", ".join(f"`{m}`" for m in model["modes"])
            self.error(f"unknown mode `{td.mode.name}` for vehicle `{vname}`", td.mode.span,
                       f"its model has the modes {modes}")
        n_before = len(self.diags)
        ctx = dict(vehicle=vname, higher=higher, lower=lower)
        formula = self.formula(td.formula, ctx, 0)
        end = self.formula(td.end, ctx, 0) if td.end is not None else None
        if end is not None and any(n.op in (Op.NEXT, Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL)
                                   for n in end.walk()):
            self.error("the `end` condition is about the hand-off state only; it cannot use "
                       "temporal operators", td.end.span,
                       "write the state it must end in, e.g. `end in C`; a condition over "
                       "time belongs in the formula")
        if len(self.diags) > n_before or formula is None:
            return None
        need = formula.horizon()
        if td.horizon is not None:
            N = self.steps(td.horizon.value, td.horizon.unit, td.horizon.span, "the horizon")
            if N is None:
                return None
            if N < 1:
                self.error("the horizon must be at least one step", td.horizon.span,
                           f"write e.g. `horizon {self.dt or 0.2:g} s` or `horizon 1 steps`")
                return None
            if need > N:
                self.interval_beyond(td.formula, N, need)
                return None
        else:
            N = need if need > 0 else settings.horizon
        if N > MAX_STEPS:
            self.error(f"sub-task `{td.name}` spans {N} steps; at most {MAX_STEPS} are allowed",
                       td.name_span, "use a coarser time step or split the sub-task")
            return None
        weights = tuple(td.weights.items) if td.weights is not None else None
        if weights is not None and model is not None:
            m = next(iter(model["modes"].values())).dynamics.m
            if len(weights) != m or any(w < 0 for w in weights):
                self.error(f"`weights` needs {m} non-negative numbers, one per input",
                           td.weights.span, "write e.g. `weights (" + ", ".join("1" * m)
                           + ")`; a 0 leaves that input free")
                return None
        objective = clearance = None
        if td.objective is not None:
            if td.objective.name not in ("effort", "robustness"):
                self.error(f"unknown objective `{td.objective.name}`", td.objective.span,
                           "use `effort` or `robustness`")
                return None
            objective = td.objective.name
        if td.clearance is not None:
            clearance = self._scale(td.clearance.value, td.clearance.unit, "length", "clearance",
                                    td.clearance.span)
            if clearance is None or clearance <= 0:
                if clearance is not None:
                    self.error("the clearance must be positive", td.clearance.span,
                               "remove `clearance` for plans that may graze the regions' faces")
                return None
        text = self.source.text if self.source else ""
        return SubTask(td.name, td.mode.name, formula, _source_text(text, td.formula.span), N,
                       end, weights, td.name_span, objective, clearance)

    def interval_beyond(self, f: ast.Formula, N: int, need: int):
        spans = [n.interval.span for n in _ast_walk(f)
                 if getattr(n, "interval", None) is not None]
        self.error(f"the formula looks {need} steps ahead, beyond the sub-task's horizon of "
                   f"{N} steps", spans[-1] if spans else f.span,
                   f"raise the horizon to at least {need} steps ({need * self.dt:g} s) or "
                   "tighten the interval")

    def formula(self, f: ast.Formula, ctx: dict, depth: int) -> Formula | None:
        if depth > MAX_DEPTH:
            self.error(f"the formula nests more than {MAX_DEPTH} levels deep", f.span,
                       "split it into sub-tasks, or name the repeated parts as regions")
            return None
        rec = lambda g: self.formula(g, ctx, depth + 1)  # noqa: E731
        if isinstance(f, ast.TrueF):
            return F(Op.TRUE, span=f.span)
        if isinstance(f, ast.FalseF):
            return F(Op.FALSE, span=f.span)
        if isinstance(f, ast.InRegion):
            ok = True
            if f.region not in self.regions:
                self.error(f"undefined region `{f.region}`", f.region_span,
                           _suggest(f.region, self.regions))
                ok = False
            if f.vehicle is not None:
                if f.vehicle == ctx["vehicle"]:
                    self.error(f"`{f.vehicle} in {f.region}` names the vehicle itself", f.span,
                               f"write `in {f.region}`")
                    ok = False
                elif f.vehicle in ctx["lower"]:
                    self.error(f"`{f.vehicle}` has lower priority than `{ctx['vehicle']}`, so its "
                               "plan is not known when this sub-task is solved", f.span,
                               "only higher-priority vehicles can be referred to; "
                               "see `priority`")
                    ok = False
                elif f.vehicle not in ctx["higher"]:
                    self.error(f"undefined vehicle `{f.vehicle}`", f.span,
                               _vehicle_hint(f.vehicle, f.region, ctx["higher"]))
                    ok = False
            return F(Op.IN, region=f.region, vehicle=f.vehicle, span=f.span) if ok else None
        if isinstance(f, ast.Not):
            a = rec(f.arg)
            return F(Op.NOT, a, span=f.span) if a else None
        if isinstance(f, ast.Next):
            a = rec(f.arg)
            return F(Op.NEXT, a, span=f.span) if a else None
        if isinstance(f, (ast.And, ast.Or)):
            # a chain of one operator (`A and B and C ...`) counts one level deep however
            # long (a list of 100 visits nests nothing), and keeps the grammar's shape,
            # left-nested pairs, built without recursion
            chain, parts = [], []
            g = f
            while type(g) is type(f):
                chain.append(g)
                parts.append(g.right)
                g = g.left
            parts.append(g)
            args = [rec(g) for g in reversed(parts)]
            if not all(args):
                return None
            op = Op.AND if isinstance(f, ast.And) else Op.OR
            out = args[0]
            for node, right in zip(reversed(chain), args[1:]):
                out = F(op, out, right, span=node.span)
            return out
        if isinstance(f, ast.Implies):
            a, b = rec(f.left), rec(f.right)
            return F(Op.IMPLIES, a, b, span=f.span) if a and b else None
        if isinstance(f, (ast.Eventually, ast.Always, ast.Until)):
            lo, hi, ok = 0, None, True
            if f.interval is not None:
                lo, hi, ok = self.interval(f.interval)
            if isinstance(f, ast.Until):
                a, b = rec(f.left), rec(f.right)
                args = (a, b) if a and b else None
            else:
                a = rec(f.arg)
                args = (a,) if a else None
            if not ok or args is None:
                return None
            op = {ast.Eventually: Op.EVENTUALLY, ast.Always: Op.ALWAYS, ast.Until: Op.UNTIL}[type(f)]
            return Formula(op, args, lo=lo, hi=hi, span=f.span)
        raise AssertionError(f"unknown formula node {type(f).__name__}")

    def interval(self, iv: ast.Interval):
        if iv.lo.value is None:
            self.error("an interval cannot start at `inf`", iv.lo.span,
                       "only the upper bound may be `inf`: `[0, inf]`")
            return 0, None, False
        hi = None
        if iv.hi.value is not None and iv.hi.unit is None:
            lo_text = f"{iv.lo.value:g}" + (f" {iv.lo.unit}" if iv.lo.unit else "")
            self.error("the interval's upper bound needs a unit", iv.hi.span,
                       f"write `[{lo_text}, {iv.hi.value:g} s]` or `[{lo_text}, "
                       f"{iv.hi.value:g} steps]`: a unit on the upper bound covers both ends")
            return 0, None, False
        if iv.hi.value is not None:
            hi = self.steps(iv.hi.value, iv.hi.unit, iv.hi.span, "the interval's upper bound")
            if hi is None:  # its error says it; a lower bound sharing its unit would repeat it
                return 0, None, False
        # `[0, 5 s]`: a unit written once, on the upper bound, covers both ends
        lo_unit = iv.lo.unit or iv.hi.unit or ("steps" if iv.lo.value == 0 else None)
        lo = self.steps(iv.lo.value, lo_unit, iv.lo.span, "the interval's lower bound")
        if lo is None:
            return 0, None, False
        if hi is not None and lo > hi:
            def written(bound, unit, steps):  # as the user wrote it, then in steps if not
                return (f"{steps} steps" if unit in ("step", "steps")
                        else f"{bound.value:g} {unit} ({steps} steps)")
            self.error(f"the interval is empty: its lower bound, {written(iv.lo, lo_unit, lo)}, "
                       f"is above its upper bound, {written(iv.hi, iv.hi.unit, hi)}",
                       iv.span, "write the smaller bound first")
            return 0, None, False
        return lo, hi, True

    def check_mode_sequence(self, vd: ast.VehicleDecl, automaton, on_ground: bool):
        prev = None
        for td in vd.tasks:
            mode = td.mode.name
            if mode not in automaton.modes:
                return
            if prev is None:
                allowed = automaton.initial_ground if on_ground else automaton.initial_air
                if mode not in allowed:
                    where = "on the ground" if on_ground else "in the air"
                    self.error(f"`{vd.name}` starts {where}, so its first sub-task cannot be in "
                               f"mode `{mode}`", td.mode.span,
                               "it can start in " + ", ".join(f"`{m}`" for m in allowed))
            elif (prev, mode) not in automaton.edges:
                succ = automaton.successors(prev)
                self.error(f"mode `{mode}` cannot follow `{prev}`: the hybrid model has no "
                           f"switch {prev} -> {mode}", td.mode.span,
                           f"after `{prev}` the allowed modes are "
                           + (", ".join(f"`{m}`" for m in succ) or "none"))
            prev = mode


def _ast_walk(f):
    yield f
    for name in ("arg", "left", "right"):
        child = getattr(f, name, None)
        if child is not None:
            yield from _ast_walk(child)


def _source_text(text: str, span: Span | None) -> str:
    if not text or span is None or not span.line:
        return ""
    lines = text.splitlines()
    if span.line == span.end_line:
        s = lines[span.line - 1][span.column - 1:span.end_column - 1]
    else:
        parts = [lines[span.line - 1][span.column - 1:]]
        parts += lines[span.line:span.end_line - 1]
        parts.append(lines[span.end_line - 1][:span.end_column - 1])
        s = " ".join(p.strip() for p in parts)
    return " ".join(s.split())


def _vehicle_hint(name: str, region: str, higher) -> str:
    """A hint for `NAME in R` where NAME is no vehicle: a misspelt operator reads as one
    (`eventualy in A`), else the vehicles that may be named here."""
    import difflib

    from mtlc.parser import KEYWORDS

    ops = ("eventually", "always", "next", "not")
    close = difflib.get_close_matches(name, ops, n=1, cutoff=0.75)
    if close:
        return f"did you mean `{close[0]} in {region}`? (`{name} in {region}` reads as " \
               f"another vehicle `{name}` in {region})"
    close = difflib.get_close_matches(name, list(higher), n=1)
    if close:
        return f"did you mean `{close[0]}`?"
    if name in KEYWORDS:
        return f"`{name}` is a keyword, not a vehicle"
    if higher:
        return ("only a higher-priority vehicle can be named here: "
                + ", ".join(f"`{h}`" for h in list(higher)[:8]))
    return "no higher-priority vehicle exists to be named here (see `priority`)"


def _suggest(name: str, known, what: str = "region") -> str:
    """A hint for an undefined name: the closest known one, or what there is."""
    import difflib
    known = list(known)
    close = difflib.get_close_matches(name, known, n=1)
    if close:
        return f"did you mean `{close[0]}`?"
    define = f"`{what} {name} : MODEL {{ ... }}`" if what == "vehicle" else f"`{what} {name} = ...`"
    if not known:
        return f"no {what} is defined; define it first: {define}"
    shown = ", ".join(f"`{k}`" for k in known[:8]) + (", ..." if len(known) > 8 else "")
    return f"define it with {define}, or use one of {shown}"


def _box_text(lo, hi) -> str:
    return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))


def check(tree: ast.MissionFile, source: Source | None = None) -> Mission:
    """Resolve and validate a parsed mission; raises :class:`CheckError` with every problem."""
    return Checker(tree, source).run()


def load(path) -> Mission:
    """Read, parse and check a mission file."""
    from mtlc.parser import parse, read_source

    source = read_source(path)
    return check(parse(source.text, source.path), source)
