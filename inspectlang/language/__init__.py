"""The .insp language: AST (the embedded DSL), parser, printer, dry-run expansion, size.

The AST classes are imported eagerly (they are light); ``parse`` (which loads
Lark), ``pretty``, ``expand``, ``size`` and ``validate`` load on first use.
"""

from __future__ import annotations

import importlib

from inspectlang.language.ast import (
    COMPARE_OPS, And, Break, Call, Comments, Compare, Cond, Const, Def, Execute, If, Node, Not,
    Or, Palindrome, Program, Repeat, Stmt,
)

_LAZY = {
    "parse": "inspectlang.language.parser",
    "pretty": "inspectlang.language.printer",
    "expand": "inspectlang.language.expand",
    "size": "inspectlang.language.size",
    "validate": "inspectlang.language.semantic",
}

__all__ = [
    "COMPARE_OPS", "And", "Break", "Call", "Comments", "Compare", "Cond", "Const", "Def",
    "Execute", "If", "Node", "Not", "Or", "Palindrome", "Program", "Repeat", "Stmt",
    *_LAZY,
]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'inspectlang.language' has no attribute {name!r}")
