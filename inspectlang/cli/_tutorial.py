"""Runs docs/tutorial.md and writes the outputs of its commands back into it (`make docs`).

The tutorial is the single source of its commands: this module finds them, runs them in
order in a scratch folder, and replaces the outputs shown under them. A fenced block takes
part when an HTML comment (invisible on the rendered page) right before its fence says how:

``<!-- tutorial: file NAME -->``
    the block's text is written to ``NAME`` in the scratch folder;
``<!-- tutorial: run -->``
    every line starting with ``$ `` is a command (continued on the next lines while a quote
    is open); the lines after it, up to the next command, are replaced by what it printed
    (stdout and stderr together, in order; progress bars left out);
``<!-- tutorial: python -->``
    the block is run as a Python script, and ``<!-- tutorial: output -->`` before the next
    block marks where what it printed goes;
``<!-- tutorial: copy SRC DEST -->`` (no block)
    once the steps before it have run, the scratch file ``SRC`` is copied to ``DEST``,
    relative to the tutorial's folder (the pictures under docs/images/).

``run`` and ``output`` take ``keep=SPEC`` (``keepN=SPEC`` for the N-th command of a ``run``
block) to show part of a long output. SPEC is a comma-separated list of line numbers and
ranges (``1-8``; negative numbers count from the end: ``-4`` is the last four lines) and
``/regex/`` or ``/regex/+K`` (the first line matching, and K lines after it); every run of
lines left out becomes one ``...`` line.

Commands run the way a person types them. ``inspectlang ...`` and ``python -c ...`` run in
this process (no start-up cost, the same code), in the scratch folder; anything else
(``ls``, ``cp``, ``echo $?``, pipes) runs under bash, with this virtual environment first on
the PATH and ``$?`` the previous command's exit status. tests/docs/test_tutorial.py runs the
same steps at small sizes and compares their outputs with the ones shown.

    python -m inspectlang.cli._tutorial [docs/tutorial.md] [--workdir DIR]
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

MARKER = re.compile(r"^<!--\s*tutorial:\s*(?P<body>.*?)\s*-->\s*$")
FENCE = re.compile(r"^```")
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
GAP = "..."


# ---- the tutorial as steps ----------------------------------------------------------------


@dataclass
class Command:
    """One ``$ command`` of a ``run`` block: its text as shown, and the output shown under it."""

    text: str
    shown: list[str]
    keep: str | None = None
    lines: int = 1  # how many lines of the block the command itself takes


@dataclass
class Step:
    """A marked part of the tutorial. ``start``/``end``: the lines inside its fence (``end``
    exclusive); ``None`` for ``copy``, which has no block."""

    kind: str  # file, run, python, output, copy
    args: list[str]
    options: dict[str, str]
    line: int  # of the marker, 1-based, for messages
    start: int | None = None
    end: int | None = None
    body: list[str] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)


def parse(text: str) -> list[Step]:
    """The marked steps of a tutorial, in order."""
    lines = text.split("\n")
    steps, pending, inside = [], None, False
    index = 0
    while index < len(lines):
        line = lines[index]
        if inside:
            index += 1
            continue
        marker = MARKER.match(line)
        if marker:
            if pending is not None:
                raise ValueError(f"line {pending.line}: a tutorial marker without its block")
            words = shlex.split(marker.group("body"))
            if not words:
                raise ValueError(f"line {index + 1}: an empty tutorial marker")
            options = dict(w.split("=", 1) for w in words[1:] if "=" in w)
            args = [w for w in words[1:] if "=" not in w]
            step = Step(words[0], args, options, index + 1)
            if step.kind not in ("file", "run", "python", "output", "copy"):
                raise ValueError(f"line {index + 1}: unknown tutorial step {step.kind!r}")
            if step.kind == "copy":
                if len(args) != 2:
                    raise ValueError(f"line {index + 1}: copy takes SRC and DEST")
                steps.append(step)
            else:
                pending = step
            index += 1
            continue
        if FENCE.match(line):
            close = next((k for k in range(index + 1, len(lines)) if lines[k].rstrip() == "```"),
                         None)
            if close is None:
                raise ValueError(f"line {index + 1}: a fenced block that never closes")
            if pending is not None:
                pending.start, pending.end = index + 1, close
                pending.body = lines[index + 1:close]
                if pending.kind == "run":
                    pending.commands = _commands(pending)
                steps.append(pending)
                pending = None
            index = close + 1
            continue
        if pending is not None and line.strip():
            raise ValueError(f"line {pending.line}: a tutorial marker must come right before "
                             "its fenced block")
        index += 1
    if pending is not None:
        raise ValueError(f"line {pending.line}: a tutorial marker without its block")
    return steps


def _commands(step: Step) -> list[Command]:
    commands: list[Command] = []
    body, k = step.body, 0
    if body and not body[0].startswith("$ "):
        raise ValueError(f"line {step.line}: a run block must start with a `$ ` command")
    while k < len(body):
        line = body[k]
        if line.startswith("$ "):
            text, taken = line[2:], 1
            while not _complete(text) and k + taken < len(body):
                text += "\n" + body[k + taken]
                taken += 1
            number = len(commands) + 1
            keep = step.options.get(f"keep{number}",
                                    step.options.get("keep") if number == 1 else None)
            commands.append(Command(text, [], keep, taken))
            k += taken
        else:
            commands[-1].shown.append(line)
            k += 1
    return commands


def _complete(command: str) -> bool:
    try:
        shlex.split(command)
    except ValueError:  # "No closing quotation"
        return False
    return not command.endswith("\\")


# ---- trimming --------------------------------------------------------------------------------


def keep(lines: list[str], spec: str | None) -> list[str]:
    """The lines ``spec`` keeps (see the module docstring), with ``...`` for each gap."""
    if not spec:
        return list(lines)
    chosen: set[int] = set()
    n = len(lines)
    for item in (part.strip() for part in spec.split(",")):
        if not item:
            continue
        if item.startswith("/"):
            pattern, _, after = item[1:].rpartition("/")
            extra = int(after[1:]) if after.startswith("+") else 0
            hit = next((i for i, line in enumerate(lines) if re.search(pattern, line)), None)
            if hit is not None:
                chosen.update(range(hit, min(n, hit + extra + 1)))
        elif item.startswith("-"):
            chosen.update(range(max(0, n - int(item[1:])), n))
        elif "-" in item:
            first, _, last = item.partition("-")
            chosen.update(range(int(first) - 1, min(n, int(last) if last else n)))
        else:
            chosen.add(int(item) - 1)
    out, previous = [], -1
    for i in sorted(c for c in chosen if 0 <= c < n):
        if i != previous + 1:
            out.append(GAP)
        out.append(lines[i])
        previous = i
    if previous != n - 1:
        out.append(GAP)
    return out


def clean(output: str) -> list[str]:
    """Printed text as the tutorial shows it: no colour codes, no progress bars (what a
    carriage return overwrote), no trailing blanks."""
    lines = []
    for raw in ANSI.sub("", output).split("\n"):
        if "\r" in raw:
            raw = raw.rsplit("\r", 1)[1]
            if not raw.strip():
                continue
        lines.append(raw.rstrip())
    while lines and not lines[-1]:
        lines.pop()
    return lines


# ---- running -------------------------------------------------------------------------------


class Session:
    """A scratch folder in which commands run one after the other, as in one shell."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.status = 0
        bin_dir = str(Path(sys.executable).parent)
        self.env = dict(os.environ, PATH=bin_dir + os.pathsep + os.environ.get("PATH", ""),
                        PYTHONUNBUFFERED="1", NO_COLOR="1")

    def command(self, text: str) -> str:
        """Run one command; returns what it printed. Sets :attr:`status`."""
        words = _simple(text)
        if words and words[0] == "inspectlang":
            output, self.status = self._here(lambda: _main(words[1:]))
        elif words and words[:2] == ["python", "-c"] and len(words) == 3:
            output, self.status = self._here(lambda: _python(words[2], "<string>"))
        else:
            done = subprocess.run(["bash", "-c", f"(exit {self.status}); {text}"],
                                  cwd=self.folder, env=self.env, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, check=False)
            output, self.status = done.stdout, done.returncode
        return output

    def python(self, source: str) -> str:
        """Run a Python block of the tutorial in its folder; returns what it printed."""
        output, self.status = self._here(lambda: _python(source, "<tutorial>"))
        return output

    def write(self, name: str, text: str) -> None:
        """Write a file the tutorial creates (its folders too)."""
        path = self.folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")

    def _here(self, call: Callable[[], int]) -> tuple[str, int]:
        buffer = io.StringIO()
        old = os.getcwd()
        os.chdir(self.folder)
        try:
            with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
                status = call()
        finally:
            os.chdir(old)
        return buffer.getvalue(), status


def _simple(text: str) -> list[str] | None:
    """The words of a command the shell would pass on unchanged, or None (pipes, ``;``,
    redirections, variables, globs: bash runs those)."""
    if "\n" in text and not text.startswith("python -c"):
        return None
    try:
        lexer = shlex.shlex(text, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        words = list(lexer)
    except ValueError:
        return None
    if any(set(w) <= set(";&|<>()") for w in words):
        return None
    if re.search(r"[$`*?~]", text.split("-c", 1)[0] if text.startswith("python -c") else text):
        return None
    return words


def _main(argv: list[str]) -> int:
    from inspectlang.cli import main

    try:
        return main(argv)
    except SystemExit as stop:  # argparse
        return stop.code if isinstance(stop.code, int) else 1


def _python(source: str, name: str) -> int:
    try:
        exec(compile(source, name, "exec"), {"__name__": "__main__"})  # noqa: S102 - the tutorial's own code
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else 1
    except Exception:  # shown as python shows it
        traceback.print_exc()
        return 1
    return 0


# ---- one pass over the tutorial ----------------------------------------------------------------


@dataclass
class Outcome:
    """What one command (or Python block) printed, against what the tutorial shows."""

    step: Step
    command: Command | None  # None for a Python block's output
    shown: list[str]
    printed: list[str] | None  # None: not run
    seconds: float = 0.0

    @property
    def kept(self) -> list[str] | None:
        """The printed lines the page keeps (``keep=`` trims long outputs), or None."""
        spec = self.command.keep if self.command else self.step.options.get("keep")
        return None if self.printed is None else keep(self.printed, spec)


def execute(steps: list[Step], folder: Path, plan: Callable[[str], str | None] = lambda c: c,
            copy_to: Path | None = None, log=None) -> list[Outcome]:
    """Run the steps in ``folder``. ``plan(command)`` gives the command (or a Python block's
    source) to run in its place (e.g. at a smaller size), or None to skip it; ``copy_to`` is where ``copy`` steps copy to
    (None: they are skipped). Returns one outcome per command and per Python output."""
    session = Session(folder)
    outcomes: list[Outcome] = []
    pending: str | None = None
    for step in steps:
        if step.kind == "file":
            session.write(step.args[0], "\n".join(step.body) + "\n")
        elif step.kind == "copy":
            if copy_to is not None:
                target = copy_to / step.args[1]
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(folder / step.args[0], target)
        elif step.kind == "python":
            started = time.perf_counter()
            source = plan("\n".join(step.body) + "\n")
            pending = None if source is None else session.python(source)
            if log and pending is not None:
                log(f"python block at line {step.line}: {time.perf_counter() - started:.1f} s")
        elif step.kind == "output":
            outcomes.append(Outcome(step, None, step.body,
                                    None if pending is None else clean(pending)))
            pending = None
        elif step.kind == "run":
            for command in step.commands:
                instead = plan(command.text)
                if instead is None:
                    outcomes.append(Outcome(step, command, command.shown, None))
                    continue
                started = time.perf_counter()
                printed = clean(session.command(instead))
                seconds = time.perf_counter() - started
                outcomes.append(Outcome(step, command, command.shown, printed, seconds))
                if log:
                    log(f"{seconds:6.1f} s  $ {command.text.splitlines()[0]}")
    return outcomes


def render(text: str, outcomes: list[Outcome]) -> str:
    """The tutorial with every block's outputs replaced by the printed ones."""
    lines = text.split("\n")
    blocks: dict[int, list[str]] = {}
    steps: dict[int, Step] = {}
    for outcome in outcomes:
        step = outcome.step
        steps[step.start] = step
        new = blocks.setdefault(step.start, [])
        kept = outcome.shown if outcome.kept is None else outcome.kept
        if outcome.command is not None:
            new.extend(["$ " + outcome.command.text.split("\n")[0]]
                       + outcome.command.text.split("\n")[1:])
        new.extend(kept)
    for start in sorted(blocks, reverse=True):
        lines[start:steps[start].end] = blocks[start]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """`make docs`: run the tutorial's marked blocks and write their outputs into the page."""
    import argparse

    from inspectlang.fileio import write_atomic

    parser = argparse.ArgumentParser(prog="python -m inspectlang.cli._tutorial",
                                     description="Run the tutorial and write its outputs into it.")
    parser.add_argument("tutorial", nargs="?", default="docs/tutorial.md")
    parser.add_argument("--workdir", help="scratch folder to run in (kept; default: a temporary one)")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    path = Path(args.tutorial)
    text = path.read_text(encoding="utf-8")
    steps = parse(text)
    log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if args.workdir:
            folder = Path(args.workdir)
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
        else:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tutorial-")))
        outcomes = execute(steps, folder, copy_to=path.parent, log=log)
    write_atomic(path, render(text, outcomes))
    print(f"wrote {path} ({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
