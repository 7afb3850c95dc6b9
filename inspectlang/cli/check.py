"""`inspectlang check` (may every controller a program calls run?) and `inspectlang graph` (draw the library)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from inspectlang.errors import ErrorGroup, InspectError, UsageError


def register(sub) -> None:
    parser = sub.add_parser(
        "check",
        help="check programs against a controller library before they run",
        description="Report every execute whose controller was not seen in the demonstrations, "
        "every unknown goal and unreachable code, with positions. Exit 0 when clean, 1 on any "
        "error, 2 on a usage or library problem.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE", help=".insp programs to check")
    parser.add_argument("--library", "-l", required=True, metavar="PATH",
                        help="library.toml, or the folder holding it")
    parser.add_argument("--format", choices=("text", "json"), default="text",
                        help="text: FILE:LINE:COL: severity: message lines (default); json: one object")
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
    graph.add_argument("-o", "--output", required=True, metavar="PNG", help="picture to write (.png)")
    graph.set_defaults(func=graph_command)


def _read_program(name: str):
    from inspectlang.language.formatting import read_source
    from inspectlang.language.parser import parse

    data = read_source(name)  # a missing file or a folder is a UsageError naming it
    program = parse(data, filename=name)  # invalid UTF-8 is a ParseError at the bad byte
    return data.decode("utf-8"), program


def _error_records(err: InspectError, file: str) -> list[dict]:
    errors = err.errors if isinstance(err, ErrorGroup) else [err]
    return [{"file": e.file or file, "severity": "error", "line": e.line, "column": e.column,
             "message": e.message, "hint": e.hint} for e in errors]


def check_command(args) -> int:
    from inspectlang.checker import ERROR, check
    from inspectlang.library import Library

    library = Library.load(args.library)
    records: list[dict] = []
    texts: list[str] = []
    for name in args.files:
        try:
            text, program = _read_program(name)
        except UsageError:
            raise
        except InspectError as err:
            if args.format == "text":
                texts.append(str(err))
            records += _error_records(err, name)
            continue
        for diagnostic in check(program, library):
            records.append({"file": name, **diagnostic.to_dict()})
            if args.format == "text":
                texts.append(diagnostic.format(name, text))
    errors = sum(r["severity"] == ERROR for r in records)
    warnings = len(records) - errors
    if args.format == "json":
        json.dump({"version": 1, "library": str(args.library), "files": list(args.files),
                   "errors": errors, "warnings": warnings, "diagnostics": records},
                  sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for text in texts:
            print(text)
        files = len(args.files)
        print(f"checked {files} file{'s' * (files != 1)}: {errors} error{'s' * (errors != 1)}, "
              f"{warnings} warning{'s' * (warnings != 1)}", file=sys.stderr)
    return 1 if errors else 0


def graph_command(args) -> int:
    from inspectlang.library import Library
    from inspectlang.plots.graph import plot_transition_graph

    output = Path(args.output)
    if output.suffix.lower() != ".png":
        raise UsageError("the picture must be a .png file", file=args.output,
                         hint="write the picture as -o graph.png")
    library = Library.load(args.library)
    program = None
    if args.program:
        _, program = _read_program(args.program)
    plot_transition_graph(library, output, program=program)
    print(f"wrote {output}", file=sys.stderr)
    return 0
