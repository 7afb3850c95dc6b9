"""Properties of parse and pretty over random programs and the golden corpora."""

import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.language.parser import parse
from inspectlang.language.printer import pretty
from tests.language.strategies import programs

CORPUS = Path(__file__).resolve().parent.parent / "corpus"
IDENTITY = sorted((CORPUS / "identity").glob("*.insp"))
PRETTY = sorted((CORPUS / "pretty").glob("*.in.insp"))


@settings(max_examples=200)
@given(programs())
def test_parse_of_pretty_is_the_program(program):
    assert parse(pretty(program)) == program


@settings(max_examples=200)
@given(programs())
def test_pretty_is_a_fixed_point_and_keeps_every_comment_on_its_statement(program):
    text = pretty(program)
    again = parse(text)
    assert pretty(again) == text
    assert _attached_comments(again) == _attached_comments(program)


def _attached_comments(node, where="program"):
    """(statement path, slot, text) for every comment in the AST, in printing order."""
    found = []
    comments = getattr(node, "comments", None)
    if comments is not None:
        found += [(where, "leading", t) for t in comments.leading if t is not None]
        if comments.trailing is not None:
            found.append((where, "trailing", comments.trailing))
    for name in ("body", "then", "orelse"):
        for index, child in enumerate(getattr(node, name, None) or ()):
            found += _attached_comments(child, f"{where}.{name}[{index}]")
        ends = {"body": "end_comments", "then": "then_end_comments",
                "orelse": "else_end_comments"}[name]
        found += [(where, ends, t) for t in getattr(node, ends, ()) if t is not None]
        close = {"body": "close_comment", "then": "then_close_comment",
                 "orelse": "else_close_comment"}[name]
        if getattr(node, close, None) is not None:
            found.append((where, close, getattr(node, close)))
        if name == "then":  # what lies between the `}` of then and the else block
            found += [(where, "before_else", t) for t in getattr(node, "before_else_comments", ())
                      if t is not None]
            if getattr(node, "else_comment", None) is not None:
                found.append((where, "else_comment", node.else_comment))
    return found


@pytest.mark.parametrize("path", IDENTITY, ids=lambda p: p.name)
def test_identity_corpus_is_canonical(path):
    text = path.read_text(encoding="utf-8")
    assert pretty(parse(text)) == text


@pytest.mark.parametrize("path", PRETTY, ids=lambda p: p.name)
def test_pretty_corpus_formats_to_its_canonical_twin(path):
    messy = path.read_bytes()
    expected = path.with_name(path.name.replace(".in.", ".out.")).read_text(encoding="utf-8")
    program = parse(messy)
    assert pretty(program) == expected
    assert parse(expected) == program  # formatting never changes the AST


def _comments_of(text):
    """Comment texts of a source, in order (the '#' starts a comment everywhere in .insp)."""
    return [line[line.index("#"):].rstrip() for line in text.splitlines() if "#" in line]


@pytest.mark.parametrize("path", IDENTITY + PRETTY, ids=lambda p: p.name)
def test_every_comment_survives_formatting(path):
    text = path.read_bytes().decode("utf-8")
    assert _comments_of(pretty(parse(text))) == _comments_of(text)


_LAYOUT_TOKEN = re.compile(r"#[^\n]*|\s+|[^\s#]+")
_WHITESPACE = st.sampled_from([" ", "\n", "\n\n", "  \t", "\n   \n  ", "\r\n"])


@settings(max_examples=200)
@given(programs(), st.data())
def test_any_layout_formats_to_the_same_program_keeping_every_comment(program, data):
    # re-lay out canonical text with random whitespace (a comment still ends its line)
    parts = []
    for match in _LAYOUT_TOKEN.finditer(pretty(program)):
        piece = match.group()
        if piece.isspace():
            piece = data.draw(_WHITESPACE)
            if parts and parts[-1].startswith("#") and "\n" not in piece:
                piece = "\n"
        parts.append(piece)
    messy = "".join(parts)
    formatted = pretty(parse(messy))
    assert parse(formatted) == program
    assert pretty(parse(formatted)) == formatted
    assert sorted(_comments_of(formatted)) == sorted(_comments_of(messy))
