"""The fuzz run of every CI build: 2,000 generated, mutated and hostile .insp inputs.

Set INSPECTLANG_FUZZ_SEED to draw other inputs (the default, 0, keeps CI repeatable);
``benchmarks/fuzz.py --count 100000`` runs the same harness longer.
"""

import os

import pytest

from tests.fuzz import harness

SEED = int(os.environ.get("INSPECTLANG_FUZZ_SEED", "0"))
COUNT = 2_000


def _report(failures) -> str:
    lines = [f"{len(failures)} inputs broke a property (seed {SEED}); reproduce one with "
             "harness.run_one(harness.FuzzInputs(SEED).input(INDEX)):"]
    for index, failure, data in failures[:5]:
        lines.append(f"  input {index}: {failure[:300]}\n    {data[:300]!r}")
    return "\n".join(lines)


@pytest.mark.timeout(120)
def test_two_thousand_inputs_raise_only_positioned_project_errors_and_format_faithfully():
    tally = harness.run(SEED, COUNT)
    assert tally.count == COUNT
    assert not tally.failures, _report(tally.failures)
    # the mix stays useful: programs accepted and rejected in numbers
    assert tally.kinds["accepted"] > COUNT // 4
    assert sum(n for kind, n in tally.kinds.items() if kind.startswith("rejected")) > COUNT // 4


def test_inputs_are_reproducible_one_by_one():
    inputs = harness.FuzzInputs(7)
    assert inputs.input(123) == harness.FuzzInputs(7).input(123)
    assert inputs.input(123) != inputs.input(124)


def test_the_harness_catches_a_lost_comment(monkeypatch):
    from inspectlang.language import printer

    def forgetful(program):  # drops whole-line comments, and is a fixed point doing so
        return "".join(line for line in printer.pretty(program).splitlines(keepends=True)
                       if not line.startswith("#"))

    monkeypatch.setattr(harness, "pretty", forgetful)
    outcome = harness.run_one(b"# kept\nexecute(1)\n")
    assert outcome.failure == "a comment was lost or changed by formatting"


def test_the_harness_catches_a_traceback(monkeypatch):
    def broken(program, library):
        raise OverflowError("int too large to convert to float")

    monkeypatch.setattr(harness, "check", broken)
    outcome = harness.run_one(b"execute(1)\n")
    assert outcome.failure == "OverflowError: int too large to convert to float"


def test_the_harness_catches_an_error_without_a_position(monkeypatch):
    from inspectlang.errors import ParseError

    def unplaced(data, filename):
        raise ParseError("something", file=filename)

    monkeypatch.setattr(harness, "parse", unplaced)
    assert harness.run_one(b"execute(1)\n").failure.startswith("no position")
