"""`inspectlang evaluate {inference,control,explain}`: ours vs the baseline against ground truth.

Each experiment lives in a private module ``inspectlang/cli/_eval_<name>.py`` that
defines ``register(subparsers)``; this module gathers them under one command.
"""

from __future__ import annotations

import importlib
import pkgutil

import inspectlang.cli as _cli_package

_PREFIX = "_eval_"


def register(sub) -> None:
    """Add `inspectlang evaluate`, with one experiment per ``cli/_eval_*.py`` module, to the CLI's
    subcommands."""
    parser = sub.add_parser(
        "evaluate",
        help="measure ours against the baseline on the simulator's ground truth",
        description="Experiments that turn the method's claims into figures.",
    )
    experiments = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    for info in sorted(pkgutil.iter_modules(_cli_package.__path__), key=lambda m: m.name):
        if info.name.startswith(_PREFIX):
            importlib.import_module(f"inspectlang.cli.{info.name}").register(experiments)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
