"""The program size metric (docs/language.md) on every construct."""

import pytest

from inspectlang.language.ast import (
    And, Break, Call, Compare, Const, Def, Execute, If, Not, Palindrome, Program, Repeat,
)
from inspectlang.language.parser import parse
from inspectlang.language.size import size


@pytest.mark.parametrize("node, expected", [
    (Execute("g"), 2),
    (Palindrome(["1", "2", "3"]), 4),
    (Repeat(3, [Execute("1")]), 4),
    (Repeat("N", [Execute("1")]), 4),
    (Break(), 1),
    (Def("p", [Execute("1"), Execute("2")]), 6),
    (Call("p"), 1),
    (Const("T", 500), 2),
    (If(Compare(">", 5), [Execute("1")]), 4),
    (If(And(Compare(">", 5), Not(Compare("<", 9))), [Execute("1")], [Break()]), 6),
])
def test_size_of_each_construct(node, expected):
    assert size(node) == expected


def test_flat_sequence_of_l_goals_has_size_2l():
    program = Program([Execute(str(i % 4 + 1)) for i in range(9)])
    assert size(program) == 18


def test_paper_patrol_is_smaller_than_its_expansion():
    program = parse("execute(1)\nrepeat 2 {\n    palindrome(2, 3, 4, 1)\n    execute(1)\n}\n")
    assert size(program) == 2 + 2 + (5 + 2)
    assert size(program) < 2 * 17  # 17 goals flat


def test_size_rejects_non_nodes():
    with pytest.raises(TypeError):
        size("execute(1)")
