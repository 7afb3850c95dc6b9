"""The language server's editor-independent answers (inspectlang.lsp.analysis)."""

from pathlib import Path

import pytest

from inspectlang.language.expand import expand
from inspectlang.language.formatting import load_program
from inspectlang.lsp import analysis

PROGRAMS = sorted((Path(__file__).resolve().parents[2] / "stdlib" / "programs").glob("*.insp"))


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.stem)
def test_the_hover_dry_run_executes_what_expand_does(path):
    program = load_program(path)
    recorder = analysis._Recorder(program, None)
    recorder.block(program.body)
    assert recorder.goals == expand(program)


def test_a_statement_in_a_repeat_records_its_first_run_and_its_count():
    text = "repeat 3 {\n    execute(1)\n    execute(2)\n}\n"
    program, _ = analysis.parse_buffer(text)
    records = analysis.dry_run_records(program, None)
    assert records[(1, 1)] == (["1", "2", "1", "2", "1", "2"], 1)
    assert records[(3, 5)] == (["2"], 3)


def test_a_finding_without_a_position_sits_at_the_top():
    span = analysis._span_at(["execute(1)"], None, None, {})
    assert span == analysis.Span(0, 0, 0, 0)
