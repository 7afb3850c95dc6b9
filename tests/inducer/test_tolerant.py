"""Tolerant induction: a few noisy goals should not hide a repeated patrol."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from inspectlang.errors import InduceError
from inspectlang.inducer import Edit, induce, induce_report
from inspectlang.language.ast import Execute, Palindrome, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.size import size

PATROL = "1 1W 2 2N 3 3E 4 4S".split()


def noisy_patrol() -> list[str]:
    goals = PATROL * 4
    goals = goals[:3] + goals[4:]  # copy 1 misses '2N' (input goal 4)
    goals = goals[:10] + ["9"] + goals[10:]  # copy 2 gains a spurious '9' (input index 10)
    goals[21] = "2"  # copy 3 reads '3E' as '2' (input index 21)
    return goals


def test_patrol_with_three_kinds_of_noise_gives_the_four_times_repeat():
    goals = noisy_patrol()
    report = induce_report(goals, tolerance=3)
    assert report.program == Program([Repeat(4, [Execute(g) for g in PATROL])])
    assert report.size == 18 < report.exact_size
    assert report.edits == (
        Edit("insert", 3, None, "2N"),
        Edit("delete", 10, "9", None),
        Edit("substitute", 21, "2", "3E"),
    )
    assert report.noise == (3, 10, 21)


def test_header_lists_the_noise():
    from inspectlang.language.printer import pretty

    text = pretty(induce(noisy_patrol(), tolerance=3))
    assert "treated as noise: '2N' missing before goal 4; goal 11 '9' spurious; " \
           "goal 22 '2' read as '3E'" in text


def test_too_small_a_budget_keeps_the_input():
    goals = noisy_patrol()
    report = induce_report(goals, tolerance=1)
    assert len(report.edits) <= 1
    assert report.size <= report.exact_size
    # whatever it edits, the program executes the input up to the reported edits
    assert len(expand(report.program)) in range(len(goals) - 1, len(goals) + 2)


def test_one_spurious_goal_in_a_patrol_of_three():
    goals = PATROL * 3
    goals = goals[:12] + ["1E"] + goals[12:]
    report = induce_report(goals, tolerance=1)
    assert report.program == Program([Repeat(3, [Execute(g) for g in PATROL])])
    assert report.edits == (Edit("delete", 12, "1E", None),)


def test_no_edit_when_it_does_not_buy_a_smaller_program():
    report = induce_report("1 2 3 4 1 4 3 2 1", tolerance=2)
    assert report.edits == () and report.size == report.exact_size == 6


@given(st.lists(st.sampled_from("123"), min_size=1, max_size=16), st.integers(0, 2))
@settings(max_examples=40)
def test_edits_account_for_the_difference_and_size_never_grows(goals, budget):
    report = induce_report(goals, tolerance=budget)
    assert len(report.edits) <= budget
    assert report.size <= report.exact_size == size(induce(goals))
    rebuilt = list(goals)
    for edit in sorted(report.edits, key=lambda e: e.position, reverse=True):
        assert edit.found == (None if edit.kind == "insert" else goals[edit.position])
        if edit.kind == "insert":
            rebuilt.insert(edit.position, edit.expected)
        elif edit.kind == "delete":
            del rebuilt[edit.position]
        else:
            rebuilt[edit.position] = edit.expected
    assert rebuilt == expand(report.program)


def test_several_noisy_demonstrations_share_one_program():
    clean = PATROL * 3
    second = clean[:5] + clean[6:]
    report = induce_report([clean, second], tolerance=1)
    assert expand(report.program) == clean
    assert report.edits == (Edit("insert", 5, None, "3E", sequence=1),)


def test_several_demonstrations_too_far_apart_say_so():
    with pytest.raises(InduceError, match="disagree by more than 1 edit"):
        induce(["1 2 3 4 1 2 3 4", "1 2 3 1 2 4 4 4"], tolerance=1)


def test_noisy_palindrome_is_mirrored_back():
    # out and back through five areas; on the way back '2' was read as '9'
    report = induce_report("1 2 3 4 5 4 3 9 1", tolerance=1)
    assert report.program == Program([Palindrome(["1", "2", "3", "4", "5"])])
    assert report.edits == (Edit("substitute", 7, "9", "2"),)


def test_an_edit_must_pay_for_itself():
    # trimming two goals would save only one size unit: not worth two edits
    assert induce_report("1 2 3 4 5 6", tolerance=3).edits == ()
