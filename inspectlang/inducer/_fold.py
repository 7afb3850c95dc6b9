"""Long sequences: fold the largest tandem repeats into atomic tokens, then the exact DP on the rest.

Up to ``EXACT_LIMIT`` tokens the exact DP runs on the whole sequence. Above it,
:func:`fold` repeatedly takes the tandem repeat that removes the most tokens
(``(copies - 1) * period``; ties: the smaller period, then the earlier start),
solves its root recursively, and replaces the run by one ``repeat`` token; the
pieces left and right of the run are folded the same way. The folded sequence
then goes to the exact DP (or, when still too long, to the exact DP in chunks
of ``CHUNK`` tokens). The expansion is always identical; only the optimality of
the choice of runs is heuristic (measured in docs/bench/inducer.md).
"""

from __future__ import annotations

import numpy as np

from inspectlang.inducer._exact import Alphabet, Table
from inspectlang.language.ast import Repeat, Stmt

EXACT_LIMIT = 2500  # sequences up to this many tokens are solved exactly (about 1.5 s)
CHUNK = 1000  # chunk length for folded sequences that are still above EXACT_LIMIT
MIN_SAVING = 8  # a run is folded only when it removes at least this many tokens


def solve(ids: np.ndarray, alphabet: Alphabet, exact_limit: int = EXACT_LIMIT) -> tuple[list[Stmt], int, bool]:
    """The best block found for ``ids``: (statements, size, exact?)."""
    if len(ids) <= exact_limit:
        table = Table(ids, alphabet)
        return table.block(), table.cost(), True
    folded = fold(ids, alphabet, exact_limit)
    stmts, cost = _solve_chunks(folded, alphabet, exact_limit)
    return stmts, cost, False


def _solve_chunks(ids: np.ndarray, alphabet: Alphabet, exact_limit: int) -> tuple[list[Stmt], int]:
    step = len(ids) if len(ids) <= exact_limit else min(CHUNK, exact_limit)
    stmts: list[Stmt] = []
    cost = 0
    for start in range(0, len(ids), step):
        table = Table(ids[start : start + step], alphabet)
        stmts.extend(table.block())
        cost += table.cost()
    return stmts, cost


def best_run(ids: np.ndarray, min_saving: int = MIN_SAVING) -> tuple[int, int, int] | None:
    """The tandem repeat (start, period, copies) that removes the most tokens, or None."""
    n = len(ids)
    best, best_score = None, min_saving - 1
    for period in range(1, n // 2 + 1):
        if n - period <= best_score:
            break  # no run of this or a longer period can remove more than n - period tokens
        same = ids[: n - period] == ids[period:]
        if not same.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([0], same.view(np.int8), [0]))))
        starts, ends = edges[::2], edges[1::2]
        copies = (ends - starts + period) // period
        score = (copies - 1) * period
        j = int(np.argmax(score))
        if score[j] > best_score:
            best, best_score = (int(starts[j]), period, int(copies[j])), int(score[j])
    return best


def fold(ids: np.ndarray, alphabet: Alphabet, window: int) -> np.ndarray:
    """``ids`` with its largest tandem repeats replaced by ``repeat`` tokens until pieces fit ``window``."""
    if len(ids) <= window:
        return ids
    run = best_run(ids)
    if run is None:
        return ids
    start, period, copies = run
    root = ids[start : start + period]
    body, body_cost, _ = solve(root, alphabet, window)
    key = ("repeat", copies, tuple(root.tolist()))
    token = alphabet.token(key, Repeat(copies, body), 2 + body_cost)
    left = fold(ids[:start], alphabet, window)
    right = fold(ids[start + copies * period :], alphabet, window)
    return np.concatenate([left, np.array([token], dtype=ids.dtype), right])
