"""Progress bars that appear only where a person watches: on a terminal, and not under -q.

Every bar in inspectlang is made by :func:`bar`. It draws (on stderr) only
when the caller wants it, the command line did not say ``-q/--quiet``, and
stderr is a terminal: a log file or a pipe gets no carriage returns and no
cursor movements.
"""

from __future__ import annotations

import os
import sys

_quiet = False


def set_quiet(quiet: bool) -> None:
    """``-q/--quiet`` from the command line: no progress output at all."""
    global _quiet
    _quiet = bool(quiet)


def quiet() -> bool:
    """Whether ``-q/--quiet`` was given."""
    return _quiet


def showing(wanted: bool = True) -> bool:
    """Whether progress should be drawn now (for output that is not a tqdm bar)."""
    return wanted and not _quiet and _is_terminal(sys.stderr)


def bar(iterable=None, *, enabled: bool = True, **options):
    """A tqdm bar on stderr, disabled unless :func:`showing` (options go to tqdm)."""
    from tqdm import tqdm

    return tqdm(iterable, disable=not showing(enabled), **options)


def silence_other_bars() -> None:
    """Make tqdm bars that do not come from :func:`bar` respect the same rule (tqdm reads
    its defaults from TQDM_* variables; worker processes inherit them)."""
    if not showing():
        os.environ["TQDM_DISABLE"] = "1"


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # replaced or closed
        return False
