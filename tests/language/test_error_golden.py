"""What a user sees for each error, word for word: position, message, source line, caret, hint.

``tests/language/golden/errors.txt`` holds the full text of every error below, as
``str(err)`` prints it (and the label). A changed message or hint must be a decision,
so the file is compared exactly; after a deliberate change, regenerate it with
``INSPECTLANG_UPDATE_GOLDEN=1 pytest tests/language/test_error_golden.py`` and review the diff.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from inspectlang.errors import ErrorGroup, InspectError
from inspectlang.language.ast import (
    And, Break, Compare, Const, Def, Execute, If, Not, Palindrome, Program, Repeat,
)
from inspectlang.language.parser import parse
from inspectlang.language.semantic import validate

GOLDEN = Path(__file__).parent / "golden" / "errors.txt"

# Source text that parse() must refuse.
PARSED = {
    "missing-paren": "execute(1\nexecute(2)\n",
    "missing-comma": "palindrome(1 2)\n",
    "missing-brace": "execute(1)\nrepeat 2 {\n    execute(1)\n",
    "missing-open-brace": "repeat 2 execute(1)\n",
    "stray-close-brace": "execute(1)\n}\n",
    "stray-else": "execute(1)\nelse {\n}\n",
    "empty-palindrome": "palindrome()\n",
    "repeat-without-count": "repeat {\n}\n",
    "repeat-zero": "repeat 0 {\n}\n",
    "repeat-fraction": "repeat 2.5 {\n}\n",
    "unknown-operator": "if timer() == 5 {\n}\n",
    "missing-comparison": "if timer() 5 {\n}\n",
    "number-too-large": "if timer() > 1e400 {\n}\n",
    "call-with-arguments": "def p {\n    execute(1)\n}\np(2)\n",
    "keyword-in-capitals": "Execute(1)\n",
    "def-in-block": "repeat 2 {\n    def x {\n    }\n}\n",
    "const-in-block": "if timer() > 1 {\n    const X = 1\n}\n",
    "stray-character": "execute(1) $\n",
    "break-outside-repeat": "execute(1)\nbreak\n",
    "undefined-const": "if timer() > LIMIT {\n}\n",
    "const-after-use": "repeat N {\n    execute(1)\n}\nconst N = 2\n",
    "undefined-procedure": "sweep()\n",
    "defined-twice": "const N = 1\nconst N = 2\n",
    "recursion": "def a {\n    b()\n}\ndef b {\n    a()\n}\na()\n",
    "bad-goal-label": "execute(1-2)\n",
    "comment-then-brace": "repeat 2 { # a comment with { in it\n    execute(1)\n",
    "not-and-or": "if not timer() > 1 and (timer() < 2 or timer() >= LIMIT) {\n}\n",
}


class NotAStatement:
    pos = None


def _with_body(node, body):
    """``node`` with a body the constructor would not give it (a list, not a tuple)."""
    object.__setattr__(node, "body", body)
    return node


# Programs built in Python (no source positions): the validator names each node by path.
BUILT = {
    "built-bad-count": Program([Repeat(0, (Execute("1"),))]),
    "built-bad-operator": Program([If(Compare("==", 5), (Execute("1"),))]),
    "built-infinite-value": Program([If(Compare(">", math.inf), (Execute("1"),))]),
    "built-bad-goal": Program([Execute("a b")]),
    "built-not-a-statement": Program([Execute("1"), NotAStatement()]),
    "built-not-a-condition": Program([If(Execute("1"), (Execute("2"),))]),
    "built-block-not-a-tuple": Program([_with_body(Repeat(2, (Execute("1"),)), [Execute("1")])]),
    "built-empty-palindrome": Program([Palindrome(())]),
    "built-break-outside": Program([Break()]),
    "built-nested-conditions": Program([If(Not(And(Compare(">", 1), Compare("<", "T"))),
                                           (Execute("1"),))]),
    "built-const-and-def": Program([Const("N", 2), Def("N", (Execute("1"),))]),
}


def shown(errors) -> str:
    return "\n".join(f"[{e.label}]\n{e}" for e in errors)


def render() -> str:
    blocks = []
    for name, text in PARSED.items():
        with pytest.raises(InspectError) as info:
            parse(text, filename="prog.insp")
        err = info.value
        errors = err.errors if isinstance(err, ErrorGroup) else [err]
        blocks.append(f"=== {name}\n{text}--- errors\n{shown(errors)}\n")
    for name, program in BUILT.items():
        blocks.append(f"=== {name}\n--- errors\n{shown(validate(program))}\n")
    return "\n".join(blocks)


def test_every_error_reads_exactly_as_the_golden_file():
    text = render()
    if os.environ.get("INSPECTLANG_UPDATE_GOLDEN"):
        GOLDEN.write_text(text, encoding="utf-8")
    expected = GOLDEN.read_text(encoding="utf-8")
    # compare block by block, so a failure names the case
    got = dict(b.split("\n", 1) for b in text.split("\n=== ") if b)
    want = dict(b.split("\n", 1) for b in expected.split("\n=== ") if b)
    assert got.keys() == want.keys()
    for name in want:
        assert got[name] == want[name], name


@pytest.mark.parametrize("name", sorted(PARSED))
def test_every_parse_error_has_a_position_and_a_hint(name):
    with pytest.raises(InspectError) as info:
        parse(PARSED[name], filename="prog.insp")
    err = info.value
    for e in err.errors if isinstance(err, ErrorGroup) else [err]:
        assert e.line is not None and e.column is not None and e.hint and e.label, (name, str(e))


def test_conditions_span_their_source():
    # columns count from 1; a span ends just after its last character, parentheses excluded
    text = "if not timer() > 1 and (timer() < 2 or timer() >= 3) {\n}\n"
    cond = parse(text).body[0].cond
    spans = [(type(n).__name__, n.pos.line, n.pos.column, n.pos.end_line, n.pos.end_column)
             for n in (cond, cond.left, cond.left.operand, cond.right, cond.right.left)]
    assert spans == [("And", 1, 4, 1, 52), ("Not", 1, 4, 1, 19), ("Compare", 1, 8, 1, 19),
                     ("Or", 1, 25, 1, 52), ("Compare", 1, 25, 1, 36)]
    two_lines = parse("if timer() > 1 or\n   timer() < 0 {\n}\n").body[0].cond
    assert (two_lines.pos.line, two_lines.pos.column, two_lines.pos.end_line) == (1, 4, 2)


def test_the_format_diff_names_both_sides_and_marks_a_missing_newline():
    from inspectlang.language.formatting import unified_diff

    assert unified_diff("execute(1)\nexecute( 2 )", "execute(1)\nexecute(2)\n", "p.insp") == (
        "--- p.insp\t(original)\n+++ p.insp\t(formatted)\n@@ -1,2 +1,2 @@\n execute(1)\n"
        "-execute( 2 )\n\\ No newline at end of file\n+execute(2)\n")


def test_a_dry_run_past_its_limit_says_where_and_what_to_do():
    from inspectlang.errors import ExpansionError
    from inspectlang.language.expand import expand

    with pytest.raises(ExpansionError) as info:
        expand(parse("repeat 1000 {\n    execute(1)\n}\n"), limit=10)
    err = info.value
    assert (err.line, err.column, err.label) == (2, 5, "limit")
    assert err.message == "expansion exceeds the limit of 10 executes"
    assert err.hint == "the program loops more than intended: lower a repeat count, or pass a larger limit"
