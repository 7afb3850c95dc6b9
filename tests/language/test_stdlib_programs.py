"""The shipped example programs: canonical, valid, and they expand as their headers say."""

import re
from importlib.resources import files

import pytest

from inspectlang.cli import main
from inspectlang.language.expand import expand
from inspectlang.language.parser import parse
from inspectlang.language.printer import pretty

PROGRAMS = sorted(p for p in files("inspectlang.stdlib").joinpath("programs").iterdir()
                  if p.name.endswith(".insp"))
EXPANDS_TO = re.compile(r"^# Expands to: (.*)$", re.MULTILINE)


def test_the_paper_programs_are_shipped():
    names = {p.name for p in PROGRAMS}
    assert {"patrol.insp", "timer_patrol.insp"} <= names
    for construct in ("execute", "palindrome", "repeat", "if_else", "break", "procedure"):
        assert f"{construct}.insp" in names


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_program_is_canonical_and_expands_as_documented(path):
    text = path.read_text(encoding="utf-8")
    program = parse(text, path.name)
    assert pretty(program) == text
    documented = EXPANDS_TO.search(text)
    assert documented, f"{path.name} has no '# Expands to:' line"
    assert " ".join(expand(program)) == documented.group(1)


def test_fmt_check_on_all_shipped_programs(capsys):
    assert main(["fmt", "--check", *map(str, PROGRAMS)]) == 0


def test_paper_patrol_is_the_listing():
    program = parse((files("inspectlang.stdlib") / "programs" / "patrol.insp").read_text())
    assert expand(program) == ["1"] + "2 3 4 1 4 3 2 1".split() * 2


def test_timer_patrol_takes_the_branch_once_time_is_up():
    text = (files("inspectlang.stdlib") / "programs" / "timer_patrol.insp").read_text()
    program = parse(text)
    slow = {("1", "2"): 100.0, ("2", "3"): 100.0, ("3", "2"): 100.0, ("2", "1"): 100.0}
    # t: 1@1 2@101 3@201 2@301 1@401 2@501 3@601 -> 601 > 500: on to 4 and stop
    assert expand(program, slow) == "1 2 3 2 1 2 3 4".split()
