"""Text to AST: the shipped Lark grammar, an in-parse transformer, comments, error mapping.

The AST is built while Lark parses (the transformer is handed to the LALR
parser, so no parse tree is ever made); comments come from a lexer callback
and are attached to statements by line afterwards. Grammar-level mistakes
raise one :class:`ParseError`; everything found after parsing (labelled
mistakes such as an empty palindrome, and the language rules of
:mod:`semantic`) is raised together as one :class:`ErrorGroup`.
"""

from __future__ import annotations

import functools
import gc
import operator
import re
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from lark import Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from inspectlang._dataclasses import dataclass
from inspectlang.cachedir import cached_lark
from inspectlang.errors import ErrorGroup, InspectError, ParseError, SourcePos
from inspectlang.language import _lexer
from inspectlang.language import semantic
from inspectlang.language.ast import (
    COMPARE_OPS, And, Break, Call, Comments, Compare, Const, Def, Execute, If, Not, Or,
    Palindrome, Program, Repeat,
)

_BLANK_BEFORE = Comments(blank_before=True)
_BLANK_LINE = re.compile(r"\n[ \t\r]*(?=\n)")
_INT = re.compile(r"-?\d+")
_LEADING_BLANKS = re.compile(r"[ \t]*")
_LINE_END = re.compile(r"\r\n?")
_BYTE_LINE_END = re.compile(rb"\r\n?|\n")

# how each terminal reads in a message
_TERMINAL_WORDS = {
    "RPAR": "')'", "LPAR": "'('", "RBRACE": "'}'", "LBRACE": "'{'", "COMMA": "','",
    "EQUAL": "'='", "LABEL": "a goal label", "NAME": "a name", "NUMBER": "a number",
    "OP": "a comparison operator", "$END": "the end of the file", "AND": "'and'", "OR": "'or'",
}
_STATEMENT_START = frozenset({"EXECUTE", "PALINDROME", "REPEAT", "IF", "BREAK", "CONST", "DEF",
                              "NAME"})


def grammar_text() -> str:
    """The grammar shipped in the wheel (``inspectlang.grammar/inspect.lark``)."""
    import inspectlang.grammar as package

    path = Path(package.__file__).with_name("inspect.lark")
    if path.is_file():  # read directly: importlib.resources costs start-up time
        return path.read_text(encoding="utf-8")
    from importlib.resources import files  # installed inside a zip

    return (files("inspectlang.grammar") / "inspect.lark").read_text(encoding="utf-8")


# --- building the AST during the parse ---------------------------------------------


def _pos(first, last) -> SourcePos:
    return SourcePos(first.line, first.column, last.end_line, last.end_column)


def _literal(text: str) -> str:
    """A literal as a message quotes it: a 5,000-digit number shortened to its ends."""
    return text if len(text) <= 24 else f"{text[:10]}...{text[-6:]} ({len(text)} characters)"


def _digits(text: str) -> int:
    """Significant digits of an integer literal, counted without converting it (Python
    refuses to convert more than 4,300 digits, and a huge one is slow)."""
    return len(text.lstrip("-").lstrip("0"))


def _int(text: str) -> int:
    """An integer literal's value; leading zeros are dropped first, since Python counts
    them against its 4,300-digit limit."""
    value = int(text.lstrip("-").lstrip("0") or "0")
    return -value if text.startswith("-") else value


class _Builder(Transformer):
    """Lark callbacks, one per rule; also the per-parse state (comments, events, problems).

    ``events`` records, for comment attachment, where each statement starts and
    where each block closes: ``(line, column, order, role, node)``.
    """

    def reset(self, text: str, blank_lines: set[int], want_events: bool) -> None:
        """Start a parse of ``text``: no comments, events or problems yet."""
        self.text = text
        self.blank_lines = blank_lines
        self.want_events = want_events
        self.comments: list = []
        self.events: list = []
        self.problems: list[InspectError] = []
        self.line_firsts: dict[int, int] = {}  # line -> offset of its first token

    def on_comment(self, token) -> None:
        """Lexer callback: keep a comment token for attachment."""
        self.comments.append(token)

    def problem(self, token, message: str, hint: str, label: str) -> None:
        """Note an error at ``token``; the parse goes on, and every problem is raised after it."""
        self.problems.append(ParseError(message, line=token.line, column=token.column,
                                        hint=hint, label=label))

    def _statement(self, node, first):
        if (first.line - 1) in self.blank_lines and self._first_on_line(first):
            object.__setattr__(node, "comments", _BLANK_BEFORE)
        if self.want_events:
            self.events.append((first.line, first.column, len(self.events), "stmt", node))
        return node

    def _first_on_line(self, token) -> bool:
        # Where the line's first token starts, found once per line: searching back to the
        # line start for every statement made a long line after a blank one quadratic.
        first = self.line_firsts.get(token.line)
        if first is None:
            line_start = self.text.rfind("\n", 0, token.start_pos) + 1
            first = _LEADING_BLANKS.match(self.text, line_start).end()
            self.line_firsts[token.line] = first
        return token.start_pos == first

    def _closer(self, token, role: str, node) -> None:
        if self.want_events:
            self.events.append((token.line, token.column, len(self.events), role, node))

    # statements

    def start(self, children):
        """The program's statements."""
        return children

    def execute(self, children):
        """``execute(G)`` -> Execute."""
        keyword, label, rpar = children
        return self._statement(Execute(label.value, pos=_pos(keyword, rpar)), keyword)

    def palindrome(self, children):
        """``palindrome(G1, ..., Gk)`` -> Palindrome (no goals is a problem)."""
        keyword, rpar = children[0], children[-1]
        goals = [token.value for token in children[1:-1]]
        if not goals:
            self.problem(keyword, "palindrome() needs at least one goal",
                         "write palindrome(G1, ..., Gk) with k >= 1, e.g. palindrome(1, 2)",
                         "empty-palindrome")
            goals = ["_"]
        return self._statement(Palindrome(goals, pos=_pos(keyword, rpar)), keyword)

    def repeat(self, children):
        """``repeat N { ... }`` -> Repeat (a bad count is a problem, read as 1)."""
        keyword, count_token, (body, rbrace) = children
        count = self._count(count_token)
        node = Repeat(count, body, pos=_pos(keyword, rbrace))
        self._closer(rbrace, "close", node)
        return self._statement(node, keyword)

    def _count(self, token):
        if token.type == "NAME":
            return token.value
        text = token.value
        if _INT.fullmatch(text) and not text.startswith("-"):
            if _digits(text) <= len(str(semantic.MAX_COUNT)) and semantic.is_count(_int(text)):
                return _int(text)
            if _digits(text) > 0:
                self.problem(token, f"repeat count {_literal(text)} is too large: a repeat "
                             "runs at most 10^18 times",
                             "write a smaller count, or loop inside a loop", "bad-count")
                return 1
        self.problem(token, f"repeat count must be a positive integer, not {_literal(text)}",
                     "write repeat N { ... } with a whole number N >= 1, or a const", "bad-count")
        return 1

    def _number(self, token):
        """A NUMBER token's value: an int when written as one; one past the language's
        range (+-MAX_NUMBER) is reported here, at the literal, and read as 0."""
        text = token.value
        if _INT.fullmatch(text):
            value = _int(text) if _digits(text) <= semantic.MAX_NUMBER_DIGITS else None
        else:
            value = float(text)  # any length is fine; too large reads as inf
        if value is None or not semantic.is_finite_number(value):
            self.problem(token, f"number {_literal(text)} is too large: numbers lie within "
                         f"+-{semantic.MAX_NUMBER:.6g}",
                         "write a smaller number (timer() counts seconds: 1e9 is 30 years)",
                         "value")
            return 0
        return value

    def if_stmt(self, children):
        """``if COND { ... } else { ... }`` -> If."""
        keyword, cond, (then, then_rbrace) = children[:3]
        orelse = None
        last = then_rbrace
        if len(children) == 5:
            else_token, (orelse, last) = children[3:]
        node = If(cond, then, orelse, pos=_pos(keyword, last))
        self._closer(then_rbrace, "then_close", node)
        if orelse is not None:
            self._closer(else_token, "else_keyword", node)
            self._closer(last, "else_close", node)
        return self._statement(node, keyword)

    def break_stmt(self, children):
        """``break`` -> Break."""
        (keyword,) = children
        return self._statement(Break(pos=_pos(keyword, keyword)), keyword)

    def const(self, children):
        """``const NAME = NUMBER`` -> Const."""
        keyword, name, value = children
        node = Const(name.value, self._number(value), pos=_pos(keyword, value))
        return self._statement(node, keyword)

    def def_stmt(self, children):
        """``def NAME { ... }`` -> Def."""
        keyword, name, (body, rbrace) = children
        node = Def(name.value, body, pos=_pos(keyword, rbrace))
        self._closer(rbrace, "close", node)
        return self._statement(node, keyword)

    def call(self, children):
        """``NAME()`` -> Call."""
        name, rpar = children
        return self._statement(Call(name.value, pos=_pos(name, rpar)), name)

    def block(self, children):
        """A block's statements and its closing brace."""
        return children[:-1], children[-1]

    # conditions

    def compare(self, children):
        """``timer() OP VALUE`` -> Compare (an unknown operator is a problem)."""
        timer, op, value = children
        if op.value not in COMPARE_OPS:
            self.problem(op, f"unknown operator '{op.value}'",
                         "compare timer() with one of < <= > >=", "unknown-operator")
        operand = value.value if value.type == "NAME" else self._number(value)
        return Compare(op.value if op.value in COMPARE_OPS else "<", operand,
                       pos=_pos(timer, value))

    def or_(self, children):
        """``A or B`` -> Or."""
        left, right = children
        return Or(left, right, pos=_span(left.pos, right.pos))

    def and_(self, children):
        """``A and B`` -> And."""
        left, right = children
        return And(left, right, pos=_span(left.pos, right.pos))

    def not_(self, children):
        """``not A`` -> Not."""
        keyword, operand = children
        return Not(operand, pos=SourcePos(keyword.line, keyword.column,
                                          operand.pos.end_line, operand.pos.end_column))


def _span(first: SourcePos, last: SourcePos) -> SourcePos:
    return SourcePos(first.line, first.column, last.end_line, last.end_column)


# --- comments -----------------------------------------------------------------------


def _attach_comments(builder: _Builder, program: Program) -> None:
    """Give each comment to the statement (or block end) it belongs to, by line.

    A comment after code on its line belongs to the last thing that started or
    closed on that line before it (a statement, or a block's ``}``). A comment
    alone on its line leads the next statement, or, when a block closes first,
    ends that block (the program, after the last statement).
    """
    events = sorted(builder.events)
    last_on_line: dict[int, tuple] = {}
    for event in events:
        last_on_line[event[0]] = event
    trivia: dict[int, dict] = {}  # id(node) -> field -> value, applied at the end
    nodes: dict[int, object] = {}
    pending: list[str] = []  # whole-line comments waiting for what comes next
    first_pending_line = 0
    blank_lines = builder.blank_lines
    index = 0
    for comment in builder.comments:
        text = comment.value[1:].rstrip()
        while index < len(events) and events[index][0] < comment.line:
            pending, first_pending_line = _flush(pending, first_pending_line, events[index],
                                                 trivia, nodes, blank_lines)
            index += 1
        owner = last_on_line.get(comment.line)
        if owner is not None and owner[1] < comment.column:
            _set_trailing(owner, text, trivia, nodes)
            continue
        if not pending:
            first_pending_line = comment.line
        elif (comment.line - 1) in blank_lines:
            pending.append(None)  # a blank line between two comments
        pending.append(text)
    while index < len(events) and pending:
        pending, first_pending_line = _flush(pending, first_pending_line, events[index],
                                             trivia, nodes, blank_lines)
        index += 1
    if pending:
        object.__setattr__(program, "end_comments",
                           _blank_prefix(first_pending_line, blank_lines) + tuple(pending))
    _apply(trivia, nodes, blank_lines)


def _blank_prefix(first_line: int, blank_lines: set[int]) -> tuple:
    """``(None,)`` when a blank line comes just before a group of end comments."""
    return (None,) if (first_line - 1) in blank_lines else ()


def _flush(pending, first_line, event, trivia, nodes, blank_lines):
    """Hand waiting whole-line comments to ``event``: a statement leads with them, a block
    close ends with them. Returns the new (pending, first_pending_line)."""
    if not pending:
        return pending, first_line
    _, _, _, role, node = event
    slot = trivia.setdefault(id(node), {})
    nodes[id(node)] = node
    if role == "stmt":
        slot["leading"] = tuple(pending)
        slot["first_line"] = first_line
    else:
        name = {"close": "end_comments", "then_close": "then_end_comments",
                "else_keyword": "before_else_comments", "else_close": "else_end_comments"}[role]
        group = _blank_prefix(first_line, blank_lines) + tuple(pending)
        slot[name] = slot.get(name, ()) + group
    return [], 0


def _set_trailing(event, text: str, trivia, nodes) -> None:
    _, _, _, role, node = event
    slot = trivia.setdefault(id(node), {})
    nodes[id(node)] = node
    name = {"stmt": "trailing", "close": "close_comment", "then_close": "then_close_comment",
            "else_keyword": "else_comment", "else_close": "else_close_comment"}[role]
    slot[name] = text


def _apply(trivia, nodes, blank_lines: set[int]) -> None:
    # The nodes were made by this parse and are not shared yet, so their
    # (compare=False) trivia fields can be filled in place without rebuilding
    # every ancestor.
    for key, slot in trivia.items():
        node = nodes[key]
        leading = slot.pop("leading", ())
        first_line = slot.pop("first_line", None)
        trailing = slot.pop("trailing", None)
        if leading or trailing is not None:
            old = node.comments or Comments()
            if first_line is None:
                blank, gap = old.blank_before, False
            else:
                blank = (first_line - 1) in blank_lines
                gap = (node.pos.line - 1) in blank_lines
            object.__setattr__(node, "comments", Comments(leading, trailing, blank, gap))
        for name, value in slot.items():
            object.__setattr__(node, name, value)


# --- errors ---------------------------------------------------------------------------


class _Source:
    """The text being parsed, for positions and caret lines."""

    def __init__(self, text: str, filename: str | None):
        self.text = text
        self.filename = filename
        self.lines = text.split("\n")

    def line_col(self, offset: int) -> tuple[int, int]:
        """The 1-based (line, column) of character ``offset``."""
        line = self.text.count("\n", 0, offset) + 1
        return line, offset - (self.text.rfind("\n", 0, offset) + 1) + 1

    def locate(self, err: InspectError) -> InspectError:
        """``err`` with this text's file name and its source line filled in."""
        err.file = self.filename
        if err.line is not None and 1 <= err.line <= len(self.lines):
            err.source_line = self.lines[err.line - 1]
        return err

    def error(self, message: str, line: int, column: int, hint: str, label: str) -> ParseError:
        """A ParseError, located in this text."""
        return self.locate(ParseError(message, line=line, column=column, hint=hint, label=label))


def _describe(token) -> str:
    if token.type == "$END":
        return "the end of the file"
    if token.type in ("LABEL", "NAME", "NUMBER", "OP"):
        return f"'{token.value}'"
    return _TERMINAL_WORDS.get(token.type, f"'{token.value}'")


def _expected_words(expected) -> str:
    words = set()
    statement = bool(expected & (_STATEMENT_START - {"NAME"}))
    for name in expected:
        if name in _STATEMENT_START and statement:
            words.add("a statement")
        else:
            words.add(_TERMINAL_WORDS.get(name, f"'{name.lower()}'"))
    return " or ".join(sorted(words))


def _end_of_previous_token(source: _Source, offset: int, comment_spans: dict[int, int]) -> int:
    """Where the last real token before ``offset`` ends (skipping blanks and comments)."""
    text = source.text
    while True:
        while offset > 0 and text[offset - 1] in " \t\r\n":
            offset -= 1
        start = comment_spans.get(offset)
        if start is None:
            return offset
        offset = start


def _unclosed_brace(source: _Source, comment_spans: dict[int, int]) -> int | None:
    """Offset of the innermost ``{`` never closed (comments skipped), if any."""
    comment_starts = {start: end for end, start in comment_spans.items()}
    stack: list[int] = []
    text = source.text
    offset = 0
    for match in re.finditer(r"[{}#]", text):
        if match.start() < offset:
            continue
        char = match.group()
        if char == "#":
            offset = comment_starts.get(match.start(), match.start() + 1)
        elif char == "{":
            stack.append(match.start())
        elif stack:
            stack.pop()
    return stack[-1] if stack else None


class _Stop:
    """Where the LALR parser stopped on an unexpected token, as the message cases read it."""

    def __init__(self, source: _Source, token, expected: set[str], spans: dict[int, int]):
        self.source, self.token, self.expected, self.spans = source, token, expected, spans
        self.at_end = token.type == "$END"
        self.offset = len(source.text) if self.at_end else token.start_pos
        self.after = _end_of_previous_token(source, self.offset, spans)  # end of the last real token

    @functools.cached_property
    def unclosed(self) -> int | None:
        """Offset of the innermost '{' never closed (None: every block is closed)."""
        return _unclosed_brace(self.source, self.spans)

    @property
    def word_before(self) -> str:
        """The word that ends where the last real token ends."""
        return _word_before(self.source.text, self.after)

    @property
    def closing(self) -> bool:
        """Only a ')' (or a ',' or a condition's 'and'/'or' before it) could come here."""
        return ("RPAR" in self.expected and self.token.type != "RPAR"
                and self.expected <= {"RPAR", "COMMA", "AND", "OR"})


def _open_brace_hint(stop: _Stop) -> str:
    if stop.token.type == "IF" and stop.word_before == "else":
        return "there is no 'else if': write else { if ... { ... } }"
    return "a block opens with '{' on the same line"


@dataclass(frozen=True)
class _Case:
    """One mistake the parser's stop can be read as: when it ``applies``, the ``message``
    (``{token}``: the unexpected token in words) with its ``hint`` and ``label``, the caret
    at offset ``at`` (by default where the last real token ends)."""

    applies: Callable[[_Stop], bool]
    message: str
    hint: str | Callable[[_Stop], str]
    label: str
    at: Callable[[_Stop], int] = operator.attrgetter("after")


# The message cases of an unexpected token, tried in order: the first that applies is the message.
_CASES = (
    _Case(lambda s: s.at_end and "RBRACE" in s.expected and s.unclosed is not None,
          "missing '}}': this block is never closed",
          "add '}' on a line of its own where the block ends", "missing-brace",
          at=operator.attrgetter("unclosed")),
    _Case(lambda s: s.closing and "COMMA" in s.expected, "missing ',' or ')' before {token}",
          "separate goals with ', ' and close the list with ')'", "missing-paren"),
    _Case(lambda s: s.closing, "missing ')' before {token}", "close the parenthesis",
          "missing-paren"),
    _Case(lambda s: s.expected == {"LPAR"} and s.word_before == "else", "'else' without an if",
          "'else' must follow the '}' of an if block", "syntax",
          at=lambda s: s.after - len("else")),
    _Case(lambda s: s.expected == {"LBRACE"}, "missing '{{' before {token}", _open_brace_hint,
          "missing-open-brace"),
    _Case(lambda s: s.expected == {"NUMBER", "NAME"} and s.token.type not in ("NUMBER", "NAME"),
          "repeat needs a count", "write repeat N { ... } with a whole number N >= 1, or a const",
          "bad-count"),
    _Case(lambda s: "OP" in s.expected, "expected a comparison after timer(), found {token}",
          "compare timer() with one of < <= > >=", "unknown-operator"),
)


def _syntax_error(err: UnexpectedInput, source: _Source, comments) -> ParseError:
    """The ParseError for where Lark stopped: the first of :data:`_CASES` that applies, else
    "unexpected X; expected Y" with a hint for what was found."""
    spans = {c.end_pos: c.start_pos for c in comments}
    if isinstance(err, UnexpectedCharacters):
        return _character_error(err, source)
    if not isinstance(err, UnexpectedToken):
        line, column = source.line_col(_end_of_previous_token(source, len(source.text), spans))
        return source.error("cannot parse the program here", line, column,
                            "see docs/language.md for the statement forms", "syntax")
    token, expected = err.token, _acceptable(err)
    stop = _Stop(source, token, expected, spans)
    # LALR states are shared between the top level and blocks: say only what fits here
    if _open_braces(source, stop.offset, spans):
        expected.discard("$END")
    else:
        expected.discard("RBRACE")
    call = _call_with_arguments(source, stop.after, token, expected)
    if call is not None:
        return call
    for case in _CASES:
        if case.applies(stop):
            hint = case.hint(stop) if callable(case.hint) else case.hint
            line, column = source.line_col(case.at(stop))
            return source.error(case.message.format(token=_describe(token)), line, column, hint,
                                case.label)
    line, column = source.line_col(stop.after) if stop.at_end else (token.line, token.column)
    return source.error(f"unexpected {_describe(token)}; expected {_expected_words(expected)}",
                        line, column, _hint_for(token, expected), "syntax")


_BRACE_OR_COMMENT = re.compile(r"[{}#]")


def _acceptable(err: UnexpectedToken) -> set[str]:
    """The terminals the parser could take where it stopped. The parser state knows them
    all; ``err.expected`` from the contextual lexer lacks keywords (they lex as NAME)."""
    try:
        symbols = err.state.parse_conf.parse_table.states[err.state.position]
    except AttributeError:
        return set(err.expected)
    return {name for name in symbols if name.isupper() or name == "$END"}  # terminals only


def _open_braces(source: _Source, offset: int, comment_spans: dict[int, int]) -> int:
    """How many blocks are open at ``offset`` (comments skipped)."""
    comment_starts = {start: end for end, start in comment_spans.items()}
    depth, skip_to = 0, 0
    for match in _BRACE_OR_COMMENT.finditer(source.text, 0, offset):
        if match.start() < skip_to:
            continue
        char = match.group()
        if char == "#":
            skip_to = comment_starts.get(match.start(), match.start() + 1)
        elif char == "{":
            depth += 1
        elif depth:
            depth -= 1
    return depth


def _call_with_arguments(source: _Source, after: int, token, expected) -> ParseError | None:
    """``NAME(x)`` where NAME is a procedure (or a misspelt keyword): calls take no arguments."""
    if expected != {"RPAR"} or token.type == "RPAR":
        return None
    before = source.text[:after].rstrip()
    if not before.endswith("("):
        return None
    stem = before[:-1].rstrip()
    name = _word_before(stem, len(stem))
    if not name or name in ("execute", "palindrome", "timer"):
        return None
    line, column = source.line_col(len(stem) - len(name))
    hint = "a procedure call is NAME() with nothing between the parentheses"
    if name.lower() in ("execute", "palindrome"):
        hint = f"keywords are lower case: {name.lower()}(...)"
    return source.error(f"'{name}' is called with arguments; procedure calls take none",
                        line, column, hint, "syntax")


def _word_before(text: str, offset: int) -> str:
    match = re.search(r"[A-Za-z0-9_]+$", text[max(0, offset - 64):offset])
    return match.group() if match else ""


def _hint_for(token, expected) -> str:
    if "TIMER" in expected:
        return "a condition is timer() OP VALUE, e.g. timer() > 60"
    if token.type == "OP":
        return "comparisons belong in an if condition: if timer() > 60 { ... }"
    if token.type == "RBRACE":
        return "this '}' closes no block; remove it"
    if token.type == "ELSE":
        return "'else' must follow the '}' of an if block"
    if "LPAR" in expected:
        return "write execute(GOAL), palindrome(G1, ..., Gk) or a call NAME()"
    return "see docs/language.md for the statement forms"


def _character_error(err: UnexpectedCharacters, source: _Source) -> ParseError:
    char = source.text[err.pos_in_stream] if err.pos_in_stream < len(source.text) else ""
    if "OP" in err.allowed:
        return source.error(f"unknown operator '{char}'", err.line, err.column,
                            "compare timer() with one of < <= > >=", "unknown-operator")
    shown = repr(char) if not char.isprintable() or char.isspace() else f"'{char}'"
    return source.error(f"stray character {shown}", err.line, err.column,
                        "remove it; comments start with '#'", "stray-character")


# --- the entry point ------------------------------------------------------------------


@contextmanager
def _gc_paused():
    """Pause the cyclic garbage collector: a parse allocates many small objects and no
    cycles, so collections during it cost time (10-20%) and free nothing."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _blank_lines(text: str) -> set[int]:
    """Numbers of the lines holding nothing but whitespace (counting newlines as it goes)."""
    blank: set[int] = set()
    line, last = 1, 0
    for match in _BLANK_LINE.finditer(text):
        line += text.count("\n", last, match.start())
        last = match.start()
        blank.add(line + 1)
    return blank


class _Parser:
    """One Lark parser with its builder; parses one text at a time (the builder holds state)."""

    def __init__(self):
        self.builder = _Builder()
        # the LALR tables come from the user's cache folder after the first run; the lexer
        # compiles each terminal's pattern once, not one alternation per state (_lexer.py)
        self.lark = cached_lark(grammar_text(), parser="lalr", transformer=self.builder,
                                lexer_callbacks={"COMMENT": self.builder.on_comment},
                                _plugins=_lexer.plugins())
        self.lock = threading.Lock()

    def parse(self, text: str, filename: str | None) -> Program:
        """``text`` as a Program; a syntax error raises at once, every other problem (the builder's
        and validate()'s) in one ErrorGroup."""
        source = _Source(text, filename)
        blank_lines = _blank_lines(text)
        with self.lock, _gc_paused():
            builder = self.builder
            builder.reset(text, blank_lines, want_events="#" in text)
            try:
                body = self.lark.parse(text)
            except UnexpectedInput as err:
                raise _syntax_error(err, source, builder.comments) from None
            program = Program(body, filename=filename)
            if builder.comments:
                _attach_comments(builder, program)
            problems = builder.problems
        errors = sorted(problems + semantic.validate(program),
                        key=lambda e: (e.line or 0, e.column or 0))
        if errors:
            raise ErrorGroup([source.locate(e) for e in errors])
        return program


_PARSER: _Parser | None = None
_PARSER_LOCK = threading.Lock()


def _parser() -> _Parser:
    global _PARSER
    with _PARSER_LOCK:
        if _PARSER is None:
            _PARSER = _Parser()
    return _PARSER


def decode(data: bytes, filename: str | None = None) -> str:
    """UTF-8 bytes as text; invalid UTF-8 is a ParseError at the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        before = data[: err.start]
        ends = [m.end() for m in _BYTE_LINE_END.finditer(before)]  # as parse() counts lines
        line = len(ends) + 1
        line_start = ends[-1] if ends else 0
        column = len(before[line_start:].decode("utf-8", errors="replace")) + 1
        rest = _BYTE_LINE_END.split(data[line_start:], maxsplit=1)[0]
        source_line = rest.decode("utf-8", errors="replace")
        raise ParseError(f"invalid UTF-8 (byte 0x{data[err.start]:02x})", file=filename,
                         line=line, column=column, source_line=source_line,
                         hint="save the file as UTF-8", label="encoding") from None


def parse(text: str | bytes, filename: str | None = None) -> Program:
    """Parse .insp text (or UTF-8 bytes) into a :class:`Program`.

    Raises :class:`ParseError` for text that does not follow the grammar and
    :class:`ErrorGroup` with every error found after parsing (labelled
    mistakes and language rules), each with its file, line and column.
    """
    if isinstance(text, (bytes, bytearray, memoryview)):
        text = decode(bytes(text), filename)
    elif not isinstance(text, str):
        raise TypeError(f"parse() takes str or bytes, not {type(text).__name__}")
    if text.startswith("\ufeff"):
        text = text[1:]  # a byte-order mark is not part of the program
    if "\r" in text:
        # CR LF and a lone CR (old Mac files) end a line as LF does; positions stay the same
        # (a column never counts the CR) and comments cannot swallow the lines that follow.
        text = _LINE_END.sub("\n", text)
    nul = text.find("\x00")
    if nul >= 0:
        source = _Source(text, filename)
        line, column = source.line_col(nul)
        raise source.error("NUL byte in the file", line, column,
                           "this looks like a binary file; .insp files are UTF-8 text", "encoding")
    return _parser().parse(text, filename)
