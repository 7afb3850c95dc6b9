"""inspectlang.language._lexer: the same tokens, programs and errors as Lark's contextual lexer."""

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from inspectlang.errors import InspectError
from inspectlang.language import _lexer, parser
from inspectlang.language.printer import pretty

from .strategies import programs

CORPUS = sorted((Path(__file__).resolve().parent.parent / "corpus").rglob("*.insp"))
STDLIB = sorted((Path(__file__).resolve().parents[2] / "stdlib").rglob("*.insp"))


def _parsers():
    ours = parser._Parser()
    assert ours.lark.parser.lexer.__class__ is _lexer.ContextualLexer
    saved = _lexer.plugins
    _lexer.plugins = dict
    try:
        larks = parser._Parser()
    finally:
        _lexer.plugins = saved
    assert larks.lark.parser.lexer.__class__ is not _lexer.ContextualLexer
    return ours, larks


OURS, LARKS = _parsers()


def _outcome(instance, text: str):
    """What parsing ``text`` gives: the program with every position and comment, or the error."""
    try:
        program = instance.parse(text, "t.insp")
    except InspectError as err:
        return ("error", type(err).__name__, str(err), repr(getattr(err, "diagnostic", None)))
    return ("program", program, repr(program), pretty(program), _positions(program))


def _positions(node):
    """Every node's position and comments (left out of ``==``)."""
    found = [(type(node).__name__, getattr(node, "pos", None), getattr(node, "comments", None))]
    for value in getattr(node, "__dict__", {}).values():
        for child in value if isinstance(value, tuple) else (value,):
            if hasattr(child, "pos"):
                found += _positions(child)
    return found


def _same(text: str) -> None:
    assert _outcome(OURS, text) == _outcome(LARKS, text)


@pytest.mark.parametrize("path", CORPUS + STDLIB, ids=lambda p: p.name)
def test_files_parse_the_same(path):
    _same(path.read_text(encoding="utf-8"))


@pytest.mark.parametrize("limit", [1, 2, 3, 10**9])
def test_either_way_of_matching_gives_the_same(monkeypatch, limit):
    """One terminal at a time, the alternation from the start, or the switch between them."""
    monkeypatch.setattr(_lexer, "ALTERNATION_AFTER", limit)
    fresh = parser._Parser()
    text = "".join(path.read_text(encoding="utf-8") for path in CORPUS[:3]) * 3
    for sample in (text, "repeat 2 { execute(1) }\n" * 100, "execute(1 2)\n", "if timer() => 3 {}"):
        assert _outcome(fresh, sample) == _outcome(LARKS, sample)


KEYWORDISH = st.sampled_from([
    "execute", "palindrome", "repeat", "if", "else", "break", "const", "def", "timer", "not",
    "and", "or", "(", ")", "{", "}", ",", "=", "<", "<=", ">=", "==", "!", "1", "2.5", "-3",
    "1e3", ".5", "x", "_a", "goal_1", "9x", "#c", "\n", " ", "\t", "\r\n", "@", "é",
])


@given(st.lists(KEYWORDISH, max_size=30))
def test_token_soup_gives_the_same_program_or_error(parts):
    _same(" ".join(parts))
    _same("".join(parts))


@given(programs())
def test_generated_programs_parse_the_same(program):
    _same(pretty(program))
