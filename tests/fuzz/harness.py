"""A fuzz harness for .insp input: generated programs, mutations of them, hostile files.

Each input is drawn from its own seed (``FuzzInputs(seed).input(i)`` is the same bytes on
every machine), so a failure names the two numbers that reproduce it. ``run_one`` feeds
one input through the API and checks what users rely on:

- nothing but the project's error (:class:`InspectError`) is ever raised;
- every error, and every checker diagnostic, has a line and column inside the text;
- an accepted program survives formatting: ``parse(pretty(p)) == p`` (the round trip),
  ``pretty`` is a fixed point (idempotence), every comment is kept, ``fmt`` keeps the
  file's line ends, and the dry run expands the formatted program to the same goals.

``tests/fuzz/test_fuzz.py`` runs a few thousand inputs in CI; ``benchmarks/fuzz.py`` runs
the same harness longer and prints its figures.
"""

from __future__ import annotations

import random
import re
import string
import time
from collections import Counter
from dataclasses import dataclass, field

from inspectlang.checker import check
from inspectlang.errors import ErrorGroup, ExpansionError, InspectError, split_lines
from inspectlang.language.expand import expand
from inspectlang.language.formatting import canonical, line_ending
from inspectlang.language.parser import parse
from inspectlang.language.printer import pretty
from inspectlang.language.size import size
from inspectlang.library import Library

LABELS = ("1", "2", "3", "4", "1W", "2N", "dock", "origin", "9")
LIBRARY = Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "3"), ("3", "4"),
                                    ("4", "1"), ("1", "1W"), ("1W", "2"), ("2", "2N")])
EXPAND_LIMIT = 1_000  # executes per dry run: enough to compare, cheap to reach
OPS = ("<", "<=", ">", ">=")
NUMBERS = ("0", "1", "5", "-3", "2.5", ".5", "1e3", "1e+20", "007", "60", "500")
# pieces a mutation inserts: keywords, punctuation, odd bytes and characters
PIECES = ("execute(", "palindrome(", "repeat", "if", "else", "break", "const", "def", "timer()",
          "and", "or", "not", "{", "}", "(", ")", ",", "=", "==", "<=", ">", "#", "\n", "\r",
          "\r\n", " ", "\t", "0", "-1", "2.5", "1W", "\x00", "\x1b[31m", "\x07", "\ufeff",
          "\u2028", "\x0c", "é", "≥", "$", "9" * 30, "1" + "0" * 400)
_TOKEN = re.compile(rb"[A-Za-z0-9_.]+|\S")  # what a mutation deletes or duplicates


@dataclass
class Outcome:
    """What one input did: ``kind`` names it; ``failure`` is set when a property broke."""

    kind: str
    seconds: float
    failure: str | None = None


@dataclass
class Tally:
    """Outcomes of a run: counts by kind, failures with the input index, the slowest input."""

    kinds: Counter = field(default_factory=Counter)
    failures: list[tuple[int, str, bytes]] = field(default_factory=list)
    slowest: tuple[float, int] = (0.0, -1)
    seconds: float = 0.0
    bytes: int = 0

    def add(self, index: int, data: bytes, outcome: Outcome) -> None:
        self.kinds[outcome.kind] += 1
        self.seconds += outcome.seconds
        self.bytes += len(data)
        self.slowest = max(self.slowest, (outcome.seconds, index))
        if outcome.failure is not None:
            self.failures.append((index, outcome.failure, data))

    @property
    def count(self) -> int:
        return sum(self.kinds.values())


# --- making inputs ----------------------------------------------------------------------


class _Writer:
    """Random program text that mostly follows the grammar and the language rules."""

    def __init__(self, rng: random.Random):
        self.rng = rng
        self.consts: list[str] = []
        self.procs: list[str] = []

    def program(self) -> str:
        rng = self.rng
        lines = []
        for i in range(rng.randrange(3)):
            name = f"C{i}"
            self.consts.append(name)
            lines.append(f"const {name} = {rng.choice(NUMBERS)}{self.comment()}")
        for i in range(rng.randrange(3)):
            name = f"p{i}"
            lines.append(f"def {name} {{{self.comment()}\n{self.block(2, False)}}}")
            self.procs.append(name)
        lines += [self.statement(3, False) for _ in range(rng.randrange(1, 6))]
        if rng.random() < 0.1:
            rng.shuffle(lines)  # uses before definitions, calls before defs
        text = "\n".join(lines) + ("\n" if rng.random() < 0.9 else "")
        return self.layout(text)

    def block(self, depth: int, in_repeat: bool) -> str:
        return "".join(self.statement(depth - 1, in_repeat) + "\n"
                       for _ in range(self.rng.randrange(3)))

    def statement(self, depth: int, in_repeat: bool) -> str:
        rng = self.rng
        kinds = ["execute", "execute", "palindrome"]
        if self.procs:
            kinds.append("call")
        if in_repeat:
            kinds.append("break")
        if depth > 0:
            kinds += ["repeat", "if", "if_else"]
        kind = rng.choice(kinds)
        if kind == "execute":
            return f"execute({rng.choice(LABELS)}){self.comment()}"
        if kind == "palindrome":
            goals = ", ".join(rng.choice(LABELS) for _ in range(rng.randrange(1, 4)))
            return f"palindrome({goals}){self.comment()}"
        if kind == "call":
            return f"{rng.choice(self.procs)}(){self.comment()}"
        if kind == "break":
            return "break"
        if kind == "repeat":
            count = rng.choice(("1", "2", "3", "1000000", "1000000000000000000") +
                               tuple(self.consts))
            return f"repeat {count} {{{self.comment()}\n{self.block(depth, True)}}}"
        head = f"if {self.condition(2)} {{{self.comment()}\n{self.block(depth, in_repeat)}}}"
        if kind == "if":
            return head
        between = self.comment() + ("\n# between\n" if rng.random() < 0.2 else " ")
        return f"{head}{between}else {{{self.comment()}\n{self.block(depth, in_repeat)}}}"

    def condition(self, depth: int) -> str:
        rng = self.rng
        kind = rng.randrange(5) if depth > 0 else 0
        if kind == 1:
            return f"{self.condition(depth - 1)} and {self.condition(depth - 1)}"
        if kind == 2:
            return f"({self.condition(depth - 1)} or {self.condition(depth - 1)})"
        if kind == 3:
            return f"not {self.condition(depth - 1)}"
        value = rng.choice(NUMBERS + tuple(self.consts))
        return f"timer() {rng.choice(OPS)} {value}"

    def comment(self) -> str:
        if self.rng.random() > 0.25:
            return ""
        text = "".join(self.rng.choice(string.printable[:-6] + "é→😀\x1b\x07")
                       for _ in range(self.rng.randrange(12)))
        return f"  # {text}"

    def layout(self, text: str) -> str:
        """Blank lines, odd spacing and another line-end style, now and then."""
        rng = self.rng
        if rng.random() < 0.3:
            text = text.replace("\n", "\n\n", rng.randrange(1, 4))
        if rng.random() < 0.2:
            text = text.replace(" {", "{").replace("(", " ( ")
        style = rng.random()
        if style < 0.1:
            text = text.replace("\n", "\r\n")
        elif style < 0.15:
            text = text.replace("\n", "\r")
        return text


def _mutate(rng: random.Random, data: bytearray) -> bytearray:
    """One random edit: delete, duplicate or insert a token, or write a random byte."""
    tokens = [(m.start(), m.end()) for m in _TOKEN.finditer(data)] or [(0, 0)]
    start, end = rng.choice(tokens)
    action = rng.randrange(4)
    if action == 0:
        del data[start:end]
    elif action == 1:
        data[end:end] = data[start:end]
    elif action == 2:
        data[start:start] = rng.choice(PIECES).encode("utf-8")
    else:
        at = rng.randrange(len(data) + 1)
        data[at:at] = bytes([rng.randrange(256)])
    return data


def _hostile(rng: random.Random) -> bytes:
    """The shapes of input that once broke something (issue 18), drawn at random sizes."""
    n = rng.randrange(1, 200)
    pick = rng.randrange(12)
    if pick == 0:
        return f"const X = 1{'0' * rng.randrange(300, 420)}\nexecute(1)\n".encode()
    if pick == 1:
        return f"repeat {'9' * rng.randrange(19, 6000)} {{ execute(1) }}\n".encode()
    if pick == 2:
        return ("\n\n" + "execute(1) " * (n * 5)).encode()  # a long line after a blank one
    if pick == 3:
        return ("# patrol\r" + "execute(1)\r" * n).encode()
    if pick == 4:
        return f"# \x1b]0;title\x07 \x1b[2J\nexecute(1)  # \x1b[31m\n".encode()
    if pick == 5:
        calls = [f"def p{i} {{\n    p{i - 1}()\n}}" for i in range(1, n * 2)]
        return "\n".join(["def p0 {\n    execute(1)\n}"] + calls + [f"p{n * 2 - 1}()"]).encode()
    if pick == 6:
        depth = rng.randrange(90, 130)
        return ("repeat 2 {\n" * depth + "execute(1)\n" + "}\n" * depth).encode()
    if pick == 7:
        return f"if {'not ' * rng.randrange(90, 400)}timer() > 1 {{\n}}\n".encode()
    if pick == 8:
        return ("if timer() > 5 {\n    execute(1)\n} # a\nelse { # b\n    execute(2)\n}\n"
                "if timer() > 9 {\n}\n# before\nelse {\n}\n").encode()
    if pick == 9:
        return b"\xef\xbb\xbfexecute(1)\r\nexecute(\xff)\r\n"
    if pick == 10:
        return ("break " * n + "\n").encode()
    return ("execute(1) " * n + "$").encode()



class FuzzInputs:
    """Input ``i`` of the run with ``seed``: about 45% generated programs, 40% mutations of
    them, 15% hostile files."""

    def __init__(self, seed: int):
        self.seed = seed

    def input(self, index: int) -> bytes:
        rng = random.Random(f"{self.seed}:{index}")  # one stream per input: reproducible alone
        roll = rng.random()
        if roll < 0.15:
            return _hostile(rng)
        data = _Writer(rng).program().encode("utf-8")
        if roll < 0.6:
            return data
        mutable = bytearray(data)
        for _ in range(rng.randrange(1, 4)):
            mutable = _mutate(rng, mutable)
        return bytes(mutable)


# --- checking one input ----------------------------------------------------------------


def run_one(data: bytes) -> Outcome:
    """Feed ``data`` through parse, check, size, pretty, canonical and expand."""
    began = time.perf_counter()
    try:
        kind, failure = _exercise(data)
    except InspectError as err:  # raised where no error was expected
        kind, failure = "failure", f"unexpected {type(err).__name__}: {err}"
    except Exception as err:  # noqa: BLE001 - exactly what the harness is looking for
        kind, failure = "failure", f"{type(err).__name__}: {err}"
    return Outcome(kind, time.perf_counter() - began, failure)


def _exercise(data: bytes) -> tuple[str, str | None]:
    text = data.decode("utf-8", errors="replace").removeprefix("\ufeff")
    lines = split_lines(text)
    try:
        program = parse(data, "fuzz.insp")
    except ErrorGroup as group:
        return f"rejected: {group.errors[0].label}", _misplaced(group.errors, lines)
    except InspectError as err:
        return f"rejected: {err.label or type(err).__name__}", _misplaced([err], lines)
    diagnostics = check(program, LIBRARY)
    bad = _misplaced(diagnostics, lines, needs_position=False)
    if bad:
        return "accepted", f"checker: {bad}"
    size(program)
    return "accepted", _formatting_problem(program, data, text)


def _misplaced(errors, lines: list[str], needs_position: bool = True) -> str | None:
    """A description of the first error or diagnostic placed outside the text, if any."""
    for err in errors:
        line, column = err.line, err.column
        if line is None or column is None:
            if needs_position:
                return f"no position: {err}"
            continue
        if not 1 <= line <= len(lines) or not 1 <= column <= len(lines[line - 1]) + 1:
            return f"position {line}:{column} outside the text: {err}"
        _render(err, lines)
    return None


def _render(err, lines: list[str]) -> str:
    """The text a user sees for an error or a diagnostic (it must render, too)."""
    return str(err) if isinstance(err, InspectError) else err.format("fuzz.insp", lines)


def _formatting_problem(program, data: bytes, text: str) -> str | None:
    formatted = pretty(program)
    again = parse(formatted)
    if again != program:
        return "round trip: parse(pretty(p)) != p"
    if pretty(again) != formatted:
        return "idempotence: pretty(parse(pretty(p))) != pretty(p)"
    if sorted(_comments(formatted)) != sorted(_comments(text)):
        return "a comment was lost or changed by formatting"
    ending = line_ending(data)
    if ending != "\n" and canonical(data) != formatted.replace("\n", ending):
        return f"fmt changed the line ends ({ending!r})"
    if _expansion(program) != _expansion(again):
        return "expansion: the formatted program executes other goals"
    return None


def _comments(text: str) -> list[str]:
    return [line[line.index("#"):].rstrip() for line in split_lines(text) if "#" in line]


def _expansion(program):
    try:
        return expand(program, limit=EXPAND_LIMIT)
    except ExpansionError as err:
        return "past the limit"  # positions move when formatting, the limit does not


def run(seed: int, count: int, start: int = 0, on_progress=None) -> Tally:
    """Run inputs ``start`` .. ``start + count - 1`` of ``seed``."""
    inputs = FuzzInputs(seed)
    tally = Tally()
    for index in range(start, start + count):
        data = inputs.input(index)
        tally.add(index, data, run_one(data))
        if on_progress is not None:
            on_progress(tally)
    return tally
