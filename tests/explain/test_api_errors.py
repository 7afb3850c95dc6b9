"""The public explain() refuses what is not a behaviour model with the project's error."""

import pytest

import inspectlang
from inspectlang.errors import ExplainError
from inspectlang.library import Library


def test_a_library_in_place_of_the_model_is_a_clear_error():
    library = Library.from_transitions([("1", "2")])
    with pytest.raises(ExplainError) as caught:
        inspectlang.explain(library, None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert "not a Library" in caught.value.message
    assert "load_model(library" in caught.value.hint


def test_any_other_object_in_place_of_the_model_is_a_clear_error():
    with pytest.raises(ExplainError, match="not str"):
        inspectlang.explain("models/1-2.pt", None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
