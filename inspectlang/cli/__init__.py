"""The `inspectlang` command: argparse only; every command is a thin call into the API.

Each module in this package registers its subcommands with ``register(subparsers)``
and sets ``func`` on its parsers; ``func(args)`` returns the exit code. Modules
import heavy libraries inside their handlers so that start-up stays fast. Every command
gets ``-q/--quiet`` (no progress); stdout is line-buffered when piped.
"""

from __future__ import annotations

import importlib
import sys

from inspectlang.cli._argparse import argparse  # first, so that argparse skips gettext
from inspectlang import __version__, progress
from inspectlang.cli._console import add_quiet, leaf_parsers, line_buffer_when_piped
from inspectlang.errors import InspectError


# Help lists commands in pipeline order; modules not named here follow, alphabetically.
PIPELINE_ORDER = ("language", "induce", "check", "sim", "infer", "models", "control",
                  "explain", "evaluate", "tour")


# The module that registers each command, so that running one builds only its parser (building
# all of them is most of a short command's start-up). A test keeps this in step with the modules;
# a command missing here still works, through the full parser.
COMMAND_MODULES = {
    "fmt": "language", "expand": "language", "size": "language", "show": "language",
    "induce": "induce", "check": "check", "graph": "check", "rigs": "sim", "demo": "sim",
    "render": "sim", "teleop": "sim", "infer": "infer", "attribution": "infer",
    "library": "infer", "models": "models", "train": "control", "run": "control",
    "explain": "explain", "evaluate": "evaluate", "tour": "tour", "lsp": "lsp",
}


# Commands that read programs and print, or rewrite a program inside a ``with`` block: run as the
# process's own command line (``main()``: the console script, ``python -m inspectlang``), they end
# with ``gc.freeze()``. The objects made until then (Lark's, the AST classes', argparse's) are then
# left out of the garbage collection the interpreter runs over every object as it exits, which
# was about 10 ms of these commands' wall time; memory is returned to the system all the same,
# and nothing these commands leave needs a collection to be finalised (their files are closed).
FREEZE_AT_EXIT = frozenset({"fmt", "expand", "size", "show", "check"})


def _command_modules(only: tuple[str, ...] | None = None):
    if only is not None:
        names = list(only)
    else:
        import pkgutil  # only for the full parser: it costs start-up time

        names = [m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")]
    rank = {name: i for i, name in enumerate(PIPELINE_ORDER)}
    for name in sorted(names, key=lambda n: (rank.get(n, len(rank)), n)):
        yield importlib.import_module(f"{__name__}.{name}")


def _module_for(argv: list[str]) -> tuple[str, ...] | None:
    """The module of the command ``argv`` names, or None (build every command's parser)."""
    command = next((a for a in argv if not a.startswith("-")), None)
    module = COMMAND_MODULES.get(command)
    return (module,) if module else None


def build_parser(only: tuple[str, ...] | None = None) -> argparse.ArgumentParser:
    """The whole command line, or with ``only`` just the commands of those modules."""
    parser = argparse.ArgumentParser(
        prog="inspectlang",
        description="Learn an inspection route from demonstrations, write it as a "
        ".insp program, check it, and run it on the simulated rig.",
    )
    parser.add_argument("--version", action="version", version=f"inspectlang {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules(only):
        module.register(sub)
    for command in leaf_parsers(parser):
        add_quiet(command)
    return parser


TERMINATED_STATUS = 143  # 128 + SIGTERM, as a shell reports a process it ended
_terminated = False


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a job scheduler, a container stopping), taken as Ctrl-C is: what
    finished is kept and every worker process is stopped. Without it Python dies at once and
    a pool's workers run on, orphaned, to the end of their tasks."""


def stop_on_sigterm() -> None:
    """Raise :class:`Terminated` in the main thread on SIGTERM (once: a second one, during the
    clean-up, is ignored so the clean-up finishes)."""
    import signal

    def handler(signum, frame):
        global _terminated
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        _terminated = True
        raise Terminated

    signal.signal(signal.SIGTERM, handler)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``) and return the exit status; an
    InspectError is printed, Ctrl-C is 130. Run as the process's own (no ``argv``), SIGTERM
    stops it as Ctrl-C does, with status 143, and the short commands of FREEZE_AT_EXIT end
    by freezing the garbage collector's objects."""
    own_command_line = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_module_for(argv))
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return 2
    line_buffer_when_piped()
    if own_command_line:
        stop_on_sigterm()
    progress.set_quiet(getattr(args, "quiet", False))
    progress.silence_other_bars()
    try:
        status = int(args.func(args) or 0)
    except InspectError as err:
        print(err, file=sys.stderr)
        status = err.exit_code
    except Terminated:
        print("inspectlang: terminated", file=sys.stderr)
        return TERMINATED_STATUS
    except KeyboardInterrupt:
        print("inspectlang: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    if _terminated and status == 130:  # a command that kept what finished and said so
        status = TERMINATED_STATUS
    if own_command_line and args.command in FREEZE_AT_EXIT:
        import gc

        gc.freeze()
    return status
