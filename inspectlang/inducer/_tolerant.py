"""Tolerant induction: treat up to K goals as noise when that buys a smaller program.

The noise goal inference produces is a spurious goal (delete it), a missed
goal (insert it) or a misread one (substitute it). The search is over noisy
odd palindromes (one half kept, the other edited to mirror it; every centre at
once) and *approximate tandem repeats*: a hypothesis says that ``s[i:y]`` is really
``r`` repeated c >= 2 times, for a root ``r`` that occurs in ``s`` (a clean
copy of the patrol), at an edit distance e <= the budget left. Its size is
``size(s[:i]) + 2 + size(r) + size(s[y:])``, every term read from the exact DP
table of ``s``. For each root length p, all roots and all starts are aligned at
once (a banded edit-distance DP over numpy arrays of shape roots x starts).

Rounds are greedy: the hypothesis with the smallest score, ``size +
EDIT_COST * edits`` (ties: fewer edits, then the earliest start), is applied
when its score is below the current optimum, the budget shrinks by its edits, and the
next round works on the edited sequence. Edits are mapped back to positions of
the input. Several sequences share one program when its expansion is within
the budget of each of them.
"""

from __future__ import annotations

import numpy as np

from inspectlang.errors import InduceError
from inspectlang.inducer._edit import Edit
from inspectlang.inducer._exact import Alphabet, Table, proper_divisors

TOLERANT_LIMIT = 400  # goals; the hypothesis search is about n^3 K / 2 array cells
# What an edit costs, in size units: as if it were written down (a statement, a
# position, a label). A hypothesis is taken only when it lowers the size by more
# than this per edit, so K edits are not spent trimming a goal or two off a
# program that has no noise.
EDIT_COST = 3


def tolerant_target(sequences, budget: int):
    """(edited target labels, edits, exact size of sequence 1, exact?) for the sequences."""
    for number, seq in enumerate(sequences, 1):
        if len(seq) > TOLERANT_LIMIT:
            raise InduceError(
                f"tolerant induction handles up to {TOLERANT_LIMIT} goals; sequence {number} "
                f"has {len(seq)}", hint="induce it with --tolerance 0, or split it into parts")
    alphabet = Alphabet.of_labels([])
    encoded = [alphabet.encode(list(seq)) for seq in sequences]
    candidates = []  # edited targets, in order of discovery
    exact_size = None
    for ids in encoded:
        target, size0 = denoise(ids, alphabet, budget)
        exact_size = size0 if exact_size is None else exact_size
        for option in (target, ids):
            if not any(np.array_equal(option, c) for c in candidates):
                candidates.append(option)
    best = None
    for option in candidates:
        scripts = [edit_script(seq, option) for seq in encoded]
        if any(len(script) > budget for script in scripts):
            continue
        size = Table(option, alphabet).cost()
        key = (size, sum(len(s) for s in scripts))
        if best is None or key < best[0]:
            best = (key, option, scripts)
    if best is None:
        _disagree(encoded, alphabet, budget)
    _, option, scripts = best
    labels = [alphabet.stmts[t].goal for t in option.tolist()]
    edits = [
        Edit(kind, position, _label(alphabet, found), _label(alphabet, expected), number)
        for number, script in enumerate(scripts)
        for kind, position, found, expected in script
    ]
    return labels, edits, exact_size, True


def _label(alphabet: Alphabet, token):
    return None if token is None else alphabet.stmts[token].goal


def _disagree(encoded, alphabet, budget):
    first = encoded[0]
    for number, other in enumerate(encoded[1:], 2):
        script = edit_script(other, first)
        if len(script) > budget:
            kind, position, found, expected = script[0]
            raise InduceError(
                f"the sequences disagree by more than {budget} edit{'s' * (budget != 1)}: "
                f"sequence {number} is {len(script)} edits from sequence 1, the first at its "
                f"goal {position + 1} ({kind} {_label(alphabet, found or expected)!r})",
                label="disagree",
                hint="raise --tolerance, or induce the sequences one at a time")
    raise InduceError(f"no single program is within {budget} edits of every sequence",
                      label="disagree", hint="raise --tolerance, or induce them one at a time")


# --- one sequence ----------------------------------------------------------------


def denoise(ids: np.ndarray, alphabet: Alphabet, budget: int) -> tuple[np.ndarray, int]:
    """(the edited sequence with the smallest program found, the size with no edits)."""
    current = ids
    table = Table(current, alphabet)
    exact_size = table.cost()
    while budget > 0:
        found = best_hypothesis(current, table, budget)
        if found is None:
            break
        score, edits, start, end, replacement = found
        current = np.concatenate([current[:start], replacement, current[end:]])
        budget -= edits
        table = Table(current, alphabet)
        if table.cost() > score - EDIT_COST * edits:
            raise AssertionError("tolerant hypothesis is larger than its own estimate")
    return current, exact_size


def best_hypothesis(ids: np.ndarray, table: Table, budget: int):
    """The best (score, edits, start, end, replacement) whose score beats the current optimum.

    ``score = size + EDIT_COST * edits``: an edit must pay for itself.
    """
    n = len(ids)
    prefix = np.array([table.cost(0, i) for i in range(n + 1)], dtype=np.int64)
    suffix = np.array([table.cost(y, n - y) for y in range(n + 1)], dtype=np.int64)
    best = _mirror_hypothesis(ids, prefix, suffix, budget)
    limit = table.cost() if best is None else min(table.cost(), best[0] + 1)
    # short roots first: the primitive root of a noisy patrol is found early and its
    # score prunes the longer roots (the search is exhaustive either way)
    for period in range(1, min(n, (n + budget) // 2) + 1):
        roots, root_cost = _roots(ids, table, period, limit)
        if len(roots) == 0:
            continue
        found = _align_period(ids, roots, root_cost, prefix, suffix, budget)
        if found is not None and (best is None or found[:3] < best[:3]):
            best = found
            limit = min(limit, found[0] + 1)
    if best is None or best[0] >= table.cost():
        return None
    return best


def _roots(ids, table, period, limit):
    """Distinct roots of this length, each with its DP size, that could still beat ``limit``."""
    n = len(ids)
    starts = np.arange(n - period + 1)
    costs = np.array([table.cost(a, period) for a in starts], dtype=np.int64)
    keep = costs + 2 + EDIT_COST < limit  # a hypothesis that helps edits at least one goal
    # a root that is itself k copies of a shorter one is beaten by that one (same
    # segment and edits, a smaller body), so only primitive roots are aligned
    for d in proper_divisors(period, n):
        keep &= table.runs[d, : n - period + 1] < period - d
    if not keep.any():
        return np.empty((0, period), dtype=ids.dtype), costs[:0]
    windows = np.lib.stride_tricks.sliding_window_view(ids, period)[keep]
    roots, first = np.unique(windows, axis=0, return_index=True)
    order = np.argsort(first)  # deterministic: roots in order of first occurrence
    return roots[order], costs[keep][first[order]]


def _band_start(budget: int, shape) -> np.ndarray:
    """Row 0 of a banded edit-distance DP: ``E[0][c] = c``; ``band[d]`` holds column ``c = d - budget``."""
    width, cap = 2 * budget + 1, budget + 1
    band = np.full((width,) + tuple(shape), cap, dtype=np.int16)
    for d in range(budget, width):
        band[d] = d - budget
    return band


def _band_step(band: np.ndarray, mismatch: np.ndarray, row: int, budget: int) -> np.ndarray:
    """Row ``row`` of a banded edit-distance DP from row ``row - 1``, every diagonal at once.

    ``band[d]`` holds ``E[row-1][c]`` for ``c = row - 1 + d - budget`` (values capped
    at budget + 1); ``mismatch[d]`` says whether the symbols meeting at
    ``(row, row + d - budget)`` differ. The move along a row, ``E[r][c-1] + 1``,
    runs along the diagonals in increasing d.
    """
    width, cap = band.shape[0], budget + 1
    value = band + mismatch  # E[r-1][c-1] + (a != b): the same diagonal
    np.minimum(value[:-1], band[1:] + 1, out=value[:-1])  # E[r-1][c] + 1: the next diagonal
    value[-1] = np.minimum(value[-1], cap)
    zero = budget - row  # the diagonal of column 0, where E[r][0] = r
    if zero >= 0:
        value[:zero] = cap
        value[zero] = min(row, cap)
    for d in range(1, width):  # (np.minimum.accumulate along axis 0 is far slower)
        np.minimum(value[d], value[d - 1] + 1, out=value[d])
    return np.minimum(value, cap, out=value)


def _align_period(ids, roots, root_cost, prefix, suffix, budget):
    """Banded edit distance of every ``ids[i:i+x]`` against every ``root^inf``, scored on the fly."""
    n, period = len(ids), roots.shape[1]
    width = 2 * budget + 1
    starts = np.arange(n)
    padded = np.concatenate([ids, np.full(n + budget + 1, -1, dtype=ids.dtype)])
    band = _band_start(budget, (len(roots), n))  # E[x][j], j = x + d - budget; (roots, starts)
    diagonals = np.arange(width) - budget
    base = prefix[None, :n] + root_cost[:, None] + 2
    best = None
    for x in range(0, n + 1):
        if x > 0:
            text = padded[starts + x - 1]
            columns = (x + diagonals - 1) % period
            mismatch = roots[:, columns].T[:, :, None] != text[None, None, :]
            band = _band_step(band, mismatch, x, budget)
        for d in range(width):
            j = x + d - budget
            if j < 2 * period or j % period:
                continue
            found = _best_end(band[d], base, suffix, starts, x, n, budget)
            if found is not None:
                r, i, score, edits = found
                candidate = (score, edits, i, i + x, np.tile(roots[r], j // period))
                if best is None or candidate[:3] < best[:3]:
                    best = candidate
    return best


def _best_end(band_row, base, suffix, starts, x, n, budget):
    """(root, start, score, edits) of the best alignment ending after x goals, or None."""
    edits = band_row.astype(np.int64)
    valid = (edits <= budget) & (starts + x <= n)[None, :]
    if not valid.any():
        return None
    score = base + suffix[np.minimum(starts + x, n)][None, :] + EDIT_COST * edits
    key = np.where(valid, score * (budget + 2) + edits, np.iinfo(np.int64).max)
    r, i = np.unravel_index(int(np.argmin(key)), key.shape)
    return int(r), int(i), int(score[r, i]), int(edits[r, i])


def _mirror_hypothesis(ids, prefix, suffix, budget):
    """The best noisy odd palindrome: one half kept, the other edited to mirror it.

    For every centre c at once, ``E[j][x]`` is the edit distance between the j
    goals left of c (read leftwards) and the x goals right of it (read
    rightwards); with e = E[j][x] <= budget, ``ids[c-j : c+x+1]`` becomes the
    palindrome of the shorter side's half (size 2 + min(j, x)).
    """
    n = len(ids)
    width = 2 * budget + 1
    centres = np.arange(n)
    # ids[c + offset] for offsets in [-n, n + budget]; distinct sentinels outside
    padded = np.concatenate([np.full(n + 1, -1, dtype=ids.dtype), ids,
                             np.full(n + budget + 2, -2, dtype=ids.dtype)])
    diagonals = np.arange(width) - budget
    band = _band_start(budget, (n,))  # E[j][x], x = j + d - budget; (centres,)
    best = None
    for j in range(0, min(n, n // 2 + budget + 1) + 1):
        if j > 0:
            left = padded[centres - j + n + 1]
            right = padded[(centres[None, :] + (j + diagonals)[:, None]).clip(-n) + n + 1]
            band = _band_step(band, left[None, :] != right, j, budget)
        for d in range(width):
            x = j + d - budget
            if x < 0 or max(j, x) == 0:
                continue
            edits = band[d].astype(np.int64)
            valid = (edits >= 1) & (edits <= budget) & (centres - j >= 0) & (centres + x < n)
            if not valid.any():
                continue
            where = np.flatnonzero(valid)
            score = (prefix[where - j] + 2 + min(j, x) + suffix[where + x + 1]
                     + EDIT_COST * edits[where])
            best_here = int(np.argmin(score * (budget + 2) + edits[where]))
            c = int(where[best_here])
            candidate = (int(score[best_here]), int(edits[c]), c - j, c + x + 1)
            if best is None or candidate < best[:4]:
                half = ids[c - j : c + 1] if j <= x else ids[c : c + x + 1][::-1]
                best = candidate + (np.concatenate([half, half[-2::-1]]),)
    return best


# --- alignment ---------------------------------------------------------------------


def edit_script(source: np.ndarray, target: np.ndarray):
    """The edits turning ``source`` (the input) into ``target`` (what the program executes).

    Returns ``[(kind, position in source, found, expected), ...]`` for an optimal
    alignment; ties prefer a match or substitution, then deleting, then inserting,
    scanning from the end, so edits sit as late as an optimal alignment allows.
    """
    a, b = source.tolist(), target.tolist()
    n, m = len(a), len(b)
    dist = np.zeros((n + 1, m + 1), dtype=np.int64)
    dist[:, 0] = np.arange(n + 1)
    dist[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            dist[i, j] = min(dist[i - 1, j - 1] + (a[i - 1] != b[j - 1]),
                             dist[i - 1, j] + 1, dist[i, j - 1] + 1)
    script = []
    i, j = n, m
    while i > 0 or j > 0:
        if i > 0 and j > 0 and dist[i, j] == dist[i - 1, j - 1] + (a[i - 1] != b[j - 1]):
            if a[i - 1] != b[j - 1]:
                script.append(("substitute", i - 1, a[i - 1], b[j - 1]))
            i, j = i - 1, j - 1
        elif i > 0 and dist[i, j] == dist[i - 1, j] + 1:
            script.append(("delete", i - 1, a[i - 1], None))
            i -= 1
        else:
            script.append(("insert", i, None, b[j - 1]))
            j -= 1
    return script[::-1]
