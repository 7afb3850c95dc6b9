"""An edit of an input goal sequence: a goal tolerant induction treats as noise.

Its own module so that the tolerant search (``_tolerant``) and the package that reports
its edits (``inducer``) both import it from below, with no cycle between them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Edit:
    """One goal of an input sequence treated as noise.

    ``position`` is a 0-based index into input sequence ``sequence``. For
    ``"delete"`` (a spurious goal) and ``"substitute"`` it is the goal's own
    index; for ``"insert"`` (a missed goal) the program executes ``expected``
    just before input goal ``position`` (``len(goals)``: at the end).
    """

    kind: str  # "insert" | "delete" | "substitute"
    position: int
    found: str | None  # the input's goal there (None for an insert)
    expected: str | None  # the goal the program executes instead (None for a delete)
    sequence: int = 0

    def describe(self) -> str:
        """The edit in words: ``goal 11 '9' spurious``, ``'2N' missing before goal 4``, ..."""
        where = f"goal {self.position + 1}"
        if self.kind == "insert":
            return f"{self.expected!r} missing before {where}"
        if self.kind == "delete":
            return f"{where} {self.found!r} spurious"
        return f"{where} {self.found!r} read as {self.expected!r}"
