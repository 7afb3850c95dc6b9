"""Procedures: def blocks where they make the program smaller, never a larger program."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st

from inspectlang.inducer import induce, induce_report
from inspectlang.language.ast import Call, Def, Execute, Program
from inspectlang.language.expand import expand
from inspectlang.language.size import size


def test_repeated_non_adjacent_piece_becomes_a_procedure():
    goals = "a b c d x a b c d y a b c d z".split()
    program = induce(goals, procedures=True)
    sweep = Def("proc1", [Execute(g) for g in "abcd"])
    assert program == Program([sweep, Call("proc1"), Execute("x"), Call("proc1"), Execute("y"),
                               Call("proc1"), Execute("z")])
    assert size(program) == 19 < size(induce(goals)) == 30
    assert expand(program) == goals


def test_no_procedure_when_it_does_not_pay():
    goals = "1 2 3 1 2".split()
    assert induce(goals, procedures=True) == induce(goals)


@given(st.lists(st.sampled_from("1234"), min_size=1, max_size=40))
@settings(max_examples=40)
def test_procedures_keep_the_expansion_and_never_grow_the_size(goals):
    report = induce_report(goals, procedures=True)
    assert expand(report.program) == goals
    assert report.size == size(report.program) <= size(induce(goals))


def test_procedure_called_inside_a_repeat_and_outside():
    piece = "1 2 3 4 2".split()
    goals = (piece + ["9"]) * 3 + ["8"] + piece + ["7"] + piece + ["1E", "1W"] + piece
    program = induce(goals, procedures=True)
    assert program.body[0] == Def("proc1", [Execute(g) for g in piece])
    assert sum(isinstance(s, Call) for s in program.body) == 3  # plus one inside the repeat
    assert expand(program) == goals
    assert size(program) == 28 < size(induce(goals)) == 52
