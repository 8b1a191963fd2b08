"""parse -> print -> parse gives the same AST, for every mission and for random formulas."""

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mtlc import ast
from mtlc.parser import parse
from mtlc.printer import formula as print_formula
from mtlc.printer import print_mission

MISSIONS = sorted((Path(__file__).parent.parent / "missions").glob("*.mtl")) + [
    Path(__file__).parent / "fixtures" / "export" / "survey.mtl"]


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_mission_round_trip(path):
    tree = parse(path.read_text(), str(path))
    printed = print_mission(tree)
    assert parse(printed) == tree
    assert print_mission(parse(printed)) == printed  # printing is a fixed point


names = st.sampled_from(["A", "B'", "H1", "C"])
bounds = st.builds(lambda a, b, u: ast.Interval(ast.Bound(a, u), ast.Bound(a + b, u)),
                   st.integers(0, 5).map(float), st.integers(0, 5).map(float),
                   st.sampled_from(["s", "steps"]))
intervals = st.one_of(st.none(), bounds)
atoms = st.one_of(st.builds(ast.InRegion, names), st.builds(ast.InRegion, names, st.just("q1")),
                  st.builds(ast.TrueF), st.builds(ast.FalseF))
formulas = st.recursive(atoms, lambda f: st.one_of(
    st.builds(ast.Not, f), st.builds(ast.Next, f),
    st.builds(ast.And, f, f), st.builds(ast.Or, f, f), st.builds(ast.Implies, f, f),
    st.builds(ast.Eventually, intervals, f), st.builds(ast.Always, intervals, f),
    st.builds(ast.Until, intervals, f, f)), max_leaves=8)


@settings(max_examples=200, deadline=None)
@given(formulas)
def test_formula_round_trip(f):
    text = f"vehicle q : m {{ task t : hover {{ {print_formula(f)} }} }}"
    tree = parse(text)
    assert tree.decls[0].tasks[0].formula == f
