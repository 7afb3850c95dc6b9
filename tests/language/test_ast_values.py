"""AST nodes are values: equality and hashing over what a program means, never where it was
written; nodes of different kinds never compare equal; the repr shows the meaningful fields."""

import dataclasses

import pytest

from inspectlang.errors import SourcePos
from inspectlang.language.ast import (And, Break, Call, Comments, Compare, Execute, If, Not, Or,
                                      Palindrome, Program, Repeat)


def test_positions_and_comments_are_left_out_of_equality_and_hashing():
    here, there = SourcePos(1, 1), SourcePos(9, 4)
    a = Execute("1", pos=here, comments=Comments(leading=("first",)))
    b = Execute("1", pos=there)
    assert a == b and hash(a) == hash(b)
    assert Repeat(2, [a], end_comments=("x",)) == Repeat(2, [b])
    assert Break(pos=here) == Break(pos=there) and hash(Break(pos=here)) == hash(Break())


def test_nodes_with_the_same_fields_but_different_kinds_differ():
    left, right = Compare(">", 3), Compare("<", 9)
    assert And(left, right) != Or(left, right)
    assert Execute("p") != Call("p")
    assert Not(left) != Not(right)
    assert Palindrome(["1", "2"]) != Palindrome(["2", "1"])
    assert Execute("1") != "1" and Execute("1") != ("1",)


def test_programs_are_hashable_and_work_as_set_members():
    p = Program([Execute("1"), If(Compare(">", 5), [Break()], [Execute("2")])])
    q = Program([Execute("1"), If(Compare(">", 5), [Break()], [Execute("2")])], filename="q.insp")
    assert {p, q} == {p} and len({p, q, Program([Execute("1")])}) == 2


def test_nodes_are_frozen_dataclasses_with_the_usual_repr():
    node = Execute("3", pos=SourcePos(2, 5))
    assert dataclasses.is_dataclass(node)
    with pytest.raises(dataclasses.FrozenInstanceError):
        node.goal = "4"
    assert repr(node) == "Execute(goal='3')"
    assert repr(If(Compare(">", 3), [Break()])) == \
        "If(cond=Compare(op='>', value=3), then=(Break(),), orelse=None)"
    assert dataclasses.replace(node, goal="4") == Execute("4")
    assert repr(Comments(("a",))) == "Comments(leading=('a',), trailing=None, blank_before=False, blank_after=False)"
