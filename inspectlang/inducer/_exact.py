"""Exact interval DP: the smallest block (the size of docs/language.md) whose expansion is a token sequence.

A *token* is a goal label or an already-built statement (a folded ``repeat`` or
a procedure call) that the DP treats as one atomic, weighted symbol. Labels can
form palindromes; other tokens cannot. On a sequence of labels only, the result
is the exact optimum over programs of ``execute``, ``palindrome`` and nested
``repeat``.

``E[i, L]`` is the cost of the best block for ``tokens[i:i+L]``. Two fills
compute it, both exact; :class:`Table` estimates their work and runs the cheaper:

* dense, by interval length L, vectorised over every start i: with ``C[L, i]``
  the costs and ``D[L, j]`` the same numbers indexed by the interval's end
  (``D[L, i+L] == C[L, i]``), all splits of all intervals of length L are one
  numpy expression, ``(C[1:L, :m] + D[L-1:0:-1, L:]).min(axis=0)``; n^3/6
  element operations and no Python-level inner loop;
* sparse, by start i from right to left: the row ``E[i, :]`` is the minimum,
  over the single statements that exist at i, of ``stmt + E[i+span, :]`` shifted
  by the span, one vector update per statement. A statement's size depends only
  on shorter intervals of the same row, so spans are taken in increasing order.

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
# one sparse statement update costs about this many dense element operations (measured)
SPARSE_OVERHEAD = 8000


@dataclass(frozen=True)
class Alphabet:
    """What each token id stands for: its statement, its size as a statement, whether it is a label."""

    stmts: list
    weights: list
    is_label: list
    index: dict  # key -> id; a label's key is the label itself

    @classmethod
    def of_labels(cls, labels) -> "Alphabet":
        """An alphabet of ``labels``, ids in order of first appearance."""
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
        """The ids of ``labels`` as an int64 array (a new label is added)."""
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
    runs = np.zeros((max_period + 1, n + 1), dtype=np.int16 if n < 32_000 else np.int32)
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


def _ranges(counts: np.ndarray) -> np.ndarray:
    """``[0..c0-1, 0..c1-1, ...]`` for counts ``[c0, c1, ...]``."""
    total = int(counts.sum())
    return np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)


def proper_divisors(length: int, n: int) -> tuple[int, ...]:
    """Divisors p < ``length`` of ``length``, ascending (``length <= n``)."""
    return _proper_divisors_table(_table_size(n))[length]


def _table_size(n: int) -> int:
    size = 64
    while size < n:
        size *= 2
    return size


class Table:
    """The filled DP for one token sequence: optimal costs of every interval and their programs.

    ``method`` picks the fill: ``"dense"`` (all splits by length, n^3/6 vector
    work), ``"sparse"`` (by start, one vector update per single statement that
    exists) or ``None`` to take the one estimated faster. Both are exact.
    """

    def __init__(self, ids, alphabet: Alphabet, method: str | None = None):
        self.ids = np.asarray(ids, dtype=np.int64)
        self.alphabet = alphabet
        self.n = n = len(self.ids)
        weights = np.asarray(alphabet.weights, dtype=np.int64)[self.ids]
        total = int(weights.sum()) if n else 0
        self.dtype = np.int16 if total < 16_000 else np.int32
        self.big = np.iinfo(self.dtype).max // 2
        label_mask = np.asarray(alphabet.is_label, dtype=bool)[self.ids]
        # other tokens get values no label or other position can mirror
        mirror_values = np.where(label_mask, self.ids, -1 - np.arange(n)).tolist()
        radii = odd_palindrome_radii(mirror_values)
        radii[~label_mask] = 0
        self.radii = radii
        self.runs = period_runs(self.ids, n // 2)
        self.method = method or self._faster_method()
        if self.method == "dense":
            self._fill_dense(weights)
        elif self.method == "sparse":
            self._fill_sparse(weights)
        else:
            raise ValueError(f"unknown DP method {method!r}")

    def _faster_method(self) -> str:
        """Estimate both fills' work (in dense element operations) and take the smaller."""
        n = self.n
        if n < 2:
            return "dense"
        palindromes = int(np.maximum(self.radii - 1, 0).sum())
        periods = np.arange(1, n // 2 + 1)[:, None]
        repeats = int((self.runs[1:, :n] // periods).sum())
        statements = n + palindromes + repeats
        sparse = statements * (SPARSE_OVERHEAD + n / 2)
        return "sparse" if sparse < n**3 / 6 else "dense"

    # --- dense fill: by interval length, every split at once ---------------------

    def _fill_dense(self, weights: np.ndarray) -> None:
        n, dt, big = self.n, self.dtype, self.big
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
            stmt, kind = self._best_statement(C, L, m)
            S[L, :m] = stmt
            K[L, :m] = kind
            best = np.minimum(split, stmt)
            C[L, :m] = best
            D[L, L:] = best
        self.E = C.T  # E[start, length]
        self._S, self._K = S, K

    @staticmethod
    def _best_split(C, D, L, m, scratch):
        buffer = scratch[: (L - 1) * m].reshape(L - 1, m)
        np.add(C[1:L, :m], D[L - 1 : 0 : -1, L:], out=buffer)
        return buffer.min(axis=0)

    def _best_statement(self, C, L, m):
        stmt = np.full(m, self.big, dtype=self.dtype)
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

    # --- sparse fill: by start, one update per single statement ----------------------

    def _fill_sparse(self, weights: np.ndarray) -> None:
        n, dt, big = self.n, self.dtype, self.big
        E = np.zeros((n + 1, n + 1), dtype=dt)
        starts, spans, periods, pal = self._all_candidates()
        # one group per (start, span); the groups of a start are consecutive, by span
        new_group = np.ones(len(starts), dtype=bool)
        new_group[1:] = (starts[1:] != starts[:-1]) | (spans[1:] != spans[:-1])
        heads = np.flatnonzero(new_group)
        tails = np.append(heads[1:], len(starts))
        group_pal = np.logical_or.reduceat(pal, heads) if len(heads) else pal[:0]
        group_start, group_span = starts[heads], spans[heads]
        row_of = np.searchsorted(group_start, np.arange(n + 1), side="left")
        self._rows = []
        costs = np.zeros(len(heads), dtype=np.int64)
        kinds = np.zeros(len(heads), dtype=np.int64)
        w = weights.tolist()
        for i in range(n - 1, -1, -1):
            row = E[i, : n - i + 1]
            row[1:] = big
            for g in range(row_of[i], row_of[i + 1]):
                span = int(group_span[g])
                lo, hi = int(heads[g]), int(tails[g])
                cost, kind = (w[i], SINGLE) if span == 1 else (big, 0)
                if periods[hi - 1] > 0:  # periods sort after the 0 of a palindrome/single
                    reps = periods[lo:hi]
                    cost, kind = int(row[reps[reps > 0]].min()) + 2, REPEAT
                if group_pal[g] and (span + 1) // 2 + 1 < cost:
                    cost, kind = (span + 1) // 2 + 1, PALINDROME
                np.minimum(row[span:], E[i + span, : n - i - span + 1] + cost, out=row[span:])
                costs[g], kinds[g] = cost, kind
        for i in range(n):
            g = slice(row_of[i], row_of[i + 1])
            self._rows.append((group_span[g], costs[g], kinds[g]))
        self.E = E

    def _all_candidates(self):
        """Every single statement's (start, span, period or 0, is palindrome), by start then span."""
        n = self.n
        single = np.arange(n)
        # palindromes of length 2r-1 >= 3 around centre c start at c - r + 1
        centres = np.flatnonzero(self.radii >= 2)
        count = self.radii[centres] - 1
        radius = _ranges(count) + 2
        pal_centre = np.repeat(centres, count)
        pal_start, pal_span = pal_centre - radius + 1, 2 * radius - 1
        # repeats: c copies of period p from x when runs[p, x] >= (c - 1) p
        P = n // 2
        extra = (self.runs[1 : P + 1, :n] // np.arange(1, P + 1)[:, None]).ravel()
        where = np.flatnonzero(extra)
        extra = extra[where]
        rep_p = np.repeat(where // n + 1, extra)
        rep_start = np.repeat(where % n, extra)
        rep_span = rep_p * (_ranges(extra) + 2)
        starts = np.concatenate([single, pal_start, rep_start])
        spans = np.concatenate([np.ones(n, dtype=np.int64), pal_span, rep_span])
        periods = np.concatenate([np.zeros(n + len(pal_start), dtype=np.int64), rep_p])
        pal = np.concatenate([np.zeros(n, bool), np.ones(len(pal_start), bool),
                              np.zeros(len(rep_p), bool)])
        order = np.lexsort((periods, spans, starts))
        return starts[order], spans[order], periods[order], pal[order]

    # --- results --------------------------------------------------------------

    def cost(self, start: int = 0, length: int | None = None) -> int:
        """The size of the best block for ``tokens[start:start+length]`` (default: all)."""
        length = self.n - start if length is None else length
        return int(self.E[start, length])

    def block(self, start: int = 0, length: int | None = None) -> list[Stmt]:
        """The best block for ``tokens[start:start+length]``, under the documented tie-break."""
        length = self.n - start if length is None else length
        stmts: list[Stmt] = []
        while length > 0:
            span, kind, cost = self._first_statement(start, length)
            stmts.append(self._statement(start, span, kind, cost))
            start += span
            length -= span
        return stmts

    def statements_at(self, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(spans, sizes, kinds) of the best single statement of each span that starts at ``start``."""
        if self.method == "sparse":
            return self._rows[start]
        column = self._S[1:, start]
        spans = np.flatnonzero(column < self.big) + 1
        return spans, column[spans - 1].astype(np.int64), self._K[spans, start].astype(np.int64)

    def _first_statement(self, start: int, length: int) -> tuple[int, int, int]:
        spans, costs, kinds = self.statements_at(start)
        fits = spans <= length
        spans, costs, kinds = spans[fits], costs[fits].astype(np.int64), kinds[fits].astype(np.int64)
        totals = costs + self.E[start + spans, length - spans]
        rank = np.where(totals == self.E[start, length], kinds * (length + 1) - spans,
                        np.iinfo(np.int64).max)
        best = int(np.argmin(rank))
        return int(spans[best]), int(kinds[best]), int(costs[best])

    def _statement(self, start: int, span: int, kind: int, cost: int) -> Stmt:
        if kind == SINGLE:
            return self.alphabet.stmts[self.ids[start]]
        if kind == PALINDROME:
            half = (span + 1) // 2
            return Palindrome([self.alphabet.stmts[t].goal for t in self.ids[start : start + half]])
        for p in proper_divisors(span, self.n):
            if self.runs[p, start] >= span - p and int(self.E[start, p]) + 2 == cost:
                return Repeat(span // p, self.block(start, p))
        raise AssertionError("inducer table is inconsistent")  # unreachable: cost came from a period
