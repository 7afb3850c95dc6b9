"""`inspectlang fmt | expand | size | show`: exit codes, messages, atomic rewrites."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from inspectlang.cli import main

SPEC = Path(__file__).resolve().parent.parent / "corpus" / "identity" / "spec_example.insp"
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def messy(tmp_path):
    path = tmp_path / "messy.insp"
    path.write_text("execute( 1 )\nrepeat 2{execute(2)}\n", encoding="utf-8")
    path.chmod(0o640)
    return path


def test_fmt_rewrites_in_place_keeping_permissions(messy, capsys):
    assert main(["fmt", str(messy)]) == 0
    assert messy.read_text() == "execute(1)\nrepeat 2 {\n    execute(2)\n}\n"
    assert (messy.stat().st_mode & 0o777) == 0o640
    assert "reformatted" in capsys.readouterr().err
    assert [p.name for p in messy.parent.iterdir()] == ["messy.insp"]  # no temp file left


def test_fmt_check_shows_a_diff_and_exits_1_without_writing(messy, capsys):
    before = messy.read_bytes()
    assert main(["fmt", "--check", str(messy)]) == 1
    out = capsys.readouterr().out
    assert "-execute( 1 )" in out and "+execute(1)" in out
    assert messy.read_bytes() == before


def test_fmt_check_passes_on_canonical_files(capsys):
    assert main(["fmt", "--check", str(SPEC)]) == 0
    assert capsys.readouterr().out == ""


def test_fmt_leaves_a_broken_file_untouched_and_goes_on(tmp_path, messy, capsys):
    broken = tmp_path / "broken.insp"
    broken.write_text("repeat 2 {\n    execute(1)\n")
    assert main(["fmt", str(broken), str(messy)]) == 1
    err = capsys.readouterr().err
    assert f"{broken}:1:10: error: missing '}}'" in err
    assert "    repeat 2 {\n             ^" in err
    assert broken.read_text() == "repeat 2 {\n    execute(1)\n"
    assert messy.read_text().startswith("execute(1)\n")


def test_fmt_missing_file_is_a_usage_error(tmp_path, capsys):
    assert main(["fmt", str(tmp_path / "nope.insp")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_expand_prints_labels_on_one_line(capsys):
    assert main(["expand", str(SPEC)]) == 0
    out = capsys.readouterr().out
    assert out == "1 2 3 4 1 4 3 2 1 2 3 4 1 4 3 2 1 2 3 2 1 2 3 2 1 2 3 2 1 3 4\n"


def test_expand_limit(capsys):
    assert main(["expand", "--limit", "5", str(SPEC)]) == 1
    assert "limit of 5 executes" in capsys.readouterr().err


def test_expand_limit_error_names_the_file_and_shows_the_line(tmp_path, capsys):
    program = tmp_path / "loop.insp"
    program.write_text("execute(1)\nrepeat 9 {\n    execute(2)\n}\n")
    assert main(["expand", "--limit", "3", str(program)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{program}:3:5: error: expansion exceeds the limit of 3 executes")
    assert "    execute(2)\n        ^" in err


def test_expand_uses_library_durations(tmp_path, capsys):
    pytest.importorskip("inspectlang.library")
    (tmp_path / "library.toml").write_text(
        'start = "origin"\n[goals.1]\nx = 0.0\ny = 0.0\n[goals.2]\nx = 1.0\ny = 0.0\n'
        '[[controllers]]\nfrom = "origin"\nto = "1"\nduration = 30.0\n'
        '[[controllers]]\nfrom = "1"\nto = "2"\n')
    program = tmp_path / "p.insp"
    program.write_text("execute(1)\nif timer() > 10 {\n    execute(2)\n}\n")
    assert main(["expand", str(program)]) == 0
    assert capsys.readouterr().out == "1\n"
    assert main(["expand", "--library", str(tmp_path), str(program)]) == 0
    assert capsys.readouterr().out == "1 2\n"


def test_size(capsys):
    assert main(["size", str(SPEC)]) == 0
    assert capsys.readouterr().out == "35\n"


def test_size_of_a_bad_program_reports_every_error(tmp_path, capsys):
    path = tmp_path / "bad.insp"
    path.write_text("break\nfoo()\n")
    assert main(["size", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:1:1: error: 'break' outside a repeat" in err
    assert f"{path}:2:1: error: call of undefined procedure 'foo'" in err
    assert "Traceback" not in err


def test_show_plain_when_not_a_terminal_and_coloured_on_request(capsys):
    assert main(["show", str(SPEC)]) == 0
    assert capsys.readouterr().out == SPEC.read_text()
    assert main(["show", "--color", "always", str(SPEC)]) == 0
    coloured = capsys.readouterr().out
    assert "\x1b[" in coloured and "execute" in coloured


def test_python_m_inspectlang_fmt_starts_without_heavy_imports():
    code = ("import sys; from inspectlang.cli import main; rc = main(['fmt', '--check', "
            f"{str(SPEC)!r}]); heavy = [m for m in ('torch', 'pymunk', 'matplotlib', 'scipy', "
            "'sklearn', 'numba') if m in sys.modules]; print(rc, heavy)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.stdout.strip() == "0 []", result.stderr
    result = subprocess.run([sys.executable, "-m", "inspectlang", "fmt", "--check", str(SPEC)],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr


def test_argparse_starts_without_gettext_and_gettext_stays_the_real_one():
    """The CLI imports argparse with a stand-in for gettext (start-up); argparse's messages are
    unchanged, and a later ``import gettext`` gets the real module."""
    code = ("import sys; import inspectlang.cli as cli; loaded = 'gettext' in sys.modules; "
            "import gettext; print(loaded, hasattr(gettext, 'translation'), "
            "cli.argparse._('usage: '), cli.argparse.ngettext('a', 'b', 2))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.stdout.split() == ["False", "True", "usage:", "b"], result.stderr
    result = subprocess.run([sys.executable, "-m", "inspectlang", "fmt"], capture_output=True,
                            text=True, cwd=REPO)
    assert result.returncode == 2 and "the following arguments are required: PATH" in result.stderr


def test_fmt_through_a_symlink_rewrites_the_target(messy, tmp_path):
    link = tmp_path / "link.insp"
    link.symlink_to(messy)
    assert main(["fmt", str(link)]) == 0
    assert link.is_symlink()
    assert messy.read_text().startswith("execute(1)\n")


def test_fmt_stdin_to_stdout(monkeypatch, capsys):
    import io

    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(b"execute( 1 )\n")))
    assert main(["fmt", "-"]) == 0
    assert capsys.readouterr().out == "execute(1)\n"


def test_fmt_check_on_stdin_prints_a_diff_and_exits_1(monkeypatch, capsys):
    import io

    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(b"execute( 1 )\n")))
    assert main(["fmt", "--check", "-"]) == 1
    out, err = capsys.readouterr()
    assert "-execute( 1 )\n+execute(1)\n" in out and "<stdin>: not in canonical format" in err
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(b"execute(1)\n")))
    assert main(["fmt", "--check", "-"]) == 0
    assert capsys.readouterr().out == ""


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_fmt_in_a_read_only_folder_is_an_error_not_a_traceback(messy, capsys):
    messy.parent.chmod(0o500)
    try:
        assert main(["fmt", str(messy)]) == 2
    finally:
        messy.parent.chmod(0o700)
    assert "cannot write the formatted file" in capsys.readouterr().err


def test_fmt_write_failure_leaves_the_file_and_no_temp(messy, monkeypatch, capsys):
    before = messy.read_bytes()

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("os.replace", refuse)
    assert main(["fmt", str(messy)]) == 2
    assert "cannot write the formatted file (Permission denied)" in capsys.readouterr().err
    assert messy.read_bytes() == before
    assert [p.name for p in messy.parent.iterdir()] == ["messy.insp"]


def test_short_commands_freeze_the_collector_only_as_the_processs_own_command_line(tmp_path):
    """Run from the console script (``main()``), fmt/check/expand/size/show end with gc.freeze()
    so that the interpreter's last collection passes over their objects (start-up, issue 19);
    called with an argv, as here and by any caller inside a longer process, nothing is frozen."""
    import gc

    before = gc.get_freeze_count()
    assert main(["expand", str(SPEC)]) == 0
    assert gc.get_freeze_count() == before
    code = ("import gc, sys; from inspectlang.cli import main, FREEZE_AT_EXIT; "
            f"sys.argv = ['inspectlang', 'expand', {str(SPEC)!r}]; rc = main(); "
            "print(rc, gc.get_freeze_count() > 0, sorted(FREEZE_AT_EXIT))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.stdout.split("\n")[-2] == "0 True ['check', 'expand', 'fmt', 'show', 'size']", \
        result.stderr
