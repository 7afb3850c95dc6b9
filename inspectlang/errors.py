"""One finding type (:class:`Diagnostic`, with its one renderer) and one error base class that
carries it, with a subclass per pipeline stage."""

from __future__ import annotations

import dataclasses
import re
from typing import Sequence

from inspectlang._dataclasses import dataclass


@dataclass(frozen=True)
class SourcePos:
    """Where something is in a file; lines and columns count from 1."""

    line: int
    column: int
    end_line: int | None = None
    end_column: int | None = None


UNNAMED = "<program>"  # what a finding with no file is called


@dataclass(frozen=True)
class Diagnostic:
    """One finding, wherever it comes from (the parser, the language rules, the checker, any
    stage's error): ``severity`` is "error", "warning" or "fault"; ``line``/``column`` count
    from 1 (None: unknown). ``file``, the quoted ``source_line`` and the ``label`` (a short
    code editors show, e.g. "syntax") are known for some findings only.

    :meth:`format` is the one renderer: ``FILE:LINE:COL: severity: message``, then the
    source line with a caret and the hint.
    """

    severity: str
    line: int | None
    column: int | None
    message: str
    hint: str | None = None
    file: str | None = None
    source_line: str | None = None
    label: str | None = None

    def where(self, file: str | None = None, unnamed: str = UNNAMED) -> str:
        """``FILE:LINE:COL`` (the column only with a line); ``file`` overrides the finding's own,
        ``unnamed`` stands in when neither is known."""
        parts = [file or self.file or unnamed]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)

    def format(self, file: str | None = None, source: str | Sequence[str] | None = None, *,
               where: str | None = None) -> str:
        """``FILE:LINE:COL: severity: message``, then the source line with a caret and the hint.

        ``source`` is the program's text or, when formatting many diagnostics of one
        file, its lines split once with :func:`split_lines`; without it the finding's own
        ``source_line`` is quoted. ``where`` replaces the location altogether.
        """
        text = f"{where or self.where(file)}: {self.severity}: {self.message}"
        quoted = self.source_line
        if source is not None:
            lines = split_lines(source) if isinstance(source, str) else source
            quoted = (lines[self.line - 1] if self.line is not None and 0 < self.line <= len(lines)
                      else None)
        if quoted is not None and self.column is not None:
            text += quote_source(quoted, self.column)
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text

    def to_dict(self) -> dict:
        """``severity``, ``line``, ``column``, ``message`` and ``hint`` (what `check --format
        json` lists for each finding, after its file)."""
        return {"severity": self.severity, "line": self.line, "column": self.column,
                "message": self.message, "hint": self.hint}


def _carried(name: str) -> property:
    """An InspectError attribute that reads and writes the error's Diagnostic."""

    def get(self):
        return getattr(self.diagnostic, name)

    def put(self, value) -> None:
        self.diagnostic = dataclasses.replace(self.diagnostic, **{name: value})

    return property(get, put, doc=f"The finding's ``{name}``.")


class InspectError(Exception):
    """Base of every user-facing error: it carries its finding as a :class:`Diagnostic`
    (``diagnostic``, whose severity is the class's ``kind``).

    ``str(err)`` is the full message a user sees: ``FILE:LINE:COL: error: ...``
    followed, when the source line is known, by that line and a caret, and by
    a hint saying what to do.
    """

    kind = "error"
    exit_code = 1  # what the CLI exits with when this error reaches it

    message = _carried("message")
    file = _carried("file")
    line = _carried("line")
    column = _carried("column")
    source_line = _carried("source_line")
    hint = _carried("hint")
    label = _carried("label")

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        source_line: str | None = None,
        hint: str | None = None,
        label: str | None = None,
    ):
        super().__init__(message)
        self.diagnostic = Diagnostic(self.kind, line, column, message, hint, file, source_line, label)

    @property
    def location(self) -> str:
        """``FILE:LINE:COL``; ``inspectlang`` for a command-line problem (no file to point at)."""
        if self.file is None and self.line is None:
            return "inspectlang"
        return self.diagnostic.where(unnamed="<input>")

    def __str__(self) -> str:
        return self.diagnostic.format(where=self.location)


SOURCE_WINDOW = 100  # characters of a source line quoted around a caret
_LINE_END = re.compile(r"\r\n?|\n")
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def quote_source(line: str, column: int) -> str:
    """The two lines under a message: ``line`` and a caret below ``column`` (from 1).

    A long line is clipped to a window of :data:`SOURCE_WINDOW` characters round
    the caret, with ``...`` where text is cut (as rustc and clang do), so that a
    thousand diagnostics on one long line print a thousand short excerpts rather
    than the line a thousand times. Control characters become U+FFFD.
    """
    line = line.rstrip("\r\n")
    caret = max(column - 1, 0)
    start, end = 0, len(line)
    if end > SOURCE_WINDOW:
        start = min(max(caret - SOURCE_WINDOW // 2, 0), max(end - SOURCE_WINDOW, 0))
        end = start + SOURCE_WINDOW
    # only the window is cleaned: a tab shows as one space, so columns stay where they were
    window = escape_controls(line[start:end].expandtabs(1), keep="")
    shown = ("..." if start else "") + window + ("..." if end < len(line) else "")
    offset = caret - start + (3 if start else 0)
    return f"\n    {shown}\n    {' ' * offset}^"


def escape_controls(text: str, keep: str = "\t\n") -> str:
    """``text`` with every control character outside ``keep`` shown as U+FFFD: a binary
    or hostile file must not drive the terminal (escape sequences, bells)."""
    if not _CONTROL.search(text):
        return text
    return "".join("\ufffd" if _is_control(c) and c not in keep else c for c in text)


def split_lines(text: str) -> list[str]:
    """The lines of a source as the parser counts them: LF, CR LF and a lone CR end a line
    (``str.splitlines`` also splits at form feeds and U+2028, which the parser does not)."""
    return _LINE_END.split(text)


def _is_control(char: str) -> bool:
    code = ord(char)
    return code < 0x20 or 0x7F <= code <= 0x9F


class ParseError(InspectError):
    """A .insp text that does not follow the grammar."""


class SemanticError(InspectError):
    """A .insp program that parses but breaks a language rule (break outside repeat, ...)."""


MAX_SHOWN = 20  # errors printed per file before a closing "N more" line (clang's default)


class ErrorGroup(InspectError):
    """Several errors reported at once (every semantic error, not only the first)."""

    def __init__(self, errors: list[InspectError]):
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(first.message, file=first.file, line=first.line, column=first.column,
                         source_line=first.source_line, hint=first.hint, label=first.label)

    def __str__(self) -> str:
        return self.format()

    def format(self, limit: int | None = MAX_SHOWN, how: str = "fix these first") -> str:
        """Every error, or the first ``limit`` and a closing "N more" line (None or 0: all);
        ``how`` tells the reader what to do about the rest."""
        shown = self.errors if not limit else self.errors[:limit]
        return "\n".join([str(e) for e in shown] + capped_line(len(self.errors), limit, how))


def capped_line(total: int, limit: int | None, how: str = "fix these first") -> list[str]:
    """The closing line of a capped listing (``[]`` when nothing was left out): a file
    with thousands of mistakes must not print megabytes."""
    more = total - limit if limit else 0
    if more <= 0:
        return []
    return [f"... and {more} more error{'s' * (more != 1)} ({how})"]


class ExpansionError(InspectError):
    """A dry run that cannot finish (too many executes, undefined names)."""


class InduceError(InspectError):
    """An induction request that cannot be met (empty input, bad label, disagreeing sequences)."""


class LibraryError(InspectError):
    """A library.toml (or its folder) that is missing, malformed or inconsistent."""

    exit_code = 2


class CheckError(InspectError):
    """A program the static checker rejects."""


class RigError(InspectError):
    """A rig TOML that is missing, malformed or physically inconsistent."""


class SimulationError(InspectError):
    """Something the simulator or the scripted operator cannot do (impossible route, ...)."""


class DemoError(InspectError):
    """A demonstration file that is missing, truncated, corrupted or inconsistent."""


class InferenceError(InspectError):
    """Goal inference that cannot run on the given input."""


class ModelError(InspectError):
    """A model file that is missing, corrupted, unsafe or does not fit its use."""


class ExplainError(InspectError):
    """An explanation request that cannot be met (unknown object, no model, time off the record)."""


class RuntimeFault(InspectError):
    """A program run that stopped early: time limit, stuck robot, collisions, interrupt."""

    kind = "fault"


class UsageError(InspectError):
    """Bad command-line use that argparse itself cannot see (exit code 2)."""

    exit_code = 2
