"""The result document's shape (docs/json.md), checked when a command reads one back.

`mtlc plot`, `simulate` and `export` take a file written by `mtlc solve --json`; one edited
by hand or cut short must end in a message naming what it lacks, not in a KeyError deep in
a plot or an integrator. :func:`problem` checks the fields those commands read, their
kinds, and that their sizes agree (a state as long as the vehicle's state names, a mode's
matrices as large as its state, a region's faces as wide as the workspace).
"""

from __future__ import annotations

_NUMBER = (int, float)
_NULL = type(None)
_MATRIX, _VECTOR = "matrix", "vector"  # a list of lists of numbers, a list of numbers

_RESULT = {"dt": _NUMBER, "regions": dict, "workspace": dict, "vehicles": list}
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
_KIND = {_NUMBER: "a number", int: "a whole number", str: "a string", list: "a list",
         dict: "an object", _MATRIX: "a matrix of numbers", _VECTOR: "a list of numbers"}


def problem(doc) -> str | None:
    """What the result document ``doc`` lacks, in words ("vehicle q2 has no
    `trajectory`"), or None when it has all that the commands read back."""
    found = (_fields(doc, _RESULT, "the document")
             or _fields(doc["workspace"], _WORKSPACE, "the workspace"))
    if found:
        return found
    dim = len(doc["workspace"]["min"])
    if len(doc["workspace"]["max"]) != dim:
        return "the workspace's `min` and `max` differ in length"
    for name, pieces in doc["regions"].items():
        found = _region(pieces, f"region {name}", dim)
        if found:
            return found
    for i, v in enumerate(doc["vehicles"]):
        found = _vehicle(v, f"vehicle {v.get('name', i + 1) if isinstance(v, dict) else i + 1}")
        if found:
            return found
    return None


def _is(value, kind) -> bool:
    if isinstance(kind, tuple) and not isinstance(kind[0], type):
        return any(_is(value, k) for k in kind)
    if kind == _VECTOR:
        return isinstance(value, list) and all(_is(c, _NUMBER) for c in value)
    if kind == _MATRIX:
        return isinstance(value, list) and all(_is(row, _VECTOR) for row in value)
    return isinstance(value, kind) and not isinstance(value, bool)


def _fields(obj, fields: dict, where: str) -> str | None:
    if not isinstance(obj, dict):
        return f"{where} is not an object"
    for key, kind in fields.items():
        if key not in obj:
            return f"{where} has no `{key}`"
        if not _is(obj[key], kind):
            first = kind[0] if isinstance(kind, tuple) and not isinstance(kind[0], type) else kind
            return f"{where}'s `{key}` is not {_KIND[first]}"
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


def _vehicle(v, who: str) -> str | None:
    found = _fields(v, _VEHICLE, who)
    if found:
        return found
    n = len(v["state_names"])
    for mode, model in v["dynamics"].items():
        found = _dynamics(model, f"{who}'s {mode} dynamics", n)
        if found:
            return found
    for j, st in enumerate(v["subtasks"]):
        found = _fields(st, _SUBTASK, f"{who}'s sub-task {j + 1}")
        if found:
            return found
    inputs = None
    for k, point in enumerate(v["trajectory"]):
        at = f"{who}'s trajectory step {k}"
        found = _fields(point, _POINT, at)
        if found:
            return found
        if len(point["state"]) != n or len(point["position"]) != len(v["position_index"]):
            return f"{at} has a state or position of the wrong length"
        if point["mode"] not in v["dynamics"]:
            return f"{at} is in mode `{point['mode']}`, which its `dynamics` does not have"
        if point["input"] is not None:
            inputs = inputs if inputs is not None else len(point["input"])
            if len(point["input"]) != inputs:
                return f"{at} has an input of another length than the steps before"
    if v["kind"] == "quadrotor":
        return _fields(v.get("physics"), _PHYSICS, f"{who}'s physics")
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
