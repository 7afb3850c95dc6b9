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


# --- parsed texts kept in the cache folder (start-up, issue 19) --------------------------------


def _error(problem):
    return LibraryError(problem.message, line=problem.line, column=problem.column)


def test_a_text_read_again_comes_from_the_cache_equal_and_in_order(tmp_path, monkeypatch):
    from inspectlang import cachedir

    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    text = TEXT + '\n[big]\nn = 123456789012345678901234567890\nf = -0.0\ni = inf\ns = "é\\u0000"\n'
    first = tomlfile.loads(text, _error)
    (saved,) = (tmp_path / "toml").iterdir()
    monkeypatch.setattr(tomlfile, "_parse", lambda *a: pytest.fail("parsed again"))
    second = tomlfile.loads(text, _error)
    assert second == first == tomllib.loads(text) and second is not first
    assert list(second) == list(first) and list(second["big"]) == ["n", "f", "i", "s"]
    assert str(second["big"]["f"]) == "-0.0" and type(second["controllers"]) is list
    saved.write_bytes(b"\x00damaged")
    monkeypatch.undo()
    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    assert tomlfile.loads(text, _error) == first  # a damaged entry: parsed (and written) again


def test_mistakes_and_datetimes_are_not_kept(tmp_path, monkeypatch):
    from inspectlang import cachedir

    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    for _ in range(2):
        with pytest.raises(LibraryError):
            tomlfile.loads("x = = 1\n", _error)
    when = tomlfile.loads("when = 1979-05-27T07:32:00Z\n", _error)
    assert when == tomllib.loads("when = 1979-05-27T07:32:00Z\n")
    assert not (tmp_path / "toml").exists() or not list((tmp_path / "toml").iterdir())


def test_the_cache_keeps_the_newest_entries_and_can_be_switched_off(tmp_path, monkeypatch):
    from inspectlang import cachedir

    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    monkeypatch.setattr(cachedir, "DATA_ENTRIES", 3)
    for n in range(5):
        tomlfile.loads(f"n = {n}\n", _error)
    assert len(list((tmp_path / "toml").glob("*.marshal"))) == 3
    assert not list((tmp_path / "toml").glob("*.tmp"))
    monkeypatch.setenv(cachedir.ENV, "")
    assert tomlfile.loads("n = 9\n", _error) == {"n": 9}


def test_check_reads_a_known_library_without_importing_tomllib(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    from inspectlang import cachedir

    (tmp_path / "library.toml").write_text(TEXT.replace("  y", "y"), encoding="utf-8")
    (tmp_path / "p.insp").write_text("execute(1)\n", encoding="utf-8")
    code = ("import sys; from inspectlang.cli import main; rc = main(['check', '-q', 'p.insp']); "
            "print(rc, 'tomllib' in sys.modules, 'datetime' in sys.modules)")
    repo = Path(__file__).resolve().parents[2]
    env = {**os.environ, cachedir.ENV: str(tmp_path / "cache"), "PYTHONPATH": str(repo)}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           cwd=tmp_path, env=env) for _ in range(2)]
    assert [r.stdout.split() for r in runs] == [["0", "True", "True"], ["0", "False", "False"]], \
        [r.stderr for r in runs]
