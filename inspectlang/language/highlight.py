"""Pygments lexer for .insp (registered as the ``insp`` lexer) and terminal highlighting."""

from __future__ import annotations

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import (
    Comment, Keyword, Name, Number, Operator, Punctuation, String, Text, Whitespace,
)

_STATEMENTS = ("execute", "palindrome", "repeat", "if", "else", "break")


class InspLexer(RegexLexer):
    """Colours .insp programs: keywords, goal labels, numbers, procedures, comments."""

    name = "Inspect"
    aliases = ["insp", "inspectlang"]
    filenames = ["*.insp"]
    mimetypes = ["text/x-insp"]

    tokens = {
        "root": [
            (r"\s+", Whitespace),
            (r"#.*?$", Comment.Single),
            (r"(const)(\s+)([A-Za-z_]\w*)", bygroups(Keyword.Declaration, Whitespace, Name.Constant)),
            (r"(def)(\s+)([A-Za-z_]\w*)", bygroups(Keyword.Declaration, Whitespace, Name.Function)),
            (r"(execute|palindrome)(\s*)(\()", bygroups(Keyword, Whitespace, Punctuation), "goals"),
            (r"(timer)(\s*)(\()(\s*)(\))", bygroups(Name.Builtin, Whitespace, Punctuation,
                                                     Whitespace, Punctuation)),
            (words(_STATEMENTS, suffix=r"\b"), Keyword),
            (words(("and", "or", "not"), suffix=r"\b"), Operator.Word),
            (r"-?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", Number),
            (r"[A-Za-z_]\w*(?=\s*\()", Name.Function),
            (r"[A-Za-z_]\w*", Name.Constant),
            (r"[<>=!]+", Operator),
            (r"[{}(),]", Punctuation),
            (r".", Text),
        ],
        "goals": [
            (r"\s+", Whitespace),
            (r"#.*?$", Comment.Single),
            (r"\w+", String.Symbol),  # goal labels
            (r",", Punctuation),
            (r"\)", Punctuation, "#pop"),
            (r".", Text, "#pop"),
        ],
    }


def highlight_terminal(text: str) -> str:
    """``text`` with ANSI colours for a terminal."""
    from pygments import highlight
    from pygments.formatters import TerminalFormatter

    return highlight(text, InspLexer(), TerminalFormatter())
