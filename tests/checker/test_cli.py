"""`inspectlang check` and `inspectlang graph`: output format and exit codes."""

import json

import pytest

from inspectlang.cli import main
from inspectlang.library import Library

GOOD = "execute(1)\nrepeat 2 {\n    execute(2)\n    execute(1)\n}\n"
BAD = "execute(1)\nrepeat 2 {\n    execute(2)\n    execute(3)\n}\n"


@pytest.fixture
def library(tmp_path):
    folder = tmp_path / "lib"
    Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "1"), ("2", "3")]).save(folder)
    return folder


def program(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_clean_program_exits_0(tmp_path, library, capsys):
    assert main(["check", program(tmp_path, "good.insp", GOOD), "--library", str(library)]) == 0
    out, err = capsys.readouterr()
    assert out == ""
    assert "checked 1 file: 0 errors, 0 warnings" in err


def test_errors_print_file_line_column_and_exit_1(tmp_path, library, capsys):
    bad = program(tmp_path, "bad.insp", BAD)
    good = program(tmp_path, "good.insp", GOOD)
    assert main(["check", good, bad, "--library", str(library / "library.toml")]) == 1
    out, err = capsys.readouterr()
    first = out.splitlines()[0]
    assert first == (f"{bad}:3:5: error: no controller from 3 to 2 was seen in the demonstrations "
                     "(the robot may be at 1, 3 here; it is at 3 when the repeat on line 2 runs again)")
    assert "    execute(2)" in out and "hint: no controller from 3 was seen at all" in out
    assert "checked 2 files: 1 error, 0 warnings" in err


def test_warnings_alone_exit_0(tmp_path, library, capsys):
    text = "repeat 2 {\n    execute(1)\n    break\n}\n"
    assert main(["check", program(tmp_path, "w.insp", text), "--library", str(library)]) == 0
    assert ":1:1: warning: repeat 2 never runs its body a second time" in capsys.readouterr().out


def test_json_format(tmp_path, library, capsys):
    bad = program(tmp_path, "bad.insp", BAD)
    assert main(["check", bad, "--library", str(library), "--format", "json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["errors"] == 1 and report["warnings"] == 0
    (d,) = report["diagnostics"]
    assert d == {"file": bad, "severity": "error", "line": 3, "column": 5,
                 "message": d["message"], "hint": d["hint"]}
    assert d["message"].startswith("no controller from 3 to 2")


def test_parse_errors_are_reported_and_exit_1(tmp_path, library, capsys):
    broken = program(tmp_path, "broken.insp", "execute(1\n")
    assert main(["check", broken, "--library", str(library), "--format", "json"]) == 1
    (d,) = json.loads(capsys.readouterr().out)["diagnostics"]
    assert d["file"] == broken and d["line"] == 1 and d["severity"] == "error"


def test_library_errors_exit_2(tmp_path, capsys):
    (tmp_path / "library.toml").write_text("[[controllers]]\nfrom = \"1\"\nto = \"2\"\n")
    good = program(tmp_path, "good.insp", GOOD)
    assert main(["check", good, "--library", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "library.toml:2:1: error: controllers[1].from: goal '1' is not declared" in err
    assert "Traceback" not in err


def test_usage_errors_exit_2(tmp_path, library, capsys):
    missing = tmp_path / "missing.insp"
    assert main(["check", str(missing), "--library", str(library)]) == 2
    assert capsys.readouterr().err.startswith(f"{missing}: error: no such file\n")
    assert main(["check", str(tmp_path), "--library", str(library)]) == 2
    assert f"{tmp_path}: error: no .insp programs in this folder" in capsys.readouterr().err
    assert main(["check", str(missing)]) == 2  # no --library: still reported, not a traceback
    assert "no such file" in capsys.readouterr().err


def test_graph_draws_a_png(tmp_path, library, capsys):
    out = tmp_path / "graph.png"
    bad = program(tmp_path, "bad.insp", BAD)
    assert main(["graph", "--library", str(library), bad, "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    jpg = tmp_path / "g.jpg"
    assert main(["graph", "--library", str(library), "-o", str(jpg)]) == 2
    assert capsys.readouterr().err.startswith(f"{jpg}: error: -o writes a picture: name it .png")
    for suffix, magic in ((".svg", b"<?xml"), (".pdf", b"%PDF")):
        picture = tmp_path / f"graph{suffix}"
        assert main(["graph", "--library", str(library), bad, "-o", str(picture)]) == 0
        assert picture.read_bytes().startswith(magic)


def test_a_library_without_goals_says_so(tmp_path, capsys):
    (tmp_path / "library.toml").write_text("")
    assert main(["check", program(tmp_path, "good.insp", GOOD), "--library", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "hint: the library declares no goals: build it from demonstrations" in out
    assert "declares \n" not in out


def test_graph_names_goals_it_cannot_place(tmp_path, library, capsys):
    unknown = program(tmp_path, "unknown.insp", "execute(1)\nexecute(9)\n")
    assert main(["graph", "--library", str(library), unknown, "-o", str(tmp_path / "g.png")]) == 0
    err = capsys.readouterr().err
    assert "goal 9 not in the library; moves to or from it are not drawn" in err
