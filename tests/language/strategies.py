"""Hypothesis strategies for random valid .insp programs (every node kind, nested).

Reusable by other areas::

    from tests.language.strategies import programs
    @given(programs())
    def test_something(program): ...

``programs(max_depth=3, comments=True, max_statements=5)`` draws a
:class:`Program` that passes the language rules: consts come first and are
used only after their definition, procedures call only procedures defined
before them (so there is no recursion), ``break`` appears only inside a
``repeat``, repeat counts are positive integers or integer consts. With
``comments=True`` statements carry comment and blank-line trivia the printer
must keep.
"""

from __future__ import annotations

import string

from hypothesis import strategies as st

from inspectlang.language.ast import (
    COMPARE_OPS, And, Break, Call, Comments, Compare, Const, Def, Execute, If, Not, Or,
    Palindrome, Program, Repeat,
)
from inspectlang.language.semantic import KEYWORDS

COMMON_LABELS = ("1", "2", "3", "4", "1W", "1E", "2N", "2S", "3E", "3W", "4S", "4N", "dock",
                 "origin")

goal_labels = st.one_of(
    st.sampled_from(COMMON_LABELS),
    st.text(string.ascii_letters + string.digits + "_", min_size=1, max_size=4),
)
names = st.builds(
    lambda head, tail: head + tail,
    st.sampled_from(string.ascii_letters + "_"),
    st.text(string.ascii_letters + string.digits + "_", max_size=5),
).filter(lambda n: n not in KEYWORDS)
numbers = st.one_of(
    st.integers(-1000, 10**6),
    st.floats(allow_nan=False, allow_infinity=False, width=64),
)
# comment text: printable ASCII plus a few non-ASCII and odd characters ('#', tab, é, emoji)
comment_texts = st.text(
    st.sampled_from(string.printable.replace("\n", "").replace("\r", "").replace("\x0b", "")
                    .replace("\x0c", "") + "é→\u00a0😀"),
    max_size=10,
).map(lambda t: (" " + t).rstrip())


# Strategies are built once here; the composite below only draws from them (building
# strategies inside a draw makes Hypothesis re-validate them and is many times slower).
_BOOL = st.booleans()
_MAYBE_COMMENT = st.none() | comment_texts
_COMMENT_OR_BLANK = st.none() | comment_texts  # None: a blank line between comments
_OPS = st.sampled_from(COMPARE_OPS)
_COUNTS = st.integers(1, 10**9)
_CONST_VALUES = st.one_of(st.integers(1, 20), numbers)


def _index(draw, n: int) -> int:
    return draw(st.integers(0, n - 1))


def _some(draw, strategy, max_size: int, min_size: int = 0) -> list:
    return [draw(strategy) for _ in range(draw(st.integers(min_size, max_size)))]


def comments_for() -> st.SearchStrategy:
    return st.builds(
        Comments,
        leading=st.lists(_COMMENT_OR_BLANK, max_size=3).map(tuple),
        trailing=_MAYBE_COMMENT,
        blank_before=_BOOL,
        blank_after=_BOOL,
    )


_COMMENTS = comments_for()


class _Env:
    """What a statement may refer to where it stands."""

    def __init__(self, consts: dict, procedures: list[str], with_comments: bool):
        self.numeric = sorted(consts)
        self.counts = sorted(n for n, v in consts.items() if isinstance(v, int) and v >= 1)
        self.procedures = procedures
        self.with_comments = with_comments


def _condition(draw, env: _Env, depth: int):
    kind = draw(st.integers(0, 3)) if depth > 0 else 0
    if kind == 1:
        return And(_condition(draw, env, depth - 1), _condition(draw, env, depth - 1))
    if kind == 2:
        return Or(_condition(draw, env, depth - 1), _condition(draw, env, depth - 1))
    if kind == 3:
        return Not(_condition(draw, env, depth - 1))
    if env.numeric and draw(_BOOL):
        value = env.numeric[_index(draw, len(env.numeric))]
    else:
        value = draw(numbers)
    return Compare(draw(_OPS), value)


def _trivia(draw, env: _Env) -> dict:
    return {"comments": draw(_COMMENTS)} if env.with_comments and draw(_BOOL) else {}


def _end(draw, env: _Env) -> tuple:
    return tuple(_some(draw, _COMMENT_OR_BLANK, 2)) if env.with_comments else ()


def _close(draw, env: _Env):
    return draw(_MAYBE_COMMENT) if env.with_comments else None


def _block(draw, env: _Env, depth: int, in_repeat: bool, max_size: int = 2) -> list:
    return [_statement(draw, env, depth, in_repeat)
            for _ in range(draw(st.integers(0, max_size)))]


def _statement(draw, env: _Env, depth: int, in_repeat: bool):
    kinds = ["execute", "palindrome"]
    if env.procedures:
        kinds.append("call")
    if in_repeat:
        kinds.append("break")
    if depth > 0:
        kinds += ["repeat", "if", "if_else"]
    kind = kinds[_index(draw, len(kinds))]
    trivia = _trivia(draw, env)
    if kind == "execute":
        return Execute(draw(goal_labels), **trivia)
    if kind == "palindrome":
        return Palindrome(_some(draw, goal_labels, 4, min_size=1), **trivia)
    if kind == "call":
        return Call(env.procedures[_index(draw, len(env.procedures))], **trivia)
    if kind == "break":
        return Break(**trivia)
    if kind == "repeat":
        if env.counts and draw(_BOOL):
            count = env.counts[_index(draw, len(env.counts))]
        else:
            count = draw(_COUNTS)
        return Repeat(count, _block(draw, env, depth - 1, True), end_comments=_end(draw, env),
                      close_comment=_close(draw, env), **trivia)
    cond = _condition(draw, env, draw(st.integers(0, 2)))
    then = _block(draw, env, depth - 1, in_repeat)
    if kind == "if":
        return If(cond, then, then_end_comments=_end(draw, env),
                  then_close_comment=_close(draw, env), **trivia)
    return If(cond, then, _block(draw, env, depth - 1, in_repeat),
              then_end_comments=_end(draw, env), then_close_comment=_close(draw, env),
              before_else_comments=_end(draw, env), else_comment=_close(draw, env),
              else_end_comments=_end(draw, env), else_close_comment=_close(draw, env), **trivia)


@st.composite
def programs(draw, max_depth: int = 3, comments: bool = True, max_statements: int = 5):
    """A random valid Program using every node kind (see the module docstring)."""
    all_names = draw(st.lists(names, unique=True, max_size=5))
    split = draw(st.integers(0, len(all_names)))
    const_names, proc_names = all_names[:split], all_names[split:]
    consts = {name: draw(_CONST_VALUES) for name in const_names}
    top = _Env(consts, proc_names, comments)
    body = [Const(name, value, **_trivia(draw, top)) for name, value in consts.items()]
    statements = []
    for index, name in enumerate(proc_names):
        env = _Env(consts, proc_names[:index], comments)  # only earlier ones: no recursion
        statements.append(Def(name, _block(draw, env, max_depth - 1, False),
                              end_comments=_end(draw, env), close_comment=_close(draw, env),
                              **_trivia(draw, env)))
    statements += [_statement(draw, top, max_depth, False)
                   for _ in range(draw(st.integers(0, max_statements)))]
    order = draw(st.permutations(statements))  # calls may come before definitions
    end = tuple(_some(draw, _COMMENT_OR_BLANK, 3)) if comments else ()
    return Program(body + list(order), end_comments=end)
