"""Tolerant induction: treat up to K goals as noise when that buys a smaller program.

The noise goal inference produces is a spurious goal (delete it), a missed
goal (insert it) or a misread one (substitute it). The search is over
*approximate tandem repeats*: a hypothesis says that ``s[i:y]`` is really
``r`` repeated c >= 2 times, for a root ``r`` that occurs in ``s`` (a clean
copy of the patrol), at an edit distance e <= the budget left. Its size is
``size(s[:i]) + 2 + size(r) + size(s[y:])``, every term read from the exact DP
table of ``s``. For each root length p, all roots and all starts are aligned at
once (a banded edit-distance DP over numpy arrays of shape roots x starts).

Rounds are greedy: the hypothesis with the smallest size (ties: fewer edits,
then the earliest start, the shortest root) is applied when it is strictly
smaller than the current optimum, the budget shrinks by its edits, and the
next round works on the edited sequence. Edits are mapped back to positions of
the input. Several sequences share one program when its expansion is within
the budget of each of them.
"""

from __future__ import annotations

import numpy as np

from inspectlang.errors import InduceError
from inspectlang.inducer._exact import Alphabet, Table

TOLERANT_LIMIT = 400  # goals; the hypothesis search is about n^3 K / 2 array cells


def tolerant_target(sequences, budget: int):
    """(edited target labels, edits, exact size of sequence 1, exact?) for the sequences."""
    from inspectlang.inducer import Edit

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
        size, edits, start, end, root, copies = found
        current = np.concatenate([current[:start], np.tile(root, copies), current[end:]])
        budget -= edits
        table = Table(current, alphabet)
        if table.cost() > size:
            raise AssertionError("tolerant hypothesis is larger than its own estimate")
    return current, exact_size


def best_hypothesis(ids: np.ndarray, table: Table, budget: int):
    """The smallest (size, edits, start, end, root, copies) strictly below the current optimum."""
    n = len(ids)
    prefix = np.array([table.cost(0, i) for i in range(n + 1)], dtype=np.int64)
    suffix = np.array([table.cost(y, n - y) for y in range(n + 1)], dtype=np.int64)
    best = None
    limit = table.cost()
    for period in range(1, (n + budget) // 2 + 1):
        if period > n:
            break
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
    keep = costs + 2 < limit
    if not keep.any():
        return np.empty((0, period), dtype=ids.dtype), costs[:0]
    windows = np.lib.stride_tricks.sliding_window_view(ids, period)[keep]
    roots, first = np.unique(windows, axis=0, return_index=True)
    order = np.argsort(first)  # deterministic: roots in order of first occurrence
    return roots[order], costs[keep][first[order]]


def _align_period(ids, roots, root_cost, prefix, suffix, budget):
    """Banded edit distance of every ``ids[i:i+x]`` against every ``root^inf``, scored on the fly."""
    n, period = len(ids), roots.shape[1]
    nr = len(roots)
    width = 2 * budget + 1
    cap = budget + 1
    starts = np.arange(n)
    padded = np.concatenate([ids, np.full(n + budget + 1, -1, dtype=ids.dtype)])
    # band[d] holds E[x][j] for j = x + d - budget, as an (roots, starts) array
    band = np.full((width, nr, n), cap, dtype=np.int16)
    for d in range(width):
        j = d - budget
        if 0 <= j:
            band[d] = min(j, cap)
    best = None
    base = prefix[None, :n] + root_cost[:, None] + 2
    for x in range(0, n + 1):
        if x > 0:
            text = padded[starts + x - 1][None, :]
            new = np.full_like(band, cap)
            for d in range(width):
                j = x + d - budget
                if j < 0:
                    continue
                if j == 0:
                    new[d] = min(x, cap)
                    continue
                pattern = roots[:, (j - 1) % period][:, None]
                value = band[d] + (pattern != text)
                if d + 1 < width:
                    value = np.minimum(value, band[d + 1] + 1)
                if d > 0:
                    value = np.minimum(value, new[d - 1] + 1)
                new[d] = np.minimum(value, cap)
            band = new
        for d in range(width):
            j = x + d - budget
            if j < 2 * period or j % period:
                continue
            edits = band[d].astype(np.int64)
            valid = (edits <= budget) & (starts + x <= n)[None, :]
            if not valid.any():
                continue
            ends = np.minimum(starts + x, n)
            size = base + suffix[ends][None, :]
            key = np.where(valid, size * (budget + 2) + edits, np.iinfo(np.int64).max)
            r, i = np.unravel_index(int(np.argmin(key)), key.shape)
            candidate = (int(size[r, i]), int(edits[r, i]), int(i), int(i + x), roots[r].copy(), j // period)
            if best is None or candidate[:3] < best[:3]:
                best = candidate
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
