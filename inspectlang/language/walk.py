"""The execution order of a program, shared by the dry run (`expand`) and the real run (interpreter).

A :class:`Walker` visits statements as a robot would execute them: palindromes
unfold, repeats loop until done or a ``break``, ``if`` picks a branch, calls
enter their procedure. Subclasses say what one ``execute`` does and what the
clock reads; hooks let them see conditions and breaks.
"""

from __future__ import annotations

import operator

from inspectlang.language.ast import (
    And, Break, Call, Compare, Const, Def, Execute, If, Not, Or, Palindrome, Program, Repeat,
)

COMPARE = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


class BreakSignal(Exception):
    """Unwinds to the innermost repeat when a ``break`` runs."""


class _Loop:
    """A repeat being run: its node, its body and the rounds still to start."""

    __slots__ = ("node", "body", "left", "mark")

    def __init__(self, node: Repeat, body, count: int):
        self.node, self.body, self.left, self.mark = node, body, count, None


class Walker:
    """Walks a validated program; ``execute(goal, node)`` and ``time`` are the subclass's.

    The walk keeps its own stack of open blocks instead of recursing, so a chain of
    thousands of nested procedure calls runs as far as a flat program does.
    """

    time: float

    def __init__(self, program: Program):
        self.consts = {s.name: s.value for s in program.body if isinstance(s, Const)}
        self.procedures = {s.name: s.body for s in program.body if isinstance(s, Def)}

    def block(self, stmts) -> None:
        """Run ``stmts``; a ``break`` with no repeat open inside them raises BreakSignal."""
        stack: list[tuple] = [(iter(stmts), None)]  # (statements left, the loop they belong to)
        while stack:
            rest, loop = stack[-1]
            stmt = next(rest, None)
            if stmt is None:
                stack.pop()
                if loop is not None and self.next_round(loop):
                    stack.append((iter(loop.body), loop))
                continue
            match stmt:
                case Execute(goal=goal):
                    self.execute(goal, stmt)
                case Palindrome(goals=goals):
                    for goal in goals + goals[-2::-1]:
                        self.execute(goal, stmt)
                case Repeat(count=count, body=body):
                    loop = _Loop(stmt, body, self.consts[count] if isinstance(count, str) else count)
                    if self.next_round(loop):
                        stack.append((iter(body), loop))
                case If(then=then, orelse=orelse):
                    if self.choose(stmt):
                        stack.append((iter(then), None))
                    elif orelse is not None:
                        stack.append((iter(orelse), None))
                case Break():
                    self.on_break(stmt)
                    while stack and stack[-1][1] is None:  # leave the innermost repeat
                        stack.pop()
                    if not stack:
                        raise BreakSignal
                    stack.pop()
                case Call(name=name):
                    stack.append((iter(self.procedures[name]), None))
                case Const() | Def():
                    pass  # definitions run nothing

    def stmt(self, stmt) -> None:
        """Run one statement."""
        self.block((stmt,))

    def next_round(self, loop: _Loop) -> bool:
        """Whether ``loop`` runs its body (again); called before each round."""
        loop.left -= 1
        return loop.left >= 0

    def choose(self, node: If) -> bool:
        """Which branch of ``node`` runs; by default its condition on the clock."""
        return self.holds(node.cond)

    def on_break(self, node: Break) -> None:
        """Called when a ``break`` runs, before it unwinds."""

    def holds(self, cond) -> bool:
        """Whether condition ``cond`` holds on the clock (``time``)."""
        match cond:
            case Compare(op=op, value=value):
                threshold = self.consts[value] if isinstance(value, str) else value
                return COMPARE[op](self.time, threshold)
            case And(left=left, right=right):
                return self.holds(left) and self.holds(right)
            case Or(left=left, right=right):
                return self.holds(left) or self.holds(right)
            case Not(operand=operand):
                return not self.holds(operand)
        raise TypeError(f"{type(cond).__name__} is not a condition")
