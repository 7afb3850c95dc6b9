"""The shared TOML helper (issue 21): one writer, one key-to-line locator, one syntax-error reading
for library.toml and rig files."""

import tomllib

import pytest

from inspectlang import tomlfile
from inspectlang.errors import LibraryError, RigError
from inspectlang.library import Library
from inspectlang.sim.rig import Rig

TEXT = """start = "origin"

[goals.1]
x = 1.0
  y = 2.0

[[controllers]]
from = "origin"
to = "1"

[[controllers]]
from = "1"
to = "1"
"""


def test_the_locator_finds_keys_tables_and_arrays_of_tables():
    locator = tomlfile.Locator(TEXT)
    assert locator.find(("start",)) == (1, 1, 'start = "origin"')
    assert locator.find(("goals", "1", "y")) == (5, 3, "  y = 2.0")
    assert locator.find(("goals", "1", "kind"))[0] == 3  # a missing key: its table's header
    assert locator.find(("controllers", 1, "to"))[0] == 13
    assert locator.find(("controllers",))[0] == 7  # an array of tables: its first header
    assert locator.find(("nowhere",)) == (None, None, None)


def test_array_values_that_start_a_line_are_not_headers():
    text = "[[walls]]\npoints = [\n  [0.0, 0.0],\n  [1.0, 0.0],\n]\nname = \"w\"\n"
    assert tomlfile.Locator(text).find(("walls", 0, "name"))[0] == 6


def test_dotted_keys_become_paths():
    assert tomlfile.key_path("obstacles[2].x") == ("obstacles", 2, "x")
    assert tomlfile.key_path("areas.1.radius") == ("areas", "1", "radius")
    assert tomlfile.key_path("width") == ("width",)


def test_the_writer_round_trips_and_escapes_what_toml_needs():
    data = {"name": 'a "quoted"\\ name\twith é and \x7f', "n": 3, "point": [1, 2.5],
            "goals": {"1": {"x": 1.0}, "odd key": {"x": 2.0}},
            "controllers": [{"from": "1", "to": "2"}]}
    text = tomlfile.dumps(data)
    parsed = tomllib.loads(text)
    assert parsed["name"] == data["name"] and parsed["n"] == 3.0 and parsed["point"] == [1.0, 2.5]
    assert parsed["goals"] == data["goals"] and parsed["controllers"] == data["controllers"]
    assert "[goals.1]" in text and '[goals."odd key"]' in text and "[[controllers]]" in text


def test_both_formats_read_syntax_errors_alike():
    bad = 'start = "origin"\nx = = 1\n'
    with pytest.raises(LibraryError) as lib:
        Library.from_dict({})  # sanity: an empty library is valid
        tomlfile.loads(bad, lambda p: LibraryError(p.message, line=p.line, column=p.column))
    with pytest.raises(RigError) as rig:
        Rig.from_toml(bad, file="bad.toml")
    assert lib.value.line == rig.value.line == 2
    assert lib.value.column == rig.value.column
