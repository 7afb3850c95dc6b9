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


class Walker:
    """Walks a validated program; ``execute(goal, node)`` and ``time`` are the subclass's."""

    time: float

    def __init__(self, program: Program):
        self.consts = {s.name: s.value for s in program.body if isinstance(s, Const)}
        self.procedures = {s.name: s.body for s in program.body if isinstance(s, Def)}

    def block(self, stmts) -> None:
        for stmt in stmts:
            self.stmt(stmt)

    def stmt(self, stmt) -> None:
        match stmt:
            case Execute(goal=goal):
                self.execute(goal, stmt)
            case Palindrome(goals=goals):
                for goal in goals + goals[-2::-1]:
                    self.execute(goal, stmt)
            case Repeat(count=count, body=body):
                self.repeat(self.consts[count] if isinstance(count, str) else count, body, stmt)
            case If(then=then, orelse=orelse):
                if self.choose(stmt):
                    self.block(then)
                elif orelse is not None:
                    self.block(orelse)
            case Break():
                self.on_break(stmt)
                raise BreakSignal
            case Call(name=name):
                self.block(self.procedures[name])
            case Const() | Def():
                pass  # definitions run nothing

    def repeat(self, count: int, body, node) -> None:
        for _ in range(count):
            try:
                self.block(body)
            except BreakSignal:
                return

    def choose(self, node: If) -> bool:
        """Which branch of ``node`` runs; by default its condition on the clock."""
        return self.holds(node.cond)

    def on_break(self, node: Break) -> None:
        """Called when a ``break`` runs, before it unwinds."""

    def holds(self, cond) -> bool:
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
