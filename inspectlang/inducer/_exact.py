"""Exact interval DP: the smallest block (SPEC §2 size) whose expansion is a token sequence.

A *token* is a goal label or an already-built statement (a folded ``repeat`` or
a procedure call) that the DP treats as one atomic, weighted symbol. Labels can
form palindromes; other tokens cannot. On a sequence of labels only, the result
is the exact optimum over programs of ``execute``, ``palindrome`` and nested
``repeat``.

The table is filled by interval length L, vectorised over every start i:

* ``C[L, i]`` — the cost of the best block for ``tokens[i:i+L]``;
* ``D[L, j]`` — the same numbers indexed by the interval's end (``D[L, i+L] == C[L, i]``),
  so that all splits of all intervals of length L are one numpy expression:
  ``min_k C[k, i] + D[L-k, i+L]`` is ``(C[1:L, :m] + D[L-1:0:-1, L:]).min(axis=0)``;
* ``S[L, i]`` / ``K[L, i]`` — the best *single statement* covering the interval and its kind.

Single statements: a palindrome when ``tokens[i:i+L]`` is an odd mirror of
labels (Manacher radii, O(n)); a repeat ``L/p`` times of the block of period p
for every divisor p of L that is a period (``R[p, i]``: how far
``tokens[x] == tokens[x+p]`` holds from x = i, one vector per p).

Tie-break (deterministic, documented in docs/inducer.md): reading a block left
to right, its first statement is chosen among those that reach the optimum by
kind — ``repeat`` before ``palindrome`` before a single token — then by the
longest span; a repeat takes the smallest period (the most rounds) among its
cheapest periods.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from inspectlang.language.ast import Execute, Palindrome, Repeat, Stmt

# statement kinds, in order of preference at equal cost
REPEAT, PALINDROME, SINGLE = 1, 2, 3


@dataclass(frozen=True)
class Alphabet:
    """What each token id stands for: its statement, its size as a statement, whether it is a label."""

    stmts: list
    weights: list
    is_label: list
    index: dict  # key -> id; a label's key is the label itself

    @classmethod
    def of_labels(cls, labels) -> "Alphabet":
        alphabet = cls([], [], [], {})
        for label in labels:
            alphabet.label(label)
        return alphabet

    def label(self, label: str) -> int:
        """The id of a goal label (added on first use)."""
        if label not in self.index:
            self._add(label, Execute(label), 2, True)
        return self.index[label]

    def token(self, key, stmt: Stmt, weight: int) -> int:
        """The id of an atomic statement token (interned by ``key``)."""
        if key not in self.index:
            self._add(key, stmt, weight, False)
        return self.index[key]

    def _add(self, key, stmt, weight, is_label) -> None:
        self.index[key] = len(self.stmts)
        self.stmts.append(stmt)
        self.weights.append(weight)
        self.is_label.append(is_label)

    def encode(self, labels) -> np.ndarray:
        return np.fromiter((self.label(g) for g in labels), dtype=np.int64, count=len(labels))


def odd_palindrome_radii(values: list[int]) -> np.ndarray:
    """Manacher: ``r[c]`` = largest r with ``values[c-r+1 : c+r]`` a palindrome."""
    n = len(values)
    radii = [0] * n
    left, right = 0, -1
    for c in range(n):
        k = 1 if c > right else min(radii[left + right - c], right - c + 1)
        while c - k >= 0 and c + k < n and values[c - k] == values[c + k]:
            k += 1
        radii[c] = k
        if c + k - 1 > right:
            left, right = c - k + 1, c + k - 1
    return np.asarray(radii, dtype=np.int64)


def period_runs(ids: np.ndarray, max_period: int) -> np.ndarray:
    """``R[p, x]``: how many consecutive positions from x satisfy ``ids[y] == ids[y + p]``."""
    n = len(ids)
    runs = np.zeros((max_period + 1, n + 1), dtype=np.int32)
    positions = np.arange(n)
    for p in range(1, max_period + 1):
        same = ids[: n - p] == ids[p:]
        # the first mismatch at or after each x, found by a reversed running minimum
        stops = np.where(same, n - p, positions[: n - p])
        next_stop = np.minimum.accumulate(stops[::-1])[::-1]
        runs[p, : n - p] = next_stop - positions[: n - p]
    return runs


@lru_cache(maxsize=None)
def _proper_divisors_table(n: int) -> tuple[tuple[int, ...], ...]:
    table: list[list[int]] = [[] for _ in range(n + 1)]
    for p in range(1, n // 2 + 1):
        for multiple in range(2 * p, n + 1, p):
            table[multiple].append(p)
    return tuple(tuple(d) for d in table)


def proper_divisors(length: int, n: int) -> tuple[int, ...]:
    """Divisors p < ``length`` of ``length``, ascending (``length <= n``)."""
    return _proper_divisors_table(_table_size(n))[length]


def _table_size(n: int) -> int:
    size = 64
    while size < n:
        size *= 2
    return size


class Table:
    """The filled DP for one token sequence: optimal costs of every interval and their programs."""

    def __init__(self, ids, alphabet: Alphabet):
        self.ids = np.asarray(ids, dtype=np.int64)
        self.alphabet = alphabet
        self.n = n = len(self.ids)
        weights = np.asarray(alphabet.weights, dtype=np.int64)[self.ids]
        total = int(weights.sum()) if n else 0
        self.dtype = np.int16 if total < 16_000 else np.int32
        label_mask = np.asarray(alphabet.is_label, dtype=bool)[self.ids]
        # other tokens get values no label or other position can mirror
        mirror_values = np.where(label_mask, self.ids, -1 - np.arange(n)).tolist()
        radii = odd_palindrome_radii(mirror_values)
        radii[~label_mask] = 0
        self.radii = radii
        self.runs = period_runs(self.ids, n // 2)
        self._fill(weights)

    def _fill(self, weights: np.ndarray) -> None:
        n, dt = self.n, self.dtype
        big = np.iinfo(dt).max // 2
        C = np.zeros((n + 1, n + 1), dtype=dt)
        D = np.zeros((n + 1, n + 1), dtype=dt)
        S = np.full((n + 1, n + 1), big, dtype=dt)
        K = np.zeros((n + 1, n + 1), dtype=np.int8)
        if n:
            C[1, :n] = D[1, 1:] = S[1, :n] = weights
            K[1, :n] = SINGLE
        # room for the largest (L-1) x (n-L+1) block of split sums, reused for every L
        scratch = np.empty((n + 2) * (n + 2) // 4 + 1, dtype=dt)
        for L in range(2, n + 1):
            m = n - L + 1
            split = self._best_split(C, D, L, m, scratch)
            stmt, kind = self._best_statement(C, L, m, big)
            S[L, :m] = stmt
            K[L, :m] = kind
            best = np.minimum(split, stmt)
            C[L, :m] = best
            D[L, L:] = best
        self.C, self.D, self.S, self.K = C, D, S, K

    @staticmethod
    def _best_split(C, D, L, m, scratch):
        buffer = scratch[: (L - 1) * m].reshape(L - 1, m)
        np.add(C[1:L, :m], D[L - 1 : 0 : -1, L:], out=buffer)
        return buffer.min(axis=0)

    def _best_statement(self, C, L, m, big):
        stmt = np.full(m, big, dtype=self.dtype)
        kind = np.zeros(m, dtype=np.int8)
        for p in proper_divisors(L, self.n):
            periodic = self.runs[p, :m] >= L - p
            if not periodic.any():
                continue
            candidate = C[p, :m] + 2
            better = periodic & (candidate < stmt)
            stmt[better] = candidate[better]
            kind[better] = REPEAT
        if L % 2 == 1:
            half = (L + 1) // 2
            mirrored = self.radii[half - 1 : half - 1 + m] >= half
            better = mirrored & (half + 1 < stmt)
            stmt[better] = half + 1
            kind[better] = PALINDROME
        return stmt, kind

    # --- results --------------------------------------------------------------

    def cost(self, start: int = 0, length: int | None = None) -> int:
        """The size of the best block for ``tokens[start:start+length]`` (default: all)."""
        length = self.n - start if length is None else length
        return int(self.C[length, start])

    def block(self, start: int = 0, length: int | None = None) -> list[Stmt]:
        """The best block for ``tokens[start:start+length]``, under the documented tie-break."""
        length = self.n - start if length is None else length
        stmts: list[Stmt] = []
        while length > 0:
            span, kind = self._first_statement(start, length)
            stmts.append(self._statement(start, span, kind))
            start += span
            length -= span
        return stmts

    def _first_statement(self, start: int, length: int) -> tuple[int, int]:
        column = start + length
        totals = self.S[1 : length + 1, start].astype(np.int64) + self.D[length - 1 :: -1, column]
        kinds = self.K[1 : length + 1, start].astype(np.int64)
        spans = np.arange(1, length + 1)
        rank = np.where(totals == self.C[length, start], kinds * (length + 1) - spans, np.iinfo(np.int64).max)
        best = int(np.argmin(rank))
        return best + 1, int(kinds[best])

    def _statement(self, start: int, span: int, kind: int) -> Stmt:
        if kind == SINGLE:
            return self.alphabet.stmts[self.ids[start]]
        if kind == PALINDROME:
            half = (span + 1) // 2
            return Palindrome([self.alphabet.stmts[t].goal for t in self.ids[start : start + half]])
        target = int(self.S[span, start])
        for p in proper_divisors(span, self.n):
            if self.runs[p, start] >= span - p and int(self.C[p, start]) + 2 == target:
                return Repeat(span // p, self.block(start, p))
        raise AssertionError("inducer table is inconsistent")  # unreachable: S came from a period
