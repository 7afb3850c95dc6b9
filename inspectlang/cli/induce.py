"""`inspectlang induce`: the smallest .insp program that executes a goal sequence."""

from __future__ import annotations

import sys

from inspectlang.errors import UsageError


def register(sub) -> None:
    """Add `inspectlang induce` to the CLI's subcommands."""
    parser = sub.add_parser(
        "induce",
        help="write the smallest program that executes a goal sequence",
        description="Induce the smallest .insp program (nested repeat and palindrome, by the "
        "size of docs/language.md) whose expansion is the given goal sequence. Several sequences (demonstrations "
        "of one task) give one program for all of them, or an error saying where they "
        "disagree.",
    )
    parser.add_argument(
        "--sequence", "-s", action="append", default=[], metavar="GOALS",
        help='goal labels separated by spaces or commas, e.g. "1 2 3 4 1"; repeat the '
        "option for several demonstrations of one task")
    parser.add_argument(
        "--goals-file", "-f", metavar="FILE",
        help="a text file with one goal sequence a line (blank and # lines skipped)")
    parser.add_argument(
        "--tolerance", "-k", type=_edits, default=0, metavar="K",
        help="treat up to K goals of each sequence as noise (inserted, deleted or "
        "substituted) when that gives a smaller program; the header lists them (default 0)")
    parser.add_argument(
        "--procedures", action="store_true",
        help="also factor repeated pieces into def blocks when that lowers the size")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the program to FILE (atomically) instead of stdout")
    parser.add_argument("demos", nargs="*", metavar="DEMO",
                        help="demonstration files (.npz): their goal sequences are inferred first "
                        "(as `inspectlang infer` does, with the shipped attribution network)")
    parser.set_defaults(func=handler)


def _edits(text: str) -> int:
    """An argparse type: a whole number of edits >= 0."""
    import argparse

    if not text.strip().isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, not {text!r}")
    return int(text)


def handler(args) -> int:
    """`inspectlang induce`: the smallest program for the goal sequences given, to stdout or
    ``--output``."""
    from inspectlang.inducer import induce_report, read_goals_file
    from inspectlang.language.printer import pretty

    # every sequence as a tuple of labels: a string of one label would read as a label
    sequences = [tuple(text.replace(",", " ").split()) for text in args.sequence]
    if args.goals_file is not None:
        sequences.extend(read_goals_file(args.goals_file))
    if args.demos:
        from inspectlang.inference.build import sequences_from_demos

        sequences.extend(tuple(s) for s in sequences_from_demos(args.demos, progress=False))
    if not args.sequence and args.goals_file is None and not args.demos:
        raise UsageError("induce needs goals: give --sequence \"1 2 3 ...\" or --goals-file FILE",
                         hint="for example: inspectlang induce --sequence \"1 2 3 2 1\"")
    goals = sequences[0] if len(sequences) == 1 else sequences
    report = induce_report(goals, tolerance=args.tolerance, procedures=args.procedures)
    text = pretty(report.program)
    if args.output:
        from inspectlang.fileio import write_atomic

        write_atomic(args.output, text)
        print(f"wrote {args.output}: size {report.size} (flat program {report.flat_size})",
              file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
