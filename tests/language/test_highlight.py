"""The Pygments lexer: registered, and every part of a program gets its token type."""

from pygments.lexers import get_lexer_by_name, get_lexer_for_filename
from pygments.token import Comment, Error, Keyword, Name, Number, Operator, String

from inspectlang.language.highlight import InspLexer

SOURCE = """# header
const LIMIT = 500  # seconds
def sweep {
    palindrome(1W, 2)
}
repeat 2 {
    if timer() > LIMIT and not timer() <= 3 {
        break
    } else {
        sweep()
        execute(dock)
    }
}
"""


def _tokens():
    return [(kind, value) for kind, value in InspLexer().get_tokens(SOURCE) if value.strip()]


def test_lexer_is_registered_under_its_alias_and_extension():
    assert isinstance(get_lexer_by_name("insp"), InspLexer)
    assert isinstance(get_lexer_for_filename("patrol.insp"), InspLexer)


def test_each_construct_has_its_token_type():
    tokens = _tokens()
    assert (Comment.Single, "# header") in tokens
    assert (Comment.Single, "# seconds") in tokens
    assert (Keyword.Declaration, "const") in tokens and (Name.Constant, "LIMIT") in tokens
    assert (Keyword.Declaration, "def") in tokens and (Name.Function, "sweep") in tokens
    assert (String.Symbol, "1W") in tokens and (String.Symbol, "dock") in tokens
    assert (Keyword, "repeat") in tokens and (Keyword, "break") in tokens
    assert (Name.Builtin, "timer") in tokens
    assert (Operator.Word, "and") in tokens and (Operator.Word, "not") in tokens
    assert (Operator, "<=") in tokens and (Number, "500") in tokens


def test_no_error_tokens_and_text_is_preserved():
    tokens = list(InspLexer().get_tokens(SOURCE))
    assert not [t for t in tokens if t[0] is Error]
    assert "".join(value for _, value in tokens) == SOURCE
