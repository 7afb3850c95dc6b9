"""Dry-run expansion: the flat goal sequence a program executes, on a deterministic clock.

The clock starts at 0 and advances by one execute's duration at a time
(``durations[(from_goal, to_goal)]``, 1 s when absent), so ``timer()`` in an
``if`` is the clock value when the ``if`` is reached. Executes are counted as
they happen and the run stops with :class:`ExpansionError` once it would pass
``limit``, before any large list is built.
"""

from __future__ import annotations

from typing import Callable, Mapping

from inspectlang.errors import ErrorGroup, ExpansionError
from inspectlang.language.ast import If, Program
from inspectlang.language.semantic import validate
from inspectlang.language.walk import BreakSignal, Walker

DEFAULT_DURATION = 1.0


class InvalidProgramError(ErrorGroup, ExpansionError):
    """A program handed to ``expand`` that breaks a language rule (catchable as either base)."""


class _DryRun(Walker):
    def __init__(self, program: Program, durations, start: str, limit: int, decide):
        super().__init__(program)
        self.durations = durations or {}
        self.position = start
        self.time = 0.0
        self.limit = limit
        self.decide = decide
        self.goals: list[str] = []
        self.budget = limit  # executes (and, with `decide`, idle loop rounds) still allowed

    def execute(self, goal: str, node) -> None:
        """Go to ``goal`` on the library's clock (1 s for a transition without a duration) and
        record it; past the limit, ExpansionError."""
        if self.budget <= 0:
            self.over_limit(node)
        self.budget -= 1
        self.time += self.durations.get((self.position, goal), DEFAULT_DURATION)
        self.position = goal
        self.goals.append(goal)

    def over_limit(self, node):
        """Raise the ExpansionError for passing the limit, at ``node``."""
        pos = node.pos
        raise ExpansionError(
            f"expansion exceeds the limit of {self.limit:,} executes",
            line=pos.line if pos else None, column=pos.column if pos else None,
            hint="the program loops more than intended: lower a repeat count, "
                 "or pass a larger limit",
            label="limit",
        )

    def next_round(self, loop) -> bool:
        """Whether ``loop`` runs again; without ``decide`` a round that executed nothing ends it,
        since every later round is the same."""
        if loop.mark is not None and len(self.goals) == loop.mark:
            # A round that executed nothing left clock and position unchanged, so
            # without `decide` every later round is the same: skip them. With a
            # `decide` callback the rounds may differ; charge them to the budget.
            if self.decide is None:
                return False
            if self.budget <= 0:
                self.over_limit(loop.node)
            self.budget -= 1
        loop.mark = len(self.goals)
        return super().next_round(loop)

    def choose(self, node: If) -> bool:
        """``decide``'s branch for ``node`` when given, else its condition on the clock."""
        if self.decide is not None:
            return bool(self.decide(node, self.time))
        return self.holds(node.cond)


def expand(
    program: Program,
    durations: Mapping[tuple[str, str], float] | None = None,
    *,
    start: str = "origin",
    limit: int = 1_000_000,
    decide: Callable[[If, float], bool] | None = None,
) -> list[str]:
    """The goals ``program`` executes, in order, from ``start``.

    ``durations`` maps ``(from_goal, to_goal)`` to seconds (1 s when absent).
    ``decide(if_node, time)``, when given, replaces every ``if`` condition (the
    checker enumerates outcomes with it). Raises :class:`ExpansionError` past
    ``limit`` executes and :class:`InvalidProgramError` (an ``ExpansionError``
    and an ``ErrorGroup``) for a program that breaks a language rule.
    """
    errors = validate(program)
    if errors:
        raise InvalidProgramError(errors)
    run = _DryRun(program, durations, start, limit, decide)
    try:
        run.block(program.body)
    except BreakSignal:  # validate() rules this out; kept so a break can never escape
        pass
    return run.goals
