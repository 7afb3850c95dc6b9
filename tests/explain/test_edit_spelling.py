"""A mistyped scene edit (--add / --move) says which form it takes, with an example."""

import pytest

from inspectlang.errors import ExplainError
from inspectlang.explain import parse_edit


@pytest.mark.parametrize("kind, text, form, example", [
    ("add", "barrel", "CLASS@X,Y[,THETA]", "--add barrel@4.5,10"),
    ("move", "barrel-1", "ID@X,Y[,THETA]", "--move barrel-1@4.5,10"),
    ("move", "x@1", "ID@X,Y[,THETA]", "--move barrel-1@4.5,10"),
])
def test_a_bad_edit_names_the_form_and_gives_an_example(kind, text, form, example):
    with pytest.raises(ExplainError) as info:
        parse_edit(kind, text)
    assert info.value.message == f"--{kind} takes {form}, not {text!r}"
    assert info.value.hint == f"e.g. {example} (metres on the deck, angle in radians)"
