"""The inducer: the smallest .insp program (the size of docs/language.md) that executes a goal sequence.

``induce(goals)`` returns a :class:`~inspectlang.language.ast.Program` built
from ``execute``, ``palindrome`` and nested ``repeat`` whose expansion is
exactly ``goals``; ``induce_report`` also says how it was found. Up to
``EXACT_LIMIT`` goals the result is the exact optimum (interval DP, see
``_exact``); above it, tandem repeats are folded first (``_fold``).
``tolerance=K`` lets up to K goals be treated as noise (inserted, deleted or
substituted) when that buys a smaller program (``_tolerant``);
``procedures=True`` factors repeated pieces into ``def`` blocks (``_procedures``).
Several sequences (demonstrations of one task) give one program for all of
them, or an :class:`~inspectlang.errors.InduceError` that says where they disagree.
"""

from __future__ import annotations

import numbers
import re
from dataclasses import dataclass, replace

from inspectlang.errors import InduceError
from inspectlang.inducer._edit import Edit
from inspectlang.inducer._exact import Alphabet
from inspectlang.inducer._fold import EXACT_LIMIT, solve
from inspectlang.language.ast import Call, Comments, Def, Execute, Palindrome, Program, Repeat

LABEL = re.compile(r"[A-Za-z0-9_]+")
HEADER_GOALS = 24  # goals quoted in the header comment before it abbreviates


@dataclass(frozen=True)
class InduceReport:
    """What ``induce_report`` found: the program and how it relates to the input."""

    program: Program
    sequences: tuple[tuple[str, ...], ...]  # the input, validated
    size: int  # size(program)
    flat_size: int  # size of the flat program: 2 per goal of the (first) sequence
    exact_size: int  # the smallest size found with no tolerance (== size when no edit was used)
    edits: tuple[Edit, ...]  # the goals treated as noise, by sequence then position
    exact: bool  # True: `exact_size` is the proven optimum (sequence within EXACT_LIMIT)
    tolerance: int = 0
    procedures: bool = False

    @property
    def noise(self) -> tuple[int, ...]:
        """The 0-based positions (in the first sequence) treated as noise."""
        return tuple(edit.position for edit in self.edits if edit.sequence == 0)


def induce(goals, tolerance: int = 0, procedures: bool = False) -> Program:
    """The smallest program that executes ``goals`` (see :func:`induce_report`)."""
    return induce_report(goals, tolerance=tolerance, procedures=procedures).program


def induce_report(goals, tolerance: int = 0, procedures: bool = False) -> InduceReport:
    """Induce a program and report its size, the flat size and any goals treated as noise.

    ``goals`` is one sequence of labels (a list of str or int, or one string of
    labels separated by spaces or commas) or a list of such sequences.
    """
    sequences = normalise_goals(goals)
    tolerance = _check_tolerance(tolerance)
    if tolerance == 0:
        _require_agreement(sequences)
        target, edits = list(sequences[0]), ()
        exact_stmts, exact_size, exact = _solve_labels(target, procedures)
        stmts, size_ = exact_stmts, exact_size
    else:
        from inspectlang.inducer._tolerant import tolerant_target

        target, edits, exact_size, exact = tolerant_target(sequences, tolerance)
        stmts, size_, _ = _solve_labels(target, procedures)
    program = Program(stmts)
    _verify(program, target)
    report = InduceReport(
        program=program, sequences=sequences, size=size_, flat_size=2 * len(sequences[0]),
        exact_size=exact_size, edits=tuple(edits), exact=exact, tolerance=tolerance,
        procedures=procedures,
    )
    return _with_header(report)


def _solve_labels(labels: list[str], procedures: bool):
    """(statements, size, exact?) for one clean label sequence."""
    alphabet = Alphabet.of_labels([])
    ids = alphabet.encode(labels)
    if procedures:
        from inspectlang.inducer._procedures import factor

        return factor(ids, alphabet)
    return solve(ids, alphabet)


# --- input ----------------------------------------------------------------------


def normalise_goals(goals) -> tuple[tuple[str, ...], ...]:
    """``goals`` as a tuple of validated label sequences.

    A string is one sequence (labels separated by spaces or commas); a list of
    labels (str or int) is one sequence; a list of lists/tuples/strings-with-
    spaces is several.
    """
    if isinstance(goals, (str, bytes)):
        sequences = [goals]
    else:
        try:
            goals = list(goals)
        except TypeError:
            raise InduceError(f"cannot induce from {type(goals).__name__}: give a sequence of "
                              "goal labels", hint="for example ['1', '2', '3'] or '1 2 3'") from None
        several = bool(goals) and all(_is_sequence(g) for g in goals)
        sequences = goals if several else [goals]
    if not sequences:
        raise InduceError("nothing to induce from: the goal sequence is empty",
                          hint="give at least one goal label, e.g. '1 2 3'")
    return tuple(_labels(seq, number, len(sequences)) for number, seq in enumerate(sequences, 1))


def _is_sequence(value) -> bool:
    """A whole sequence rather than one label: a list/tuple, or a string of several labels."""
    if isinstance(value, str):
        return len(value.replace(",", " ").split()) > 1
    return isinstance(value, (list, tuple))


def read_goals_file(path) -> tuple[tuple[str, ...], ...]:
    """The sequences in a goals file: one a line, labels separated by spaces or commas.

    Blank lines and lines starting with ``#`` are skipped. A bad label is
    reported with its file, line and column.
    """
    from pathlib import Path

    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # tolerate a BOM
    except FileNotFoundError:
        raise InduceError(f"goals file {str(path)!r} does not exist", file=str(path),
                          hint="give the path of a text file with one goal sequence a line") from None
    except IsADirectoryError:
        raise InduceError(f"goals file {str(path)!r} is a folder, not a file", file=str(path),
                          hint="give the path of a text file with one goal sequence a line") from None
    except UnicodeDecodeError as err:
        raise InduceError(f"goals file {str(path)!r} is not UTF-8 text (byte {err.start})",
                          file=str(path),
                          hint="a goals file is plain text: one goal sequence a line") from None
    except OSError as err:
        raise InduceError(f"cannot read goals file {str(path)!r} ({err.strerror})",
                          file=str(path), hint="check the path and its permissions") from None
    sequences = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        for match in re.finditer(r"[^\s,]+", line):
            if not LABEL.fullmatch(match.group()):
                raise InduceError(f"{match.group()!r} is not a goal label", file=str(path),
                                  line=number, column=match.start() + 1, source_line=line,
                                  hint="goal labels are letters, digits and _ (such as 1, 2N, dock)")
        sequences.append(tuple(re.findall(r"[^\s,]+", line)))
    if not sequences:
        raise InduceError(f"goals file {str(path)!r} holds no goal sequence", file=str(path),
                          hint="write one sequence a line, such as: 1 2 3 4 1")
    return tuple(sequences)


def _labels(seq, number: int, total: int) -> tuple[str, ...]:
    name = f"sequence {number}" if total > 1 else "the goal sequence"
    if isinstance(seq, bytes):
        seq = seq.decode("utf-8", errors="replace")
    items = seq.replace(",", " ").split() if isinstance(seq, str) else list(seq)
    if not items:
        raise InduceError(f"nothing to induce from: {name} is empty",
                          hint="give at least one goal label, e.g. '1 2 3'")
    labels = []
    for index, item in enumerate(items, 1):
        if isinstance(item, numbers.Integral) and not isinstance(item, bool):
            item = int(item)
        if isinstance(item, bool) or not isinstance(item, (str, int)):
            raise InduceError(f"goal {index} of {name} is {item!r}, not a goal label",
                              hint="goal labels are strings of letters, digits and _")
        text = str(item)
        if not LABEL.fullmatch(text):
            raise InduceError(f"goal {index} of {name} is {text!r}, not a goal label",
                              hint="goal labels are letters, digits and _ (such as 1, 2N, dock)")
        labels.append(text)
    return tuple(labels)


def _check_tolerance(tolerance) -> int:
    if isinstance(tolerance, bool) or not isinstance(tolerance, int) or tolerance < 0:
        raise InduceError(f"tolerance must be a whole number of edits >= 0, not {tolerance!r}",
                          hint="use 0 for an exact program, or K to treat up to K goals as noise")
    return tolerance


def _require_agreement(sequences) -> None:
    first = sequences[0]
    for number, other in enumerate(sequences[1:], 2):
        if other == first:
            continue
        common = next((i for i, (a, b) in enumerate(zip(first, other)) if a != b), None)
        if common is not None:
            message = (f"the sequences disagree: at goal {common + 1} sequence {number} has "
                       f"{other[common]!r} where sequence 1 has {first[common]!r}")
        else:
            shorter = min(len(first), len(other))
            message = (f"the sequences disagree: sequence {number} has {len(other)} goals and "
                       f"sequence 1 has {len(first)} (the first {shorter} agree)")
        raise InduceError(message, label="disagree",
                          hint="one program executes one sequence: induce each on its own, or "
                               "pass a tolerance (--tolerance K) to treat up to K goals of each "
                               "sequence as noise")


# --- output ---------------------------------------------------------------------


def _with_header(report: InduceReport) -> InduceReport:
    program = report.program
    if not program.body:
        return report
    first = program.body[0]
    lines = tuple(f" {line}" for line in header_lines(report))
    old = first.comments or Comments()
    first = replace(first, comments=Comments(lines + old.leading, old.trailing, False))
    program = Program((first,) + program.body[1:], end_comments=program.end_comments)
    return replace(report, program=program)


def header_lines(report: InduceReport) -> list[str]:
    """The header comment: what the program was induced from, its size, the flat size."""
    seqs = report.sequences
    count = f"{len(seqs)} sequences" if len(seqs) > 1 else "1 sequence"
    lines = [f"Induced by inspectlang from {count} of {_goal_count(seqs)}:"]
    for seq in seqs:
        shown = " ".join(seq[:HEADER_GOALS]) + (" ..." if len(seq) > HEADER_GOALS else "")
        lines.append(f"  {shown}")
    how = "exact optimum" if report.exact and not report.edits else (
        "best found" if not report.exact
        else f"within {report.tolerance} edit{'s' * (report.tolerance != 1)}")
    extras = ", with procedures" if report.procedures else ""
    lines.append(f"size {report.size} ({how}{extras}); the flat program has size {report.flat_size}")
    if report.edits:
        noise = "; ".join(
            (f"sequence {e.sequence + 1}: " if len(seqs) > 1 else "") + e.describe()
            for e in report.edits)
        lines.append(f"treated as noise: {noise}")
    return lines


def _goal_count(seqs) -> str:
    lengths = sorted({len(s) for s in seqs})
    if len(lengths) > 1:
        return f"{lengths[0]}-{lengths[-1]} goals"
    return "1 goal" if lengths[0] == 1 else f"{lengths[0]} goals"


def _verify(program: Program, target: list[str]) -> None:
    """The inducer's own guarantee, checked on every result: the expansion is exactly the target."""
    if flatten(program) != list(target):
        raise AssertionError("inducer produced a program whose expansion differs from its input")


def flatten(program: Program) -> list[str]:
    """The goals of a program without ``if``/``break``/``const`` (the inducer's own output)."""
    procedures = {s.name: s.body for s in program.body if isinstance(s, Def)}
    out: list[str] = []

    def run(stmts):
        for stmt in stmts:
            match stmt:
                case Execute(goal=goal):
                    out.append(goal)
                case Palindrome(goals=goals):
                    out.extend(goals + goals[-2::-1])
                case Repeat(count=count, body=body):
                    for _ in range(count):
                        run(body)
                case Call(name=name):
                    run(procedures[name])
                case Def():
                    pass
                case _:
                    raise TypeError(f"the inducer does not emit {type(stmt).__name__}")

    run(program.body)
    return out


__all__ = ["induce", "induce_report", "InduceReport", "Edit", "EXACT_LIMIT", "normalise_goals",
           "read_goals_file", "header_lines", "flatten"]
