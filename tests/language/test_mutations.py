"""Random damage to valid programs raises only the domain error, always positioned in range."""

import re
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.errors import ErrorGroup, InspectError, split_lines
from inspectlang.language.ast import Program
from inspectlang.language.parser import parse
from inspectlang.language.printer import pretty

CORPUS = Path(__file__).resolve().parent.parent / "corpus"
STDLIB = Path(__file__).resolve().parents[2] / "stdlib" / "programs"
# valid programs to damage: the golden corpora and the shipped examples
SEEDS = [p.read_bytes() for p in sorted(CORPUS.glob("*/*.insp")) + sorted(STDLIB.glob("*.insp"))]
TOKEN = re.compile(rb"[A-Za-z0-9_.]+|\S")
PIECES = [b"execute(", b"palindrome(", b"repeat", b"if", b"else", b"break", b"const", b"def",
          b"timer()", b"and", b"or", b"not", b"{", b"}", b"(", b")", b",", b"=", b"==", b"<=",
          b">", b"#", b"\n", b" ", b"0", b"-1", b"2.5", b"1W", b"\x00", b"\xff", b"\xc3",
          b"\t", b"\r", b"$", b"\xe2\x89\xa5"]


@st.composite
def damaged(draw):
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 3))):
        tokens = [m.span() for m in TOKEN.finditer(data)] or [(0, 0)]
        start, end = draw(st.sampled_from(tokens))
        action = draw(st.sampled_from(["delete", "duplicate", "insert", "byte"]))
        if action == "delete":
            del data[start:end]
        elif action == "duplicate":
            data[end:end] = data[start:end]
        elif action == "insert":
            data[start:start] = draw(st.sampled_from(PIECES))
        else:
            at = draw(st.integers(0, len(data)))
            data[at:at] = bytes([draw(st.integers(0, 255))])
    return bytes(data)


def _assert_in_range(err: InspectError, data: bytes) -> None:
    text = data.decode("utf-8", errors="replace").removeprefix("\ufeff")
    lines = split_lines(text)  # LF, CR LF and a lone CR end a line
    assert err.line is not None and err.column is not None, str(err)
    assert 1 <= err.line <= len(lines), (err.line, len(lines), str(err))
    assert 1 <= err.column <= len(lines[err.line - 1]) + 1, (err.column, str(err))
    assert str(err)  # renders without failing


@settings(max_examples=2000)
@given(damaged())
def test_damaged_text_raises_only_positioned_domain_errors(data):
    try:
        program = parse(data, "damaged.insp")
    except ErrorGroup as group:
        assert group.errors
        for err in group.errors:
            _assert_in_range(err, data)
    except InspectError as err:
        _assert_in_range(err, data)
    else:
        assert isinstance(program, Program)
        text = pretty(program)
        assert parse(text) == program  # same AST
        assert pretty(parse(text)) == text  # a fixed point of fmt
