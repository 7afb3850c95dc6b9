"""Canonical printing of embedded-API programs: layout, numbers, parentheses, comments."""

import pytest

from inspectlang.language.ast import (
    And, Break, Call, Comments, Compare, Const, Def, Execute, If, Not, Or, Palindrome, Program,
    Repeat,
)
from inspectlang.language.printer import format_condition, pretty

A, B, C = Compare("<", 1), Compare(">", 2), Compare(">=", "T")


def test_canonical_layout_of_every_statement():
    program = Program([
        Const("T", 500),
        Execute("1"),
        Repeat(2, [Palindrome(["2", "3", "4", "1"]), Execute("1")]),
        Repeat("N", [If(Compare(">", "T"), [Execute("4"), Break()], [Execute("2")])]),
        Def("sweep", [Execute("3")]),
        Call("sweep"),
    ])
    assert pretty(program) == (
        "const T = 500\n"
        "execute(1)\n"
        "repeat 2 {\n"
        "    palindrome(2, 3, 4, 1)\n"
        "    execute(1)\n"
        "}\n"
        "repeat N {\n"
        "    if timer() > T {\n"
        "        execute(4)\n"
        "        break\n"
        "    } else {\n"
        "        execute(2)\n"
        "    }\n"
        "}\n"
        "def sweep {\n"
        "    execute(3)\n"
        "}\n"
        "sweep()\n"
    )


def test_empty_program_and_empty_blocks():
    assert pretty(Program([])) == ""
    assert pretty(Program([Repeat(1, []), If(A, [], [])])) == (
        "repeat 1 {\n}\nif timer() < 1 {\n} else {\n}\n")


@pytest.mark.parametrize("value, text", [(500, "500"), (2.5, "2.5"), (500.0, "500.0"),
                                         (-3, "-3"), (1e20, "1e+20")])
def test_numbers_print_so_they_read_back_as_the_same_type(value, text):
    assert pretty(Program([Const("X", value)])) == f"const X = {text}\n"


@pytest.mark.parametrize("cond, text", [
    (And(A, B), "timer() < 1 and timer() > 2"),
    (And(And(A, B), C), "timer() < 1 and timer() > 2 and timer() >= T"),
    (And(A, And(B, C)), "timer() < 1 and (timer() > 2 and timer() >= T)"),
    (Or(Or(A, B), C), "timer() < 1 or timer() > 2 or timer() >= T"),
    (Or(A, Or(B, C)), "timer() < 1 or (timer() > 2 or timer() >= T)"),
    (Or(And(A, B), C), "timer() < 1 and timer() > 2 or timer() >= T"),
    (And(Or(A, B), C), "(timer() < 1 or timer() > 2) and timer() >= T"),
    (And(A, Or(B, C)), "timer() < 1 and (timer() > 2 or timer() >= T)"),
    (Not(A), "not timer() < 1"),
    (Not(Not(A)), "not not timer() < 1"),
    (Not(And(A, B)), "not (timer() < 1 and timer() > 2)"),
    (And(Not(A), Not(B)), "not timer() < 1 and not timer() > 2"),
    (Or(Not(Or(A, B)), C), "not (timer() < 1 or timer() > 2) or timer() >= T"),
])
def test_parentheses_only_where_precedence_needs_them(cond, text):
    assert format_condition(cond) == text


def test_comments_and_blank_lines_from_trivia():
    program = Program(
        [
            Const("T", 5, comments=Comments(leading=(" limits",), trailing=" seconds")),
            Execute("1", comments=Comments(blank_before=True)),
            Repeat(2, [Execute("2")], comments=Comments(trailing=" loop"),
                   end_comments=(" end of body",), close_comment=" done"),
        ],
        end_comments=(" the end",),
    )
    assert pretty(program) == (
        "# limits\n"
        "const T = 5  # seconds\n"
        "\n"
        "execute(1)\n"
        "repeat 2 {  # loop\n"
        "    execute(2)\n"
        "    # end of body\n"
        "}  # done\n"
        "# the end\n"
    )


def test_blank_line_is_never_first_in_a_block():
    program = Program([Execute("1", comments=Comments(blank_before=True)),
                       Repeat(1, [Execute("2", comments=Comments(blank_before=True))])])
    assert pretty(program) == "execute(1)\nrepeat 1 {\n    execute(2)\n}\n"


def test_if_comments_on_each_closing_line():
    stmt = If(A, [Execute("1")], [Execute("2")], then_end_comments=(" t",),
              else_comment=" otherwise", else_end_comments=(" e",),
              else_close_comment=" end")
    assert pretty(Program([stmt])) == (
        "if timer() < 1 {\n    execute(1)\n    # t\n} else {  # otherwise\n"
        "    execute(2)\n    # e\n}  # end\n")


def test_comments_between_the_brace_and_else_stay_there():
    # `} # a`, a comment line, then `else { # b`: each comment where it was written
    stmt = If(A, [Execute("1")], [Execute("2")], then_close_comment=" a",
              before_else_comments=(" between",), else_comment=" b")
    assert pretty(Program([stmt])) == (
        "if timer() < 1 {\n    execute(1)\n}  # a\n# between\nelse {  # b\n"
        "    execute(2)\n}\n")


def test_trivia_does_not_change_equality():
    plain = Program([Execute("1")])
    commented = Program([Execute("1", comments=Comments(leading=(" x",)))])
    assert plain == commented and hash(plain) == hash(commented)
    assert pretty(plain) != pretty(commented)


def test_a_line_break_in_a_comment_cannot_inject_code():
    program = Program([Execute("1", comments=Comments(leading=(" a\nexecute(9)",),
                                                      trailing=" b\r\nbreak"))])
    assert pretty(program) == "# a execute(9)\nexecute(1)  # b  break\n"
