"""`inspectlang check` as CI runs it: stdin, folders, the nearest library, one bad file among many."""

import io
import json

import pytest

from inspectlang.cli import main
from inspectlang.library import Library

GOOD = "execute(1)\nexecute(2)\n"
BAD = "execute(1)\nexecute(3)\n"


@pytest.fixture
def project(tmp_path):
    Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "3")]).save(tmp_path)
    (tmp_path / "routes" / "deep").mkdir(parents=True)
    (tmp_path / "routes" / "good.insp").write_text(GOOD)
    (tmp_path / "routes" / "deep" / "bad.insp").write_text(BAD)
    return tmp_path


def test_stdin_is_checked_against_the_library_of_the_current_folder(project, monkeypatch, capsys):
    monkeypatch.chdir(project)
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(BAD.encode())))
    assert main(["check", "-"]) == 1
    assert capsys.readouterr().out.startswith("<stdin>:2:1: error: no controller from 1 to 3")


def test_a_folder_is_searched_and_each_program_uses_the_nearest_library(project, capsys):
    assert main(["check", str(project / "routes")]) == 1
    out, err = capsys.readouterr()
    assert "bad.insp:2:1: error" in out and "good.insp" not in out
    assert "checked 2 files: 1 error, 0 warnings" in err


def test_one_missing_file_is_reported_and_json_lists_every_file(project, capsys):
    good = str(project / "routes" / "good.insp")
    missing = str(project / "missing.insp")
    assert main(["check", missing, good, "--format", "json", "-l", str(project)]) == 2
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert report["files"] == [missing, good]
    assert report["library"] == report["libraries"][good] == str(project)
    (record,) = report["diagnostics"]
    assert record["file"] == missing and record["message"] == "no such file"
    assert "missing.insp: error: no such file" in err


def test_a_program_with_no_library_above_it_is_a_usage_error(tmp_path, capsys):
    lonely = tmp_path / "lonely.insp"
    lonely.write_text(GOOD)
    assert main(["check", str(lonely)]) == 2
    err = capsys.readouterr().err
    assert "no library.toml in this program's folder or any folder above" in err
    assert "hint: pass --library PATH" in err


def test_quiet_check_prints_findings_but_no_summary(project, capsys):
    assert main(["check", "-q", str(project / "routes")]) == 1
    out, err = capsys.readouterr()
    assert "bad.insp:2:1: error" in out and err == ""
