"""Renders docs/cli.md from the argparse definitions (`make docs`; CI checks it is current)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

WIDTH = "100"  # fixed so the reference does not depend on the terminal it was made in


def _subparsers(parser: argparse.ArgumentParser):
    for action in parser._actions:  # argparse exposes no public walk over subcommands
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _sections(parser: argparse.ArgumentParser, prefix: str):
    for name, child in _subparsers(parser):
        command = f"{prefix} {name}"
        yield command, child
        yield from _sections(child, command)


def render() -> str:
    """The CLI reference as markdown: the help of every command, at a fixed width."""
    from inspectlang.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        parser = build_parser()
        parts = [
            "# CLI reference\n",
            "Generated from the argparse definitions by `make docs`; a test checks it is current.\n",
            "```text\n" + parser.format_help() + "```\n",
        ]
        for command, child in _sections(parser, "inspectlang"):
            parts.append(f"## `{command}`\n")
            parts.append("```text\n" + child.format_help() + "```\n")
        return "\n".join(parts)
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def main(argv: list[str]) -> int:
    """Write the CLI reference to ``argv[0]`` (default docs/cli.md)."""
    target = Path(argv[0]) if argv else Path("docs/cli.md")
    from inspectlang.fileio import write_atomic

    write_atomic(target, render())
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
