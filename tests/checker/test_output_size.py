"""`inspectlang check` output stays proportional to what it reports (issue 18, item 4):
each diagnostic quotes a window of its line, and a file's diagnostics are capped."""

import json

import pytest

from inspectlang.checker import check
from inspectlang.cli import main
from inspectlang.language.parser import parse
from inspectlang.library import Library

LONG_LINE = "execute(1) " * 4000  # 44 KB on one line: 3,999 moves 1 -> 1 the library lacks


@pytest.fixture
def library(tmp_path):
    folder = tmp_path / "lib"
    Library.from_transitions([("origin", "1"), ("1", "2")]).save(folder)
    return folder


@pytest.fixture
def long_line(tmp_path):
    path = tmp_path / "long.insp"
    path.write_text(LONG_LINE + "\n")
    return path


def test_diagnostics_are_capped_with_a_closing_count(long_line, library, capsys):
    assert main(["check", str(long_line), "--library", str(library)]) == 1
    out, err = capsys.readouterr()
    assert out.count(": error: ") == 20
    assert out.rstrip().endswith(f"... and 3979 more errors (in {long_line}; "
                                 "--max-errors 0 lists them all)")
    assert len(out) < 20_000
    assert "3999 errors" in err  # the summary still counts every one


def test_max_errors_zero_lists_every_diagnostic_each_clipped(long_line, library, capsys):
    assert main(["check", str(long_line), "--library", str(library), "--max-errors", "0"]) == 1
    out = capsys.readouterr().out
    assert out.count(": error: ") == 3999
    assert "more errors" not in out
    assert max(len(line) for line in out.splitlines()) < 200  # 44 KB line quoted as a window
    assert len(out) < 3999 * 600  # it was 265 MB


def test_each_caret_points_at_its_column(long_line, library, capsys):
    main(["check", str(long_line), "--library", str(library), "--max-errors", "3"])
    blocks = capsys.readouterr().out.split(f"{long_line}:")[1:]
    for block in blocks[:3]:
        column = int(block.split(":")[1])
        _, source, caret = block.split("\n")[:3]
        assert source[caret.index("^"):].startswith("execute(1)")
        assert LONG_LINE[column - 1:].startswith("execute(1)")


def test_json_output_keeps_every_diagnostic(long_line, library, capsys):
    main(["check", str(long_line), "--library", str(library), "--format", "json"])
    assert json.loads(capsys.readouterr().out)["errors"] == 3999


def test_parse_errors_are_capped_too(tmp_path, library, capsys):
    path = tmp_path / "breaks.insp"
    path.write_text("break " * 500 + "\n")
    assert main(["check", str(path), "--library", str(library), "--max-errors", "5"]) == 1
    out = capsys.readouterr().out
    assert out.count("'break' outside a repeat") == 5 and "... and 495 more errors" in out


def test_a_bad_max_errors_is_a_usage_error(long_line, library, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["check", str(long_line), "--library", str(library), "--max-errors", "-1"])
    assert exit_.value.code == 2
    assert "expected a whole number >= 0" in capsys.readouterr().err


def test_diagnostic_format_counts_lines_as_the_parser_does():
    # a form feed in a comment is not a line end for the parser, nor for the caret line
    text = "# a\x0cb\nexecute(1)\nexecute(3)\n"
    library = Library.from_transitions([("origin", "1")])
    (diagnostic,) = [d for d in check(parse(text), library) if d.line == 3]
    assert diagnostic.format("p.insp", text).split("\n")[1] == "    execute(3)"


# --- call chains: deep, and exponentially many ------------------------------------------

def _procedures(depth: int, calls_per_level: int, bottom: str) -> str:
    lines = [f"def p0 {{\n    {bottom}\n}}"]
    for i in range(1, depth):
        body = "\n".join(f"    p{i - 1}()" for _ in range(calls_per_level))
        lines.append(f"def p{i} {{\n{body}\n}}")
    return "\n".join(lines + ["execute(1)", f"p{depth - 1}()"]) + "\n"


def test_a_chain_of_two_thousand_nested_calls_is_checked():
    library = Library.from_transitions([("origin", "1"), ("1", "1")])
    assert check(parse(_procedures(2000, 1, "execute(1)")), library) == []


def test_a_violation_reached_through_two_to_the_forty_call_chains_is_counted():
    # p_i calls p_(i-1) twice: 2**39 chains reach p0; the checker once listed them all
    library = Library.from_transitions([("origin", "1"), ("1", "1"), ("2", "1")])
    (diagnostic,) = check(parse(_procedures(40, 2, "execute(2)")), library)
    assert (diagnostic.line, diagnostic.column) == (2, 5)
    assert diagnostic.message.endswith("(in every call of p0)")


def test_only_the_first_chain_fails_and_is_named():
    library = Library.from_transitions([("origin", "1"), ("1", "1"), ("2", "1"), ("2", "2")])
    (diagnostic,) = check(parse(_procedures(40, 2, "execute(2)")), library)
    assert "no controller from 1 to 2" in diagnostic.message
    assert "when p0 is called from line 5 (reached through p39() on line 1" in diagnostic.message
    assert "more" not in diagnostic.message
