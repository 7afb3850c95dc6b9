"""The checker against the dry run: every forced timer outcome of random programs on random libraries."""

from hypothesis import given, settings

from inspectlang.checker import ERROR, check, possible_transitions
from tests.checker.strategies import libraries, moves, outcomes, programs


def errors(program, library):
    return [d for d in check(program, library) if d.severity == ERROR]


@settings(max_examples=400)
@given(libraries(), programs())
def test_accepted_programs_only_use_seen_transitions(library, program):
    runs, _ = outcomes(program)
    if not errors(program, library):
        for run in runs:
            unseen = [pair for pair in zip(run, run[1:]) if pair not in library.transitions]
            assert not unseen, (run, unseen)


@settings(max_examples=200)
@given(libraries(), programs(loops=False, procedures=False))
def test_rejected_loop_free_programs_really_hit_an_unseen_transition(library, program):
    runs, complete = outcomes(program)
    assert complete
    if errors(program, library):
        assert moves(runs) - library.transitions


@settings(max_examples=300)
@given(libraries(), programs())
def test_possible_moves_are_exactly_those_of_some_outcome(library, program):
    runs, complete = outcomes(program)
    possible = possible_transitions(program, library)
    assert moves(runs) <= set(possible)
    if complete:
        assert moves(runs) == set(possible)
    assert bool(errors(program, library)) == (not all(possible.values()))
    assert all(ok == (pair in library.transitions) for pair, ok in possible.items())
