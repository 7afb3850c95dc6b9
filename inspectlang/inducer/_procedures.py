"""Procedures: factor repeated pieces of a sequence into ``def`` blocks when that lowers the size.

Grammar compression in the spirit of Sequitur, but scored by the size (docs/language.md, Size)
rather than by rule count. Each round lists the pieces (2 to ``MAX_PIECE``
tokens) that occur at least twice without overlapping and not only back to
back (that is a repeat's job), ranks them by the flat saving
``(g - 1) * flat - k - 2`` for k occurrences in g separate groups, and scores the best
``CANDIDATES`` of them exactly: the DP size of the sequence with every
occurrence replaced by a call (an atomic token of size 1), plus ``2 +`` the DP
size of the body, plus the procedures already made. The best strict
improvement is kept and the next round runs on the new sequence (so a later
procedure may call an earlier one); it stops when nothing lowers the size.
"""

from __future__ import annotations

import numpy as np

from inspectlang.inducer._exact import Alphabet
from inspectlang.inducer._fold import EXACT_LIMIT, fold, solve
from inspectlang.language.ast import Call, Def, Stmt

MAX_PIECE = 64
CANDIDATES = 8
MAX_PROCEDURES = 26


def factor(ids: np.ndarray, alphabet: Alphabet) -> tuple[list[Stmt], int, bool]:
    """(statements with any ``def`` blocks first, total size, exact?) for ``ids``."""
    main, main_cost, exact = solve(ids, alphabet)
    current = fold(ids, alphabet, EXACT_LIMIT) if len(ids) > EXACT_LIMIT else ids
    procedures: list[tuple[Def, int]] = []  # (definition, its size), callees first
    while len(procedures) < MAX_PROCEDURES:
        defined = sum(cost for _, cost in procedures)
        best = None
        name = f"proc{len(procedures) + 1}"
        for piece in candidate_pieces(current, alphabet):
            body, body_cost, _ = solve(piece, alphabet)
            call = alphabet.token(("call", name, tuple(piece.tolist())), Call(name), 1)
            replaced = replace_occurrences(current, piece, call)
            stmts, cost, _ = solve(replaced, alphabet)
            total = cost + defined + 2 + body_cost
            if total < main_cost + defined and (best is None or total < best[0]):
                best = (total, Def(name, body), 2 + body_cost, replaced, stmts, cost)
        if best is None:
            break
        _, definition, def_cost, current, main, main_cost = best
        procedures.append((definition, def_cost))
    stmts = [definition for definition, _ in procedures] + list(main)
    return stmts, main_cost + sum(cost for _, cost in procedures), exact and not procedures


def candidate_pieces(ids: np.ndarray, alphabet: Alphabet) -> list[np.ndarray]:
    """The pieces worth scoring: repeated without overlap, highest flat saving first."""
    weights = np.asarray(alphabet.weights, dtype=np.int64)[ids]
    seq = ids.tolist()
    n = len(seq)
    scored = []
    for length in range(2, min(MAX_PIECE, n // 2) + 1):
        starts: dict[tuple, list[int]] = {}
        for i in range(n - length + 1):
            starts.setdefault(tuple(seq[i : i + length]), []).append(i)
        for piece, where in starts.items():
            count, groups = _non_overlapping(where, length)
            if groups < 2:
                continue
            flat = int(weights[where[0] : where[0] + length].sum())
            # back-to-back copies are a repeat's job: a group of them is one call site
            saving = (groups - 1) * flat - count - 2
            if saving > 0:
                scored.append((-saving, -length, where[0], piece))
    scored.sort()
    return [np.asarray(piece, dtype=ids.dtype) for *_, piece in scored[:CANDIDATES]]


def _non_overlapping(starts: list[int], length: int) -> tuple[int, int]:
    """(occurrences taken left to right without overlap, groups of back-to-back ones)."""
    count, groups, free = 0, 0, -1
    for start in starts:
        if start >= free:
            count += 1
            groups += start != free
            free = start + length
    return count, groups


def replace_occurrences(ids: np.ndarray, piece: np.ndarray, token: int) -> np.ndarray:
    """``ids`` with each non-overlapping occurrence of ``piece`` (left to right) replaced by ``token``."""
    seq, target, length = ids.tolist(), piece.tolist(), len(piece)
    out, i = [], 0
    while i < len(seq):
        if seq[i : i + length] == target:
            out.append(token)
            i += length
        else:
            out.append(seq[i])
            i += 1
    return np.asarray(out, dtype=ids.dtype)
