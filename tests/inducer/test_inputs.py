"""Inputs the inducer refuses, word for word, and sequences too long for the exact search."""

from __future__ import annotations

import pytest

from inspectlang.errors import InduceError
from inspectlang.inducer import EXACT_LIMIT, induce, induce_report, read_goals_file
from inspectlang.language.ast import Execute, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.printer import pretty

PATROL = "1 1W 2 2N 3 3E 4 4S".split()


@pytest.mark.parametrize("goals, message, hint", [
    (5, "cannot induce from int: give a sequence of goal labels",
     "for example ['1', '2', '3'] or '1 2 3'"),
    ([1.5], "goal 1 of the goal sequence is 1.5, not a goal label",
     "goal labels are strings of letters, digits and _"),
    (["1", "a b"], "goal 2 of the goal sequence is 'a b', not a goal label",
     "goal labels are letters, digits and _ (such as 1, 2N, dock)"),
])
def test_bad_goals_are_refused_with_a_hint(goals, message, hint):
    with pytest.raises(InduceError) as info:
        induce(goals)
    assert (info.value.message, info.value.hint) == (message, hint)


def test_a_missing_goals_file(tmp_path):
    path = tmp_path / "missing.txt"
    with pytest.raises(InduceError) as info:
        read_goals_file(path)
    assert info.value.message == f"goals file {str(path)!r} does not exist"
    assert info.value.file == str(path)
    assert info.value.hint == "give the path of a text file with one goal sequence a line"


def test_a_goals_file_that_is_not_text(tmp_path):
    path = tmp_path / "goals.txt"
    path.write_bytes(b"1 2 \xff\xfe 3\n")
    with pytest.raises(InduceError) as info:
        read_goals_file(path)
    assert info.value.message == f"goals file {str(path)!r} is not UTF-8 text (byte 4)"
    assert info.value.file == str(path) and "plain text" in info.value.hint


def test_a_goals_file_that_cannot_be_read_at_all(tmp_path):
    path = tmp_path / ("x" * 5000)  # longer than any file name may be
    with pytest.raises(InduceError) as info:
        read_goals_file(path)
    assert info.value.message.startswith("cannot read goals file")
    assert info.value.hint == "check the path and its permissions"


def test_a_sequence_longer_than_the_exact_search_is_folded_and_says_so():
    goals = ["3", "3E"] + PATROL * 190 + ["1", "1W", "2"] + ["5", "6"] * 60
    assert len(goals) > EXACT_LIMIT
    report = induce_report(goals)
    assert not report.exact
    assert expand(report.program) == goals
    body = report.program.body
    assert body[2] == Repeat(190, tuple(Execute(g) for g in PATROL))
    assert body[-1] == Repeat(60, (Execute("5"), Execute("6")))
    assert report.size == 34
    assert "size 34 (best found); the flat program has size 3290" in pretty(report.program)


def _statements(goals) -> list[str]:
    return [line.strip() for line in pretty(induce(goals)).splitlines() if not line.startswith("#")]


@pytest.mark.parametrize("goals, expected", [
    ("1 1", ["repeat 2 {", "execute(1)", "}"]),
    ("1 1 1 1 1", ["repeat 5 {", "execute(1)", "}"]),  # not the equally small palindrome(1, 1, 1)
    # a repeat first, though a palindrome would cover more goals at the same total size
    ("1 1 1 2 1", ["repeat 2 {", "execute(1)", "}", "palindrome(1, 2)"]),
])
def test_equal_size_programs_follow_the_documented_tie_break(goals, expected):
    # docs/inducer.md: the first statement by kind (repeat, palindrome, execute), then the
    # longest span
    assert _statements(goals) == expected
