"""The tolerance is a promise: the program is within K edits of every sequence, never K + 1.

The header says "within K edits"; a user reads it as a bound on how much of each
demonstration was treated as noise. These tests hold the inducer to it where it is
easiest to break: sequences exactly K + 1 edits apart.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from inspectlang.errors import InduceError
from inspectlang.inducer import Edit, induce_report
from inspectlang.language.ast import Execute, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.printer import pretty

PATROL = "1 1W 2 2N 3 3E 4 4S".split()


def distance(a, b) -> int:
    """Levenshtein distance, written out here so the test does not trust the inducer's own."""
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, y in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (x != y))
    return row[-1]


def two_noisy_copies() -> tuple[list[str], list[str]]:
    """A clean patrol of three rounds, and the same with two goals wrong (2 edits apart)."""
    clean = PATROL * 3
    noisy = list(clean)
    noisy[5] = "9"  # '3E' misread in round 1
    del noisy[18]  # '2' missed in round 3
    return clean, noisy


def test_sequences_k_plus_one_edits_apart_are_refused_with_the_count():
    clean, noisy = two_noisy_copies()
    assert distance(clean, noisy) == 2
    with pytest.raises(InduceError) as info:
        induce_report([clean, noisy], tolerance=1)
    assert info.value.message == ("the sequences disagree by more than 1 edit: sequence 2 is 2 edits "
                                  "from sequence 1, the first at its goal 6 (substitute '9')")
    assert "--tolerance" in info.value.hint


def test_the_same_sequences_within_k_edits_share_the_clean_patrol():
    clean, noisy = two_noisy_copies()
    report = induce_report([clean, noisy], tolerance=2)
    assert report.program == Program([Repeat(3, [Execute(g) for g in PATROL])])
    assert report.edits == (Edit("substitute", 5, "9", "3E", sequence=1),
                            Edit("insert", 18, None, "2", sequence=1))
    assert "size 18 (within 2 edits)" in pretty(report.program)


def test_two_short_sequences_two_edits_apart():
    with pytest.raises(InduceError, match="sequence 2 is 2 edits from sequence 1, the first at its goal 3"):
        induce_report(["1 2 3 4", "1 2 5 6"], tolerance=1)
    assert len(induce_report(["1 2 3 4", "1 2 5 6"], tolerance=2).edits) == 2


def test_the_refusal_names_the_sequence_that_is_too_far():
    # sequence 2 is within 1 edit of sequence 1; sequence 3 is not
    with pytest.raises(InduceError) as info:
        induce_report(["1 2 3 4 1 2 3 4", "1 2 3 4 1 2 3 3", "5 6 3 4 1 2 3 4"], tolerance=1)
    assert "sequence 3 is 2 edits from sequence 1, the first at its goal 1 (substitute '5')" in str(info.value)


def test_one_sequence_with_k_plus_one_noisy_goals_uses_at_most_k_edits():
    _, noisy = two_noisy_copies()
    report = induce_report(noisy, tolerance=1)
    assert len(report.edits) == distance(expand(report.program), noisy) == 1
    assert "(within 1 edit)" in pretty(report.program)
    assert report.program != Program([Repeat(3, [Execute(g) for g in PATROL])])  # that needs 2


def test_three_noisy_goals_with_a_budget_of_two_spend_exactly_two():
    from tests.inducer.test_tolerant import noisy_patrol

    goals = noisy_patrol()  # a four-round patrol with three noisy goals
    report = induce_report(goals, tolerance=2)
    assert report.edits == (Edit("delete", 10, "9", None), Edit("substitute", 21, "2", "3E"))
    assert distance(expand(report.program), goals) == 2
    assert report.size == 32 < report.exact_size == 64  # the two edits still buy a repeat


@st.composite
def edited(draw, base):
    """``base`` with 0-3 random insertions, deletions or substitutions."""
    seq = list(base)
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["insert", "delete", "substitute"]))
        if kind == "insert" or len(seq) <= 1:
            seq.insert(draw(st.integers(0, len(seq))), draw(st.sampled_from("1234")))
        else:
            i = draw(st.integers(0, len(seq) - 1))
            if kind == "delete":
                del seq[i]
            else:
                seq[i] = draw(st.sampled_from("1234"))
    return seq


@st.composite
def two_demonstrations(draw):
    base = draw(st.lists(st.sampled_from("123"), min_size=2, max_size=12))
    return base, draw(edited(base))


@given(two_demonstrations(), st.integers(1, 2))
@settings(max_examples=60)
def test_the_program_is_within_the_tolerance_of_every_sequence(pair, tolerance):
    first, second = pair
    try:
        report = induce_report([first, second], tolerance=tolerance)
    except InduceError as err:
        # refused only when no program could be within K of both: the first itself is not
        assert distance(first, second) > tolerance, err
        return
    executed = expand(report.program)
    for number, seq in enumerate((first, second)):
        edits = [e for e in report.edits if e.sequence == number]
        assert len(edits) == distance(executed, seq) <= tolerance
