"""No input, however broken, produces anything but an MtlcError (never a traceback)."""

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtlc.checker import check
from mtlc.conflicts import required_conflicts
from mtlc.errors import MtlcError, render
from mtlc.parser import parse

MISSIONS = [p.read_text() for p in sorted((Path(__file__).parent.parent / "missions").glob("*.mtl"))]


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
