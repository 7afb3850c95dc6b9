"""The canonical .insp format (SPEC §2): what ``inspectlang fmt`` writes.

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
    lines: list[str] = []
    _block(program.body, "", lines)
    _comment_lines(program.end_comments, "", lines)
    return "\n".join(lines) + "\n" if lines else ""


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


def _comment_lines(comments, indent: str, lines: list[str]) -> None:
    for text in comments:
        lines.append(f"{indent}#{text}")


def _with_comment(text: str, comment: str | None) -> str:
    return text if comment is None else f"{text}  #{comment}"


def _block(stmts, indent: str, lines: list[str]) -> None:
    first = True
    for stmt in stmts:
        comments = stmt.comments or _NO_COMMENTS
        if comments.blank_before and not first:
            lines.append("")
        first = False
        _comment_lines(comments.leading, indent, lines)
        _stmt(stmt, indent, comments.trailing, lines)


def _close(indent: str, end_comments, close_comment: str | None, lines: list[str]) -> None:
    _comment_lines(end_comments, indent + INDENT, lines)
    lines.append(_with_comment(f"{indent}}}", close_comment))


def _stmt(stmt, indent: str, trailing: str | None, lines: list[str]) -> None:
    inner = indent + INDENT
    match stmt:
        case Execute(goal=goal):
            lines.append(_with_comment(f"{indent}execute({goal})", trailing))
        case Palindrome(goals=goals):
            lines.append(_with_comment(f"{indent}palindrome({', '.join(goals)})", trailing))
        case Repeat(count=count, body=body):
            lines.append(_with_comment(f"{indent}repeat {count} {{", trailing))
            _block(body, inner, lines)
            _close(indent, stmt.end_comments, stmt.close_comment, lines)
        case If(cond=cond, then=then, orelse=orelse):
            lines.append(_with_comment(f"{indent}if {format_condition(cond)} {{", trailing))
            _block(then, inner, lines)
            _comment_lines(stmt.then_end_comments, inner, lines)
            if orelse is None:
                lines.append(_with_comment(f"{indent}}}", stmt.then_close_comment))
                return
            lines.append(_with_comment(f"{indent}}} else {{", stmt.then_close_comment))
            _block(orelse, inner, lines)
            _close(indent, stmt.else_end_comments, stmt.else_close_comment, lines)
        case Break():
            lines.append(_with_comment(f"{indent}break", trailing))
        case Const(name=name, value=value):
            lines.append(_with_comment(f"{indent}const {name} = {format_number(value)}", trailing))
        case Def(name=name, body=body):
            lines.append(_with_comment(f"{indent}def {name} {{", trailing))
            _block(body, inner, lines)
            _close(indent, stmt.end_comments, stmt.close_comment, lines)
        case Call(name=name):
            lines.append(_with_comment(f"{indent}{name}()", trailing))
        case _:
            raise TypeError(f"{type(stmt).__name__} is not a statement")
