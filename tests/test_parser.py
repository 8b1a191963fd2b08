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
