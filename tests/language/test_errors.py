"""Every error label: the message, the label and the position a user sees."""

import pytest

from inspectlang.errors import ErrorGroup, InspectError, ParseError, SemanticError
from inspectlang.language.parser import parse


def _errors(text, filename="prog.insp"):
    with pytest.raises(InspectError) as info:
        parse(text, filename)
    err = info.value
    return err.errors if isinstance(err, ErrorGroup) else [err]


@pytest.mark.parametrize("text, label, line, column, message", [
    ("execute(1\nexecute(2)\n", "missing-paren", 1, 10, "missing ')'"),
    ("if (timer() > 5 {\n}\n", "missing-paren", 1, 16, "missing ')'"),
    ("palindrome(1 2)\n", "missing-paren", 1, 13, "missing ',' or ')'"),
    ("execute(1)\nrepeat 2 {\n    execute(1)\n", "missing-brace", 2, 10, "missing '}'"),
    ("repeat 2 {\n    if timer() > 1 {\n    }\n", "missing-brace", 1, 10, "missing '}'"),
    ("repeat 2 execute(1)\n", "missing-open-brace", 1, 9, "missing '{'"),
    ("execute(1)\npalindrome()\n", "empty-palindrome", 2, 1, "at least one goal"),
    ("repeat 0 {\n}\n", "bad-count", 1, 8, "positive integer, not 0"),
    ("repeat -2 {\n}\n", "bad-count", 1, 8, "positive integer, not -2"),
    ("repeat 2.5 {\n}\n", "bad-count", 1, 8, "positive integer, not 2.5"),
    ("repeat {\n}\n", "bad-count", 1, 7, "repeat needs a count"),
    ("const N = 1.5\nrepeat N {\n}\n", "bad-count", 2, 1, "not a positive integer"),
    ("if timer() == 5 {\n}\n", "unknown-operator", 1, 12, "unknown operator '=='"),
    ("if timer() => 5 {\n}\n", "unknown-operator", 1, 12, "unknown operator '=>'"),
    ("if timer() ≥ 5 {\n}\n", "unknown-operator", 1, 12, "unknown operator '≥'"),
    ("if timer() 5 {\n}\n", "unknown-operator", 1, 11, "expected a comparison"),
    ("repeat 2 {\n    def x {\n    }\n}\n", "def-inside-block", 2, 5, "'def' inside a block"),
    ("if timer() > 1 {\n  const X = 1\n}\n", "const-inside-block", 2, 3, "'const' inside"),
    ("execute(1) $\n", "stray-character", 1, 12, "stray character '$'"),
    ("execute(1)\n\texecute(2) \x07\n", "stray-character", 2, 13, "stray character '\\x07'"),
    ("execute(1)\nbreak\n", "break-outside-repeat", 2, 1, "'break' outside a repeat"),
    ("def p {\n    break\n}\nrepeat 2 {\n    p()\n}\n", "break-outside-repeat", 2, 5,
     "outside a repeat"),
    ("if timer() > LIMIT {\n}\n", "undefined-const", 1, 4, "undefined const 'LIMIT'"),
    ("repeat TIMES {\n}\n", "undefined-const", 1, 1, "undefined const 'TIMES'"),
    ("sweep()\n", "undefined-procedure", 1, 1, "undefined procedure 'sweep'"),
    ("def p {\n}\ndef p {\n}\n", "duplicate-definition", 3, 1, "'p' is defined twice"),
    ("const X = 1\nconst X = 2\n", "duplicate-definition", 2, 1, "'X' is defined twice"),
    ("def p {\n    p()\n}\n", "recursion", 2, 5, "recursive call: p -> p"),
    ("def a {\n    b()\n}\ndef b {\n    a()\n}\n", "recursion", 5, 5, "a -> b -> a"),
    ("repeat N {\n}\nconst N = 2\n", "const-after-use", 1, 1, "used before its definition"),
    ("else {\n}\n", "syntax", 1, 1, "'else' without an if"),
    ("}\n", "syntax", 1, 1, "unexpected '}'"),
    ("execute 1\n", "syntax", 1, 9, "unexpected '1'; expected '('"),
    ("Execute(1)\n", "syntax", 1, 1, "'Execute' is called with arguments"),
    ("execute(1))\n", "syntax", 1, 11, "unexpected ')'; expected a statement or the end"),
    ("repeat 2 {\n    execute(1))\n}\n", "syntax", 2, 15, "expected '}' or a statement"),
    ("const = 5\n", "syntax", 1, 7, "unexpected '='; expected a name"),
    ("if timer() > 5 {\n} else if timer() > 3 {\n}\n", "missing-open-brace", 2, 7,
     "missing '{' before 'if'"),
    (b"execute(\xff)\n", "encoding", 1, 9, "invalid UTF-8"),
    (b"execute(1)\n# caf\xc3\xa9 \xc3\n", "encoding", 2, 8, "invalid UTF-8"),
    ("execute(1)\nexecute(\x002)\n", "encoding", 2, 9, "NUL byte"),
])
def test_error_label_message_and_position(text, label, line, column, message):
    errors = _errors(text)
    matching = [e for e in errors if e.label == label]
    assert matching, [(e.label, str(e)) for e in errors]
    err = matching[0]
    assert (err.line, err.column) == (line, column), str(err)
    assert message in err.message
    assert err.file == "prog.insp"
    rendered = str(err)
    assert rendered.startswith(f"prog.insp:{line}:{column}: error: ")
    assert err.hint and err.hint in rendered


def test_caret_points_at_the_column():
    (err,) = _errors("repeat 2 {\n    execute(1) $\n}\n")
    _, source, caret, _ = str(err).split("\n")
    assert source == "        execute(1) $"
    assert caret.index("^") == source.index("$")


def test_all_semantic_errors_are_reported_at_once_in_source_order():
    text = ("break\nfoo()\nrepeat N {\n}\ndef a {\n    b()\n}\ndef b {\n    a()\n}\n"
            "def a {\n}\nif timer() > X {\n}\nconst X = 1\npalindrome()\n")
    with pytest.raises(ErrorGroup) as info:
        parse(text, "many.insp")
    labels = [e.label for e in info.value.errors]
    assert labels == ["break-outside-repeat", "undefined-procedure", "undefined-const",
                      "recursion", "duplicate-definition", "const-after-use",
                      "empty-palindrome"]
    lines = [e.line for e in info.value.errors]
    assert lines == sorted(lines)
    assert str(info.value).count("many.insp:") == len(labels)


def test_syntax_errors_are_parse_errors_and_rule_errors_come_grouped():
    with pytest.raises(ParseError):
        parse("execute(")
    with pytest.raises(ErrorGroup) as info:
        parse("break\n")
    assert all(isinstance(e, SemanticError) for e in info.value.errors)


def test_keywords_stay_goal_labels_inside_execute():
    program = parse("execute(if)\npalindrome(repeat, 2)\n")
    assert [s.goal if hasattr(s, "goal") else s.goals for s in program.body] == [
        "if", ("repeat", "2")]


def test_numeric_labels_and_counts():
    program = parse("repeat 2 {\n    execute(2)\n    execute(1W)\n}\n")
    assert program.body[0].count == 2
    assert [s.goal for s in program.body[0].body] == ["2", "1W"]


def test_positions_are_recorded():
    program = parse("execute(1)\nrepeat 2 {\n    execute(3)\n}\n")
    repeat = program.body[1]
    assert (repeat.pos.line, repeat.pos.column, repeat.pos.end_line) == (2, 1, 4)
    assert (repeat.body[0].pos.line, repeat.body[0].pos.column) == (3, 5)


def test_byte_order_mark_and_bytes_input():
    assert parse("\ufeffexecute(1)\n") == parse(b"execute(1)\n")


def test_parse_rejects_non_text():
    with pytest.raises(TypeError):
        parse(42)


@pytest.mark.parametrize("text", [
    "repeat 2 {" * 150 + "}" * 150,
    "if " + "not " * 5000 + "timer() > 1 {\n}\n",
    "if " + " and ".join(["timer() > 1"] * 3000) + " {\n}\n",
])
def test_absurd_nesting_is_one_error_not_a_crash(text):
    errors = _errors(text)
    assert [e.label for e in errors] == ["depth"]


def test_deep_parentheses_alone_are_fine():
    assert parse("if " + "(" * 3000 + "timer() > 1" + ")" * 3000 + " {\n}\n").body


def test_the_shown_source_line_cannot_drive_the_terminal():
    (err,) = _errors("execute(1)\r\nexecute(\x1b[31mRED)\r\n")
    shown = str(err)
    assert "\x1b" not in shown and "\r" not in shown
    assert "    execute(\ufffd[31mRED)\n            ^" in shown  # the caret still lines up
