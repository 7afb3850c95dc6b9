"""`inspectlang fmt | expand | size | show`: format, dry-run, measure and print .insp programs."""

from __future__ import annotations

import sys

from inspectlang.errors import ExpansionError, InspectError


def register(sub) -> None:
    fmt = sub.add_parser(
        "fmt", help="rewrite .insp programs in the canonical format",
        description="Rewrite each FILE in the canonical format (atomically; a file that does not "
        "parse is left untouched). With --check nothing is written: print a diff for each file "
        "that is not canonical and exit 1.")
    fmt.add_argument("files", nargs="+", metavar="FILE", help=".insp programs ('-': stdin to stdout)")
    fmt.add_argument("--check", action="store_true",
                     help="only report files that are not canonical (exit 1, with a diff)")
    fmt.set_defaults(func=fmt_command)

    expand = sub.add_parser(
        "expand", help="print the goal sequence a program executes (dry run)",
        description="Print the flat goal sequence, space separated on one line, with a dry-run "
        "clock of 1 s per execute (or the controllers' durations from --library).")
    expand.add_argument("file", metavar="FILE", help="an .insp program")
    expand.add_argument("--library", "-l", metavar="PATH",
                        help="library.toml (or its folder): its start and controller durations")
    expand.add_argument("--limit", type=_positive_int, default=1_000_000, metavar="N",
                        help="stop with an error past N executes (default 1000000)")
    expand.set_defaults(func=expand_command)

    size = sub.add_parser("size", help="print a program's size (the metric the inducer minimises)",
                          description="Print the size of the program in FILE (SPEC §2).")
    size.add_argument("file", metavar="FILE", help="an .insp program")
    size.set_defaults(func=size_command)

    show = sub.add_parser("show", help="print a program with syntax highlighting",
                          description="Print FILE highlighted (plain text when output is not a "
                          "terminal, unless --color always).")
    show.add_argument("file", metavar="FILE", help="an .insp program")
    show.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                      help="colour the output: auto (when a terminal), always or never")
    show.set_defaults(func=show_command)


def _positive_int(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, not {text!r}")
    return value


def fmt_command(args) -> int:
    from inspectlang.language.formatting import format_file

    status = 0
    for name in args.files:
        try:
            if name == "-":
                if _stdin_not_canonical(args.check):
                    status = 1
                continue
            result = format_file(name, check=args.check)
        except InspectError as err:
            if err.exit_code != 1:
                raise
            print(err, file=sys.stderr)
            status = 1
            continue
        if result.changed and args.check:
            sys.stdout.write(result.diff)
            print(f"{name}: not in canonical format", file=sys.stderr)
            status = 1
        elif result.changed:
            print(f"reformatted {name}", file=sys.stderr)
    return status


def _stdin_not_canonical(check: bool) -> bool:
    """Format standard input to standard output; with ``check`` print only a diff instead.
    True when ``check`` found the input not canonical."""
    from inspectlang.language.formatting import canonical, unified_diff

    data = sys.stdin.buffer.read()
    new = canonical(data, "<stdin>")
    if not check:
        sys.stdout.write(new)
        return False
    old = data.decode("utf-8")  # canonical() parsed it, so it is valid UTF-8
    if old == new:
        return False
    sys.stdout.write(unified_diff(old, new, "<stdin>"))
    print("<stdin>: not in canonical format", file=sys.stderr)
    return True


def expand_command(args) -> int:
    from inspectlang.language.expand import expand
    from inspectlang.language.formatting import load_program

    program = load_program(args.file)
    durations, start = None, "origin"
    if args.library:
        from inspectlang.library import Library

        library = Library.load(args.library)
        durations, start = library.durations(), library.start
    try:
        goals = expand(program, durations, start=start, limit=args.limit)
    except ExpansionError as err:
        raise _located(err, args.file) from None
    print(" ".join(goals))
    return 0


def _located(err: InspectError, path: str) -> InspectError:
    """``err`` naming ``path`` and showing its source line (the dry run knows only positions)."""
    from inspectlang.language.formatting import read_source

    if err.file is None:
        err.file = path
    if err.source_line is None and err.line is not None:
        lines = read_source(path).decode("utf-8", errors="replace").splitlines()
        if err.line <= len(lines):
            err.source_line = lines[err.line - 1]
    return err


def size_command(args) -> int:
    from inspectlang.language.formatting import load_program
    from inspectlang.language.size import size

    print(size(load_program(args.file)))
    return 0


def show_command(args) -> int:
    from inspectlang.language.formatting import load_program, read_source

    load_program(args.file)  # a program that does not parse is reported, not coloured
    text = read_source(args.file).decode("utf-8")
    colour = args.color == "always" or (args.color == "auto" and sys.stdout.isatty())
    if colour:
        from inspectlang.language.highlight import highlight_terminal

        text = highlight_terminal(text)
    sys.stdout.write(text)
    return 0
