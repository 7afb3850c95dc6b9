"""Hypothesis strategies for the checker's tests: random transition graphs and programs over them."""

from __future__ import annotations

from hypothesis import strategies as st

from inspectlang.language.ast import Break, Call, Compare, Def, Execute, If, Palindrome, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.library import ORIGIN, Goal, Library

GOALS = ("1", "2", "3", "4")


@st.composite
def libraries(draw, goals=GOALS):
    """A library over ``goals``: a random set of seen transitions, origin leading somewhere."""
    places = (ORIGIN,) + goals
    pairs = [(a, b) for a in places for b in goals]  # self-loops too, so repeats can pass
    if draw(st.booleans()):  # dense: all but a few, so that many programs pass
        missing = set(draw(st.lists(st.sampled_from(pairs), max_size=3)))
        chosen = [pair for pair in pairs if pair not in missing]
    else:
        chosen = draw(st.lists(st.sampled_from(pairs), unique=True, min_size=1, max_size=len(pairs)))
    declared = {g: Goal(g, 2.0 * i, 0.0) for i, g in enumerate(goals)}
    return Library.from_transitions(chosen + [(ORIGIN, goals[0])], goals=declared)


@st.composite
def programs(draw, goals=GOALS, loops=True, procedures=True, max_ifs=4, max_statements=6):
    """A valid program over ``goals``; ``loops``/``procedures`` allow repeat/break and def/call."""
    budget = {"ifs": max_ifs, "statements": max_statements}
    goal = st.sampled_from(goals)

    def block(depth, in_repeat, callable_procs, min_size=1):
        size = draw(st.integers(min_size, 3))
        stmts = []
        for _ in range(size):
            if budget["statements"] <= 0:
                break
            budget["statements"] -= 1
            stmts.append(statement(depth, in_repeat, callable_procs))
        return stmts or [Execute(draw(goal))]

    def statement(depth, in_repeat, callable_procs):
        kinds = ["execute", "execute", "palindrome"]
        if depth < 3 and budget["ifs"] > 0:
            kinds.append("if")
        if loops and depth < 3:
            kinds.append("repeat")
        if in_repeat:
            kinds.append("break")
        if callable_procs:
            kinds += ["call", "call"]
        kind = draw(st.sampled_from(kinds))
        if kind == "execute":
            return Execute(draw(goal))
        if kind == "palindrome":
            return Palindrome(draw(st.lists(goal, min_size=1, max_size=3)))
        if kind == "if":
            budget["ifs"] -= 1
            then = block(depth + 1, in_repeat, callable_procs)
            orelse = block(depth + 1, in_repeat, callable_procs) if draw(st.booleans()) else None
            return If(Compare(">", draw(st.integers(0, 5))), then, orelse)
        if kind == "repeat":
            return Repeat(draw(st.integers(1, 3)), block(depth + 1, True, callable_procs))
        if kind == "break":
            return Break()
        return Call(draw(st.sampled_from(callable_procs)))

    body = []
    names: list[str] = []
    if procedures:
        for i in range(draw(st.integers(0, 2))):
            budget["statements"] = 3
            body.append(Def(f"p{i}", block(1, False, list(names))))
            names.append(f"p{i}")
    budget["statements"] = max_statements
    body += block(0, False, names, min_size=2)
    return Program(body)


def outcomes(program: Program, start: str = ORIGIN, cap: int = 400) -> tuple[list[list[str]], bool]:
    """The expansions under every forced timer outcome (up to ``cap`` runs); and whether that was all."""
    runs = []
    pending = [[]]
    while pending and len(runs) < cap:
        prefix = pending.pop()
        made: list[bool] = []

        def decide(node, time, prefix=prefix, made=made):
            value = prefix[len(made)] if len(made) < len(prefix) else False
            made.append(value)
            return value

        runs.append([start] + expand(program, start=start, decide=decide))
        for i in range(len(prefix), len(made)):
            pending.append(made[:i] + [True])
    return runs, not pending


def moves(runs) -> set[tuple[str, str]]:
    return {pair for run in runs for pair in zip(run, run[1:])}
