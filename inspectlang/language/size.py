"""The size metric (docs/language.md, Size): what the inducer minimises and `inspectlang size` prints."""

from __future__ import annotations

from inspectlang.language.ast import (
    Break, Call, Const, Def, Execute, If, Node, Palindrome, Program, Repeat, Stmt,
    And, Or, Not, Compare,
)


def size(node: Node) -> int:
    """Every statement counts 1, every goal label 1, every number literal 1.

    ``execute(g)`` = 2, ``palindrome(g1..gk)`` = 1 + k, ``repeat n { B }`` =
    2 + size(B), ``break`` = 1, ``def n { B }`` = 2 + size(B), a call = 1.
    Read literally for the rest: a ``repeat`` over a const name counts its
    count like a literal (1); an ``if`` counts 1 plus the value of each
    comparison in its condition (1 each; ``timer()``, ``and``, ``or``, ``not``
    are neither statements nor literals) plus both blocks; ``const N = v``
    counts 2 (a statement and a literal).
    """
    match node:
        case Program(body=body):
            return _block(body)
        case Execute():
            return 2
        case Palindrome(goals=goals):
            return 1 + len(goals)
        case Repeat(body=body):
            return 2 + _block(body)
        case Break() | Call():
            return 1
        case Def(body=body):
            return 2 + _block(body)
        case Const():
            return 2
        case If(cond=cond, then=then, orelse=orelse):
            return 1 + size(cond) + _block(then) + _block(orelse or ())
        case Compare():
            return 1
        case And(left=left, right=right) | Or(left=left, right=right):
            return size(left) + size(right)
        case Not(operand=operand):
            return size(operand)
    raise TypeError(f"size() takes an AST node, not {type(node).__name__}")


def _block(stmts: tuple[Stmt, ...]) -> int:
    return sum(size(s) for s in stmts)
