"""Small text helpers for messages: counted nouns and the natural order of goal names."""

from __future__ import annotations

import re

_RUNS = re.compile(r"(\d+)")


def plural(count: int, noun: str, many: str | None = None) -> str:
    """``"1 obstacle"``, ``"2 obstacles"``, ``"0 collisions"`` (``many``: an irregular plural)."""
    return f"{count} {noun if count == 1 else many or noun + 's'}"


def natural_key(name: str) -> tuple:
    """Sort key that orders digit runs by value: ``g2`` before ``g10``, ``1`` before ``1W``
    before ``2``; names that differ only in leading zeros still sort the same way every time."""
    key = []
    for i, run in enumerate(_RUNS.split(name)):
        if i % 2:
            key.append((0, int(run), run))
        elif run:
            key.append((1, 0, run))
    return tuple(key)
