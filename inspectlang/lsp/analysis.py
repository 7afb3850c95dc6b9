"""What the language server knows about one buffer, without any LSP types.

Every function takes the buffer's text and returns plain data: positions here
are 0-based lines and 0-based code-point columns (the server converts them to
the editor's UTF-16 units). Nothing here raises for bad input: a buffer that
does not parse gets its errors as findings, and features that need a parsed
program answer nothing.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from inspectlang.errors import Diagnostic, ErrorGroup, InspectError
from inspectlang.language.ast import (
    Break, Call, Const, Def, Execute, If, Palindrome, Program, Repeat,
)
from inspectlang.language.expand import DEFAULT_DURATION
from inspectlang.language.walk import BreakSignal, Walker
from inspectlang.library import FILENAME, ORIGIN, Library, _natural, nearest_library

ERROR, WARNING = "error", "warning"
KEYWORDS = ("execute", "palindrome", "repeat", "if", "else", "break", "const", "def", "timer",
            "and", "or", "not")
HOVER_GOALS = 40  # goals shown in a hover before "..."
DRY_RUN_LIMIT = 20_000  # executes the hover's dry run may make
_WORD = re.compile(r"[A-Za-z0-9_]+")
_GOAL_ARGUMENTS = re.compile(r"\b(?:execute|palindrome)\s*\(([^()]*)$")
_USED_GOALS = re.compile(r"\b(?:execute|palindrome)\s*\(([^()]*)\)")


@dataclass(frozen=True)
class Span:
    """A range of text: 0-based lines and columns, the end exclusive."""

    line: int
    column: int
    end_line: int
    end_column: int


@dataclass(frozen=True)
class Finding:
    """One diagnostic: ``severity`` is "error" or "warning"."""

    span: Span
    severity: str
    message: str
    code: str | None = None


@dataclass(frozen=True)
class Completion:
    """One completion item: ``kind`` is "goal", "procedure", "const" or "keyword"."""

    label: str
    kind: str
    detail: str
    insert: str | None = None


# --- finding the library ----------------------------------------------------------------


def find_library(document: str | os.PathLike | None, setting: str | os.PathLike | None = None,
                 root: str | os.PathLike | None = None) -> Path | None:
    """The library.toml that checks ``document`` (see docs/editors.md).

    ``setting`` (the editor's ``inspectlang.library``, or ``lsp --library``) wins; a
    relative one is taken from ``root`` (the workspace folder). Otherwise the nearest
    library.toml in the document's folder or a folder above it; for an unsaved buffer,
    from ``root``. None: no library, so only the language's own rules are checked.
    """
    if setting:
        path = Path(setting).expanduser()
        if not path.is_absolute() and root is not None:
            path = Path(root) / path
        return path / FILENAME if path.is_dir() else path
    start = Path(document).resolve().parent if document else root
    return nearest_library(start) if start is not None else None


class LibraryCache:
    """Libraries by path, reloaded when their file changes (editing library.toml re-checks)."""

    def __init__(self):
        self._entries: dict[Path, tuple[float, Library | InspectError]] = {}

    def get(self, path: Path) -> Library | InspectError:
        """The library at ``path``, or the error that loading it raised."""
        try:
            stamp = path.stat().st_mtime_ns
        except OSError:
            stamp = -1
        cached = self._entries.get(path)
        if cached is not None and cached[0] == stamp:
            return cached[1]
        try:
            value: Library | InspectError = Library.load(path)
        except InspectError as err:
            value = err
        self._entries[path] = (stamp, value)
        return value


# --- diagnostics --------------------------------------------------------------------------


def parse_buffer(text: str, filename: str | None = None) -> tuple[Program | None, list[InspectError]]:
    """The program in ``text``, or None and every error the parser reports."""
    from inspectlang.language.parser import parse

    try:
        return parse(text, filename=filename), []
    except ErrorGroup as err:
        return None, list(err.errors)
    except InspectError as err:
        return None, [err]


def diagnose(text: str, library: Library | InspectError | None = None,
             filename: str | None = None) -> list[Finding]:
    """Syntax and language-rule errors; with a library, also the checker's findings.

    A library that failed to load is reported once, at the top of the buffer.
    """
    program, errors = parse_buffer(text, filename)
    lines = text.split("\n")
    findings = [_finding(err.diagnostic, lines, {}, err.label) for err in errors]
    if isinstance(library, InspectError):
        findings.insert(0, Finding(Span(0, 0, 0, 0), WARNING,
                                   f"the library cannot be used, so only the language rules are "
                                   f"checked: {_one_line(library)}", "library"))
    elif program is not None and library is not None:
        from inspectlang.checker import check

        starts = _statement_spans(program)
        findings += [_finding(d, lines, starts, "check") for d in check(program, library)]
    return findings


def _one_line(err: InspectError) -> str:
    text = f"{err.location}: {err.message}"
    return text + (f" (hint: {err.hint})" if err.hint else "")


def _finding(diagnostic: Diagnostic, lines: list[str], statements: dict[tuple[int, int], Span],
             code: str | None) -> Finding:
    """The editor's view of one finding: its range, severity and message (the hint below it)."""
    message = diagnostic.message + (f"\nhint: {diagnostic.hint}" if diagnostic.hint else "")
    return Finding(_span_at(lines, diagnostic.line, diagnostic.column, statements),
                   diagnostic.severity, message, code)


def _span_at(lines: list[str], line: int | None, column: int | None,
             statements: dict[tuple[int, int], Span]) -> Span:
    """The range to underline for a 1-based (line, column): a short statement whole, else the
    word there, else one character (zero-width at the end of a line)."""
    if line is None:
        return Span(0, 0, 0, 0)
    row = min(max(line - 1, 0), max(len(lines) - 1, 0))
    col = max((column or 1) - 1, 0)
    known = statements.get((line, column or 1))
    if known is not None:
        return known
    text = lines[row] if lines else ""
    match = _WORD.match(text, col)
    if match:
        return Span(row, col, row, match.end())
    return Span(row, col, row, min(col + 1, len(text)) if col < len(text) else col)


def _statement_spans(program: Program) -> dict[tuple[int, int], Span]:
    """Statement start -> the range to underline: a one-line statement whole, else its keyword."""
    spans = {}
    for node in _statements(program.body):
        pos = node.pos
        if pos is None or pos.end_line is None:
            continue
        if isinstance(node, (Execute, Palindrome, Call, Break)) and pos.end_line == pos.line:
            span = Span(pos.line - 1, pos.column - 1, pos.end_line - 1, pos.end_column - 1)
        else:
            word = {Repeat: "repeat", If: "if", Def: "def", Const: "const"}.get(type(node), "")
            span = Span(pos.line - 1, pos.column - 1, pos.line - 1, pos.column - 1 + len(word))
        spans[(pos.line, pos.column)] = span
    return spans


def _statements(stmts):
    """Every statement, depth first, in source order."""
    for stmt in stmts:
        yield stmt
        for block in _blocks(stmt):
            yield from _statements(block)


def _blocks(stmt):
    if isinstance(stmt, (Repeat, Def)):
        return (stmt.body,)
    if isinstance(stmt, If):
        return (stmt.then,) if stmt.orelse is None else (stmt.then, stmt.orelse)
    return ()


# --- formatting ---------------------------------------------------------------------------


def format_buffer(text: str) -> str | None:
    """The canonical text of the buffer; None when it does not parse (nothing to change)."""
    from inspectlang.language.formatting import canonical

    try:
        return canonical(text)
    except InspectError:
        return None


# --- hover --------------------------------------------------------------------------------


def hover(text: str, line: int, column: int, library: Library | InspectError | None = None) -> str | None:
    """Markdown for the 0-based position: the statement there, what its dry run executes and
    the goals the robot may be at before it; on a goal label, that goal from the library."""
    program, _ = parse_buffer(text)
    if program is None:
        return None
    library = library if isinstance(library, Library) else None
    node = _innermost(program.body, line + 1, column + 1)
    if node is None:
        return None
    parts = [f"```insp\n{_headline(text, node)}\n```"]
    goal = _goal_under_cursor(text, node, line, column)
    if goal is not None:
        parts.append(_describe_goal(goal, library))
    parts.append(_dry_run_text(program, node, library))
    parts.append(_positions_text(program, node, library))
    return "\n\n".join(p for p in parts if p)


def _innermost(stmts, line: int, column: int):
    """The deepest statement whose range holds the 1-based (line, column)."""
    for stmt in stmts:
        pos = stmt.pos
        if pos is None or pos.end_line is None:
            continue
        if (pos.line, pos.column) <= (line, column) < (pos.end_line, pos.end_column):
            for block in _blocks(stmt):
                inner = _innermost(block, line, column)
                if inner is not None:
                    return inner
            return stmt
    return None


def _headline(text: str, node) -> str:
    """The statement's first source line, with a block's body elided."""
    first = text.split("\n")[node.pos.line - 1].strip()
    return first + (" … }" if first.endswith("{") else "")


def _goal_under_cursor(text: str, node, line: int, column: int) -> str | None:
    if not isinstance(node, (Execute, Palindrome)):
        return None
    word = word_at(text, line, column)
    goals = (node.goal,) if isinstance(node, Execute) else node.goals
    return word if word in goals else None


def _describe_goal(goal: str, library: Library | None) -> str:
    if library is None:
        return f"goal **{goal}** (no library.toml found: positions unknown)"
    spec = library.goals.get(goal)
    if spec is None:
        if goal == ORIGIN:
            return f"goal **{ORIGIN}**: wherever the robot stands when the program starts"
        return f"goal **{goal}**: not in the library"
    return f"goal **{goal}**: {spec.kind}, at ({spec.x:g}, {spec.y:g}), radius {spec.radius:g} m"


def _dry_run_text(program: Program, node, library: Library | None) -> str:
    """What the dry run executes for ``node`` (for a def: on its first call)."""
    records = dry_run_records(program, library)
    key = _key(node)
    if isinstance(node, Def):
        first_call = next((s for s in _statements(program.body)
                           if isinstance(s, Call) and s.name == node.name and _key(s) in records),
                          None)
        if first_call is None:
            return "Dry run: never called."
        goals, runs = records[_key(first_call)]
        return f"Dry run, first call: {_goal_list(goals)}"
    if isinstance(node, Const):
        return f"`{node.name}` = {node.value:g}"
    if key not in records:
        return "Dry run: not reached (a condition or a break skips it on the dry-run clock)."
    goals, runs = records[key]
    clock = "the library's durations" if library is not None else "1 s per execute"
    times = "once" if runs == 1 else f"{runs} times; the first time"
    return f"Dry run ({clock}): runs {times}: {_goal_list(goals)}"


def _goal_list(goals: list[str]) -> str:
    if not goals:
        return "executes nothing"
    shown = " ".join(goals[:HOVER_GOALS])
    more = f" … ({len(goals)} goals)" if len(goals) > HOVER_GOALS else ""
    return f"`{shown}`{more}"


def _positions_text(program: Program, node, library: Library | None) -> str:
    if isinstance(node, (Def, Const)):
        return ""
    from inspectlang.checker import possible_positions

    try:
        at = possible_positions(program, library or Library(goals={}, controllers={}))
    except RecursionError:
        return ""
    goals = at.get(_key(node))
    if goals is None:
        return "The robot never gets here (every path before it ends in break)."
    where = ", ".join(goals)
    return f"The robot may be at: {where}" + ("" if library else " (no library.toml found)")


def _key(node) -> tuple[int, int]:
    return (node.pos.line, node.pos.column)


def dry_run_records(program: Program, library: Library | None) -> dict[tuple[int, int], tuple[list[str], int]]:
    """Statement start -> (the goals its first run executes, how many times it runs), on the
    clock ``expand`` uses (the library's durations, else 1 s per execute)."""
    recorder = _Recorder(program, library)
    try:
        recorder.block(program.body)
    except (_Stop, RecursionError):
        pass  # what ran before the limit is still shown
    return {key: (recorder.goals[a:b], runs) for key, (a, b, runs) in recorder.spans.items()}


class _Stop(Exception):
    """The hover's dry run has made DRY_RUN_LIMIT executes (or met a stray break)."""


class _Recorder(Walker):
    """The dry run of ``expand``, statement by statement, noting what each one's first run
    executes (``expand`` gives only the whole sequence). Conditions are read by the shared
    ``Walker.holds``; a test keeps the sequence equal to ``expand``'s."""

    def __init__(self, program: Program, library: Library | None):
        super().__init__(program)
        self.durations = library.durations() if library is not None else {}
        self.position = library.start if library is not None else ORIGIN
        self.time = 0.0
        self.goals: list[str] = []
        self.spans: dict[tuple[int, int], list] = {}

    def block(self, stmts) -> None:
        """Run ``stmts`` one at a time, noting what each executes."""
        for stmt in stmts:
            before = len(self.goals)
            try:
                self.run(stmt)
            finally:
                self.note(stmt, before)

    def note(self, stmt, before: int) -> None:
        """Record what ``stmt`` executed since ``before`` on its first run; count its later runs."""
        if stmt.pos is None:
            return
        span = self.spans.get(_key(stmt))
        if span is None:
            self.spans[_key(stmt)] = [before, len(self.goals), 1]
        else:
            span[2] += 1

    def run(self, stmt) -> None:
        """Run one statement of the dry run."""
        if isinstance(stmt, Execute):
            self.step(stmt.goal)
        elif isinstance(stmt, Palindrome):
            for goal in stmt.goals + stmt.goals[-2::-1]:
                self.step(goal)
        elif isinstance(stmt, Repeat):
            self.loop(stmt)
        elif isinstance(stmt, If):
            branch = stmt.then if self.holds(stmt.cond) else stmt.orelse
            self.block(branch or ())
        elif isinstance(stmt, Break):
            raise BreakSignal
        elif isinstance(stmt, Call):
            self.block(self.procedures[stmt.name])

    def loop(self, stmt: Repeat) -> None:
        """Run a repeat; a break or a round that executed nothing ends it."""
        count = self.consts[stmt.count] if isinstance(stmt.count, str) else stmt.count
        for _ in range(int(count)):
            before = len(self.goals)
            try:
                self.block(stmt.body)
            except BreakSignal:
                return
            if len(self.goals) == before:
                return  # a round that executed nothing: every later round is the same

    def step(self, goal: str) -> None:
        """Execute ``goal`` on the library's clock; past DRY_RUN_LIMIT executes the dry run stops."""
        if len(self.goals) >= DRY_RUN_LIMIT:
            raise _Stop
        self.time += self.durations.get((self.position, goal), DEFAULT_DURATION)
        self.position = goal
        self.goals.append(goal)


# --- go to definition ---------------------------------------------------------------------


def word_at(text: str, line: int, column: int) -> str | None:
    """The label or name under the 0-based position (touching it from either side)."""
    lines = text.split("\n")
    if not 0 <= line < len(lines):
        return None
    for match in _WORD.finditer(lines[line]):
        if match.start() <= column <= match.end():
            return match.group()
    return None


def definition(text: str, line: int, column: int) -> Span | None:
    """Where the procedure or const named under the 0-based position is defined."""
    name = word_at(text, line, column)
    if name is None or name in KEYWORDS:
        return None
    program, _ = parse_buffer(text)
    lines = text.split("\n")
    if program is not None:
        for stmt in program.body:
            if isinstance(stmt, (Def, Const)) and stmt.name == name and stmt.pos is not None:
                return _name_span(lines, stmt.pos.line - 1, stmt.pos.column - 1, name)
        return None
    # a buffer being edited may not parse: find the definition by its shape
    pattern = re.compile(rf"^[ \t]*(?:def|const)[ \t]+({re.escape(name)})\b")
    for row, text_line in enumerate(lines):
        match = pattern.match(text_line)
        if match:
            return Span(row, match.start(1), row, match.end(1))
    return None


def _name_span(lines: list[str], row: int, column: int, name: str) -> Span:
    found = re.compile(rf"\b{re.escape(name)}\b").search(lines[row], column)
    start = found.start() if found else column
    return Span(row, start, row, start + len(name))


# --- completion ---------------------------------------------------------------------------


def completions(text: str, line: int, column: int,
                library: Library | InspectError | None = None) -> list[Completion]:
    """Goal labels inside ``execute(``/``palindrome(``; elsewhere keywords, procedures, consts."""
    lines = text.split("\n")
    before = lines[line][:column] if 0 <= line < len(lines) else ""
    library = library if isinstance(library, Library) else None
    if _GOAL_ARGUMENTS.search(before):
        return goal_completions(text, library)
    items = [Completion(k, "keyword", "keyword") for k in KEYWORDS]
    for match in re.finditer(r"^[ \t]*(def|const)[ \t]+([A-Za-z_][A-Za-z0-9_]*)", text, re.M):
        kind, name = match.groups()
        if kind == "def":
            items.append(Completion(name, "procedure", "procedure", f"{name}()"))
        else:
            items.append(Completion(name, "const", "constant"))
    return items


def goal_completions(text: str, library: Library | None) -> list[Completion]:
    """Every goal of the library in natural order; without one, the goals the buffer uses."""
    if library is None:
        used = {label for args in _USED_GOALS.findall(text) for label in _WORD.findall(args)}
        return [Completion(g, "goal", "used in this file (no library.toml found)")
                for g in sorted(used, key=_natural)]
    items = []
    for name in sorted(library.goal_names, key=_natural):
        goal = library.goals.get(name)
        if goal is None:
            detail = "where the robot stands at the start"
        else:
            ins = ", ".join(sorted(library.predecessors(name), key=_natural)) or "nowhere"
            detail = f"{goal.kind} goal at ({goal.x:g}, {goal.y:g}); reached from {ins}"
        items.append(Completion(name, "goal", detail))
    return items
