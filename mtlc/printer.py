"""Print an AST back as mission text, in a canonical layout.

``parse(print_mission(parse(text)))`` equals ``parse(text)`` for every mission file
(tests/test_roundtrip.py): parentheses are written exactly where precedence needs them.
"""

from __future__ import annotations

import math

from mtlc import ast

# binding strength: implies 1 < or 2 < and 3 < until 4 < prefix 5 < atom 6
_LEVEL = {ast.Implies: 1, ast.Or: 2, ast.And: 3, ast.Until: 4}


def num(v: float) -> str:
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


def _level(f) -> int:
    return _LEVEL.get(type(f), 5 if isinstance(f, (ast.Not, ast.Next, ast.Eventually, ast.Always)) else 6)


def _at(f, need: int) -> str:
    s = formula(f)
    return f"({s})" if _level(f) < need else s


def _bound(b: ast.Bound) -> str:
    if b.value is None:
        return "inf"
    return num(b.value) + (f" {b.unit}" if b.unit else "")


def _interval(iv: ast.Interval | None) -> str:
    return "" if iv is None else f"[{_bound(iv.lo)}, {_bound(iv.hi)}] "


def formula(f) -> str:
    """Render a formula with the fewest parentheses that keep its tree."""
    if isinstance(f, ast.TrueF):
        return "true"
    if isinstance(f, ast.FalseF):
        return "false"
    if isinstance(f, ast.InRegion):
        return f"in {f.region}" if f.vehicle is None else f"{f.vehicle} in {f.region}"
    if isinstance(f, ast.Not):
        return "not " + _at(f.arg, 5)
    if isinstance(f, ast.Next):
        return "next " + _at(f.arg, 5)
    if isinstance(f, ast.Eventually):
        return "eventually " + _interval(f.interval) + _at(f.arg, 5)
    if isinstance(f, ast.Always):
        return "always " + _interval(f.interval) + _at(f.arg, 5)
    if isinstance(f, ast.Until):
        iv = _interval(f.interval)
        return f"{_at(f.left, 5)} until {iv}{_at(f.right, 5)}"
    if isinstance(f, ast.And):
        return f"{_at(f.left, 3)} and {_at(f.right, 4)}"
    if isinstance(f, ast.Or):
        return f"{_at(f.left, 2)} or {_at(f.right, 3)}"
    if isinstance(f, ast.Implies):
        return f"{_at(f.left, 2)} implies {_at(f.right, 1)}"
    raise TypeError(f"not a formula: {f!r}")


def _range(r: ast.Range) -> str:
    return f"[{num(r.lo)}, {num(r.hi)}]"


def _linexpr(terms) -> str:
    out = []
    for i, (c, coord) in enumerate(terms):
        mag = abs(c)
        body = coord if coord and mag == 1 else (f"{num(mag)} {coord}" if coord else num(mag))
        if i == 0:
            out.append(("-" if c < 0 else "") + body)
        else:
            out.append(("- " if c < 0 else "+ ") + body)
    return " ".join(out)


def region(e) -> str:
    if isinstance(e, ast.Box):
        return "box " + " x ".join(_range(r) for r in e.ranges)
    if isinstance(e, ast.Polytope):
        hs = "; ".join(f"{_linexpr(h.lhs)} {h.op} {_linexpr(h.rhs)}" for h in e.halfspaces)
        return "polytope { " + hs + " }"
    if isinstance(e, ast.RegionRef):
        return e.name
    if isinstance(e, ast.Band):
        base = region(e.base)
        if isinstance(e.base, (ast.Union_, ast.Difference)):
            base = f"({base})"
        return f"{base} at altitude {_range(e.altitude)}"
    if isinstance(e, (ast.Union_, ast.Difference)):
        op = "|" if isinstance(e, ast.Union_) else "-"
        right = region(e.right)
        if isinstance(e.right, (ast.Union_, ast.Difference)):
            right = f"({right})"
        return f"{region(e.left)} {op} {right}"
    raise TypeError(f"not a region expression: {e!r}")


def value(v) -> str:
    if isinstance(v, ast.Quantity):
        return num(v.value) + (f" {v.unit}" if v.unit else "")
    if isinstance(v, ast.Vector):
        return "(" + ", ".join(num(x) for x in v.items) + ")" + (f" {v.unit}" if v.unit else "")
    if isinstance(v, ast.Matrix):
        return ("[" + ", ".join("[" + ", ".join(num(x) for x in r) + "]" for r in v.rows) + "]"
                + (f" {v.unit}" if v.unit else ""))
    if isinstance(v, ast.Ident):
        return v.name
    raise TypeError(f"not a value: {v!r}")


def _params(params, indent: str) -> list[str]:
    return [f"{indent}{p.name} {value(p.value)}" for p in params]


def print_mission(m: ast.MissionFile) -> str:
    """The whole file, one declaration per line (blocks indented by four spaces)."""
    out: list[str] = []
    for d in m.decls:
        if isinstance(d, ast.MissionName):
            out.append(f"mission {d.name}")
        elif isinstance(d, ast.Workspace):
            out.append("workspace " + " x ".join(_range(r) for r in d.ranges))
        elif isinstance(d, ast.Timestep):
            out.append(f"timestep {value(d.value)}")
        elif isinstance(d, ast.Origin):
            out.append(f"origin {value(d.lat)}, {value(d.lon)}, {value(d.alt)}")
        elif isinstance(d, ast.Settings):
            out += ["settings {", *_params(d.params, "    "), "}"]
        elif isinstance(d, ast.RegionDecl):
            out.append(f"region {d.name} = {region(d.expr)}")
        elif isinstance(d, ast.ObstacleDecl):
            out.append("obstacle " + ", ".join(n.name for n in d.names))
        elif isinstance(d, ast.ExclusiveDecl):
            out.append("exclusive " + ", ".join(n.name for n in d.names))
        elif isinstance(d, ast.ModelDecl):
            out.append(f"model {d.name} = {d.kind.name} {{")
            out += _params(d.params, "    ")
            for mb in d.modes:
                out.append(f"    mode {mb.name} {{ " + "  ".join(
                    f"{p.name} {value(p.value)}" for p in mb.params) + " }")
            for e in d.edges:
                out.append(f"    {'no edge' if e.remove else 'edge'} {e.source.name} -> {e.target.name}")
            for g in d.guards:
                out.append(f"    guard {g.source.name} -> {g.target.name} {{ " + "  ".join(
                    f"{p.name} {value(p.value)}" for p in g.params) + " }")
            out.append("}")
        elif isinstance(d, ast.VehicleDecl):
            out.append(f"vehicle {d.name} : {d.model.name} {{")
            out += _params(d.params, "    ")
            for t in d.tasks:
                body = formula(t.formula)
                if t.end is not None:
                    body += f" end {formula(t.end)}"
                if t.horizon is not None:
                    body += f" horizon {value(t.horizon)}"
                if t.weights is not None:
                    body += f" weights {value(t.weights)}"
                if t.objective is not None:
                    body += f" objective {t.objective.name}"
                if t.clearance is not None:
                    body += f" clearance {value(t.clearance)}"
                out.append(f"    task {t.name} : {t.mode.name} {{ {body} }}")
            out.append("}")
        elif isinstance(d, ast.PriorityDecl):
            out.append("priority " + " > ".join(n.name for n in d.names))
        else:
            raise TypeError(f"unknown declaration {d!r}")
    return "\n".join(out) + "\n"
