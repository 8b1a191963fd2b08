"""The result document's shape (docs/json.md), checked when a command reads one back.

`mtlc plot`, `simulate` and `export` take a file written by `mtlc solve --json`; one edited
by hand or cut short must end in a message naming what it lacks, not in a KeyError deep in
a plot or an integrator. :func:`problem` checks the fields those commands read, their
kinds, that their sizes agree (a state as long as the vehicle's state names, a mode's
matrices as large as its state, a region's faces as wide as the workspace), and that each
step is what its mode's dynamics make of the one before.
"""

from __future__ import annotations

from mtlc.model import TEMPORAL, Op

_NULL = type(None)
# kinds beyond Python's types: an int or float (not a bool), a list of numbers, a list of
# lists of numbers; a tuple of kinds is any one of them
_NUMBER, _VECTOR, _MATRIX = "number", "vector", "matrix"

_RESULT = {"dt": _NUMBER, "regions": dict, "workspace": dict, "vehicles": list,
           "obstacles": list, "exclusive": list, "checks": list}
_OPTIONAL = {"min_separation": (_NUMBER, _NULL)}  # (simulate reads it as 0 when absent)
_CHECK = {"name": str, "ok": bool}
_ORIGIN = {"lat": _NUMBER, "lon": _NUMBER, "alt": _NUMBER}  # or null: no origin
_WORKSPACE = {"min": _VECTOR, "max": _VECTOR}
_PIECE = {"A": _MATRIX, "b": _VECTOR}
_VEHICLE = {"name": str, "kind": str, "position_index": list, "state_names": list,
            "dynamics": dict, "subtasks": list, "trajectory": list}
_SUBTASK = {"name": str, "mode": str, "start_step": int, "end_step": int}
# (a vehicle's last step has no input, and no sub-task after it)
_POINT = {"step": int, "t": _NUMBER, "position": _VECTOR, "state": _VECTOR,
          "input": (_VECTOR, _NULL), "mode": str, "subtask": (str, _NULL)}
_PHYSICS = {"mass": _NUMBER, "inertia": _MATRIX, "gravity": _NUMBER, "drag": _VECTOR,
            "max_thrust": (_NUMBER, _NULL), "min_thrust": _NUMBER, "max_torque": list,
            "max_tilt": _NUMBER}
_OPS = {op.value for op in Op}
# each operator's arguments (`and`, `or`: any number from one)
_ARITY = {Op.NOT: 1, Op.NEXT: 1, Op.EVENTUALLY: 1, Op.ALWAYS: 1, Op.UNTIL: 2,
          Op.IMPLIES: 2, Op.TRUE: 0, Op.FALSE: 0}
# what flying a quadrotor's plan reads of its state (mtlc.simulate)
_QUADROTOR_STATES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "p", "q")
_KIND = {bool: "true or false", _NUMBER: "a number", int: "a whole number", str: "a string", list: "a list",
         dict: "an object", _MATRIX: "a matrix of numbers", _VECTOR: "a list of numbers"}


def problem(doc) -> str | None:
    """What the result document ``doc`` lacks, in words ("vehicle q2 has no
    `trajectory`"), or None when it has all that the commands read back."""
    found = (_fields(doc, _RESULT, "the document")
             or _fields(doc["workspace"], _WORKSPACE, "the workspace"))
    if found:
        return found
    dim = len(doc["workspace"]["min"])
    if len(doc["workspace"]["max"]) != dim or dim not in (1, 2, 3):
        return "the workspace's `min` and `max` are not of one length, 1 to 3"
    if not 0 < doc["dt"] < float("inf"):
        return "the document's `dt` is not a positive number of seconds"
    for name, pieces in doc["regions"].items():
        found = _region(pieces, f"region {name}", dim)
        if found:
            return found
    for key in ("obstacles", "exclusive"):
        unknown = [n for n in doc[key] if not isinstance(n, str) or n not in doc["regions"]]
        if unknown:
            return f"the document's `{key}` names {unknown[0]!r}, which `regions` does not have"
    found = _fields({k: doc.get(k) for k in _OPTIONAL}, _OPTIONAL, "the document")
    if found:
        return found
    if doc.get("origin") is not None:
        found = _fields(doc["origin"], _ORIGIN, "the document's `origin`")
        if found:
            return found
    for j, check in enumerate(doc["checks"]):
        found = _fields(check, _CHECK, f"the document's check {j + 1}")
        if found:
            return found
    names = {v.get("name") for v in doc["vehicles"] if isinstance(v, dict)}
    for i, v in enumerate(doc["vehicles"]):
        found = _vehicle(v, f"vehicle {v.get('name', i + 1) if isinstance(v, dict) else i + 1}",
                         dim, doc["dt"], doc["regions"], names)
        if found:
            return found
    return None


def _is(value, kind) -> bool:
    if isinstance(kind, tuple):
        return any(_is(value, k) for k in kind)
    if kind == _NUMBER:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == _VECTOR:
        return isinstance(value, list) and all(_is(c, _NUMBER) for c in value)
    if kind == _MATRIX:
        return isinstance(value, list) and all(_is(row, _VECTOR) for row in value)
    return isinstance(value, kind) and (kind is bool or not isinstance(value, bool))


def _fields(obj, fields: dict, where: str) -> str | None:
    if not isinstance(obj, dict):
        return f"{where} is not an object"
    for key, kind in fields.items():
        if key not in obj:
            return f"{where} has no `{key}`"
        if not _is(obj[key], kind):
            return f"{where}'s `{key}` is not {_KIND.get(kind) or _KIND[kind[0]]}"
    return None


def _region(pieces, where: str, dim: int) -> str | None:
    if not isinstance(pieces, list):
        return f"{where} is not a list of pieces"
    for j, piece in enumerate(pieces):
        at = f"{where}'s piece {j + 1}"
        found = _fields(piece, _PIECE, at)
        if found:
            return found
        if len(piece["b"]) != len(piece["A"]) or any(len(row) != dim for row in piece["A"]):
            return f"{at} has an `A` that is not {len(piece['b'])} x {dim} (its `b` by the workspace)"
    return None


def _vehicle(v, who: str, dim: int, dt: float, regions: dict, names: set) -> str | None:
    found = _fields(v, _VEHICLE, who)
    if found:
        return found
    n = len(v["state_names"])
    if not all(isinstance(name, str) for name in v["state_names"]):
        return f"{who}'s `state_names` are not all strings"
    if v["kind"] == "quadrotor" and not set(_QUADROTOR_STATES) <= set(v["state_names"]):
        return f"{who}'s `state_names` are not a quadrotor's ({', '.join(_QUADROTOR_STATES)})"
    index = v["position_index"]
    if len(index) != dim or not all(_is(i, int) and 0 <= i < n for i in index):
        return f"{who}'s `position_index` is not {dim} of its {n} states"
    for mode, model in v["dynamics"].items():
        found = _dynamics(model, f"{who}'s {mode} dynamics", n)
        if found:
            return found
    steps = len(v["trajectory"])
    for j, st in enumerate(v["subtasks"]):
        at = f"{who}'s sub-task {j + 1}"
        found = _fields(st, _SUBTASK, at) or _tree(st.get("tree"), f"{at}'s `tree`", regions, names)
        if found:
            return found
        if not 0 <= st["start_step"] <= st["end_step"] < steps:
            return f"{at}'s steps {st['start_step']}..{st['end_step']} are not within its trajectory"
    inputs = None
    for k, point in enumerate(v["trajectory"]):
        at = f"{who}'s trajectory step {k}"
        found = _fields(point, _POINT, at)
        if found:
            return found
        if len(point["state"]) != n or len(point["position"]) != dim:
            return f"{at} has a state or position of the wrong length"
        if point["step"] != k or abs(point["t"] - k * dt) > 1e-6 * max(1.0, k * dt):
            return f"{at} is not step {k} at {k * dt:g} s (`step`, `t` and `dt` disagree)"
        if point["mode"] not in v["dynamics"]:
            return f"{at} is in mode `{point['mode']}`, which its `dynamics` does not have"
        if point["input"] is not None:
            inputs = inputs if inputs is not None else len(point["input"])
            if len(point["input"]) != inputs:
                return f"{at} has an input of another length than the steps before"
    found = _follows(v, dt, who)
    if found:
        return found
    if v["kind"] == "quadrotor":
        return _physics(v.get("physics"), f"{who}'s physics")
    return None


# How far a step may be from what its mode's dynamics make of the step before, relative
# to the state's size: the verified plan's own residual is ~1e-7 (mtlc.verify allows 1e-4)
_RESIDUAL = 1e-4


def _follows(v, dt: float, who: str) -> str | None:
    """Whether every step of ``v``'s trajectory that holds an input is what the step's mode
    makes of it by the next step, with every number finite: an edited or damaged state,
    input or matrix would be flown between the samples (mtlc.export.flight) as written."""
    import numpy as np

    from mtlc.dynamics import zoh

    rows = v["trajectory"]
    maps: dict = {}
    for k, (row, nxt) in enumerate(zip(rows, rows[1:])):
        if row["input"] is None:
            continue
        mode = row["mode"]
        model = v["dynamics"][mode]
        if mode not in maps:
            continuous = model.get("time") == "continuous"
            A, B, c = (np.asarray(model[key], float) for key in
                       (("A", "B", "c") if continuous else ("Ad", "Bd", "cd")))
            if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(c))):
                return f"{who}'s {mode} dynamics has a number that is not finite"
            if B.shape[1:] != (len(row["input"]),) and B.size:
                return f"{who}'s {mode} dynamics takes {B.shape[1]} inputs, step {k} holds {len(row['input'])}"
            with np.errstate(all="ignore"):
                maps[mode] = zoh(A, B.reshape(len(A), -1), c, dt) if continuous else (A, B, c)
        Phi, Gu, g = maps[mode]
        x, u, x1 = (np.asarray(row["state"], float), np.asarray(row["input"], float),
                    np.asarray(nxt["state"], float))
        with np.errstate(all="ignore"):
            off = float(np.max(np.abs(Phi @ x + Gu @ u + g - x1), initial=0.0))
            scale = 1.0 + float(np.max(np.abs(x1), initial=0.0))
        # (a state or input that is not finite leaves `off` not finite, even times a zero)
        if not (np.isfinite(off) and off <= _RESIDUAL * scale):
            by = f"off by {off:.3g}" if np.isfinite(off) else "not a finite state"
            return (f"{who}'s trajectory does not follow its {mode} dynamics from step {k} "
                    f"to step {k + 1} ({by}): the file was edited or is damaged")
    return None


def _tree(node, where: str, regions: dict, names: set) -> str | None:
    """A formula's tree (Formula.to_json): known operators, regions and vehicles, and
    intervals of whole steps."""
    if not isinstance(node, dict) or node.get("op") not in _OPS:
        return f"{where} has a node that is not a formula's"
    op = Op(node["op"])
    if op is Op.IN:
        if node.get("region") not in regions:
            return f"{where} names a region `regions` does not have"
        if node.get("vehicle") not in names | {None}:
            return f"{where} names a vehicle the document does not have"
        return None
    args = node.get("args")
    if not isinstance(args, list) or len(args) != _ARITY.get(op, max(len(args), 1)):
        return f"{where} has a `{op.value}` without its arguments"
    if op in TEMPORAL:
        interval = node.get("interval")
        if not (isinstance(interval, list) and len(interval) == 2 and _is(interval[0], int)
                and interval[0] >= 0 and (interval[1] is None or _is(interval[1], int)
                                          and interval[1] >= interval[0])):
            return f"{where} has a `{op.value}` without an interval of steps"
    for a in args:
        found = _tree(a, where, regions, names)
        if found:
            return found
    return None


def _physics(physics, where: str) -> str | None:
    found = _fields(physics, _PHYSICS, where)
    if found:
        return found
    inertia, drag, torque = physics["inertia"], physics["drag"], physics["max_torque"]
    if not (physics["mass"] > 0 and physics["gravity"] > 0 and len(inertia) == 3
            and all(len(row) == 3 for row in inertia) and len(drag) in (1, 3)
            and len(torque) == 3 and all(_is(t, (_NUMBER, _NULL)) for t in torque)):
        return (f"{where} is not a quadrotor's (a positive mass and gravity, a 3 x 3 inertia, "
                "one or three drag coefficients, three torques)")
    return None


def _dynamics(model, where: str, n: int) -> str | None:
    if not isinstance(model, dict):
        return f"{where} is not an object"
    names = ("A", "B", "c") if model.get("time") == "continuous" else ("Ad", "Bd", "cd")
    found = _fields(model, dict(zip(names, (_MATRIX, _MATRIX, _VECTOR))), where)
    if found:
        return found
    A, B, c = (model[k] for k in names)
    if len(A) != n or any(len(row) != n for row in A) or len(B) != n or len(c) != n \
            or len({len(row) for row in B}) > 1:
        return f"{where} does not match the vehicle's {n} states"
    return None
