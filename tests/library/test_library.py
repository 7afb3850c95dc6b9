"""library.toml: loading, every validation error (file, key, fix), atomic saving, model paths."""

import os
from pathlib import Path

import pytest

from inspectlang.errors import LibraryError, UsageError
from inspectlang.fileio import LOCK_FILE
from inspectlang.library import ControllerSpec, Goal, Library

GOOD = """start = "origin"
rig = "default"

[goals.1]
x = 2.0
y = 2.0
kind = "visiting"

[goals.1W]
x = 6
y = 2.0
kind = "transit"
radius = 0.5

[[controllers]]
from = "origin"
to = "1"
model = "models/origin-1.pt"
duration = 12.5

[[controllers]]
from = "1"
to = "1W"
"""


def write(tmp_path, text, name="library.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(tmp_path, text) -> LibraryError:
    path = write(tmp_path, text)
    with pytest.raises(LibraryError) as info:
        Library.load(tmp_path)
    err = info.value
    assert err.file == str(path)
    assert err.hint
    assert err.exit_code == 2
    return err


def test_load_reads_goals_controllers_and_defaults(tmp_path):
    write(tmp_path, GOOD)
    library = Library.load(tmp_path)
    assert library.start == "origin" and library.rig == "default"
    assert library.goals["1"] == Goal("1", 2.0, 2.0, "visiting", 1.0)
    assert library.goals["1W"] == Goal("1W", 6.0, 2.0, "transit", 0.5)
    assert library.transitions == {("origin", "1"), ("1", "1W")}
    assert library.controllers[("origin", "1")] == ControllerSpec("origin", "1", "models/origin-1.pt", 12.5)
    assert library.controllers[("1", "1W")].model is None
    assert library.root == tmp_path.resolve()
    assert library.model_path("origin", "1") == tmp_path.resolve() / "models" / "origin-1.pt"
    assert library.model_path("1", "1W") is None
    assert library.durations() == {("origin", "1"): 12.5}
    assert Library.load(tmp_path / "library.toml") == library


def test_save_round_trips_and_leaves_no_temporary_files(tmp_path):
    write(tmp_path, GOOD)
    library = Library.load(tmp_path)
    out = tmp_path / "copy"
    assert library.save(out) == out / "library.toml"
    again = Library.load(out)
    assert (again.goals, again.controllers, again.start, again.rig) == (
        library.goals, library.controllers, library.start, library.rig)
    assert "[[controllers]]" in (out / "library.toml").read_text()
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE, "library.toml"]


def test_a_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    write(tmp_path, GOOD)
    library = Library.load(tmp_path)
    before = (tmp_path / "library.toml").read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(UsageError, match="cannot write the output file: disk full"):
        Library.from_transitions([("origin", "9")]).save(tmp_path)
    assert (tmp_path / "library.toml").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOCK_FILE, "library.toml"]
    assert Library.load(tmp_path) == library


def test_missing_library(tmp_path):
    with pytest.raises(LibraryError, match="holds no library.toml"):
        Library.load(tmp_path)
    with pytest.raises(LibraryError, match="does not exist"):
        Library.load(tmp_path / "nope.toml")


def test_toml_syntax_error_points_at_the_line(tmp_path):
    err = load_error(tmp_path, 'start = "origin"\n[goals.1\nx = 1\n')
    assert err.message.startswith("not valid TOML")
    assert err.line == 2


def test_unknown_top_level_key(tmp_path):
    err = load_error(tmp_path, 'colour = "red"\n' + GOOD)
    assert "unknown key 'colour' in a library" in err.message
    assert "start, rig, goals, controllers" in err.hint


def test_unknown_goal_key(tmp_path):
    err = load_error(tmp_path, GOOD.replace('kind = "transit"', 'kind = "transit"\nheight = 3'))
    assert err.message == "goals.1W.height: unknown key 'height' in a goal"
    assert err.line == 13 and err.source_line == "height = 3"
    assert "x, y, kind, radius" in err.hint


def test_unknown_controller_key(tmp_path):
    err = load_error(tmp_path, GOOD + "speed = 2\n")
    assert err.message == "controllers[2].speed: unknown key 'speed' in a controller"
    assert err.line == 24


def test_goal_position_of_the_wrong_type(tmp_path):
    err = load_error(tmp_path, GOOD.replace("x = 6", 'x = "six"'))
    assert err.message == "goals.1W.x: must be a number of metres, not a string"
    assert err.line == 10


def test_goal_missing_a_position(tmp_path):
    err = load_error(tmp_path, GOOD.replace("x = 6\n", ""))
    assert err.message == "goals.1W: missing 'x'"


def test_goal_kind_not_visiting_or_transit(tmp_path):
    err = load_error(tmp_path, GOOD.replace('kind = "transit"', 'kind = "corner"'))
    assert "kind must be \"visiting\" or \"transit\"" in err.message


def test_goal_radius_not_positive(tmp_path):
    err = load_error(tmp_path, GOOD.replace("radius = 0.5", "radius = 0"))
    assert err.message == "goals.1W.radius: radius must be positive, not 0"


def test_goal_name_not_a_label(tmp_path):
    err = load_error(tmp_path, GOOD + '\n[goals."a b"]\nx = 1\ny = 1\n')
    assert "is not a label" in err.message


def test_controller_naming_an_undeclared_goal(tmp_path):
    err = load_error(tmp_path, GOOD + '\n[[controllers]]\nfrom = "1W"\nto = "7"\n')
    assert err.message == "controllers[3].to: goal '7' is not declared"
    assert err.line == 27
    assert "declare [goals.7]" in err.hint and "declared: 1, 1W" in err.hint


def test_controller_end_of_the_wrong_type(tmp_path):
    err = load_error(tmp_path, GOOD + '\n[[controllers]]\nfrom = "1W"\nto = 1\n')
    assert err.message == "controllers[3].to: must be a goal name (a string), not an integer"
    assert 'to = "1"' in err.hint


def test_controller_missing_an_end(tmp_path):
    err = load_error(tmp_path, GOOD + '\n[[controllers]]\nfrom = "1W"\n')
    assert err.message == "controllers[3]: missing 'to'"


def test_duplicate_controllers(tmp_path):
    err = load_error(tmp_path, GOOD + '\n[[controllers]]\nfrom = "1"\nto = "1W"\n')
    assert err.message == "controllers[3]: duplicate controller 1 -> 1W (already controllers[2])"
    assert err.line == 25
    assert "one [[controllers]] entry per transition" in err.hint


def test_model_path_absolute(tmp_path):
    err = load_error(tmp_path, GOOD.replace("models/origin-1.pt", "/etc/passwd"))
    assert err.message == "controllers[1].model: model path '/etc/passwd' is absolute"
    assert err.line == 18
    assert "relative to the library folder" in err.hint


def test_model_path_empty(tmp_path):
    err = load_error(tmp_path, GOOD.replace('"models/origin-1.pt"', '""'))
    assert err.message == ("controllers[1].model: must be a relative file path (a string), "
                           "not an empty string")
    assert "leave model out" in err.hint


def test_model_path_escaping_the_folder(tmp_path):
    err = load_error(tmp_path, GOOD.replace("models/origin-1.pt", "models/../../x.pt"))
    assert err.message == "controllers[1].model: model path 'models/../../x.pt' escapes the library folder"


def test_model_path_escaping_through_a_link(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    folder = tmp_path / "lib"
    folder.mkdir()
    (folder / "models").symlink_to(outside)
    write(folder, GOOD)
    with pytest.raises(LibraryError, match="leads outside the library folder"):
        Library.load(folder)


def test_duration_not_positive(tmp_path):
    err = load_error(tmp_path, GOOD.replace("duration = 12.5", "duration = -1"))
    assert err.message == "controllers[1].duration: duration must be positive, not -1"


def test_start_not_declared(tmp_path):
    err = load_error(tmp_path, GOOD.replace('start = "origin"', 'start = "dock"'))
    assert err.message == "start: start goal 'dock' is not declared"
    assert err.line == 1


def test_rig_of_the_wrong_type(tmp_path):
    err = load_error(tmp_path, GOOD.replace('rig = "default"', "rig = 3"))
    assert err.message == "rig: must be a rig name or path (a string), not an integer"


def test_controllers_not_an_array_of_tables(tmp_path):
    err = load_error(tmp_path, 'controllers = "all"\n')
    assert err.message == "controllers: must be an array of tables, not a string"


def test_error_text_names_file_line_and_fix(tmp_path):
    err = load_error(tmp_path, GOOD.replace("models/origin-1.pt", "../x.pt"))
    text = str(err)
    assert text.startswith(f"{tmp_path / 'library.toml'}:18:1: error: controllers[1].model:")
    assert "hint: keep model files inside the library folder" in text


def test_from_transitions_declares_every_goal():
    library = Library.from_transitions([("origin", "1"), ("1", "2")])
    assert set(library.goals) == {"1", "2"}
    assert library.successors("1") == ("2",) and library.predecessors("1") == ("origin",)
    assert library.goal_names == ("1", "2", "origin")


def test_a_byte_order_mark_is_tolerated(tmp_path):
    (tmp_path / "library.toml").write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    plain = tmp_path / "plain"
    plain.mkdir()
    write(plain, GOOD)
    assert Library.load(tmp_path).goals == Library.load(plain).goals
