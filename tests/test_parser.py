"""Golden error files: one .mtl per error kind, the exact rendered message beside it (.err).

Regenerate after an intended message change with ``MTLC_REGOLD=1 pytest tests/test_parser.py``
and review the diff.
"""

import os
from pathlib import Path

import pytest

from mtlc.checker import check
from mtlc.errors import MtlcError, render
from mtlc.parser import parse, read_source

FIXTURES = Path(__file__).parent / "fixtures" / "errors"
CASES = sorted(FIXTURES.glob("*.mtl"))


def diagnose(path: Path) -> str:
    try:
        source = read_source(path)
        source = type(source)(path.name, source.text)
        check(parse(source.text, path.name), source)
    except MtlcError as e:
        if e.source is not None:
            e.source = type(e.source)(path.name, e.source.text)
        return render(e) + "\n"
    return "no error\n"


@pytest.mark.parametrize("case", CASES, ids=[c.stem for c in CASES])
def test_golden_error(case):
    got = diagnose(case)
    expected = case.with_suffix(".err")
    if os.environ.get("MTLC_REGOLD"):
        expected.write_text(got)
    assert expected.exists(), f"{expected.name} is missing: write it with MTLC_REGOLD=1"
    assert got == expected.read_text()
    assert got != "no error\n"


def test_every_error_kind_has_a_golden_file():
    kinds = {c.stem.split("-")[0] for c in CASES}
    assert {"syntax", "name", "mode", "interval", "region", "physics", "bad"} <= kinds


def test_errors_are_collected_not_first_only():
    text = (FIXTURES / "name-many.mtl").read_text()
    with pytest.raises(MtlcError) as e:
        check(parse(text, "x.mtl"))
    assert len(e.value.diagnostics) >= 3


def test_errors_are_reported_in_the_order_of_the_file():
    """The checker's passes go by kind (region lists before vehicles); its report goes by
    line, as a reader meets them: an undefined vehicle in a formula (line 6) before a
    second `priority` (line 8) before an undefined `exclusive` region (line 9)."""
    text = """workspace [0, 10] x [0, 10]
timestep 1 s
region A = box [1, 2] x [1, 2]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
vehicle a : di { start (1.5, 1.5)
    task t : move { eventually [0, 5 s] in A and always not q3 in A } }
vehicle b : di { start (5, 5)  task t : move { eventually [0, 9 s] in A } }
priority a > b   priority b > a
exclusive Z
"""
    with pytest.raises(MtlcError) as e:
        check(parse(text, "x.mtl"))
    lines = [d.span.line for d in e.value.diagnostics]
    assert lines == sorted(lines) and lines[0] == 6 and lines[-1] == 9, lines
    assert e.value.message == e.value.diagnostics[0].message


@pytest.mark.parametrize("before", ["solver cbc", "time_limit 60 s", "weights (1, 1, 1)"])
@pytest.mark.parametrize("key, value", [("objective", "robustness"), ("clearance", "0.1 m"),
                                        ("horizon", "30 steps"), ("weights", "(1, 1, 1)")])
def test_settings_may_use_the_task_options_names(before, key, value):
    """`objective`, `clearance`, `horizon` and `weights` are task options and settings.
    After a setting whose value is a quantity or a vector, the parser's state is the one a
    task option would follow too; the settings block must still read them as settings
    (`objective robustness` there was a syntax error until session 6)."""
    text = (f"mission t\nworkspace [0, 4] x [0, 4]\ntimestep 0.2 s\n"
            f"settings {{\n    {before}\n    {key} {value}\n}}\n")
    tree = parse(text, "t.mtl")
    settings = next(d for d in tree.decls if type(d).__name__ == "Settings")
    assert [p.name for p in settings.params] == [before.split()[0], key]


def test_the_parser_tables_are_cached_and_a_broken_cache_is_rebuilt(tmp_path, monkeypatch,
                                                                     capsys):
    """Lark's tables live in the user's cache directory; a damaged file there is no error."""
    from mtlc import parser as mod

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cache = tmp_path / "mtlc" / "mtl-grammar.lark-cache"
    for damage in (None, b"not a lark cache\n", b""):
        if damage is not None:
            cache.write_bytes(damage)
        mod._lark.cache_clear()
        assert parse("mission m\nworkspace [0, 1] x [0, 1]\ntimestep 1 s\n", "m.mtl").decls
        assert cache.stat().st_size > 1000
    monkeypatch.setenv("XDG_CACHE_HOME", "/proc/no-such-dir")  # nowhere to write: no cache
    mod._lark.cache_clear()
    assert parse("mission m\nworkspace [0, 1] x [0, 1]\ntimestep 1 s\n", "m.mtl").decls
    mod._lark.cache_clear()
    assert capsys.readouterr() == ("", "")


def test_every_golden_error_says_what_to_write_instead():
    for case in CASES:
        text = case.with_suffix(".err").read_text()
        errors = text.count(": error: ")
        assert errors and text.count("\n  hint: ") >= errors, case.name


_BASE = """mission t
workspace [0, 6] x [0, 6]
timestep 0.5 s
settings { min_separation 0.5 m }
region A = box [1, 2] x [1, 2]
region B = box [4, 5] x [4, 5]
model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }
model lti = linear { A [[1, 0], [0, 1]]  B [[1, 0], [0, 1]]  max_input (1, 1) }
vehicle r : di { start (1.5, 1.5)  task go : move { eventually [0, 10 s] in B } }
vehicle s : lti { state (4.5, 1.5)  task go : move { eventually [0, 10 s] in A } }
priority r > s
"""


@pytest.mark.parametrize("old, new", [
    ("min_separation 0.5 m", "min_separation -1 m"),
    ("min_separation 0.5 m", "min_separation 0.5 m  min_separation 1 m"),
    ("min_separation 0.5 m", "solver gurobi"),
    ("timestep 0.5 s", "timestep 2 m"),
    ("timestep 0.5 s", "timestep 0 Hz"),
    ("workspace [0, 6] x [0, 6]", "workspace [0, 6]"),
    ("box [4, 5] x [4, 5]", "box [4, 5] x [4, 4]"),
    ("box [4, 5] x [4, 5]", "box [4, 5]"),
    ("box [4, 5] x [4, 5]", "polytope { x + y <= 9; x + y >= 9; x >= 0 }"),
    ("box [4, 5] x [4, 5]", "polytope { x <= 5; 2 >= 1 }"),
    ("box [4, 5] x [4, 5]", "polytope { x <= 5; z >= 1 }"),
    ("box [4, 5] x [4, 5]", "A at altitude [0, 1]"),
    ("region B = box [4, 5] x [4, 5]", "region B = box [4, 5] x [4, 5]\nregion A = box [0, 1] x [0, 1]"),
    ("max_accel 1 m/s^2", "max_accel -1 m/s^2"),
    ("max_speed 1 m/s }", "max_speed 1 m/s  mode move { max_speed 1 m/s } }"),
    ("max_input (1, 1)", "max_input (1, -1)"),
    ("max_input (1, 1)", "max_input (1, 1)  min_state (0, 5)  max_state (6, 4)"),
    ("A [[1, 0], [0, 1]]  ", ""),
    ("A [[1, 0], [0, 1]]", "A [[1, 0], [0]]"),
    ("B [[1, 0], [0, 1]]", "B [[1, 0]]"),
    ("max_input (1, 1) }", "max_input (1, 1)  position (0, 5) }"),
    ("state (4.5, 1.5)  ", ""),
    ("start (1.5, 1.5)", "start (9, 1.5)"),
    ("start (1.5, 1.5)", "start 1"),
    ("task go : move { eventually [0, 10 s] in B } }",
     "task go : move { eventually [0, 10 s] in B }  task go : move { in B } }"),
    ("in B } }", "in B  end eventually [0, 1 s] in B } }"),
    ("in B } }", "in B  horizon 0 steps } }"),
    ("in B } }", "in B  weights (1, -1) } }"),
    ("in B } }", "in B  clearance -1 m } }"),
    ("[0, 10 s] in B", "[-1 s, 10 s] in B"),
    ("[0, 10 s] in B", "[8 s, 2 s] in B"),
    ("[0, 10 s] in B", "[0, 10 m] in B"),
    ("priority r > s", "priority r > t"),
    ("priority r > s", "priority r > s > r"),
    ("vehicle s : lti", "vehicle r : lti"),
])
def test_every_check_error_has_a_hint(old, new):
    assert _BASE.count(old) == 1, old
    text = _BASE.replace(old, new)
    with pytest.raises(MtlcError) as e:
        check(parse(text, "t.mtl"))
    for d in e.value.diagnostics:
        assert d.hint and d.span is not None, (d.message, d.hint)


def test_the_checker_cannot_report_an_error_without_a_hint():
    """Every call of Checker.error passes a hint (the parameter is required, so a call
    without one would be a TypeError the user sees only when it is reached)."""
    import ast as pyast
    import mtlc.checker

    src = Path(mtlc.checker.__file__).read_text()
    for node in pyast.walk(pyast.parse(src)):
        if (isinstance(node, pyast.Call) and isinstance(node.func, pyast.Attribute)
                and node.func.attr == "error"):
            assert len(node.args) + len(node.keywords) == 3, node.lineno
            hint = node.args[2] if len(node.args) == 3 else node.keywords[0].value
            assert not (isinstance(hint, pyast.Constant) and hint.value is None), node.lineno


def test_a_byte_order_mark_is_not_part_of_the_text(tmp_path):
    """Some Windows editors save UTF-8 with a byte-order mark first: it was an "unexpected
    character '\\ufeff'" at 1:1; now the file reads as without it, columns included."""
    text = (FIXTURES / "interval-empty.mtl").read_text()
    plain, marked = tmp_path / "plain.mtl", tmp_path / "marked.mtl"
    plain.write_text(text)
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert read_source(marked).text == read_source(plain).text == text


def test_a_long_chain_of_one_operator_is_not_deep_nesting():
    """`eventually in G and eventually in G and ...` 100 times was "the formula nests more
    than 60 levels deep", reported at two places: a chain of `and` (or of `or`) counts
    one level, and keeps the grammar's left-nested pairs."""
    from mtlc.model import Op

    head = ("workspace [0, 10] x [0, 10]\ntimestep 0.5 s\nregion G = box [7, 8] x [7, 8]\n"
            "model di = double_integrator { max_accel 1 m/s^2  max_speed 1 m/s }\n")
    for word in ("and", "or"):
        body = f" {word} ".join(["eventually [0, 10 s] in G"] * 100)
        text = head + f"vehicle r : di {{ start (1, 1)  task t : move {{ {body} }} }}\n"
        f = check(parse(text)).vehicles[0].tasks[0].formula
        depth = 0
        while f.op in (Op.AND, Op.OR):
            assert len(f.args) == 2 and f.args[1].op is Op.EVENTUALLY
            f, depth = f.args[0], depth + 1
        assert depth == 99
    deep = head + ("vehicle r : di { start (1, 1)  task t : move { " + "not " * 70
                   + "in G } }\n")
    with pytest.raises(MtlcError, match="nests more than 60 levels deep"):
        check(parse(deep))
