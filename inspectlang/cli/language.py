"""`inspectlang fmt | expand | size | show`: format, dry-run, measure and print .insp programs."""

from __future__ import annotations

import sys

from inspectlang.cli._console import add_color, colour
from inspectlang.errors import ExpansionError, InspectError, escape_controls, split_lines


def register(sub) -> None:
    """Add `fmt`, `expand`, `size` and `show` to the CLI's subcommands."""
    fmt = sub.add_parser(
        "fmt", help="rewrite .insp programs in the canonical format",
        description="Rewrite each program in the canonical format (atomically; a file that does "
        "not parse is reported and left untouched, and the others are still formatted). Folders "
        "are searched for *.insp. --diff prints what would change instead; --check also exits 1 "
        "when anything would. Exit 0 when all is canonical, 1 when a program would change or "
        "does not parse, 2 when a file cannot be read.")
    fmt.add_argument("files", nargs="+", metavar="PATH",
                     help=".insp programs or folders ('-': standard input to standard output)")
    fmt.add_argument("--check", action="store_true",
                     help="write nothing; print a diff for each program that is not canonical "
                     "and exit 1")
    fmt.add_argument("--diff", action="store_true",
                     help="write nothing; print a diff for each program that is not canonical "
                     "(exit 0 unless --check)")
    add_color(fmt)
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
                          description="Print the size of the program in FILE (docs/language.md, Size).")
    size.add_argument("file", metavar="FILE", help="an .insp program")
    size.set_defaults(func=size_command)

    show = sub.add_parser("show", help="print a program with syntax highlighting",
                          description="Print FILE highlighted (plain text when output is not a "
                          "terminal, unless --color always).")
    show.add_argument("file", metavar="FILE", help="an .insp program")
    add_color(show)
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
    """Format every program named or found; the worst exit code wins."""
    from inspectlang.language.files import program_paths

    show_diff = args.check or args.diff
    status = changed = failed = 0
    paths = program_paths(args.files)
    for name in paths:
        try:
            result = _format_one(name, show_diff)
        except InspectError as err:
            print(err, file=sys.stderr)
            status = max(status, err.exit_code)
            failed += 1
            continue
        if result is None:
            continue
        changed += 1
        if show_diff:
            sys.stdout.write(_coloured_diff(_terminal_safe(result.diff), args.color))
            if args.check:
                print(f"{result.path}: not in canonical format", file=sys.stderr)
        elif not args.quiet:
            print(f"reformatted {result.path}", file=sys.stderr)
    if not args.quiet:
        _fmt_summary(len(paths), changed, failed, args)
    return max(status, 1 if args.check and changed else 0)


def _format_one(name: str, diff_only: bool):
    """The FormatResult of one program, or None when it was already canonical."""
    from pathlib import Path

    from inspectlang.language.files import read_program_source
    from inspectlang.language.formatting import format_file

    if name == "-":
        return _format_stdin(diff_only)
    if Path(name).is_dir():
        read_program_source(name)  # raises: a folder with no programs in it
    result = format_file(name, check=diff_only)
    return result if result.changed else None


def _fmt_summary(files: int, changed: int, failed: int, args) -> None:
    """``2 programs reformatted, 5 left unchanged, 1 failed`` on stderr."""
    from inspectlang.words import plural

    if not files:
        print("no .insp programs found: nothing to format", file=sys.stderr)
        return
    verb = "would be reformatted" if args.check or args.diff else "reformatted"
    text = f"{plural(changed, 'program')} {verb}, {files - changed - failed} left unchanged"
    print(text + (f", {failed} failed" if failed else ""), file=sys.stderr)


def _format_stdin(diff_only: bool):
    """Format standard input to standard output; with ``diff_only`` return its diff instead.
    None when nothing is to be shown as a change."""
    from inspectlang.language.formatting import FormatResult, canonical, unified_diff

    data = sys.stdin.buffer.read()
    new = canonical(data, "<stdin>")
    if not diff_only:
        sys.stdout.write(new)
        return None
    old = data.decode("utf-8")  # canonical() parsed it, so it is valid UTF-8
    if old == new:
        return None
    return FormatResult("<stdin>", True, unified_diff(old, new, "<stdin>"))


def _terminal_safe(diff: str) -> str:
    """On a terminal, control characters from comments (ESC, BEL) show as U+FFFD, as in
    `show`; piped, the diff stays byte for byte what `patch` needs."""
    return escape_controls(diff, keep="\t\n\r") if sys.stdout.isatty() else diff


def _coloured_diff(diff: str, choice: str) -> str:
    """``diff`` with removed lines red, added green and hunk headers cyan, when colour is on."""
    if not colour(choice):
        return diff
    styles = (("+++", "\033[1m"), ("---", "\033[1m"), ("@@", "\033[36m"), ("+", "\033[32m"),
              ("-", "\033[31m"))
    out = []
    for line in diff.splitlines(keepends=True):
        style = next((code for prefix, code in styles if line.startswith(prefix)), None)
        out.append(line if style is None else f"{style}{line.rstrip(chr(10))}\033[0m\n")
    return "".join(out)


def expand_command(args) -> int:
    """Print the goals the program's dry run executes, in order."""
    from inspectlang.language.expand import expand
    from inspectlang.language.formatting import load_program

    program = load_program(args.file)
    # Without a library, expand()'s defaults: 1 s per execute, from the library's ORIGIN (the
    # library module, with tomllib, is imported only for --library: it costs start-up time).
    run = {}
    if args.library:
        from inspectlang.library import Library

        library = Library.load(args.library)
        run = {"durations": library.durations(), "start": library.start}
    try:
        goals = expand(program, limit=args.limit, **run)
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
        lines = split_lines(read_source(path).decode("utf-8", errors="replace"))
        if err.line <= len(lines):
            err.source_line = lines[err.line - 1]
    return err


def size_command(args) -> int:
    """Print the program's size (what the inducer minimises)."""
    from inspectlang.language.formatting import load_program
    from inspectlang.language.size import size

    print(size(load_program(args.file)))
    return 0


def show_command(args) -> int:
    """Print the program with syntax colours."""
    from inspectlang.language.formatting import load_program, read_source

    load_program(args.file)  # a program that does not parse is reported, not coloured
    text = read_source(args.file).decode("utf-8").removeprefix("\ufeff")
    # A comment may hold ESC or BEL: shown raw they would drive the terminal. Lines end as
    # the parser reads them (a lone CR too); control characters show as U+FFFD.
    text = escape_controls("\n".join(split_lines(text)))
    if colour(args.color):
        from inspectlang.language.highlight import highlight_terminal

        text = highlight_terminal(text)
    sys.stdout.write(text)
    return 0
