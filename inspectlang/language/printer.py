"""The canonical .insp format (docs/language.md, Canonical format): what ``inspectlang fmt`` writes.

4-space indent, one statement a line, ``{`` on the opening line and ``}``
alone, ``, `` between arguments, one space around operators, comments kept on
the statement they belong to, at most one blank line in a row, a final
newline. Conditions are parenthesised only where precedence needs it
(``not`` binds tighter than ``and``, ``and`` tighter than ``or``; both are
left-associative, so ``a and (b and c)`` keeps its parentheses).
"""

from __future__ import annotations

from inspectlang.language.ast import (
    And, Break, Call, Comments, Compare, Const, Def, Execute, If, Not, Or, Palindrome, Program,
    Repeat,
)

INDENT = "    "
_NO_COMMENTS = Comments()
# binding strength of each condition form; a child weaker than its slot needs parentheses
_OR, _AND, _NOT = 1, 2, 3


def pretty(program: Program) -> str:
    """``program`` as canonical text; ``parse(pretty(p)) == p`` for every valid program."""
    out = _Lines()
    _block(program.body, "", out)
    out.comments(program.end_comments, "")
    return "\n".join(out.lines) + "\n" if out.lines else ""


class _Lines:
    """The output lines; knows when a blank line is allowed (never first in a block,
    never two in a row, never last)."""

    def __init__(self):
        self.lines: list[str] = []
        self.fresh = True  # nothing written yet in the current block
        self.want_blank = False

    def emit(self, line: str) -> None:
        """Append ``line``, after a blank line when one was asked for and is allowed here."""
        if self.want_blank and not self.fresh:
            self.lines.append("")
        self.want_blank = False
        self.lines.append(line)
        self.fresh = False

    def blank(self) -> None:
        """Ask for a blank line before the next line (dropped where none is allowed)."""
        self.want_blank = True

    def open_block(self, line: str) -> None:
        """Emit the line that opens a block (no blank line may follow it)."""
        self.emit(line)
        self.fresh = True

    def close_block(self, line: str) -> None:
        """Emit the line that closes a block (never after a blank line)."""
        self.want_blank = False  # a blank line just before `}` is dropped
        self.emit(line)

    def comments(self, comments, indent: str) -> None:
        """Emit ``comments`` as ``#`` lines at ``indent``; None stands for a blank line."""
        for text in comments:
            if text is None:
                self.blank()
            else:
                self.emit(f"{indent}#{_one_line(text)}")


def format_number(value) -> str:
    """A number literal that parses back to the same value and type."""
    return repr(value) if isinstance(value, float) else str(value)


def format_condition(cond, slot: int = _OR) -> str:
    """``cond`` as text, in parentheses when it binds more weakly than ``slot`` allows."""
    match cond:
        case Compare(op=op, value=value):
            text = f"timer() {op} {value if isinstance(value, str) else format_number(value)}"
            strength = _NOT
        case Or(left=left, right=right):
            text = f"{format_condition(left, _OR)} or {format_condition(right, _AND)}"
            strength = _OR
        case And(left=left, right=right):
            text = f"{format_condition(left, _AND)} and {format_condition(right, _NOT)}"
            strength = _AND
        case Not(operand=operand):
            text = f"not {format_condition(operand, _NOT)}"
            strength = _NOT
        case _:
            raise TypeError(f"{type(cond).__name__} is not a condition")
    return f"({text})" if strength < slot else text


def _with_comment(text: str, comment: str | None) -> str:
    return text if comment is None else f"{text}  #{_one_line(comment)}"


def _one_line(comment: str) -> str:
    """A comment built in Python may hold a line break; printed as is it would end the
    comment and turn the rest into code."""
    if "\n" in comment or "\r" in comment:
        return comment.replace("\r", " ").replace("\n", " ")
    return comment


def _block(stmts, indent: str, out: _Lines) -> None:
    for stmt in stmts:
        comments = stmt.comments or _NO_COMMENTS
        if comments.blank_before:
            out.blank()
        out.comments(comments.leading, indent)
        if comments.blank_after and comments.leading:
            out.blank()
        _stmt(stmt, indent, comments.trailing, out)


def _close(indent: str, end_comments, close_comment: str | None, out: _Lines) -> None:
    out.comments(end_comments, indent + INDENT)
    out.close_block(_with_comment(f"{indent}}}", close_comment))


def _turn_to_else(stmt: If, indent: str, out: _Lines) -> None:
    """``} else {``, or, when comments were written between the ``}`` and the ``else``,
    ``}`` and ``else {`` on lines of their own with each comment where it was."""
    between = stmt.before_else_comments
    if stmt.then_close_comment is None and all(text is None for text in between):
        out.close_block(_with_comment(f"{indent}}} else {{", stmt.else_comment))
    else:
        out.close_block(_with_comment(f"{indent}}}", stmt.then_close_comment))
        out.comments(between, indent)
        out.close_block(_with_comment(f"{indent}else {{", stmt.else_comment))  # no blank before
    out.fresh = True


def _stmt(stmt, indent: str, trailing: str | None, out: _Lines) -> None:
    inner = indent + INDENT
    match stmt:
        case Execute(goal=goal):
            out.emit(_with_comment(f"{indent}execute({goal})", trailing))
        case Palindrome(goals=goals):
            out.emit(_with_comment(f"{indent}palindrome({', '.join(goals)})", trailing))
        case Repeat(count=count, body=body):
            out.open_block(_with_comment(f"{indent}repeat {count} {{", trailing))
            _block(body, inner, out)
            _close(indent, stmt.end_comments, stmt.close_comment, out)
        case If(cond=cond, then=then, orelse=orelse):
            out.open_block(_with_comment(f"{indent}if {format_condition(cond)} {{", trailing))
            _block(then, inner, out)
            out.comments(stmt.then_end_comments, inner)
            if orelse is None:
                out.close_block(_with_comment(f"{indent}}}", stmt.then_close_comment))
                return
            _turn_to_else(stmt, indent, out)
            _block(orelse, inner, out)
            _close(indent, stmt.else_end_comments, stmt.else_close_comment, out)
        case Break():
            out.emit(_with_comment(f"{indent}break", trailing))
        case Const(name=name, value=value):
            out.emit(_with_comment(f"{indent}const {name} = {format_number(value)}", trailing))
        case Def(name=name, body=body):
            out.open_block(_with_comment(f"{indent}def {name} {{", trailing))
            _block(body, inner, out)
            _close(indent, stmt.end_comments, stmt.close_comment, out)
        case Call(name=name):
            out.emit(_with_comment(f"{indent}{name}()", trailing))
        case _:
            raise TypeError(f"{type(stmt).__name__} is not a statement")
