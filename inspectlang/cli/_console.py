"""Conventions every command shares: -q/--quiet, --color, line-buffered output when piped."""

from __future__ import annotations

import argparse
import os
import sys

COLOR_CHOICES = ("auto", "always", "never")


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` (no progress bars or progress messages), unless the command has one."""
    if "--quiet" in parser._option_string_actions:  # argparse has no public lookup
        return
    short = () if "-q" in parser._option_string_actions else ("-q",)
    parser.add_argument(*short, "--quiet", action="store_true",
                        help="no progress bars or progress messages (errors and results still print)")


def add_color(parser: argparse.ArgumentParser) -> None:
    """Add the ``--color auto|always|never`` option to ``parser``."""
    parser.add_argument("--color", choices=COLOR_CHOICES, default="auto",
                        help="colour the output: auto (on a terminal, unless NO_COLOR is set or "
                        "TERM=dumb), always or never")


def colour(choice: str, stream=None) -> bool:
    """Whether to colour ``stream`` (stdout by default) for ``--color choice``.

    ``always`` and ``never`` win; ``auto`` colours a terminal unless NO_COLOR is set
    (https://no-color.org) or TERM is ``dumb``.
    """
    if choice == "always":
        return True
    if choice == "never":
        return False
    if os.environ.get("NO_COLOR") or os.environ.get("TERM") == "dumb":
        return False
    stream = stream if stream is not None else sys.stdout
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def line_buffer_when_piped() -> None:
    """Flush stdout at every newline when it is a file or a pipe (`train > log` shows lines
    as they happen, not at the end)."""
    try:
        if not sys.stdout.isatty():
            sys.stdout.reconfigure(line_buffering=True)
    except (AttributeError, ValueError, OSError):  # replaced by a test, or closed
        pass


def leaf_parsers(parser: argparse.ArgumentParser):
    """Every parser that runs a command (has no subcommands of its own)."""
    children = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not children:
        yield parser
        return
    for action in children:
        for child in dict.fromkeys(action.choices.values()):  # aliases share a parser
            yield from leaf_parsers(child)
