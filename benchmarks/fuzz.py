"""The .insp fuzz harness of tests/fuzz, run long: throughput, outcomes, failures.

Feeds ``--count`` inputs (generated programs, mutations of them, hostile files; see
tests/fuzz/harness.py) through parse, check, size, pretty, fmt's line ends and expand,
and prints the inputs per second, the share of each outcome, the slowest input and
every input that broke a property (with the seed and index that reproduce it). Exits 1
when any did.

    .venv/bin/python benchmarks/fuzz.py --count 100000 [--seed 1] [--start 0]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository: tests.fuzz

from tests.fuzz.harness import FuzzInputs, run  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=10_000, help="inputs to run (default 10000)")
    parser.add_argument("--seed", type=int, default=1,
                        help="input seed (default 1; the CI test runs seed 0)")
    parser.add_argument("--start", type=int, default=0, help="index of the first input")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, {platform.machine()}; seed {args.seed}, "
          f"inputs {args.start} to {args.start + args.count - 1}", flush=True)
    began = time.perf_counter()
    step = max(args.count // 10, 1)

    def progress(tally):
        if tally.count % step == 0:
            print(f"  {tally.count:,} inputs, {len(tally.failures)} failures, "
                  f"{time.perf_counter() - began:,.0f} s", flush=True)

    tally = run(args.seed, args.count, args.start, on_progress=progress)
    wall = time.perf_counter() - began
    print(f"{tally.count:,} inputs ({tally.bytes / 1e6:,.1f} MB) in {wall:,.1f} s: "
          f"{tally.count / wall:,.0f} inputs/s, mean {1e3 * tally.seconds / tally.count:.1f} ms, "
          f"slowest {1e3 * tally.slowest[0]:,.0f} ms (input {tally.slowest[1]}, "
          f"{len(FuzzInputs(args.seed).input(tally.slowest[1])):,} bytes)")
    print("outcome | inputs | share")
    for kind, n in tally.kinds.most_common():
        print(f"{kind} | {n:,} | {100 * n / tally.count:.1f}%")
    print(f"failures: {len(tally.failures)}")
    for index, failure, data in tally.failures[:20]:
        print(f"  input {index}: {failure[:300]}\n    {data[:200]!r}")
    return 1 if tally.failures else 0


if __name__ == "__main__":
    sys.exit(main())
