"""`inspectlang check` (may every controller a program calls run?) and `inspectlang graph` (draw the library)."""

from __future__ import annotations

import sys
from pathlib import Path

from inspectlang.errors import MAX_SHOWN


def register(sub) -> None:
    """Add `inspectlang check` and `inspectlang graph` to the CLI's subcommands."""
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


def check_command(args) -> int:
    """Check the programs and print the report: text (capped per file) or one JSON object."""
    from inspectlang.checker import check_files

    report = check_files(args.files, args.library)
    for checked in report.files:
        if checked.problem:  # unreadable, or no library: reported on stderr
            print(checked.error, file=sys.stderr)
    if args.format == "json":
        import json

        json.dump(report.to_json(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for checked in report.files:
            for text in checked.text(args.max_errors, _MORE.format(checked.file)):
                sys.stdout.write(text + "\n")  # one write: a line-buffered pipe gets whole lines
        if not args.quiet:
            _summary(len(report.files), report.errors, report.warnings)
    return report.exit_code


def _summary(files: int, errors: int, warnings: int) -> None:
    from inspectlang.words import plural

    print(f"checked {plural(files, 'file')}: {plural(errors, 'error')}, "
          f"{plural(warnings, 'warning')}", file=sys.stderr)


def graph_command(args) -> int:
    """Draw the library's transition graph, with the program's moves when one is named."""
    from inspectlang.library import Library
    from inspectlang.plots.graph import plot_transition_graph

    from inspectlang.plots import check_picture_name

    check_picture_name(args.output, "-o", "graph")
    output = Path(args.output)
    library = Library.load(args.library)
    moves = name = None
    if args.program:
        from inspectlang.checker import classify_moves
        from inspectlang.language.files import read_program

        _, program = read_program(args.program)
        moves, name = classify_moves(program, library), program.filename
    plot_transition_graph(library, output, moves, name=name)
    print(f"wrote {output}", file=sys.stderr)
    return 0
