"""Dry-run expansion: every construct, the clock, `decide`, the bound, invalid programs."""

import pytest

from inspectlang.errors import ErrorGroup, ExpansionError
from inspectlang.language.ast import (
    And, Break, Call, Compare, Const, Def, Execute, If, Not, Or, Palindrome, Program, Repeat,
)
from inspectlang.language.expand import InvalidProgramError, expand


def test_palindrome_goes_out_and_back():
    assert expand(Program([Palindrome(["2", "3", "4", "1"])])) == list("2341432")


def test_single_goal_palindrome_is_one_execute():
    assert expand(Program([Palindrome(["dock"])])) == ["dock"]


def test_paper_induced_patrol():
    program = Program([Execute("1"), Repeat(2, [Palindrome(["2", "3", "4", "1"]), Execute("1")])])
    assert expand(program) == ["1"] + list("23414321") * 2


def test_nested_repeat():
    program = Program([Repeat(2, [Execute("a"), Repeat(3, [Execute("b")])])])
    assert expand(program) == ["a", "b", "b", "b"] * 2


def test_break_inside_if_inside_repeat_leaves_only_innermost_repeat():
    inner = Repeat(5, [Execute("x"), If(Compare(">=", 2), [Break()])])
    program = Program([Repeat(2, [inner, Execute("y")])])
    # clock: x@1 (1 >= 2 false), x@2 -> break; y@3; x@4 -> break at once; y
    assert expand(program) == ["x", "x", "y", "x", "y"]


def test_else_branch_runs_when_condition_is_false():
    program = Program([If(Compare(">", 10), [Execute("a")], [Execute("b")])])
    assert expand(program) == ["b"]


def test_if_without_else_runs_nothing_when_false():
    assert expand(Program([If(Compare("<", 0), [Execute("a")])])) == []


def test_procedures_run_at_each_call_and_not_at_definition():
    program = Program([Def("sweep", [Execute("3"), Execute("4")]), Call("sweep"), Call("sweep")])
    assert expand(program) == ["3", "4", "3", "4"]


def test_call_may_come_before_its_definition():
    program = Program([Call("p"), Def("p", [Execute("1")])])
    assert expand(program) == ["1"]


def test_timer_against_default_clock_of_one_second_per_execute():
    # the synthesised timer program of the paper with a threshold of 3 s
    loop = [Execute("2"), Execute("3"),
            If(Compare(">", "LIMIT"), [Execute("4"), Break()]), Execute("2"), Execute("1")]
    program = Program([Const("LIMIT", 3), Execute("1"), Repeat(3, loop)])
    # t after each execute: 1:1 2:2 3:3 (3 > 3 no) 2:4 1:5 2:6 3:7 (7 > 3 yes) 4:8 break
    assert expand(program) == ["1", "2", "3", "2", "1", "2", "3", "4"]


def test_timer_uses_the_duration_table_per_transition():
    program = Program([Execute("1"), Execute("2"),
                       If(Compare(">=", 10.5), [Execute("late")], [Execute("early")])])
    assert expand(program, {("origin", "1"): 10.0, ("1", "2"): 0.5}) == ["1", "2", "late"]
    assert expand(program, {("origin", "1"): 10.0}) == ["1", "2", "late"]  # 10 + 1 default
    assert expand(program, {("origin", "1"): 9.0}) == ["1", "2", "early"]


def test_start_names_the_first_from_goal():
    program = Program([Execute("1"), If(Compare(">", 4), [Execute("late")])])
    assert expand(program, {("dock", "1"): 5.0}, start="dock") == ["1", "late"]
    assert expand(program, {("dock", "1"): 5.0}) == ["1"]


def test_timer_is_clock_value_when_if_is_reached():
    program = Program([Repeat(4, [If(Compare("<", 2), [Execute("a")], [Execute("b")])])])
    assert expand(program) == ["a", "a", "b", "b"]


def test_boolean_combinations():
    both = And(Compare(">", 0), Not(Compare(">=", 5)))
    either = Or(Compare(">", 100), Compare("<=", 1))
    program = Program([If(both, [Execute("x")], [Execute("y")]), If(either, [Execute("z")])])
    assert expand(program) == ["y", "z"]  # t=0: 0 > 0 is false; then t=1 <= 1
    program = Program([Execute("s"), If(both, [Execute("x")], [Execute("y")])])
    assert expand(program) == ["s", "x"]


def test_decide_replaces_every_condition_and_sees_the_clock():
    seen = []

    def decide(node, time):
        seen.append(time)
        return len(seen) == 2

    program = Program([Repeat(3, [Execute("a"), If(Compare(">", 1000), [Execute("b"), Break()])])])
    assert expand(program, decide=decide) == ["a", "a", "b"]
    assert seen == [1.0, 2.0]


def test_repeat_count_from_const():
    program = Program([Const("N", 3), Repeat("N", [Execute("g")])])
    assert expand(program) == ["g", "g", "g"]


def test_expansion_bound_raises_before_building_huge_lists():
    program = Program([Repeat(10**12, [Repeat(10**12, [Execute("1")])])])
    with pytest.raises(ExpansionError, match="limit of 1,000 executes"):
        expand(program, limit=1000)


def test_limit_is_exact():
    program = Program([Repeat(5, [Execute("1")])])
    assert len(expand(program, limit=5)) == 5
    with pytest.raises(ExpansionError):
        expand(program, limit=4)


def test_idle_loops_without_decide_finish_at_once():
    program = Program([Repeat(10**15, [If(Compare(">", 5), [Execute("1")])])])
    assert expand(program) == []


def test_idle_loops_with_decide_are_bounded():
    program = Program([Repeat(10**15, [If(Compare(">", 5), [Execute("1")])])])
    with pytest.raises(ExpansionError):
        expand(program, limit=100, decide=lambda node, time: False)


def test_invalid_embedded_program_reports_every_error():
    program = Program([Break(), Call("nowhere"), Repeat("N", [Execute("1")]),
                       Def("a", [Call("b")]), Def("b", [Call("a")])])
    with pytest.raises(InvalidProgramError) as info:
        expand(program)
    assert isinstance(info.value, ExpansionError) and isinstance(info.value, ErrorGroup)
    labels = sorted(e.label for e in info.value.errors)
    assert labels == ["break-outside-repeat", "recursion", "undefined-const",
                      "undefined-procedure"]
    assert "body[0]" in str(info.value)


@pytest.mark.parametrize("program, label", [
    (Program([Palindrome([])]), "empty-palindrome"),
    (Program([Repeat(0, [Execute("1")])]), "bad-count"),
    (Program([Repeat(True, [Execute("1")])]), "bad-count"),
    (Program([Const("N", 2.5), Repeat("N", [])]), "bad-count"),
    (Program([If(Compare("==", 1), [])]), "unknown-operator"),
    (Program([Execute("no spaces")]), "label"),
    (Program([Const("if", 1)]), "name"),
    (Program([Const("X", float("inf"))]), "value"),
    (Program([Repeat(1, [Def("p", [])])]), "def-inside-block"),
    (Program([Repeat(1, [Const("X", 1)])]), "const-inside-block"),
    (Program([Repeat("X", []), Const("X", 1)]), "const-after-use"),
    (Program([Const("X", 1), Def("X", [])]), "duplicate-definition"),
    (Program([Def("p", [Call("p")])]), "recursion"),
    (Program([Def("p", [Break()]), Repeat(2, [Call("p")])]), "break-outside-repeat"),
])
def test_each_rule_of_the_language(program, label):
    with pytest.raises(InvalidProgramError) as info:
        expand(program)
    assert label in [e.label for e in info.value.errors]


def test_the_default_start_is_the_librarys_origin():
    """`inspectlang expand` without --library leaves ``start`` to this default (so that it need
    not import the library module)."""
    import inspect

    from inspectlang.library import ORIGIN

    assert inspect.signature(expand).parameters["start"].default == ORIGIN
