"""What the checker reports and what the editor tools read from it, in the corners mutation
testing found unguarded: unknown goals, repeated warnings, the dry-run clock, positions."""

from inspectlang.checker import (CONDITIONAL, ERROR, MAIN, WARNING, Diagnostic, check, classify_moves,
                                 possible_positions, possible_transitions)
from inspectlang.language.parser import parse
from inspectlang.library import ControllerSpec, Library


def lib(*pairs):
    return Library.from_transitions([tuple(p.split(">")) for p in pairs])


def test_every_unknown_goal_is_reported_and_none_cascades():
    found = check(parse("execute(8)\nexecute(9)\nexecute(1)\n"), lib("origin>1"))
    assert [(d.line, d.message) for d in found] == [
        (1, "unknown goal 8: the library has no goal of that name"),
        (2, "unknown goal 9: the library has no goal of that name"),
    ]  # and no "no controller from 9 to 1": the unknown goal's own error says it


def test_an_unknown_goal_in_an_empty_library_says_how_to_build_one():
    (only,) = check(parse("execute(7)\n"), Library.from_transitions([]))
    assert only.hint == ("the library declares no goals: build it from demonstrations "
                         "(`inspectlang library build`) or add [goals.NAME] tables")


def test_possible_moves_leave_out_moves_from_unknown_goals():
    assert possible_transitions(parse("execute(8)\nexecute(1)\n"), lib("origin>1")) == {
        ("origin", "8"): False}


def test_each_unreachable_spot_gets_its_own_warning():
    text = ("repeat 2 {\n    execute(1)\n    break\n    execute(1)\n}\n"
            "repeat 2 {\n    execute(1)\n    break\n    execute(1)\n}\n")
    found = [(d.severity, d.line) for d in check(parse(text), lib("origin>1", "1>1"))]
    assert found == [(WARNING, 1), (WARNING, 4), (WARNING, 6), (WARNING, 9)]


def test_main_moves_follow_the_librarys_durations():
    program = parse("execute(1)\nif timer() > 5 {\n    execute(2)\n} else {\n    execute(3)\n}\n")
    library = lib("origin>1", "1>2", "1>3")
    # the default dry-run clock: 1 s per execute, so timer() is 1 at the if
    assert classify_moves(program, library) == {
        ("origin", "1"): MAIN, ("1", "2"): CONDITIONAL, ("1", "3"): MAIN}
    slow = Library(goals=library.goals, controllers={
        **library.controllers, ("origin", "1"): ControllerSpec("origin", "1", duration=10.0)})
    assert classify_moves(program, slow) == {
        ("origin", "1"): MAIN, ("1", "2"): MAIN, ("1", "3"): CONDITIONAL}


def test_possible_positions_before_each_statement():
    text = "execute(2)\nrepeat 2 {\n    execute(3)\n    if timer() > 1 {\n        execute(2)\n    }\n}\n"
    library = lib("origin>2", "1>2", "2>3", "3>2", "3>3", "2>2")  # 1 is declared, never reached
    assert possible_positions(parse(text), library) == {
        (1, 1): ["origin"], (2, 1): ["2"], (3, 5): ["2", "3"], (4, 5): ["3"], (5, 9): ["3"]}


def test_an_if_without_else_adds_no_exit_of_its_own():
    # 1 is declared (first) but the robot is never there: after the loop it is at 2.
    text = "execute(2)\nrepeat 2 {\n    if timer() > 5 {\n        execute(3)\n    }\n    execute(2)\n}\nexecute(4)\n"
    assert check(parse(text), lib("origin>2", "1>2", "2>3", "3>2", "2>2", "2>4")) == []


def test_a_break_leaves_only_where_the_robot_is():
    # The outer loop re-enters at the inner loop's exits (2 by falling through, 3 by break),
    # never at 1, which is declared first and never visited.
    text = ("execute(2)\nrepeat 2 {\n    repeat 2 {\n        execute(3)\n"
            "        if timer() > 5 {\n            break\n        }\n        execute(2)\n    }\n}\n")
    assert check(parse(text), lib("origin>2", "1>2", "2>3", "3>2", "3>3")) == []


def test_a_diagnostic_past_the_end_of_the_source_is_shown_without_a_quote():
    d = Diagnostic(ERROR, 5, 2, "no controller from 1 to 3 was seen", "try 2")
    assert d.format("f.insp", "execute(1)\nexecute(3)\n") == (
        "f.insp:5:2: error: no controller from 1 to 3 was seen\n  hint: try 2")
