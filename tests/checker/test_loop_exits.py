"""Where a loop can be left: every break's goal reaches the statement after the loop.

A loop body with more than one break leaves the loop at more than one goal; the
move after the loop must be allowed from each of them, not only from the last
break the checker walked past.
"""

import pytest

from inspectlang.checker import ERROR, check, possible_transitions
from inspectlang.language.parser import parse
from inspectlang.library import Library


def lib(*pairs):
    return Library.from_transitions([tuple(p.split(">")) for p in pairs])


def found(text, library):
    return [(d.severity, d.line, d.column, d.message) for d in check(parse(text), library)]


# After 50 s the robot heads for 3 and stops there, unless it is already past 100 s:
# then it stops at once, at 2. So the loop is left at 1 (all rounds run), 2 or 3.
NESTED_BREAKS = """\
execute(1)
repeat 3 {
    execute(2)
    if timer() > 50 {
        if timer() > 100 {
            break
        }
        execute(3)
        break
    }
    execute(1)
}
execute(4)
"""
# The same exits from two conditional breaks one after the other.
SEQUENTIAL_BREAKS = """\
execute(1)
repeat 3 {
    execute(2)
    if timer() > 50 {
        break
    }
    execute(3)
    if timer() > 100 {
        break
    }
    execute(1)
}
execute(4)
"""
RING = ("origin>1", "1>2", "2>1", "2>3", "3>1")
TWO_EXITS = pytest.mark.parametrize("text", [NESTED_BREAKS, SEQUENTIAL_BREAKS], ids=["nested", "sequential"])


@TWO_EXITS
def test_a_move_after_the_loop_must_be_allowed_from_the_first_break(text):
    # 2 -> 4 was never seen: the break at 2 makes execute(4) unsafe.
    assert found(text, lib(*RING, "1>4", "3>4")) == [(
        ERROR, 13, 1,
        "no controller from 2 to 4 was seen in the demonstrations (the robot may be at 1, 2, 3 here)",
    )]


@TWO_EXITS
def test_a_move_after_the_loop_must_be_allowed_from_the_later_break(text):
    # 3 -> 4 was never seen: the later break at 3 makes it unsafe.
    assert found(text, lib(*RING, "1>4", "2>4")) == [(
        ERROR, 13, 1,
        "no controller from 3 to 4 was seen in the demonstrations (the robot may be at 1, 2, 3 here)",
    )]


@TWO_EXITS
def test_every_exit_allowed_is_accepted(text):
    assert check(parse(text), lib(*RING, "1>4", "2>4", "3>4")) == []


@TWO_EXITS
def test_possible_moves_after_the_loop_come_from_every_exit(text):
    moves = possible_transitions(parse(text), lib(*RING, "1>4", "3>4"))
    assert {pair for pair in moves if pair[1] == "4"} == {("1", "4"), ("2", "4"), ("3", "4")}
    assert moves[("2", "4")] is False and moves[("3", "4")] is True


# The same two exits from an inner loop, seen by an outer loop that runs again:
# the second round of the outer loop starts wherever the inner loop was left.
NESTED = """\
execute(1)
repeat 2 {
    repeat 3 {
        execute(2)
        if timer() > 50 {
            break
        }
        execute(3)
        if timer() > 100 {
            break
        }
        execute(1)
    }
}
"""


def test_an_outer_loop_re_enters_from_every_exit_of_the_inner_one():
    library = lib("origin>1", "1>2", "2>3", "3>1", "3>2")  # 2 -> 2 was never seen
    (only,) = check(parse(NESTED), library)
    assert (only.severity, only.line, only.column) == (ERROR, 4, 9)
    assert only.message == ("no controller from 2 to 2 was seen in the demonstrations "
                            "(the robot may be at 1, 2, 3 here)")
    assert check(parse(NESTED), lib("origin>1", "1>2", "2>3", "3>1", "3>2", "2>2")) == []
