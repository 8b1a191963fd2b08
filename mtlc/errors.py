"""One error family for every stage, and the one renderer that prints them.

Every error a user can cause is an :class:`MtlcError` carrying a message, optionally a
:class:`Span` into a source file and a hint. :func:`render` prints the
``file:line:col: error: message`` form with the source line and a caret under the span.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class ExitCode(IntEnum):
    """The documented exit statuses of the ``mtlc`` command (docs/cli.md)."""

    OK = 0
    SPEC_ERROR = 1  # the mission file is malformed or inconsistent
    USAGE_ERROR = 2  # bad command line, missing file
    NO_PLAN = 3  # a sub-task is infeasible or timed out without a solution
    INTERNAL_ERROR = 4  # solver crash, monitor disagreement: a bug or a broken install


@dataclass(frozen=True, slots=True)
class Span:
    """A region of source text: 1-based line and column of its first and last character."""

    line: int
    column: int
    end_line: int
    end_column: int

    @staticmethod
    def point(line: int, column: int) -> "Span":
        return Span(line, column, line, column + 1)


@dataclass(frozen=True, slots=True)
class Source:
    """A mission file's name and text, kept so errors can quote the offending line."""

    path: str
    text: str

    def line(self, number: int) -> str:
        lines = self.text.splitlines()
        return lines[number - 1] if 0 < number <= len(lines) else ""


@dataclass
class Diagnostic:
    """One problem: a message, where it is, and how to fix it if we can tell."""

    message: str
    span: Span | None = None
    hint: str | None = None
    severity: str = "error"


class MtlcError(Exception):
    """Base of every error mtlc reports to a user. Carries one or more diagnostics."""

    exit_code = ExitCode.SPEC_ERROR

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None,
                 *, diagnostics: list[Diagnostic] | None = None, source: Source | None = None):
        self.diagnostics = diagnostics or [Diagnostic(message, span, hint)]
        self.source = source
        super().__init__(message)

    @property
    def message(self) -> str:
        return self.diagnostics[0].message


class ParseError(MtlcError):
    """The text is not a mission in the language's grammar."""


class CheckError(MtlcError):
    """The mission parses but is inconsistent; holds every problem the checker found."""


class UsageError(MtlcError):
    """A bad command line: missing file, unknown option value."""

    exit_code = ExitCode.USAGE_ERROR


def missing_file(path) -> "UsageError":
    """``no such file``, with the nearest names in its folder as the hint (a typo is the
    usual cause) or what the folder holds of the same kind."""
    import difflib
    from pathlib import Path

    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        names = sorted(q.name for q in folder.iterdir() if not q.name.startswith("."))
    except OSError:
        return UsageError(f"no such file: {p}", hint=f"there is no folder {folder}")
    close = difflib.get_close_matches(p.name, names, n=1, cutoff=0.8)
    if close:
        return UsageError(f"no such file: {p}", hint=f"did you mean {folder / close[0]}?")
    same = [n for n in names if p.suffix and n.endswith(p.suffix)]
    shown = ", ".join(same[:6]) + (", ..." if len(same) > 6 else "")
    return UsageError(f"no such file: {p}",
                      hint=f"{folder} has {shown}" if same else "check the path")


class NoPlanError(MtlcError):
    """A sub-task has no solution (infeasible, or time-out without an incumbent)."""

    exit_code = ExitCode.NO_PLAN

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None, *,
                 partial=None, source: Source | None = None,
                 diagnostics: list[Diagnostic] | None = None):
        super().__init__(message, span, hint, source=source, diagnostics=diagnostics)
        self.partial = partial  # the plan of everything solved before the failure


class SolverError(MtlcError):
    """The solver is missing, crashed, or returned something we cannot read."""

    exit_code = ExitCode.INTERNAL_ERROR


class InternalError(MtlcError):
    """mtlc contradicted itself, e.g. the monitor rejects a plan the MILP accepted."""

    exit_code = ExitCode.INTERNAL_ERROR


def render(error: MtlcError) -> str:
    """Format every diagnostic of ``error`` as ``file:line:col: error: message`` with context."""
    return "\n".join(render_diagnostic(d, error.source) for d in error.diagnostics)


def render_diagnostic(diag: Diagnostic, source: Source | None) -> str:
    lines: list[str] = []
    where = source.path if source else "mtlc"
    if diag.span is not None:
        where = f"{where}:{diag.span.line}:{diag.span.column}"
    lines.append(f"{where}: {diag.severity}: {diag.message}")
    if diag.span is not None and source is not None:
        text = source.line(diag.span.line).expandtabs(1)
        if len(text) > 200:  # a minified or binary line: show the neighbourhood only
            start = max(diag.span.column - 40, 1)
            text = text[start - 1:start + 119]
            column = diag.span.column - start + 1
        else:
            column = diag.span.column
        width = 1
        if diag.span.end_line == diag.span.line:
            width = max(diag.span.end_column - diag.span.column, 1)
        width = min(width, max(len(text) - column + 1, 1))
        gutter = f"{diag.span.line:>5} | "
        lines.append(gutter + text)
        lines.append(" " * (len(gutter) + column - 1) + "^" * width)
    if diag.hint:
        lines.append(f"  hint: {diag.hint}")
    return "\n".join(lines)
