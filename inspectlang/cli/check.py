"""`inspectlang check` (may every controller a program calls run?) and `inspectlang graph` (draw the library)."""

from __future__ import annotations

import sys
from pathlib import Path

from inspectlang.errors import (
    MAX_SHOWN, ErrorGroup, InspectError, UsageError, capped_line, split_lines,
)


def register(sub) -> None:
    parser = sub.add_parser(
        "check",
        help="check programs against a controller library before they run",
        description="Report every execute whose controller was not seen in the demonstrations, "
        "every unknown goal and unreachable code, with positions. Folders are searched for "
        "*.insp; a file that cannot be read is reported and the others are still checked. "
        "Exit 0 when clean, 1 on any error, 2 on a usage or library problem (the worst wins).",
    )
    parser.add_argument("files", nargs="+", metavar="PATH",
                        help=".insp programs or folders ('-': the program on standard input)")
    parser.add_argument("--library", "-l", metavar="PATH",
                        help="library.toml, or the folder holding it (default: for each program, "
                        "the nearest library.toml in its folder or a folder above)")
    parser.add_argument("--format", choices=("text", "json"), default="text",
                        help="text: FILE:LINE:COL: severity: message lines (default); json: one object")
    parser.add_argument("--max-errors", type=_count, default=MAX_SHOWN, metavar="N",
                        help=f"print at most N diagnostics per file, then how many more "
                        f"(default {MAX_SHOWN}; 0: all; --format json always lists all)")
    parser.set_defaults(func=check_command)

    graph = sub.add_parser(
        "graph",
        help="draw a library's transition graph on the deck, optionally with a program's moves",
        description="Goals at their positions and an arrow per controller; with PROGRAM, its moves "
        "overlaid: the dry run's main sequence green, moves taken only under a condition yellow, "
        "moves the library lacks red.",
    )
    graph.add_argument("program", nargs="?", metavar="PROGRAM", help="an .insp program to overlay")
    graph.add_argument("--library", "-l", required=True, metavar="PATH",
                       help="library.toml, or the folder holding it")
    graph.add_argument("-o", "--output", required=True, metavar="OUT.png",
                       help="picture to write: PNG, SVG or PDF, as its extension says")
    graph.set_defaults(func=graph_command)


_MORE = "in {}; --max-errors 0 lists them all"


def _count(text: str) -> int:
    import argparse

    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, not {text!r}")
    return int(text)


def _read_program(name: str):
    from inspectlang.cli._files import read_program_source
    from inspectlang.language.parser import parse

    data = read_program_source(name)  # a missing file or a folder is a UsageError naming it
    name = display_name(name)
    program = parse(data, filename=name)  # invalid UTF-8 is a ParseError at the bad byte
    return data.decode("utf-8"), program


def display_name(name: str) -> str:
    return "<stdin>" if name == "-" else name


class _Libraries:
    """The library for each program: --library for all, else the nearest library.toml."""

    def __init__(self, given: str | None):
        from inspectlang.library import Library

        self.given = given
        self.shared = Library.load(given) if given else None  # a broken one stops at once
        self.loaded: dict = {}
        self.paths: dict[str, str | None] = {}  # program -> its library, for --format json

    def for_program(self, name: str):
        from inspectlang.library import Library, nearest_library

        if self.shared is not None:
            self.paths[display_name(name)] = self.given
            return self.shared
        folder = Path.cwd() if name == "-" else Path(name).resolve().parent
        path = nearest_library(folder)
        self.paths[display_name(name)] = str(path) if path else None
        if path is None:
            raise UsageError("no library.toml in this program's folder or any folder above",
                             file=display_name(name),
                             hint="pass --library PATH, or put a library.toml beside the programs")
        if path not in self.loaded:
            try:
                self.loaded[path] = Library.load(path)
            except InspectError as err:  # kept, so that each program it checks says so
                self.loaded[path] = err
        found = self.loaded[path]
        if isinstance(found, InspectError):
            raise found
        return found


def _error_records(err: InspectError, file: str) -> list[dict]:
    errors = err.errors if isinstance(err, ErrorGroup) else [err]
    return [{"file": e.file or file, "severity": "error", "line": e.line, "column": e.column,
             "message": e.message, "hint": e.hint} for e in errors]


def check_command(args) -> int:
    from inspectlang.checker import ERROR, check
    from inspectlang.cli._files import program_paths

    libraries = _Libraries(args.library)
    records: list[dict] = []
    texts: list[str] = []
    paths = program_paths(args.files)
    worst = 0  # the exit code of the worst problem that is not a finding (2: unreadable)
    for name in paths:
        try:
            text, program = _read_program(name)
            library = libraries.for_program(name)
        except InspectError as err:
            if err.exit_code != 1:  # unreadable, or no library: reported now, on stderr
                print(err, file=sys.stderr)
                worst = max(worst, err.exit_code)
                records += _error_records(err, display_name(name))
                continue
            name = display_name(name)
            found = _error_records(err, name)
            if args.format == "text":
                texts.append(err.format(args.max_errors, _MORE.format(name))
                             if isinstance(err, ErrorGroup) else str(err))
            records += found
            continue
        name = display_name(name)
        diagnostics = check(program, library)
        records += [{"file": name, **d.to_dict()} for d in diagnostics]
        if args.format == "text":
            lines = split_lines(text)  # once per file: each diagnostic quotes one line
            shown = diagnostics[:args.max_errors] if args.max_errors else diagnostics
            texts += [d.format(name, lines) for d in shown]
            texts += capped_line(len(diagnostics), args.max_errors, _MORE.format(name))
    errors = sum(r["severity"] == ERROR for r in records)
    warnings = len(records) - errors
    if args.format == "json":
        import json

        json.dump({"version": 1, "library": args.library, "libraries": libraries.paths,
                   "files": [display_name(p) for p in paths],
                   "errors": errors, "warnings": warnings, "diagnostics": records},
                  sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for text in texts:
            sys.stdout.write(text + "\n")  # one write: a line-buffered pipe gets whole lines
        if not args.quiet:
            _summary(len(paths), errors, warnings)
    return max(worst, 1 if errors else 0)


def _summary(files: int, errors: int, warnings: int) -> None:
    from inspectlang.words import plural

    print(f"checked {plural(files, 'file')}: {plural(errors, 'error')}, "
          f"{plural(warnings, 'warning')}", file=sys.stderr)


def graph_command(args) -> int:
    from inspectlang.library import Library
    from inspectlang.plots.graph import plot_transition_graph

    from inspectlang.plots import check_picture_name

    check_picture_name(args.output, "-o", "graph")
    output = Path(args.output)
    library = Library.load(args.library)
    program = None
    if args.program:
        _, program = _read_program(args.program)
    plot_transition_graph(library, output, program=program)
    print(f"wrote {output}", file=sys.stderr)
    return 0
