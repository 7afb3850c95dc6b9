"""The public explain() refuses what is not a behaviour model with the project's error,
and `inspectlang.explain` stays that function (issue 18, item 18)."""

import sys

import pytest

import inspectlang
from inspectlang.errors import ExplainError
from inspectlang.library import Library


def test_the_api_name_stays_the_function_after_its_module_is_imported():
    import inspectlang.explain  # noqa: F401 - what a run's fault explanation does

    module = sys.modules["inspectlang.explain"]
    assert inspectlang.explain is module.explain
    assert callable(inspectlang.explain)


def test_a_library_in_place_of_the_model_is_a_clear_error():
    library = Library.from_transitions([("1", "2")])
    with pytest.raises(ExplainError) as caught:
        inspectlang.explain(library, None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert "not a Library" in caught.value.message
    assert "from inspectlang.explain import load_model" in caught.value.hint


def test_any_other_object_in_place_of_the_model_is_a_clear_error():
    with pytest.raises(ExplainError, match="not str"):
        inspectlang.explain("models/1-2.pt", None, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
