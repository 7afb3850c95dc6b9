"""Exact induction: expansion identical, optimal size (against brute force), paper goldens."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from inspectlang.errors import InduceError
from inspectlang.inducer import induce, induce_report
from inspectlang.language.ast import Execute, Palindrome, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.printer import pretty
from inspectlang.language.size import size

GOLDEN = Path(__file__).parent / "golden"

PAPER = "1 2 3 4 1 4 3 2 1 2 3 4 1 4 3 2 1"
SCENARIO_A = "1 1W 2 2N 3 3E 4 4S 1 4N 4 3W 3 2S 2 1E 1"
SCENARIO_B = "1 2 1 4 1 2 3 2 1 4 3 4 1"
SCENARIO_C = "1 2 3 2 1 4 3 4 1 2 3 2 1 4 3 4 1"


def brute_force_size(goals: tuple[str, ...]) -> int:
    """The optimum straight from the grammar: a block is statements; a statement is
    execute(g), an odd palindrome of labels, or repeat n {block} of an exact period."""

    @lru_cache(maxsize=None)
    def block(seq: tuple[str, ...]) -> int:
        options = [statement(seq)]
        options += [block(seq[:k]) + block(seq[k:]) for k in range(1, len(seq))]
        return min(options)

    @lru_cache(maxsize=None)
    def statement(seq: tuple[str, ...]) -> int:
        n = len(seq)
        options = [2] if n == 1 else []
        if n % 2 == 1 and n > 1 and seq == seq[::-1]:
            options.append(1 + (n + 1) // 2)
        for period in range(1, n):
            if n % period == 0 and seq == seq[:period] * (n // period):
                options.append(2 + block(seq[:period]))
        return min(options, default=10**9)

    return block(tuple(goals))


labels = st.sampled_from(["1", "2", "3", "4"])


def sequences(alphabet_size: int = 4, max_size: int = 60):
    return st.lists(st.sampled_from(["1", "2", "3", "4", "1W", "dock"][:alphabet_size]),
                    min_size=1, max_size=max_size)


@given(st.integers(1, 4).flatmap(lambda k: sequences(k)))
@settings(max_examples=150)
def test_expansion_is_the_input(goals):
    assert expand(induce(goals)) == goals


@given(st.integers(1, 3).flatmap(lambda k: sequences(k, max_size=12)))
@settings(max_examples=200)
def test_size_equals_brute_force_optimum(goals):
    assert size(induce(goals)) == brute_force_size(tuple(goals))


def _statements(depth: int):
    execute = labels.map(Execute)
    palindrome = st.lists(labels, min_size=1, max_size=4).map(Palindrome)
    if depth == 0:
        return st.one_of(execute, palindrome)
    inner = _statements(depth - 1)
    repeat = st.builds(Repeat, st.integers(1, 4), st.lists(inner, min_size=1, max_size=3))
    return st.one_of(execute, palindrome, repeat)


plain_programs = st.lists(_statements(2), min_size=1, max_size=4).map(Program)


@given(plain_programs)
@settings(max_examples=150)
def test_never_larger_than_a_program_with_the_same_expansion(program):
    goals = expand(program)
    induced = induce(goals)
    assert expand(induced) == goals
    assert size(induced) <= size(program)


def test_paper_sequence_beats_the_papers_program():
    report = induce_report(PAPER)
    assert report.size == size(report.program) == 10 < 11
    assert report.flat_size == 34 and report.exact
    assert expand(report.program) == PAPER.split()


@pytest.mark.parametrize("name, goals, expected_size", [
    ("paper", PAPER, 10),
    ("scenario_a", SCENARIO_A, 34),  # lane goals: nothing to compress, flat is optimal
    ("scenario_b", SCENARIO_B, 14),
    ("scenario_c", SCENARIO_C, 11),
])
def test_golden_programs(name, goals, expected_size):
    report = induce_report(goals)
    assert report.size == expected_size == brute_force_size(tuple(goals.split()))
    text = pretty(report.program)
    assert text == (GOLDEN / f"{name}.insp").read_text(encoding="utf-8")


def test_scenario_c_is_a_repeat_of_two_palindromes():
    program = induce(SCENARIO_C)
    assert program == Program([Repeat(2, [Palindrome(["1", "2", "3"]), Palindrome(["4", "3"])]),
                               Execute("1")])


def test_header_says_source_size_and_flat_size():
    text = pretty(induce(PAPER))
    header = [line for line in text.splitlines() if line.startswith("#")]
    assert "1 sequence of 17 goals" in header[0]
    assert PAPER in header[1]
    assert "size 10" in header[2] and "flat program has size 34" in header[2]


def test_printed_program_parses_back_to_the_same_program():
    parser = pytest.importorskip("inspectlang.language.parser")
    program = induce(SCENARIO_B)
    assert parser.parse(pretty(program)) == program


def test_ties_prefer_repeat_structure():
    assert induce("1 1") == Program([Repeat(2, [Execute("1")])])
    # repeat 5 {execute(1)} and palindrome(1, 1, 1) both have size 4
    assert induce("1 1 1 1 1") == Program([Repeat(5, [Execute("1")])])


def test_deterministic():
    goals = "1 2 1 2 3 1 2 1 2 3 4 4 3 2 1 2".split()
    assert pretty(induce(goals)) == pretty(induce(list(goals)))


def test_long_sequence_exact_up_to_limit_and_correct_beyond():
    from inspectlang.inducer._exact import Alphabet
    from inspectlang.inducer._fold import solve

    body = "1 2 3 2 1 4".split()
    goals = ["9"] + (body * 7 + ["5", "6"]) * 9 + ["1"]
    exact = induce_report(goals)
    assert exact.exact and expand(exact.program) == goals
    alphabet = Alphabet.of_labels([])
    stmts, cost, is_exact = solve(alphabet.encode(goals), alphabet, exact_limit=40)
    assert not is_exact
    assert expand(Program(stmts)) == goals and size(Program(stmts)) == cost
    assert exact.size <= cost <= 1.05 * exact.size


@pytest.mark.parametrize("goals, message", [
    ("", "is empty"),
    ([], "is empty"),
    ("1 2 x-y", "goal 3 of the goal sequence is 'x-y'"),
    (["1", 2.5], "goal 2 of the goal sequence is 2.5"),
])
def test_bad_input_is_a_clear_error(goals, message):
    with pytest.raises(InduceError, match=message):
        induce(goals)


def test_integer_labels_are_accepted():
    assert expand(induce([1, 2, 1])) == ["1", "2", "1"]


def test_bad_tolerance():
    with pytest.raises(InduceError, match="tolerance must be"):
        induce("1 2", tolerance=-1)


def test_several_equal_sequences_give_their_program():
    assert induce([PAPER, PAPER]) == induce(PAPER)


def test_several_disagreeing_sequences_say_where():
    with pytest.raises(InduceError, match=r"at goal 3 sequence 2 has '4' where sequence 1 has '3'"):
        induce(["1 2 3 1", "1 2 4 1"])
    with pytest.raises(InduceError, match=r"sequence 2 has 3 goals and sequence 1 has 4"):
        induce([["1", "2", "3", "1"], ["1", "2", "3"]])


@given(st.integers(1, 4).flatmap(lambda k: sequences(k, max_size=80)))
@settings(max_examples=60)
def test_dense_and_sparse_fills_agree_on_size_and_program(goals):
    from inspectlang.inducer._exact import Alphabet, Table

    alphabet = Alphabet.of_labels([])
    ids = alphabet.encode(goals)
    dense, sparse = Table(ids, alphabet, "dense"), Table(ids, alphabet, "sparse")
    n = len(goals)
    start, length = np.indices((n + 1, n + 1))
    inside = start + length <= n  # every interval of the sequence
    assert np.array_equal(np.asarray(dense.E)[inside], sparse.E[inside])
    assert dense.block() == sparse.block()


def test_above_the_exact_limit_the_folded_program_is_correct_and_small():
    from inspectlang.inducer import EXACT_LIMIT

    inner = Repeat(3, [Palindrome(["1", "2", "3"]), Execute("4")])
    program = Program([Execute("9"), Repeat(70, [inner, Palindrome(["2N", "3E"]), Execute("1")]),
                       Palindrome(["4", "1W", "1"])])
    goals = expand(program)
    assert len(goals) > EXACT_LIMIT
    report = induce_report(goals)
    assert not report.exact and "best found" in pretty(report.program)
    assert expand(report.program) == goals
    assert report.size <= size(program)
