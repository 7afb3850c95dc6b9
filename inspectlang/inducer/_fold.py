"""Long sequences: fold the largest tandem repeats into atomic tokens, then the exact DP on the rest.

Up to ``EXACT_LIMIT`` tokens the exact DP runs on the whole sequence. Above it,
:func:`fold` repeatedly takes the tandem repeat that removes the most tokens
(``(copies - 1) * period``; ties: the smaller period, then the earlier start),
solves its root recursively (trying up to ``MAX_ROTATIONS`` alignments where
the run extends past its whole copies: a goal before the loop that happens to
equal the root's last goal must not rotate the root), and replaces the run by
one ``repeat`` token; the
pieces left and right of the run are folded the same way, down to pieces of
``window`` tokens; while the folded whole is still above ``EXACT_LIMIT`` the
window halves (down to ``MIN_WINDOW``) and the folded sequence is folded again.
It then goes to the exact DP (or, when still too long, to the exact DP in
chunks of ``EXACT_LIMIT`` tokens). The expansion is always identical; only the optimality of
the choice of runs is heuristic (measured in docs/bench/inducer.md).
"""

from __future__ import annotations

import numpy as np

from inspectlang.inducer._exact import Alphabet, Table
from inspectlang.language.ast import Repeat, Stmt

EXACT_LIMIT = 1500  # sequences up to this many tokens are solved exactly (worst case ~1 s)
MIN_WINDOW = 64  # the finest piece length that folding goes down to
MAX_ROTATIONS = 8  # root alignments tried within a run's slack
MIN_SAVING = 8  # a run is folded only when it removes at least this many tokens
SAVING_SHARE = 64  # ... and at least 1/64 of the piece: small runs are left to the exact DP


def solve(ids: np.ndarray, alphabet: Alphabet, exact_limit: int = EXACT_LIMIT) -> tuple[list[Stmt], int, bool]:
    """The best block found for ``ids``: (statements, size, exact?)."""
    if len(ids) <= exact_limit:
        table = Table(ids, alphabet)
        return table.block(), table.cost(), True
    folded, window = fold(ids, alphabet, exact_limit), exact_limit
    # pieces below the window stay unfolded; while the whole is still too long, fold finer
    while len(folded) > exact_limit and window > MIN_WINDOW:
        window //= 2
        refolded = fold(folded, alphabet, window)
        if len(refolded) == len(folded):
            break
        folded = refolded
    stmts, cost = _solve_chunks(folded, alphabet, exact_limit)
    return stmts, cost, False


def _solve_chunks(ids: np.ndarray, alphabet: Alphabet, exact_limit: int) -> tuple[list[Stmt], int]:
    step = exact_limit
    stmts: list[Stmt] = []
    cost = 0
    for start in range(0, len(ids), step):
        table = Table(ids[start : start + step], alphabet)
        stmts.extend(table.block())
        cost += table.cost()
    return stmts, cost


def best_run(ids: np.ndarray, min_saving: int = MIN_SAVING) -> tuple[int, int, int, int] | None:
    """The tandem repeat (start, period, copies, run length) that removes the most tokens, or None.

    The run length is how far the period holds from ``start``; it may exceed
    ``copies * period`` by less than a period, which leaves room to rotate the root.
    """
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
            length = int(ends[j] - starts[j] + period)
            best, best_score = (int(starts[j]), period, int(copies[j]), length), int(score[j])
    return best


def _best_rotation(ids, alphabet, window, start, period, slack):
    """The root alignment (shifted by up to ``slack`` within the run) with the smallest body."""
    best = None
    for shift in range(min(slack, MAX_ROTATIONS - 1) + 1):
        body, cost, _ = solve(ids[start + shift : start + shift + period], alphabet, window)
        if best is None or cost < best[2]:
            best = (start + shift, body, cost)
    return best


def fold(ids: np.ndarray, alphabet: Alphabet, window: int) -> np.ndarray:
    """``ids`` with its largest tandem repeats replaced by ``repeat`` tokens until pieces fit ``window``."""
    if len(ids) <= window:
        return ids
    run = best_run(ids, max(MIN_SAVING, len(ids) // SAVING_SHARE))
    if run is None:
        return ids
    start, period, copies, length = run
    start, body, body_cost = _best_rotation(ids, alphabet, window, start, period,
                                            length - copies * period)
    root = ids[start : start + period]
    key = ("repeat", copies, tuple(root.tolist()))
    token = alphabet.token(key, Repeat(copies, body), 2 + body_cost)
    left = fold(ids[:start], alphabet, window)
    right = fold(ids[start + copies * period :], alphabet, window)
    return np.concatenate([left, np.array([token], dtype=ids.dtype), right])
