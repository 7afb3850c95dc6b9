"""AST of .insp programs: frozen dataclasses that are also the embedded Python DSL.

Build programs directly::

    Program([Execute("1"), Repeat(2, [Palindrome(["2", "3", "4", "1"]), Execute("1")])])

Source positions (``pos``) and trivia (comments, blank lines) are keyword-only
fields left out of equality and hashing, so ``parse(pretty(p)) == p`` is a
plain ``==``. Lists given to constructors are stored as tuples, so every node
is hashable.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, field, fields
from operator import attrgetter
from typing import Union

from inspectlang._dataclasses import dataclass as _dataclass
from inspectlang.errors import SourcePos

# Every class is a frozen dataclass whose ``==``, ``hash`` and ``repr`` are the shared ones of
# ``_Value`` below rather than methods generated for each class: the dataclass module compiles
# every generated method with ``exec`` at import, and those 108 (for 18 classes) were the
# largest part of the start-up of ``fmt``, ``check`` and ``expand``. ``__init__`` and the frozen
# ``__setattr__``/``__delattr__`` are still generated (doing without them cost memory per node);
# their code comes compiled from the user's cache folder after the first run (_dataclasses.py).
# Equality and hashing use the same fields as ``@dataclass(frozen=True)``'s would. Every class
# has a docstring: without one, the dataclass module writes one from ``inspect.signature``.
def dataclass(cls):
    """``@dataclass(frozen=True)``, with ``_Value``'s equality, hash and repr."""
    cls = _dataclass(frozen=True, eq=False, repr=False)(cls)
    names = [f.name for f in fields(cls) if f.compare]
    # An attrgetter is not a descriptor, so ``self._compared`` is the getter itself. With no
    # field to compare, every instance of the class is equal: the class is the key.
    cls._compared = attrgetter(*names) if names else attrgetter("__class__")
    return cls


def _trivia(default=None):
    return field(default=default, compare=False, hash=False, repr=False)


class _Value:
    """Equality and hashing over the fields that compare, and a repr of those that show: what
    ``@dataclass(frozen=True)`` generates for every class, written once."""

    __slots__ = ()
    _compared: attrgetter

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._compared(self) == self._compared(other)

    def __hash__(self):
        return hash(self._compared(self))

    def __repr__(self):
        shown = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self) if f.repr)
        return f"{self.__class__.__qualname__}({shown})"


@dataclass
class Comments(_Value):
    """Comments that belong to a statement.

    ``leading``: whole-line comments above it (text after ``#``, stripped of the
    newline; a ``None`` entry stands for a blank line between them, as it does in
    every ``end_comments``); ``trailing``: a comment at the end of its (first) line;
    ``blank_before``: a blank line separated it from what came before;
    ``blank_after``: a blank line separated the leading comments from it.
    """

    leading: tuple[str, ...] = ()
    trailing: str | None = None
    blank_before: bool = False
    blank_after: bool = False


@dataclass
class Node(_Value):
    """Anything in a program: carries where it was written (``pos``), left out of equality."""

    _: KW_ONLY
    pos: SourcePos | None = _trivia()


def _as_tuple(node: Node, name: str) -> None:
    value = getattr(node, name)
    if value is not None and not isinstance(value, tuple):
        object.__setattr__(node, name, tuple(value))


# --- statements -------------------------------------------------------------


@dataclass
class Stmt(Node):
    """A statement: carries the comments written with it, left out of equality."""

    _: KW_ONLY
    comments: Comments | None = _trivia()


@dataclass
class Execute(Stmt):
    """``execute(goal)``: run the controller from the current goal to ``goal``."""

    goal: str


@dataclass
class Palindrome(Stmt):
    """``palindrome(g1, ..., gk)``: g1 .. gk then g(k-1) .. g1 (2k-1 executes)."""

    goals: tuple[str, ...]

    def __post_init__(self):
        _as_tuple(self, "goals")


@dataclass
class Repeat(Stmt):
    """``repeat count { body }``; ``count`` is an int >= 1 or the name of a ``const``."""

    count: Union[int, str]
    body: tuple[Stmt, ...]
    _: KW_ONLY
    end_comments: tuple[str, ...] = _trivia(())  # comments before the closing ``}``
    close_comment: str | None = _trivia()  # a comment after the closing ``}``

    def __post_init__(self):
        _as_tuple(self, "body")
        _as_tuple(self, "end_comments")


@dataclass
class If(Stmt):
    """``if cond { then } else { orelse }``; ``orelse`` is None when there is no else."""

    cond: Cond
    then: tuple[Stmt, ...]
    orelse: tuple[Stmt, ...] | None = None
    _: KW_ONLY
    then_end_comments: tuple[str, ...] = _trivia(())  # comments before the ``}`` of ``then``
    else_end_comments: tuple[str, ...] = _trivia(())
    then_close_comment: str | None = _trivia()  # after the ``}`` of ``then``, before ``else``
    before_else_comments: tuple[str, ...] = _trivia(())  # lines between ``}`` and ``else``
    else_comment: str | None = _trivia()  # after ``else {``
    else_close_comment: str | None = _trivia()  # after the final ``}`` of ``else``

    def __post_init__(self):
        for name in ("then", "orelse", "then_end_comments", "else_end_comments",
                     "before_else_comments"):
            _as_tuple(self, name)


@dataclass
class Break(Stmt):
    """``break``: leave the innermost ``repeat``."""


@dataclass
class Const(Stmt):
    """``const NAME = NUMBER`` (top level only, before use)."""

    name: str
    value: Union[int, float]


@dataclass
class Def(Stmt):
    """``def NAME { body }``: a procedure (top level only, no recursion)."""

    name: str
    body: tuple[Stmt, ...]
    _: KW_ONLY
    end_comments: tuple[str, ...] = _trivia(())
    close_comment: str | None = _trivia()  # a comment after the closing ``}``

    def __post_init__(self):
        _as_tuple(self, "body")
        _as_tuple(self, "end_comments")


@dataclass
class Call(Stmt):
    """``NAME()``: run the procedure ``NAME``."""

    name: str


# --- conditions ---------------------------------------------------------------


@dataclass
class Cond(Node):
    """A condition of an ``if``."""


@dataclass
class Compare(Cond):
    """``timer() op value``; ``op`` is one of ``< <= > >=``; ``value`` a number or const name."""

    op: str
    value: Union[int, float, str]


@dataclass
class And(Cond):
    """``left and right``."""

    left: Cond
    right: Cond


@dataclass
class Or(Cond):
    """``left or right``."""

    left: Cond
    right: Cond


@dataclass
class Not(Cond):
    """``not operand``."""

    operand: Cond


# --- the program ----------------------------------------------------------------


@dataclass
class Program(Node):
    """A whole .insp file: top-level statements (including ``const`` and ``def``) in order."""

    body: tuple[Stmt, ...]
    _: KW_ONLY
    end_comments: tuple[str, ...] = _trivia(())  # comments after the last statement
    filename: str | None = _trivia()

    def __post_init__(self):
        _as_tuple(self, "body")
        _as_tuple(self, "end_comments")


COMPARE_OPS = ("<", "<=", ">", ">=")

__all__ = [
    "Comments", "Node", "Stmt", "Execute", "Palindrome", "Repeat", "If", "Break",
    "Const", "Def", "Call", "Cond", "Compare", "And", "Or", "Not", "Program", "COMPARE_OPS",
]
