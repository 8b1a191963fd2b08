"""No input, however broken, produces anything but an MtlcError (never a traceback)."""

import copy
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtlc.checker import check
from mtlc.conflicts import required_conflicts
from mtlc.errors import MtlcError, render
from mtlc.parser import parse

MISSIONS_DIR = Path(__file__).parent.parent / "missions"
MISSIONS = [p.read_text() for p in sorted(MISSIONS_DIR.glob("*.mtl"))]


def compile_text(text: str) -> None:
    try:
        m = check(parse(text, "fuzz.mtl"))
        for d in required_conflicts(m):  # (`mtlc check` runs it on what checks)
            assert d.message and d.hint
    except MtlcError as e:
        assert render(e)  # renders without raising


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=300))
def test_random_text(text):
    compile_text(text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(MISSIONS))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        kind = draw(st.sampled_from(["delete", "insert", "truncate", "swap"]))
        if kind == "delete":
            j = draw(st.integers(i, min(len(text), i + 20)))
            text = text[:i] + text[j:]
        elif kind == "insert":
            text = text[:i] + draw(st.sampled_from(
                ["(", ")", "{", "}", "[", "]", " in ", " and ", " until ", "-", "1e9", "0",
                 " always ", "'", "\n", " x ", " -> ", ";", " s", " steps", "@", "\x00"])) + text[i:]
        elif kind == "truncate":
            text = text[:i]
        else:
            text = text[i:] + text[:i]
    return text


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_missions(text):
    compile_text(text)


def test_deep_nesting():
    compile_text("vehicle q : m { task t : hover { " + "(" * 100_000 + "in A" + ")" * 100_000 + " } }")
    compile_text("vehicle q : m { task t : hover { " + "not " * 20_000 + "in A } }")


def test_binary_garbage():
    compile_text(bytes(range(256)).decode("latin-1") * 50)


NUMBERS = st.one_of(st.sampled_from([0, -1, 1e-9, 1e9, 0.5, 2, 90, 180]),
                    st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3)))
QUAD_PARAMS = [("mass", "kg"), ("gravity", "m/s^2"), ("drag", ""), ("max_thrust", "N"),
               ("min_thrust", "N"), ("max_torque", "N*m")]
MODE_PARAMS = [("max_speed", "m/s"), ("max_climb", "m/s"), ("max_descent", "m/s"),
               ("max_tilt", "deg"), ("max_rate", "deg/s"), ("climb_rate", "m/s")]


@st.composite
def quadrotor_models(draw):
    """A quadrotor model with a few of its physical parameters and one mode's limits set to
    numbers of any sign and size (the text mutations above seldom reach a model's
    numbers: a `min_thrust` above a defaulted `max_thrust` once ended in a KeyError)."""
    params = [f"{k} {draw(NUMBERS)} {u}" for k, u in draw(st.lists(
        st.sampled_from(QUAD_PARAMS), max_size=3, unique=True))]
    mode = draw(st.sampled_from(["hover", "takeoff", "land", "steer", "grasp"]))
    limits = [f"{k} {draw(NUMBERS)} {u}" for k, u in draw(st.lists(
        st.sampled_from(MODE_PARAMS), max_size=3, unique=True))]
    if mode == "steer" and draw(st.booleans()):
        limits.append(f"cruise ({draw(NUMBERS)}, {draw(NUMBERS)}) m/s")
    return f"""workspace [0, 10] x [0, 10] x [0, 3]
timestep 0.2 s
region A = box [1, 2] x [1, 2]
region A' = A at altitude [1, 2]
model quad = quadrotor {{ {"  ".join(params)}  mode {mode} {{ {"  ".join(limits)} }} }}
vehicle q : quad {{ start (1.5, 1.5, 0)
    task up : takeoff {{ always in A and eventually [0, 5 s] in A' }} }}
"""


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(quadrotor_models())
def test_quadrotor_models_of_any_numbers(text):
    compile_text(text)


@st.composite
def linear_models(draw):
    """A `linear` model or a double integrator with numbers of any sign and size, and state
    bounds that may cross, miss the start or be `inf`."""
    n = draw(st.integers(1, 5))
    row = lambda k: "[" + ", ".join(str(draw(NUMBERS)) for _ in range(k)) + "]"  # noqa: E731
    vec = lambda k: "(" + ", ".join(draw(st.sampled_from(["inf", "-inf", str(draw(NUMBERS))]))  # noqa: E731
                                     for _ in range(k)) + ")"
    if draw(st.booleans()):
        model = f"double_integrator {{ max_accel {draw(NUMBERS)} m/s^2  max_speed {draw(NUMBERS)} m/s }}"
        start = f"start ({draw(NUMBERS)}, {draw(NUMBERS)})"
    else:
        parts = [f"A [{', '.join(row(n) for _ in range(n))}]",
                 f"B [{', '.join(row(draw(st.integers(1, 2))) for _ in range(n))}]",
                 f"position ({', '.join(str(i) for i in range(min(n, 2)))})",
                 f"max_input {vec(draw(st.integers(1, 2)))}"]
        parts += [f"{k} {vec(draw(st.integers(1, n)))}" for k in ("min_state", "max_state")
                  if draw(st.booleans())]
        model = "linear { " + "  ".join(parts) + " }"
        start = f"state {vec(n)}"
    return f"""workspace [0, 10] x [0, 10]
timestep 1 s
region goal = box [4, 5] x [4, 5]
model m = {model}
vehicle r : m {{ {start}  task t : move {{ eventually [0, 8 s] in goal }} }}
"""


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(linear_models())
def test_linear_models_of_any_numbers(text):
    compile_text(text)


def _paths(node, path=()):
    """Every (path, value) of a JSON document, its root first."""
    yield path, node
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for key, value in items:
        yield from _paths(value, path + (key,))


@pytest.fixture(scope="module")
def hop_result(tmp_path_factory):
    from typer.testing import CliRunner

    from mtlc.cli import app
    out = tmp_path_factory.mktemp("hop") / "r.json"
    res = CliRunner().invoke(app, ["solve", str(MISSIONS_DIR / "hop.mtl"), "-q", "--json", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(out.read_text())


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_result_damaged_anywhere_is_read_back_or_refused(hop_result, tmp_path, data):
    """A result JSON with one field deleted or replaced, anywhere: `simulate` and `export`
    (setpoints, crazyswarm) either work or refuse it (exit 2), never a traceback."""
    from typer.testing import CliRunner

    from mtlc.cli import app
    doc = copy.deepcopy(hop_result)
    paths = [p for p, _ in _paths(doc) if p]
    path = data.draw(st.sampled_from(paths))
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if data.draw(st.booleans()) and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = data.draw(st.sampled_from([None, "x", -1, 0, 1e9, [], {}, [1.0]]))
    f = tmp_path / "damaged.json"
    f.write_text(json.dumps(doc))
    for args in (["simulate", str(f)],
                 ["export", str(f), "-f", "setpoints,crazyswarm", "-o", str(tmp_path / "o")]):
        res = CliRunner().invoke(app, args)
        assert res.exit_code in (0, 2), (path, res.output)
        assert "Traceback" not in res.output and "internal error" not in res.output, (path, res.output)
