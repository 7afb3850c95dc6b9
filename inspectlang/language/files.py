"""The program files a command works on: names as given, folders searched for *.insp, '-' for stdin."""

from __future__ import annotations

import os
from pathlib import Path

# folders never searched: tool and environment folders (hidden ones are skipped too)
SKIPPED = frozenset({"__pycache__", "node_modules", "site-packages", "venv", "__pypackages__"})
SUFFIX = ".insp"


def program_paths(names: list[str]) -> list[str]:
    """``names`` with every folder replaced by the .insp programs under it (in natural order,
    hidden and tool folders skipped). Anything else, '-', missing paths and folders with no
    programs included, is kept as given, for the command to read or report."""
    paths: list[str] = []
    for name in names:
        if name != "-" and Path(name).is_dir():
            # a folder without programs stays, so that the command reports it
            paths += _programs_under(Path(name)) or [name]
        else:
            paths.append(name)
    return list(dict.fromkeys(paths))  # a file named twice is processed once


def _programs_under(folder: Path) -> list[str]:
    from inspectlang.words import natural_key

    found = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = [d for d in dirs if not d.startswith(".") and d not in SKIPPED]
        found += [os.path.join(root, f) for f in files
                  if f.endswith(SUFFIX) and not f.startswith(".")]
    return sorted(found, key=lambda p: [natural_key(part) for part in Path(p).parts])


def read_program_source(name: str) -> bytes:
    """The bytes of the program ``name`` ('-': standard input); a folder (one with no
    programs in it, since the others were searched) or a missing file is a UsageError."""
    import sys

    from inspectlang.errors import UsageError
    from inspectlang.language.formatting import read_source

    if name == "-":
        return sys.stdin.buffer.read()
    if Path(name).is_dir():
        raise UsageError("no .insp programs in this folder", file=name,
                         hint="name .insp files, or a folder that holds some")
    return read_source(name)


def display_name(name: str) -> str:
    """How messages name a program: as given, or ``<stdin>`` for '-'."""
    return "<stdin>" if name == "-" else name


def read_program(name: str):
    """(text, Program) of the program ``name`` ('-': standard input), parsed under its display
    name; a missing file or a folder is a UsageError, bad text (or bad UTF-8) a ParseError."""
    from inspectlang.language.parser import parse

    data = read_program_source(name)  # a missing file or a folder is a UsageError naming it
    program = parse(data, filename=display_name(name))  # invalid UTF-8 is a ParseError at the bad byte
    return data.decode("utf-8"), program
