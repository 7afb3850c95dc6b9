"""Inducer benchmark: time and size on random structured sequences, against a textbook DP.

Run: ``.venv/bin/python benchmarks/bench_inducer.py [--quick] [--seed N]``.

* exact mode vs the reference (the plain O(n^3) memoised recursion, written
  below) on the same inputs: time, and that both give the same size;
* 50 to 10,000 goals: time, size, the exact size (at 10,000 goals from the
  by-start DP run on its own, about 0.5 GB), the generator's size;
* exact mode's worst cases at 1,000 goals (highly periodic inputs);
* the folded method against the exact size where the exact size is computable
  (the folding threshold lowered so that both run on the same input);
* tolerant mode on noisy patrols.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from functools import lru_cache

import numpy as np

from inspectlang.inducer import EXACT_LIMIT, induce_report
from inspectlang.inducer._exact import Alphabet, Table
from inspectlang.inducer._fold import solve
from inspectlang.language.ast import Execute, Palindrome, Program, Repeat
from inspectlang.language.expand import expand
from inspectlang.language.size import size

LABELS = ["1", "2", "3", "4", "1W", "1E", "2N", "2S", "3E", "3W", "4S", "4N"]


# --- inputs ---------------------------------------------------------------------


def random_block(rng: np.random.Generator, length: int, depth: int) -> list:
    """Statements whose expansion is exactly ``length`` goals: repeats, palindromes, lane goals."""
    stmts, total = [], 0
    while total < length:
        room = length - total
        stmt, goals = _random_statement(rng, room, depth)
        if goals > room:  # overshoot: fill the rest with lane goals
            stmt = Repeat(1, [Execute(str(g)) for g in rng.choice(LABELS, room)])
            goals = room
        stmts.append(stmt)
        total += goals
    return stmts


def _random_statement(rng: np.random.Generator, room: int, depth: int):
    roll = rng.random()
    if depth > 0 and room >= 8 and roll < 0.45:
        count = int(rng.integers(2, 7))
        body = random_block(rng, max(2, room // count // int(rng.integers(1, 3))), depth - 1)
        stmt = Repeat(count, body)
    elif roll < 0.75:
        stmt = Palindrome([str(x) for x in rng.choice(LABELS, int(rng.integers(2, 6)))])
    else:
        stmt = Execute(str(rng.choice(LABELS)))
    return stmt, len(expand(Program([stmt]), limit=10**7))


def structured_sequence(rng: np.random.Generator, length: int) -> tuple[list[str], int]:
    """(a sequence of exactly ``length`` goals, the size of the program that generated it).

    The generator's size is an upper bound on the optimum (the `repeat 1` that
    fills an overshoot costs 2 more than its executes).
    """
    program = Program(random_block(rng, length, depth=3))
    goals = expand(program, limit=10**7)
    assert len(goals) == length
    return goals, size(program)


# --- the baseline -------------------------------------------------------------------


def reference_size(goals) -> int:
    """Textbook interval recursion with memoisation: O(n^3) splits, plain Python."""
    s = tuple(goals)
    sys.setrecursionlimit(max(10_000, 4 * len(s)))

    @lru_cache(maxsize=None)
    def best(i: int, j: int) -> int:
        length = j - i
        if length == 1:
            return 2
        cost = min(best(i, k) + best(k, j) for k in range(i + 1, j))
        piece = s[i:j]
        if length % 2 == 1 and piece == piece[::-1]:
            cost = min(cost, 1 + (length + 1) // 2)
        for p in range(1, length // 2 + 1):
            if length % p == 0 and piece == s[i : i + p] * (length // p):
                cost = min(cost, 2 + best(i, i + p))
        return cost

    return best(0, len(s))


def timed(fn, *args, repeat: int = 1):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn(*args)
        times.append(time.perf_counter() - start)
    return value, min(times)


def folded_size(goals, exact_limit: int) -> int:
    alphabet = Alphabet.of_labels([])
    _, cost, _ = solve(alphabet.encode(goals), alphabet, exact_limit=exact_limit)
    return cost


def exact_size(goals) -> int:
    """The proven optimum at any length (the by-start DP; memory grows as n^2)."""
    alphabet = Alphabet.of_labels([])
    return Table(alphabet.encode(goals), alphabet).cost()


def noisy_patrol(rng: np.random.Generator, length: int, noise: int):
    """(a 10-goal patrol repeated to ``length`` goals with ``noise`` goals misread, where)."""
    patrol = [str(g) for g in rng.choice(LABELS, 10, replace=False)]
    goals = (patrol * (length // 10 + 1))[:length]
    where = tuple(sorted(int(i) for i in rng.choice(length, noise, replace=False)))
    for i in where:
        goals[i] = "noise"
    return goals, where


# --- main -------------------------------------------------------------------------------


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true",
                        help="skip the 300-goal reference run and the exact size at 10,000 goals")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"# inducer benchmark  (python {platform.python_version()}, {platform.machine()}, "
          f"seed {args.seed}, EXACT_LIMIT {EXACT_LIMIT})\n")

    print("## exact mode vs the textbook O(n^3) memoised DP (same inputs)\n")
    print("| goals | ours (s) | reference (s) | speed-up | our size | reference size |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in ([50, 200] if args.quick else [50, 200, 300]):
        goals, _ = structured_sequence(rng, n)
        report, ours = timed(induce_report, goals, repeat=5)
        ref, ref_time = timed(reference_size, goals)
        print(f"| {n} | {ours:.4f} | {ref_time:.3f} | {ref_time / ours:.0f}x | {report.size} | {ref} |")
        assert report.size == ref, "the exact DP disagrees with the reference"

    print("\n## time and size on random structured sequences\n")
    print("| goals | mode | time (s) | size | exact size | gap | generator's size | flat size |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    for n in (50, 300, 1000, 10_000):
        goals, generator = structured_sequence(rng, n)
        report, seconds = timed(induce_report, goals)
        assert expand(report.program, limit=10**7) == goals
        mode = "exact" if report.exact else "folded"
        optimum = report.size if report.exact else (None if args.quick else exact_size(goals))
        gap = "-" if optimum is None else f"{100 * (report.size - optimum) / optimum:.1f}%"
        print(f"| {n:,} | {mode} | {seconds:.2f} | {report.size} | {optimum or '-'} | {gap} | "
              f"{generator} | {report.flat_size} |")

    print("\n## 10,000 goals: folded against exact, several inputs\n")
    print("| input | folded (s) | folded size | exact size | gap | exact DP alone (s) |")
    print("|---|---:|---:|---:|---:|---:|")
    inputs = [(f"structured #{k + 1}", structured_sequence(rng, 10_000)[0])
              for k in range(0 if args.quick else 4)]
    inputs.append(("random over 2 labels", [str(g) for g in rng.integers(1, 3, 10_000)]))
    inputs.append(("random over 12 labels", [str(g) for g in rng.choice(LABELS, 10_000)]))
    for name, goals in inputs:
        report, seconds = timed(induce_report, goals)
        assert expand(report.program, limit=10**7) == goals
        if args.quick:
            print(f"| {name} | {seconds:.2f} | {report.size} | - | - | - |")
            continue
        optimum, exact_time = timed(exact_size, goals)
        gap = 100 * (report.size - optimum) / optimum
        print(f"| {name} | {seconds:.2f} | {report.size} | {optimum} | {gap:.1f}% | {exact_time:.1f} |")

    print("\n## exact mode at 1,000 goals, worst cases (highly periodic input)\n")
    print("| input | time (s) | size |")
    print("|---|---:|---:|")
    worst = {"one goal 1,000 times": ["1"] * 1000,
             "period 2": ["1", "2"] * 500,
             "period 7 palindromic": (list("1234321") * 143)[:1000],
             "random over 2 labels": [str(g) for g in rng.integers(1, 3, 1000)]}
    for name, goals in worst.items():
        report, seconds = timed(induce_report, goals)
        print(f"| {name} | {seconds:.2f} | {report.size} |")

    print("\n## folded method against the exact size (folding forced above 400 goals)\n")
    print("| goals | exact size | folded size | gap | exact (s) | folded (s) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in (1000, 2500, 5000):
        goals, _ = structured_sequence(rng, n)
        exact, exact_time = timed(exact_size, goals)
        folded, folded_time = timed(folded_size, goals, 400)
        gap = 100 * (folded - exact) / exact
        print(f"| {n:,} | {exact} | {folded} | {gap:.1f}% | {exact_time:.2f} | {folded_time:.2f} |")

    print("\n## tolerant mode: a 10-goal patrol with 3 goals misread, K = 3\n")
    print("| goals | time (s) | size | exact size | noise found | noise injected |")
    print("|---:|---:|---:|---:|---|---|")
    for n in (50, 100, 400):
        goals, where = noisy_patrol(rng, n, 3)
        report, seconds = timed(induce_report, goals, 3)
        print(f"| {n} | {seconds:.2f} | {report.size} | {report.exact_size} | {report.noise} | "
              f"{where} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
