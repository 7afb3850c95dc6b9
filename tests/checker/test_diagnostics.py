"""Each kind of diagnostic on a small program: position, wording, and nothing else reported."""

import pytest

from inspectlang.checker import ERROR, WARNING, Diagnostic, check
from inspectlang.language.ast import Execute, Program, Repeat
from inspectlang.language.parser import parse
from inspectlang.library import Library


def lib(*pairs):
    return Library.from_transitions([tuple(p.split(">")) for p in pairs])


def diagnostics(text, library):
    return [(d.severity, d.line, d.column, d.message, d.hint) for d in check(parse(text), library)]


def test_a_clean_program_gets_no_diagnostics():
    library = lib("origin>1", "1>2", "2>3", "3>4", "4>1")
    assert check(parse("execute(1)\nrepeat 3 {\n    execute(2)\n    execute(3)\n    execute(4)\n"
                       "    execute(1)\n}\n"), library) == []


def test_the_step_after_a_loop_that_can_exit_by_break_at_a_different_goal():
    library = lib("origin>1", "1>2", "2>3", "2>1", "1>4")
    text = """execute(1)
repeat 3 {
    execute(2)
    if timer() > 100 {
        execute(3)
        break
    }
    execute(1)
}
execute(4)
"""
    assert diagnostics(text, library) == [(
        ERROR, 10, 1,
        "no controller from 3 to 4 was seen in the demonstrations (the robot may be at 1, 3 here)",
        "no controller from 3 was seen at all; 4 can be reached from 1",
    )]


def test_a_loops_second_iteration():
    library = lib("origin>1", "1>2", "2>3")
    text = "execute(1)\nrepeat 2 {\n    execute(2)\n    execute(3)\n}\n"
    assert diagnostics(text, library) == [(
        ERROR, 3, 5,
        "no controller from 3 to 2 was seen in the demonstrations (the robot may be at 1, 3 here; "
        "it is at 3 when the repeat on line 2 runs again)",
        "no controller from 3 was seen at all; 2 can be reached from 1",
    )]
    # one iteration never re-enters, so the same body is fine
    assert diagnostics(text.replace("repeat 2", "repeat 1"), library) == []


def test_a_repeat_count_from_a_const_re_enters_too():
    library = lib("origin>1", "1>2", "2>3")
    text = "const N = 2\nexecute(1)\nrepeat N {\n    execute(2)\n    execute(3)\n}\n"
    assert [d[1:3] for d in diagnostics(text, library)] == [(4, 5)]


def test_a_palindromes_entry():
    library = lib("origin>1", "1>2", "2>3", "3>4", "4>3", "3>2")
    text = "execute(1)\nexecute(2)\nexecute(3)\nexecute(4)\npalindrome(2, 3, 4)\n"
    assert diagnostics(text, library) == [(
        ERROR, 5, 1,
        "no controller from 4 to 2 was seen in the demonstrations (the first step of palindrome(2, 3, 4))",
        "from 4 the robot can go to 3; 2 can be reached from 1, 3",
    )]


def test_a_palindromes_internal_transitions():
    library = lib("origin>1", "1>2", "2>3", "3>2")
    assert diagnostics("execute(1)\npalindrome(1, 2, 3)\n", library) == [
        (ERROR, 2, 1, "no controller from 1 to 1 was seen in the demonstrations "
                      "(the first step of palindrome(1, 2, 3))",
         "from 1 the robot can go to 2; 1 can be reached from origin"),
        (ERROR, 2, 1, "no controller from 2 to 1 was seen in the demonstrations "
                      "(step 5 of palindrome(1, 2, 3), which goes 1 2 3 2 1)",
         "from 2 the robot can go to 3; 1 can be reached from origin"),
    ]


def test_an_if_where_only_one_branch_leaves_the_robot_at_a_bad_goal():
    library = lib("origin>1", "1>2", "1>4", "2>3")
    text = """execute(1)
if timer() > 30 {
    execute(2)
} else {
    execute(4)
}
execute(3)
"""
    assert diagnostics(text, library) == [(
        ERROR, 7, 1,
        "no controller from 4 to 3 was seen in the demonstrations (the robot may be at 2, 4 here)",
        "no controller from 4 was seen at all; 3 can be reached from 2",
    )]


def test_an_if_without_else_keeps_the_state_from_before():
    library = lib("origin>1", "1>2", "2>3")
    text = "execute(1)\nif timer() > 30 {\n    execute(2)\n}\nexecute(3)\n"
    ((_, line, column, message, _),) = diagnostics(text, library)
    assert (line, column) == (5, 1)
    assert message.startswith("no controller from 1 to 3 ")


def test_a_procedure_called_from_two_places_one_of_them_invalid():
    library = lib("origin>2", "2>3", "3>4", "4>1")
    text = """def sweep {
    execute(3)
    execute(4)
}
execute(2)
sweep()
execute(1)
sweep()
"""
    assert diagnostics(text, library) == [(
        ERROR, 2, 5,
        "no controller from 1 to 3 was seen in the demonstrations (when sweep is called from line 8)",
        "no controller from 1 was seen at all; 3 can be reached from 2",
    )]


def test_a_procedure_wrong_in_every_call_says_so_and_names_nested_calls():
    library = lib("origin>2", "2>3", "3>2", "4>3")
    text = """def inner {
    execute(4)
}
def outer {
    inner()
}
execute(2)
outer()
execute(3)
outer()
"""
    found = check(parse(text), lib("origin>2", "2>3", "3>2", "2>4", "4>3"))
    (only,) = found
    assert (only.line, only.column) == (2, 5)
    assert only.message == ("no controller from 3 to 4 was seen in the demonstrations "
                            "(when inner is called from line 5 (reached through outer() on line 10))")
    every = check(parse(text), library)
    assert [d.message for d in every] == [
        "no controller from 2 or 3 to 4 was seen in the demonstrations (in every call of inner)"]


def test_nested_loops_where_the_inner_always_breaks():
    library = lib("origin>1", "1>2", "2>1")
    text = """execute(1)
repeat 3 {
    repeat 2 {
        execute(2)
        break
    }
    execute(1)
}
"""
    assert diagnostics(text, library) == [(
        WARNING, 3, 5,
        "repeat 2 never runs its body a second time: every path through it ends in break",
        "remove the repeat (the body runs once) or make the break conditional with if",
    )]


def test_one_mistake_gives_one_error():
    library = lib("origin>1", "1>2", "3>4", "4>1")
    found = diagnostics("execute(1)\nexecute(3)\nexecute(4)\nexecute(1)\n", library)
    assert [(d[1], d[3]) for d in found] == [
        (2, "no controller from 1 to 3 was seen in the demonstrations")]


def test_an_unknown_goal_is_reported_once_without_a_cascade():
    library = lib("origin>1", "1>2", "2>3")
    assert diagnostics("execute(1)\nexecute(22)\nexecute(3)\nexecute(22)\n", library) == [
        (ERROR, 2, 1, "unknown goal 22: the library has no goal of that name",
         "did you mean 2? the library declares 1, 2, 3"),
        (ERROR, 4, 1, "unknown goal 22: the library has no goal of that name",
         "did you mean 2? the library declares 1, 2, 3"),
    ]


def test_unreachable_code_after_an_unconditional_break():
    library = lib("origin>1", "1>2")
    text = "repeat 2 {\n    execute(1)\n    break\n    execute(2)\n}\n"
    assert diagnostics(text, library) == [
        (WARNING, 1, 1, "repeat 2 never runs its body a second time: every path through it ends in break",
         "remove the repeat (the body runs once) or make the break conditional with if"),
        (WARNING, 4, 5, "unreachable code: the break on line 3 always leaves the loop first",
         "remove the statements after the break, or make the break conditional with if"),
    ]


def test_unreachable_code_after_an_if_whose_branches_both_break():
    library = lib("origin>1", "1>2", "2>1")
    text = ("repeat 2 {\n    execute(1)\n    if timer() > 5 {\n        break\n    } else {\n"
            "        break\n    }\n    execute(2)\n}\n")
    messages = {(d[1], d[3]) for d in diagnostics(text, library)}
    assert (8, "unreachable code: every path through the statement on line 3 ends in break") in messages


def test_an_uncalled_procedure_is_a_warning():
    library = lib("origin>1")
    assert diagnostics("def spare {\n    execute(1)\n}\nexecute(1)\n", library) == [
        (WARNING, 1, 1, "procedure spare is never called, so it was not checked",
         "call it as spare() or remove it")]


def test_the_start_goal_comes_from_the_library():
    library = Library.from_transitions([("1", "2"), ("2", "1")], start="1")
    assert check(parse("execute(2)\nexecute(1)\n"), library) == []
    assert check(parse("execute(1)\n"), library)[0].message.startswith("no controller from 1 to 1")


def test_programs_built_in_python_are_checked_without_positions():
    library = lib("origin>1", "1>2")
    (found,) = check(Program([Execute("1"), Repeat(2, [Execute("2")])]), library)
    assert (found.line, found.column) == (None, None)
    assert "from 2 to 2" in found.message


def test_language_rule_violations_come_back_as_errors():
    from inspectlang.language.ast import Break
    library = lib("origin>1")
    (found,) = check(Program([Execute("1"), Break()]), library)
    assert found.severity == ERROR and "break" in found.message


def test_diagnostic_format_names_file_line_and_column_and_shows_the_line():
    d = Diagnostic(ERROR, 2, 5, "no controller from 1 to 3 was seen", "from 1 the robot can go to 2")
    assert d.format("prog.insp", "execute(1)\n    execute(3)\n").splitlines() == [
        "prog.insp:2:5: error: no controller from 1 to 3 was seen",
        "        execute(3)",
        "        ^",
        "  hint: from 1 the robot can go to 2",
    ]
    with pytest.raises(Exception):
        d.line = 3  # frozen
