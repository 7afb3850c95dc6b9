"""Command-line conventions shared with black, ruff and mypy: diffs patch accepts, folders,
one bad file among many, -q/--quiet everywhere, colour rules, line buffering, plurals."""

from __future__ import annotations

import io
import shutil
import subprocess
import sys

import pytest

from inspectlang import progress
from inspectlang.cli import build_parser, main
from inspectlang.cli._console import colour, leaf_parsers
from inspectlang.words import natural_key, plural


@pytest.fixture
def tree(tmp_path):
    (tmp_path / "routes" / ".hidden").mkdir(parents=True)
    (tmp_path / "routes" / "g10.insp").write_text("execute( 10 )\n")
    (tmp_path / "routes" / "g2.insp").write_text("execute(2)\n")
    (tmp_path / "routes" / ".hidden" / "skip.insp").write_text("not a program(\n")
    (tmp_path / "routes" / "notes.txt").write_text("not a program(\n")
    return tmp_path


@pytest.mark.skipif(shutil.which("patch") is None, reason="needs patch(1)")
def test_fmt_check_diff_applies_with_patch_when_the_file_has_no_final_newline(tmp_path, capsys):
    path = tmp_path / "last.insp"
    path.write_text("execute( 1 )\nexecute(2)")  # no newline at the end
    assert main(["fmt", "--check", str(path)]) == 1
    diff = capsys.readouterr().out
    assert "\\ No newline at end of file" in diff
    result = subprocess.run(["patch", "-p0", "--silent", str(path)], input=diff, text=True,
                            capture_output=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert path.read_text() == "execute(1)\nexecute(2)\n"


def test_fmt_diff_writes_nothing_and_exits_0_unless_check(tmp_path, capsys):
    path = tmp_path / "messy.insp"
    path.write_text("execute( 1 )\n")
    assert main(["fmt", "--diff", str(path)]) == 0
    assert "+execute(1)" in capsys.readouterr().out
    assert main(["fmt", "--diff", "--check", str(path)]) == 1
    assert path.read_text() == "execute( 1 )\n"


def test_fmt_walks_folders_in_natural_order_and_skips_hidden_ones(tree, capsys):
    assert main(["fmt", "--check", str(tree / "routes")]) == 1
    out, err = capsys.readouterr()
    assert out.count("+++ ") == 1 and "g10.insp" in out
    assert "1 program would be reformatted, 1 left unchanged" in err
    from inspectlang.language.files import program_paths

    assert [p.rsplit("/", 1)[1] for p in program_paths([str(tree / "routes")])] == [
        "g2.insp", "g10.insp"]


def test_one_broken_and_one_missing_file_do_not_stop_the_rest(tree, capsys):
    broken = tree / "broken.insp"
    broken.write_text("repeat {\n")
    good = tree / "routes" / "g10.insp"
    code = main(["fmt", str(broken), str(tree / "missing.insp"), str(good)])
    err = capsys.readouterr().err
    assert code == 2  # the worst: a file that cannot be read
    assert "broken.insp:1:" in err and "missing.insp: error: no such file" in err
    assert good.read_text() == "execute(10)\n"
    assert "1 program reformatted, 0 left unchanged, 2 failed" in err


def test_quiet_fmt_prints_no_progress(tree, capsys):
    assert main(["fmt", "-q", str(tree / "routes")]) == 0
    assert capsys.readouterr().err == ""


def test_every_command_takes_quiet():
    missing = [p.prog for p in leaf_parsers(build_parser())
               if "--quiet" not in p._option_string_actions]
    assert missing == []


def test_colour_follows_the_flag_then_no_color_and_term(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.delenv("NO_COLOR", raising=False)
    monkeypatch.setenv("TERM", "xterm")
    assert colour("auto", Terminal()) and not colour("auto", io.StringIO())
    assert colour("always", io.StringIO()) and not colour("never", Terminal())
    monkeypatch.setenv("NO_COLOR", "1")
    assert not colour("auto", Terminal()) and colour("always", Terminal())
    monkeypatch.delenv("NO_COLOR")
    monkeypatch.setenv("TERM", "dumb")
    assert not colour("auto", Terminal())


def test_fmt_colours_its_diff_only_when_asked(tmp_path, capsys):
    path = tmp_path / "messy.insp"
    path.write_text("execute( 1 )\n")
    main(["fmt", "--diff", "--color", "always", str(path)])
    assert "\033[32m+execute(1)\033[0m" in capsys.readouterr().out
    main(["fmt", "--diff", str(path)])  # auto, and captured output is no terminal
    assert "\033[" not in capsys.readouterr().out


def test_progress_bars_only_on_a_terminal_and_never_when_quiet(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert not progress.showing()
    bar = progress.bar(range(3))
    list(bar)
    assert sys.stderr.getvalue() == ""  # no \r, no ESC[A in a log
    monkeypatch.setattr(progress, "_is_terminal", lambda stream: True)
    assert progress.showing()
    progress.set_quiet(True)
    try:
        assert not progress.showing()
    finally:
        progress.set_quiet(False)


def test_stdout_is_line_buffered_when_piped():
    code = ("import sys; from inspectlang.cli._console import line_buffer_when_piped; "
            "line_buffer_when_piped(); print(sys.stdout.line_buffering)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert out.strip() == "True"


def test_plurals_and_natural_order():
    assert plural(1, "obstacle") == "1 obstacle"
    assert plural(0, "collision") == "0 collisions"
    assert sorted(["g10", "g2", "1W", "10", "2", "1", "dock"], key=natural_key) == [
        "1", "1W", "2", "10", "dock", "g2", "g10"]


def test_help_texts_point_at_docs_not_at_a_spec_that_does_not_ship():
    from inspectlang.cli._reference import render

    offenders = {line for line in render().splitlines() if "SPEC" in line}
    assert offenders == set()


def test_show_honours_no_color(tmp_path, monkeypatch, capsys):
    path = tmp_path / "p.insp"
    path.write_text("execute(1)\n")
    monkeypatch.setenv("NO_COLOR", "1")
    monkeypatch.setattr("inspectlang.cli._console.sys.stdout.isatty", lambda: True, raising=False)
    assert main(["show", str(path)]) == 0
    assert "\033[" not in capsys.readouterr().out
    assert main(["show", "--color", "always", str(path)]) == 0
    assert "\033[" in capsys.readouterr().out


def test_each_command_is_found_in_the_module_the_fast_path_names():
    from inspectlang.cli import COMMAND_MODULES, _command_modules

    def commands(parser):
        return {name for action in parser._actions if hasattr(action, "choices")
                and isinstance(action.choices, dict) for name in action.choices}

    everything = commands(build_parser())
    assert set(COMMAND_MODULES) == everything
    for module in {m.__name__.rsplit(".", 1)[1] for m in _command_modules()}:
        mine = {c for c, m in COMMAND_MODULES.items() if m == module}
        assert commands(build_parser((module,))) == mine, module
