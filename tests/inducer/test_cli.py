"""`inspectlang induce`: output, files, errors and exit codes."""

from __future__ import annotations

import pytest

from inspectlang.cli import main
from inspectlang.language.expand import expand
from inspectlang.language.parser import parse


def test_sequence_prints_the_program(capsys):
    assert main(["induce", "--sequence", "1 2 3 2 1 4 3 4 1 2 3 2 1 4 3 4 1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# Induced by inspectlang from 1 sequence of 17 goals:")
    assert "repeat 2 {" in out and "size 11" in out
    assert expand(parse(out)) == "1 2 3 2 1 4 3 4 1 2 3 2 1 4 3 4 1".split()


def test_output_file_is_written(tmp_path, capsys):
    target = tmp_path / "patrol.insp"
    assert main(["induce", "-s", "1,2,1,2,1,2", "-o", str(target)]) == 0
    assert "size" in capsys.readouterr().err
    assert expand(parse(target.read_text())) == ["1", "2"] * 3
    assert [p.name for p in tmp_path.iterdir()] == ["patrol.insp"]


def test_goals_file_with_several_sequences(tmp_path, capsys):
    goals = tmp_path / "goals.txt"
    goals.write_text("# two demonstrations\n1 2 3 2 1\n\n1 2 3 2 1\n")
    assert main(["induce", "--goals-file", str(goals)]) == 0
    out = capsys.readouterr().out
    assert "from 2 sequences of 5 goals" in out and "palindrome(1, 2, 3)" in out


def test_tolerance_and_procedures_flags(capsys):
    assert main(["induce", "-s", "1 2 3 1 2 3 1 9 2 3", "--tolerance", "1"]) == 0
    assert "repeat 3 {" in capsys.readouterr().out
    assert main(["induce", "-s", "a b c d x a b c d y a b c d z", "--procedures"]) == 0
    assert "def proc1 {" in capsys.readouterr().out


def test_bad_label_in_goals_file_points_at_it(tmp_path, capsys):
    goals = tmp_path / "goals.txt"
    goals.write_text("1 2 3\n1 2 @x 3\n")
    assert main(["induce", "-f", str(goals)]) == 1
    err = capsys.readouterr().err
    assert f"{goals}:2:5: error: '@x' is not a goal label" in err and "Traceback" not in err


def test_empty_sequence_and_disagreement_exit_1(capsys):
    assert main(["induce", "-s", ""]) == 1
    assert "is empty" in capsys.readouterr().err
    assert main(["induce", "-s", "1 2 3", "-s", "1 3 3"]) == 1
    assert "disagree" in capsys.readouterr().err


def test_missing_goals_file_and_no_input(tmp_path, capsys):
    assert main(["induce", "-f", str(tmp_path / "none.txt")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["induce"]) == 2
    assert "needs goals" in capsys.readouterr().err


def test_goals_file_that_is_a_folder_or_binary(tmp_path, capsys):
    assert main(["induce", "-f", str(tmp_path)]) == 1
    assert "is a folder, not a file" in capsys.readouterr().err
    binary = tmp_path / "goals.bin"
    binary.write_bytes(b"1 2\xff\xfe 3\n")
    assert main(["induce", "-f", str(binary)]) == 1
    err = capsys.readouterr().err
    assert "is not UTF-8 text" in err and "codec" not in err


def test_unwritable_output_is_a_usage_error_and_writes_nothing(tmp_path, capsys):
    a_file = tmp_path / "plain.txt"
    a_file.write_text("x")
    assert main(["induce", "-s", "1 2", "-o", str(a_file / "out.insp")]) == 2
    err = capsys.readouterr().err
    assert f"{a_file / 'out.insp'}: error: cannot write the output file" in err
    assert "is a file, not a folder" in err and "Traceback" not in err
    folder = tmp_path / "folder"
    folder.mkdir()
    assert main(["induce", "-s", "1 2", "-o", str(folder)]) == 2
    assert "it is a folder" in capsys.readouterr().err
    assert list(folder.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == [
        "folder", "plain.txt"]


def test_several_sequences_one_of_them_a_single_goal(capsys):
    # "3" alone once made the two options read as one sequence of the labels '1 2' and '3'
    assert main(["induce", "-s", "1 2", "-s", "3"]) == 1
    assert "the sequences disagree" in capsys.readouterr().err
    assert main(["induce", "-s", "1 2", "-s", ""]) == 1
    assert "sequence 2 is empty" in capsys.readouterr().err
    assert main(["induce", "-s", "1", "-s", "1"]) == 0
    assert capsys.readouterr().out.endswith("execute(1)\n")


def test_goals_file_with_a_byte_order_mark(tmp_path, capsys):
    goals = tmp_path / "goals.txt"
    goals.write_bytes(b"\xef\xbb\xbf1 2 3\n")
    assert main(["induce", "-f", str(goals)]) == 0
    assert capsys.readouterr().out.endswith("execute(1)\nexecute(2)\nexecute(3)\n")


def test_a_negative_tolerance_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["induce", "-s", "1 2", "-k", "-1"])
    assert info.value.code == 2
    assert "argument --tolerance/-k: expected a whole number >= 0, not '-1'" in capsys.readouterr().err
