"""One error base class with a source position; a subclass per pipeline stage."""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class SourcePos:
    """Where something is in a file; lines and columns count from 1."""

    line: int
    column: int
    end_line: int | None = None
    end_column: int | None = None


class InspectError(Exception):
    """Base of every user-facing error.

    ``str(err)`` is the full message a user sees: ``FILE:LINE:COL: error: ...``
    followed, when the source line is known, by that line and a caret, and by
    a hint saying what to do.
    """

    kind = "error"
    exit_code = 1  # what the CLI exits with when this error reaches it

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
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.source_line = source_line
        self.hint = hint
        self.label = label

    @property
    def location(self) -> str:
        if self.file is None and self.line is None:
            return "inspectlang"  # a command-line problem: no file to point at
        parts = [self.file or "<input>"]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)

    def __str__(self) -> str:
        text = f"{self.location}: {self.kind}: {self.message}"
        if self.source_line is not None and self.column is not None:
            text += quote_source(self.source_line, self.column)
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text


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
