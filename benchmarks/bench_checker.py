"""Checker cost against parser cost on generated programs of 1k, 10k and 100k lines with nested loops.

Target (issue 4): checking costs at most as much as parsing (ratio <= 1.0) at 10k lines.
Run: .venv/bin/python benchmarks/bench_checker.py [--sizes 1000 10000 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from inspectlang.checker import ERROR, check
from inspectlang.language.parser import parse
from inspectlang.library import Library

RING = [str(i) for i in range(1, 9)]  # goals 1..8 round a ring corridor, driven both ways


def ring_library() -> Library:
    pairs = [("origin", "1")]
    for i, a in enumerate(RING):
        b = RING[(i + 1) % len(RING)]
        pairs += [(a, b), (b, a)]
    return Library.from_transitions(pairs)


def _step(goal: str, direction: int) -> str:
    return RING[(RING.index(goal) + direction) % len(RING)]


class _Writer:
    """Emits a program walking the ring, with nested repeats, ifs, breaks, palindromes and calls.

    It tracks where the robot is so that most moves are seen ones (as in a real program):
    loops and else branches walk back to where they began, procedures start and end at their
    own goal. Breaks still leave loops at other goals, so some errors remain.
    """

    def __init__(self, rng: np.random.Generator, lines: int, procedures: int = 16):
        self.rng = rng
        self.target = lines
        self.out: list[str] = []
        self.at = "origin"
        self.procedures = {f"leg{i}": RING[i % len(RING)] for i in range(procedures)}

    def emit(self, depth: int, text: str) -> None:
        self.out.append("    " * depth + text)

    def move(self, depth: int, goal: str) -> None:
        self.emit(depth, f"execute({goal})")
        self.at = goal

    def walk_to(self, depth: int, goal: str) -> None:
        while self.at != goal:
            if self.at == "origin":
                self.move(depth, "1")
                continue
            distance = (RING.index(goal) - RING.index(self.at)) % len(RING)
            self.move(depth, _step(self.at, 1 if distance <= len(RING) // 2 else -1))

    def block(self, depth: int, in_repeat: bool, budget: int, calls: bool = True) -> None:
        start = len(self.out)
        while len(self.out) - start < budget and len(self.out) < self.target:
            roll = self.rng.random()
            if self.at == "origin":
                self.move(depth, "1")
            elif roll < 0.12 and depth < 5:
                entry = self.at
                self.emit(depth, f"repeat {int(self.rng.integers(2, 5))} {{")
                self.block(depth + 1, True, int(self.rng.integers(3, 12)), calls)
                self.walk_to(depth + 1, entry)
                self.emit(depth, "}")
            elif roll < 0.20 and depth < 5:
                before = self.at
                self.emit(depth, f"if timer() > {int(self.rng.integers(10, 900))} {{")
                self.block(depth + 1, in_repeat, int(self.rng.integers(1, 5)), calls)
                after = self.at
                if in_repeat and self.rng.random() < 0.3:
                    self.emit(depth + 1, "break")
                    after = before
                if self.rng.random() < 0.5:
                    self.emit(depth, "} else {")
                    self.at = before
                    self.block(depth + 1, in_repeat, int(self.rng.integers(1, 5)), calls)
                    self.walk_to(depth + 1, after)
                else:
                    self.at = before  # without else the robot may still be where it was
                    self.emit(depth, "}")
                    continue
                self.emit(depth, "}")
            elif roll < 0.27:
                direction = 1 if self.rng.random() < 0.5 else -1
                goals = [_step(self.at, direction)]
                for _ in range(int(self.rng.integers(1, 4))):
                    goals.append(_step(goals[-1], direction))
                self.emit(depth, f"palindrome({', '.join(goals)})")
                self.at = goals[0]
            elif roll < 0.32 and calls:
                near = [n for n, g in self.procedures.items() if g in (_step(self.at, 1), _step(self.at, -1))]
                name = near[int(self.rng.integers(len(near)))]
                self.emit(depth, f"{name}()")
                self.at = self.procedures[name]
            else:
                self.move(depth, _step(self.at, 1 if self.rng.random() < 0.7 else -1))

    def program(self) -> str:
        for name, home in self.procedures.items():
            self.emit(0, f"def {name} {{")
            self.at = "origin"
            self.emit(1, f"execute({home})")
            self.at = home
            self.block(1, False, 8, calls=False)
            self.walk_to(1, home)
            self.emit(0, "}")
        self.at = "origin"
        while len(self.out) < self.target:
            self.block(0, False, self.target)
        return "\n".join(self.out) + "\n"


def generate(lines: int, seed: int) -> str:
    return _Writer(np.random.default_rng(seed), lines).program()


def best_of(repeats: int, fn) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    library = ring_library()
    print(f"# bench_checker  python {platform.python_version()}  {platform.machine()}  seed {args.seed}")
    print(f"{'lines':>8} {'statements':>10} {'parse s':>9} {'check s':>9} {'ratio':>6} {'errors':>7} {'warnings':>8}")
    for size in args.sizes:
        text = generate(size, args.seed)
        repeats = 3 if size <= 10_000 else 1
        parse_s, program = best_of(repeats, lambda: parse(text))
        check_s, found = best_of(repeats, lambda: check(program, library))
        errors = sum(d.severity == ERROR for d in found)
        statements = text.count("\n") - text.count("}")
        print(f"{text.count(chr(10)):>8} {statements:>10} {parse_s:>9.3f} {check_s:>9.3f} "
              f"{check_s / parse_s:>6.2f} {errors:>7} {len(found) - errors:>8}")


if __name__ == "__main__":
    main()
