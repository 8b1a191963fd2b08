"""Parse ``.mtl`` text into the AST of :mod:`mtlc.ast`.

The grammar lives in ``grammars/mtl.lark``; the tree Lark builds is already shaped like the
AST, so the :class:`_ToAst` transformer is a one-line constructor call per rule. Lark's
failures (``UnexpectedCharacters``, ``UnexpectedToken``, ``UnexpectedEOF``) are turned into a
:class:`ParseError` that speaks of the language ("expected a region name after `in`"), not
of Lark's terminal names.
"""

from __future__ import annotations

import difflib
import logging
import os
import re
from functools import lru_cache
from importlib import resources
from pathlib import Path

from lark import Lark, Token, Transformer, v_args
from lark import logger as lark_logger
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from mtlc import ast
from mtlc.cache import user_cache_dir
from mtlc.errors import ParseError, Source, Span, UsageError, missing_file

GRAMMAR = "mtl.lark"  # package data of mtlc.grammars (the top-level grammars/ folder)
MAX_BYTES = 1_000_000  # a mission is a few kB; this bounds the worst-case parse time


@lru_cache(maxsize=1)
def _lark() -> Lark:
    """The LALR parser of the grammar. Building its tables is most of a `mtlc check`'s
    parse, so Lark keeps them between runs in the user's cache directory (mtlc.cache; Lark
    checks the file against the grammar and its own version, and rebuilds when either
    changed)."""
    text = resources.files("mtlc.grammars").joinpath(GRAMMAR).read_text(encoding="utf-8")
    quiet = lark_logger.level
    lark_logger.setLevel(logging.CRITICAL)  # an unreadable or unwritable cache: no cache
    try:
        return Lark(text, parser="lalr", propagate_positions=True, maybe_placeholders=False,
                    cache=_cache_file())
    finally:
        lark_logger.setLevel(quiet)


def _cache_file() -> str | bool:
    """The tables' file in the user's cache directory (mtlc.cache), or False: no cache."""
    folder = user_cache_dir()
    return False if folder is None else os.path.join(folder, "mtl-grammar.lark-cache")


def _span(meta) -> Span:
    if getattr(meta, "empty", False):
        return ast.NO_SPAN
    return Span(meta.line, meta.column, meta.end_line, meta.end_column)


def _tok_span(tok: Token) -> Span:
    return Span(tok.line, tok.column, tok.end_line or tok.line, tok.end_column or tok.column + 1)


@v_args(meta=True)
class _ToAst(Transformer):
    """Builds AST nodes bottom-up; does no checking (that is :mod:`mtlc.checker`'s job)."""

    # values
    def number(self, meta, c):
        return float(c[0])

    def neg_number(self, meta, c):
        return -float(c[0])

    def inf_number(self, meta, c):
        return float("inf")

    def neg_inf_number(self, meta, c):
        return -float("inf")

    def quantity(self, meta, c):
        return ast.Quantity(c[0], str(c[1]) if len(c) > 1 else None, span=_span(meta))

    def vector(self, meta, c):
        unit = str(c[-1]) if isinstance(c[-1], Token) else None
        items = tuple(x for x in c if isinstance(x, float))
        return ast.Vector(items, unit, span=_span(meta))

    def row(self, meta, c):
        return tuple(c)

    def matrix(self, meta, c):
        rows = tuple(r for r in c if not isinstance(r, Token))
        return ast.Matrix(rows, str(c[-1]) if isinstance(c[-1], Token) else None, span=_span(meta))

    def ident(self, meta, c):
        return ast.Ident(str(c[0]), span=_tok_span(c[0]))

    def param(self, meta, c):
        return ast.Param(str(c[0]), c[1], span=_span(meta))

    def range(self, meta, c):
        return ast.Range(c[0], c[1], span=_span(meta))

    # formulas
    def bound(self, meta, c):
        return ast.Bound(c[0], str(c[1]) if len(c) > 1 else None, span=_span(meta))

    def inf_bound(self, meta, c):
        return ast.Bound(None, None, span=_span(meta))

    def interval(self, meta, c):
        return ast.Interval(c[0], c[1], span=_span(meta))

    def true(self, meta, c):
        return ast.TrueF(span=_span(meta))

    def false(self, meta, c):
        return ast.FalseF(span=_span(meta))

    def in_self(self, meta, c):
        return ast.InRegion(str(c[0]), None, span=_span(meta), region_span=_tok_span(c[0]))

    def in_other(self, meta, c):
        return ast.InRegion(str(c[1]), str(c[0]), span=_span(meta), region_span=_tok_span(c[1]))

    def not_(self, meta, c):
        return ast.Not(c[0], span=_span(meta))

    def next_(self, meta, c):
        return ast.Next(c[0], span=_span(meta))

    def and_(self, meta, c):
        return ast.And(c[0], c[1], span=_span(meta))

    def or_(self, meta, c):
        return ast.Or(c[0], c[1], span=_span(meta))

    def implies(self, meta, c):
        return ast.Implies(c[0], c[1], span=_span(meta))

    def _temporal(self, cls, meta, c):
        interval = c[0] if isinstance(c[0], ast.Interval) else None
        rest = c[1:] if interval is not None else c
        return cls(interval, *rest, span=_span(meta))

    def eventually(self, meta, c):
        return self._temporal(ast.Eventually, meta, c)

    def always(self, meta, c):
        return self._temporal(ast.Always, meta, c)

    def until(self, meta, c):
        if isinstance(c[1], ast.Interval):
            return ast.Until(c[1], c[0], c[2], span=_span(meta))
        return ast.Until(None, c[0], c[1], span=_span(meta))

    # regions
    def box(self, meta, c):
        return ast.Box(tuple(c), span=_span(meta))

    def scaled_term(self, meta, c):
        return (c[0], str(c[1]) if len(c) > 1 else None)

    def coord_term(self, meta, c):
        return (1.0, str(c[0]))

    def neg_lterm(self, meta, c):
        return (-1.0, str(c[0]))

    def plus_term(self, meta, c):
        return c[0]

    def minus_term(self, meta, c):
        return (-c[0][0], c[0][1])

    def linexpr(self, meta, c):
        return tuple(c)

    def halfspace(self, meta, c):
        return ast.Halfspace(c[0], str(c[1]), c[2], span=_span(meta))

    def polytope(self, meta, c):
        return ast.Polytope(tuple(c), span=_span(meta))

    def ref(self, meta, c):
        return ast.RegionRef(str(c[0]), span=_tok_span(c[0]))

    def band(self, meta, c):
        return ast.Band(c[0], c[1], span=_span(meta))

    def union(self, meta, c):
        return ast.Union_(c[0], c[1], span=_span(meta))

    def difference(self, meta, c):
        return ast.Difference(c[0], c[1], span=_span(meta))

    # declarations
    def mission(self, meta, c):
        return ast.MissionName(str(c[0]), span=_span(meta))

    def workspace(self, meta, c):
        return ast.Workspace(tuple(c), span=_span(meta))

    def timestep(self, meta, c):
        return ast.Timestep(c[0], span=_span(meta))

    def origin(self, meta, c):
        return ast.Origin(c[0], c[1], c[2], span=_span(meta))

    def settings(self, meta, c):
        return ast.Settings(tuple(c), span=_span(meta))

    def region(self, meta, c):
        return ast.RegionDecl(str(c[0]), c[1], span=_span(meta), name_span=_tok_span(c[0]))

    def _names(self, c):
        return tuple(ast.Ident(str(t), span=_tok_span(t)) for t in c)

    def obstacle(self, meta, c):
        return ast.ObstacleDecl(self._names(c), span=_span(meta))

    def exclusive(self, meta, c):
        return ast.ExclusiveDecl(self._names(c), span=_span(meta))

    def priority(self, meta, c):
        return ast.PriorityDecl(self._names(c), span=_span(meta))

    def mode_block(self, meta, c):
        return ast.ModeBlock(str(c[0]), tuple(c[1:]), span=_span(meta))

    def edge(self, meta, c):
        a, b = self._names(c)
        return ast.EdgeDecl(a, b, False, span=_span(meta))

    def no_edge(self, meta, c):
        a, b = self._names(c)
        return ast.EdgeDecl(a, b, True, span=_span(meta))

    def guard(self, meta, c):
        a, b = self._names(c[:2])
        return ast.GuardDecl(a, b, tuple(c[2:]), span=_span(meta))

    def model(self, meta, c):
        name, kind, *items = c
        pick = lambda cls: tuple(i for i in items if isinstance(i, cls))  # noqa: E731
        return ast.ModelDecl(str(name), ast.Ident(str(kind), span=_tok_span(kind)),
                             pick(ast.Param), pick(ast.ModeBlock), pick(ast.EdgeDecl),
                             pick(ast.GuardDecl), span=_span(meta), name_span=_tok_span(name))

    def end_clause(self, meta, c):
        return ("end", c[0])

    def horizon_clause(self, meta, c):
        return ("horizon", c[-1])

    def weights_clause(self, meta, c):
        return ("weights", c[-1])

    def objective_clause(self, meta, c):
        return ("objective", ast.Ident(str(c[-1]), span=_tok_span(c[-1])))

    def clearance_clause(self, meta, c):
        return ("clearance", c[-1])

    def task(self, meta, c):
        name, mode, formula, *opts = c
        return ast.TaskDecl(str(name), ast.Ident(str(mode), span=_tok_span(mode)), formula,
                            span=_span(meta), name_span=_tok_span(name),
                            **{k: v for k, v in opts})

    def vehicle(self, meta, c):
        name, model, *items = c
        return ast.VehicleDecl(str(name), ast.Ident(str(model), span=_tok_span(model)),
                               tuple(i for i in items if isinstance(i, ast.Param)),
                               tuple(i for i in items if isinstance(i, ast.TaskDecl)),
                               span=_span(meta), name_span=_tok_span(name))

    def start(self, meta, c):
        return ast.MissionFile(tuple(c), span=_span(meta))


# What each terminal is called in the language's own terms.
_TERMINAL_WORDS = {
    "NAME": "a name", "NUMBER": "a number", "UNIT": "a unit", "COORD": "a coordinate (x, y, z)",
    "CMP": "`<=` or `>=`", "_BY": "`x`", "LBRACE": "`{`", "RBRACE": "`}`", "LPAR": "`(`",
    "RPAR": "`)`", "LSQB": "`[`", "RSQB": "`]`", "COMMA": "`,`", "COLON": "`:`", "EQUAL": "`=`",
    "SEMICOLON": "`;`", "MINUS": "`-`", "PLUS": "`+`", "VBAR": "`|`", "MORETHAN": "`>`",
    "__ANON_0": "`->`", "_INF": "`inf`", "$END": "the end of the file",
}

# After these words, say what should follow in the user's terms, and an example of it (the
# hint).
_AFTER = {
    "in": ("expected a region name after `in`",
          "`in A`, with `A` declared by `region A = ...`"),
    "region": ("expected a region name after `region`",
              "`region A = box [0, 1] x [0, 1]`"),
    "vehicle": ("expected a vehicle name after `vehicle`",
               "`vehicle q1 : quad { start (1, 1, 0)  task ... }`"),
    "task": ("expected a sub-task name after `task`",
            "`task go : steer { eventually [0, 5 s] in C }`"),
    "model": ("expected a model name after `model`",
             "`model quad = quadrotor { }`"),
    "obstacle": ("expected a region name after `obstacle`",
                "`obstacle wall, pillar`"),
    "exclusive": ("expected a region name after `exclusive`",
                 "`exclusive door`"),
    "eventually": ("expected an interval `[lo, hi]` or a formula after `eventually`",
                  "`eventually [0, 5 s] in C`"),
    "always": ("expected an interval `[lo, hi]` or a formula after `always`",
              "`always [0, 5 s] not in O`, or `always not in O` for the whole sub-task"),
    "until": ("expected an interval `[lo, hi]` or a formula after `until`",
             "`in D until [0, 8 s] not q1 in C`"),
    "not": ("expected a formula after `not`",
           "`not in O`"),
    "next": ("expected a formula after `next`",
            "`next in C`"),
    "and": ("expected a formula after `and`",
           "`in A and eventually [0, 5 s] in B`"),
    "or": ("expected a formula after `or`",
          "`in A or in B`"),
    "implies": ("expected a formula after `implies`",
               "`in A implies next in B`"),
    "box": ("expected a range `[lo, hi]` after `box`",
           "`box [0, 1] x [0, 1]` (and `x [z0, z1]` for altitudes)"),
    "workspace": ("expected a range `[lo, hi]` after `workspace`",
                 "`workspace [0, 10] x [0, 10] x [0, 3]`"),
    "timestep": ("expected a duration such as `0.2 s` or `5 Hz` after `timestep`",
                "`timestep 0.2 s` or `timestep 5 Hz`"),
    "origin": ("expected `LAT, LON, ALT` after `origin` (degrees, degrees, metres)",
              "`origin 47.397742, 8.545594, 488 m`"),
}


KEYWORDS = ("eventually", "always", "until", "next", "not", "and", "or", "implies", "true",
            "false", "region", "vehicle", "task", "model", "mission", "workspace", "timestep",
            "origin", "settings", "obstacle", "exclusive", "priority", "polytope", "altitude", "horizon",
            "weights", "objective", "clearance", "mode", "edge", "guard", "box", "quadrotor",
            "double_integrator", "linear", "automaton", "start", "velocity", "state")


def _describe(expected: set[str]) -> str:
    words = sorted({_TERMINAL_WORDS.get(t, f"`{t.lower()}`") for t in expected})
    if len(words) > 6:
        words = words[:6] + ["..."]
    return ", ".join(words)


def _previous_word(text: str, pos: int) -> str:
    m = re.search(r"([A-Za-z_][A-Za-z0-9_']*)\s*$", text[:pos])
    return m.group(1) if m else ""


def _to_parse_error(e: UnexpectedInput, source: Source) -> ParseError:
    line, column = max(e.line, 1), max(e.column, 1)
    pos = e.pos_in_stream if e.pos_in_stream is not None else len(source.text)
    span = Span.point(line, column)
    found: str
    if isinstance(e, UnexpectedCharacters):
        ch = source.text[pos] if pos < len(source.text) else ""
        found = f"unexpected character {ch!r}"
        expected = set(e.allowed or ())
    elif isinstance(e, UnexpectedToken):
        tok = e.token
        if tok.type == "$END":
            found = "unexpected end of file"
            span = _end_span(source)
            pos = len(source.text)
        else:
            found = f"unexpected `{tok}`"
            span = _tok_span(tok)
            pos = tok.start_pos if tok.start_pos is not None else pos
        expected = set(e.expected or ())
    else:  # UnexpectedEOF
        found = "unexpected end of file"
        span = _end_span(source)
        pos = len(source.text)
        expected = set(getattr(e, "expected", ()) or ())
    prev = _previous_word(source.text, pos)
    at = source.text.rfind(prev, 0, pos)
    # `obstacle A | B`, `exclusive box [..]`: a declaration that lists region names
    line_start = source.text.rfind("\n", 0, pos) + 1
    listing = re.match(r"\s*(obstacle|exclusive)\b", source.text[line_start:pos])
    before = _previous_word(source.text, at)
    if prev in ("box", "polytope") and (before == "in" or listing and before == listing.group(1)):
        # `in box [..]`: the region written out where its name goes
        word = "in" if before == "in" else listing.group(1)
        line = source.text.count("\n", 0, at) + 1
        column = at - source.text.rfind("\n", 0, at)
        span = Span(line, column, line, column + len(prev))
        name = {"in": "goal", "obstacle": "wall", "exclusive": "door"}[word]
        return ParseError(f"`{word}` takes a region's name, not a `{prev}`", span,
                          f"declare it first, e.g. `region {name} = {prev} ...`, and write "
                          f"`{word} {name}`", source=source)
    if {"REGION", "VEHICLE", "MODEL"} <= expected and prev not in _AFTER:
        message = f"{found}; expected a declaration (`region`, `model`, `vehicle`, `priority`, ...)"
    elif prev in _AFTER:
        message = f"{_AFTER[prev][0]}, found {found.removeprefix('unexpected ')}"
    elif expected:
        message = f"{found}; expected {_describe(expected)}"
    else:
        message = found
    hint = None
    close = difflib.get_close_matches(prev, KEYWORDS, n=1, cutoff=0.75) if prev not in KEYWORDS else []
    at_end = found == "unexpected end of file"
    unclosed = _unclosed(source.text, pos)
    declaring = (isinstance(e, UnexpectedToken) and not at_end
                 and str(e.token) in _DECLARATIONS)
    odd = source.text[pos] if isinstance(e, UnexpectedCharacters) and pos < len(source.text) else ""
    if odd.isalpha() and not odd.isascii():
        hint = (f"names are ASCII letters, digits and `_` (primes may end one: `A'`); "
                f"`{odd}` is not one of them")
    elif close:
        hint = f"`{prev}` is not a keyword; did you mean `{close[0]}`?"
    elif (isinstance(e, UnexpectedToken) and str(e.token) in ("<=", ">=", "=", "<", ">")
          and _inside_polytope(source.text, pos)):
        hint = "a polytope's halfspaces are separated by `;`: `{ x + y <= 3; x >= 0 }`"
    elif listing and not at_end:
        word = listing.group(1)
        message = f"{found}; `{word}` takes a list of region names"
        hint = (f"separate the names with commas; for a union or a shape, declare a region "
                f"first (`region walls = A | B`, then `{word} walls`)")
    elif unclosed is not None and prev not in _AFTER and (at_end or declaring):
        char, ln, opener = unclosed
        hint = (f"the `{char}` on line {ln} ({opener}) is never closed: end it with "
                f"`{_CLOSING[char]}`")
    elif "UNIT" in expected and prev not in _AFTER:
        hint = "quantities take a unit after the number, e.g. `0.5 m/s`, `5 s`, `10 steps`"
    elif prev in _AFTER:
        hint = f"for example {_AFTER[prev][1]}"
    else:
        hint = _syntax_hint(source.text, pos)
    return ParseError(message, span, hint, source=source)


# where docs/language.md shows each declaration's syntax
_SECTIONS = {"region": "Regions", "obstacle": "Regions", "exclusive": "Regions",
             "model": "Models", "vehicle": "Vehicles and sub-tasks", "task": "Formulas",
             "priority": "Vehicles and sub-tasks"}


def _syntax_hint(text: str, pos: int) -> str:
    """The hint of a syntax error nothing more specific explains: the section of
    docs/language.md that shows the syntax of the declaration (or formula) it is in."""
    words = re.findall(r"(?m)^\s*(\w+)|\b(task)\b", text[:pos])
    last = next((a or b for a, b in reversed(words) if (a or b) in _DECLARATIONS | {"task"}),
                None)
    section = _SECTIONS.get(last, "Declarations")
    return f"docs/language.md, \"{section}\", shows the syntax with examples"


def _inside_polytope(text: str, pos: int) -> bool:
    """Whether ``pos`` lies between a `polytope {` and its closing brace."""
    opened = text.rfind("polytope", 0, pos)
    return opened >= 0 and "{" in text[opened:pos] and "}" not in text[opened:pos]


_CLOSING = {"{": "}", "(": ")", "[": "]"}
_DECLARATIONS = {"mission", "workspace", "timestep", "origin", "settings", "region",
                 "obstacle", "exclusive", "model", "vehicle", "priority"}


def _unclosed(text: str, pos: int):
    """The innermost bracket still open at ``pos`` (comments skipped), as (bracket, line,
    the start of its line, stripped), or None when every one is closed."""
    stack = []
    line, i = 1, 0
    starts = [0]
    while i < min(pos, len(text)):
        c = text[i]
        if c == "#":
            while i < len(text) and text[i] != "\n":
                i += 1
            continue
        if c == "\n":
            line += 1
            starts.append(i + 1)
        elif c in _CLOSING:
            stack.append((c, line))
        elif c in _CLOSING.values() and stack and _CLOSING[stack[-1][0]] == c:
            stack.pop()
        i += 1
    if not stack:
        return None
    char, ln = stack[-1]
    opener = text[starts[ln - 1]:].split("\n", 1)[0].strip()
    if len(opener) > 40:
        opener = opener[:37] + "..."
    return char, ln, f"`{opener}`"


def _end_span(source: Source) -> Span:
    lines = source.text.splitlines() or [""]
    return Span.point(len(lines), len(lines[-1]) + 1)


def parse(text: str, path: str = "<string>") -> ast.MissionFile:
    """Parse mission text into an :class:`ast.MissionFile`; raise :class:`ParseError`."""
    source = Source(path, text)
    if "\x00" in text:
        raise ParseError("this is not a text file (it contains NUL bytes)", source=source,
                         hint="a mission is a plain-text `.mtl` file; is this the right path?")
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as e:
        raise _to_parse_error(e, source) from None
    try:
        return _ToAst().transform(tree)
    except RecursionError:
        raise ParseError("the file nests too deeply for mtlc to read", Span.point(1, 1),
                         "split the formula into sub-tasks or named parts", source=source) from None


def read_source(path: str | Path) -> Source:
    """Read a mission file as text; a missing or unreadable file is a usage error."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise missing_file(p) from None
    except IsADirectoryError:
        found = sorted(q.name for q in p.glob("*.mtl"))[:6]
        raise UsageError(f"{p} is a directory, not a mission file",
                         hint=f"name one of its missions: {', '.join(found)}" if found
                         else "name a `.mtl` file") from None
    except OSError as e:
        raise UsageError(f"cannot read {p}: {e.strerror}",
                         hint="check the file's permissions") from None
    if len(data) > MAX_BYTES:
        raise ParseError(f"{p} is {len(data)} bytes; mission files are limited to {MAX_BYTES}",
                         source=Source(str(p), ""),
                         hint="is this the right file? a mission of many vehicles fits in a few "
                              "kilobytes")
    try:
        # (a byte-order mark, as some Windows editors write first, is not part of the text)
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        before = data[data.rfind(b"\n", 0, e.start) + 1:e.start].decode("utf-8")
        shown = data.decode("utf-8", errors="replace")
        raise ParseError(f"this is not a UTF-8 text file (byte {e.start} is not UTF-8)",
                         Span.point(line, len(before) + 1),
                         "save the file with the UTF-8 encoding (an editor's \"save with encoding\")",
                         source=Source(str(p), shown)) from None
    return Source(str(p), text)


def parse_file(path: str | Path) -> tuple[ast.MissionFile, Source]:
    source = read_source(path)
    return parse(source.text, source.path), source
