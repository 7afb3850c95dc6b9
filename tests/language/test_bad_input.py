"""Hostile and odd .insp input (issue 18): huge literals, long lines, old line ends,
terminal escapes, deep call chains. Each gets a positioned error or the right answer,
never a traceback."""

import sys
import time

import pytest

from inspectlang.cli import main
from inspectlang.errors import ErrorGroup, InspectError, quote_source
from inspectlang.language.ast import Const, Execute, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.parser import parse
from inspectlang.language.printer import pretty
from inspectlang.language.semantic import MAX_COUNT, MAX_NUMBER, validate


def _errors(text):
    with pytest.raises(InspectError) as info:
        parse(text, "bad.insp")
    err = info.value
    return err.errors if isinstance(err, ErrorGroup) else [err]


# --- 1, 2: numbers and counts beyond the language's range -----------------------------

@pytest.mark.parametrize("text, column", [
    ("const X = 1" + "0" * 400 + "\n", 11),
    ("if timer() > 1" + "0" * 400 + " {\n    execute(1)\n}\n", 14),
    ("const X = -1" + "0" * 5000 + "\n", 11),
    ("const X = 1e999\n", 11),
])
def test_a_number_beyond_the_largest_float_is_a_positioned_error(text, column):
    (err,) = _errors(text)
    assert (err.line, err.column) == (1, column)
    assert "too large" in err.message
    assert len(str(err)) < 600  # the literal is shortened, not printed in full


@pytest.mark.parametrize("count", ["9" * 5000, "1" + "0" * 18 + "1", "1" + "0" * 30])
def test_a_count_beyond_ten_to_the_eighteen_is_a_positioned_error(count):
    (err,) = _errors(f"repeat {count} {{ execute(1) }}\n")
    assert (err.line, err.column, err.label) == (1, 8, "bad-count")
    assert "too large" in err.message and "10^18" in err.message


def test_the_largest_count_and_number_are_accepted_and_print_back():
    text = (f"const BIG = {int(MAX_NUMBER)}\nconst HUGE = 1.7976931348623157e+308\n"
            f"repeat {MAX_COUNT} {{\n    execute(1)\n}}\n")
    program = parse(text)
    assert parse(pretty(program)) == program
    assert program.body[0].value == int(MAX_NUMBER)


def test_leading_zeros_do_not_count_as_size():
    program = parse("repeat " + "0" * 5000 + "3 {\n    execute(1)\n}\n")
    assert program.body[0].count == 3


def test_programs_built_in_python_get_the_same_limits():
    errors = validate(Program([Const("X", 10**400), Repeat(MAX_COUNT + 1, [Execute("1")])]))
    assert [e.label for e in errors] == ["value", "bad-count"]
    assert "more than 309 digits" in errors[0].message


def test_size_of_a_huge_literal_reports_instead_of_crashing(tmp_path, capsys):
    path = tmp_path / "big.insp"
    path.write_text("const X = 1" + "0" * 400 + "\n")
    assert main(["size", str(path)]) == 1
    assert f"{path}:1:11: error: number" in capsys.readouterr().err


# --- 3: parsing stays linear on one long line after a blank line ------------------------

def _parse_seconds(statements: int) -> float:
    text = "\n\n" + "execute(1) " * statements
    best = float("inf")
    for _ in range(3):
        began = time.perf_counter()
        parse(text)
        best = min(best, time.perf_counter() - began)
    return best


def test_parse_time_grows_linearly_with_one_long_line():
    small, large = _parse_seconds(4_000), _parse_seconds(16_000)
    # 4x the text: about 4x the time when linear, 16x when quadratic (as it was)
    assert large / small < 8, (small, large)


def test_only_the_first_statement_of_a_line_after_a_blank_line_keeps_the_blank():
    program = parse("execute(1)\n\n  execute(2) execute(3)\n")
    assert pretty(program) == "execute(1)\n\nexecute(2)\nexecute(3)\n"


# --- 14: a lone CR ends a line --------------------------------------------------------

def test_a_lone_cr_ends_a_comment_and_a_line():
    program = parse("# patrol\rexecute(1)\rexecute(2)")
    assert [s.goal for s in program.body] == ["1", "2"]
    assert program.body[0].comments.leading == (" patrol",)
    (err,) = _errors("execute(1)\rexecute(2) $\r")
    assert (err.line, err.column) == (2, 12)


def test_crlf_and_cr_positions_match_lf_positions():
    for ending in ("\r\n", "\r"):
        (err,) = _errors(ending.join(["execute(1)", "repeat 0 {", "}", ""]))
        assert (err.line, err.column) == (2, 8)


def test_invalid_utf8_after_a_lone_cr_is_on_the_second_line():
    (err,) = _errors(b"execute(1)\rexecute(\xff)\r")
    assert (err.line, err.column) == (2, 9)


@pytest.mark.parametrize("ending", ["\r\n", "\r", "\n"])
def test_fmt_keeps_the_files_line_ends(tmp_path, ending):
    path = tmp_path / "p.insp"
    path.write_bytes(ending.join(["# patrol", "execute( 1 )", "repeat 2{execute(2)}", ""]).encode())
    assert main(["fmt", str(path)]) == 0
    expected = ending.join(["# patrol", "execute(1)", "repeat 2 {", "    execute(2)", "}", ""])
    assert path.read_bytes() == expected.encode()
    assert main(["fmt", "--check", str(path)]) == 0  # and it is canonical now


# --- 16: show never sends control characters to the terminal -------------------------

@pytest.mark.parametrize("color", ["never", "always"])
def test_show_escapes_control_characters_in_comments(tmp_path, capsys, color):
    path = tmp_path / "p.insp"
    path.write_bytes(b"# \x1b]0;owned\x07 \x1b[2J\r\nexecute(1)\t# tab kept\r\n")
    assert main(["show", "--color", color, str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x07" not in out and "\r" not in out and "]0;owned" in out
    if color == "never":
        assert out == "# \ufffd]0;owned\ufffd \ufffd[2J\nexecute(1)\t# tab kept\n"


# --- 4 (the part in every message): a long source line is quoted round the caret -------

def test_a_long_source_line_is_clipped_round_the_caret():
    line = "execute(1) " * 4000
    quoted = quote_source(line, 22_001)
    _, shown, caret = quoted.split("\n")
    assert len(shown) < 120 and shown.startswith("    ...") and shown.endswith("...")
    assert shown[caret.index("^")] == line[22_000]


def test_a_short_line_is_quoted_whole():
    assert quote_source("execute(1) $", 12) == "\n    execute(1) $\n               ^"


def test_an_error_group_prints_at_most_twenty_errors_and_says_how_many_more():
    text = "\n".join(["break"] * 50) + "\n"
    with pytest.raises(ErrorGroup) as info:
        parse(text, "b.insp")
    shown = str(info.value)
    assert shown.count("error: 'break' outside a repeat") == 20
    assert shown.endswith("... and 30 more errors (fix these first)")
    assert info.value.format(None).count("error:") == 50


# --- 17: a long chain of procedure calls expands ----------------------------------------

def _chain(depth: int) -> str:
    lines = ["def p0 {\n    execute(1)\n}"]
    lines += [f"def p{i} {{\n    p{i - 1}()\n    execute({i % 3})\n}}" for i in range(1, depth)]
    return "\n".join(lines + [f"p{depth - 1}()"]) + "\n"


def test_a_chain_of_two_thousand_nested_calls_expands():
    goals = expand(parse(_chain(2000)))
    assert goals == ["1"] + [str(i % 3) for i in range(1, 2000)]


def test_break_leaves_only_the_innermost_repeat_through_calls_and_ifs():
    text = ("def inner {\n    repeat 3 {\n        execute(1)\n        if timer() > 0 {\n"
            "            break\n        }\n    }\n}\nrepeat 2 {\n    inner()\n    execute(2)\n}\n")
    assert expand(parse(text)) == ["1", "2", "1", "2"]


def test_fmt_check_diff_escapes_control_characters_on_a_terminal(tmp_path, capsys,
                                                                  monkeypatch):
    path = tmp_path / "p.insp"
    path.write_bytes(b"# \x1b[2J\x07\nexecute( 1 )\n")
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert main(["fmt", "--check", "--color", "never", str(path)]) == 1
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out
    assert "-execute( 1 )\n+execute(1)\n" in out and "# \ufffd[2J\ufffd" in out


def test_fmt_check_diff_piped_is_left_as_patch_needs_it(tmp_path, capsys):
    path = tmp_path / "p.insp"
    path.write_bytes(b"# \x1b[2J\nexecute( 1 )\n")
    assert main(["fmt", "--check", str(path)]) == 1
    assert "# \x1b[2J" in capsys.readouterr().out
