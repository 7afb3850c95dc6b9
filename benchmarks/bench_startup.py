"""Start-up of the short commands against `python -c 'import lark'`, measured side by side.

Each round runs, in turn, ``python -c 'import lark'`` and ``inspectlang fmt --check``,
``check`` and ``expand`` on a small program (every command in a fresh process, as a
user or a pre-commit hook runs it); the rounds interleave the commands so that a
change in the machine's load reaches all of them alike. It prints the median and
the fastest wall time of each and the ratio of medians to ``import lark`` (the
target is <= 1.3), with the parse tables cached (the normal case) and, for
comparison, with the cache switched off (``INSPECTLANG_CACHE_DIR=``).

Bytecode is written to a temporary folder (PYTHONPYCACHEPREFIX), so that a
machine with PYTHONDONTWRITEBYTECODE set measures what users see, not the
compiler; one untimed warm-up round fills it.

With ``--baseline DIR`` (a checkout of other code, e.g. ``git archive COMMIT | tar -x -C DIR``)
every round also runs the three commands of that code (``PYTHONPATH=DIR``), interleaved with
this code's, so that a change is measured against the code before it under the same load; the
ratios of both are to the same ``import lark``.

    .venv/bin/python benchmarks/bench_startup.py [--rounds 21] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PROGRAM = """\
const ROUNDS = 2
execute(1)
repeat ROUNDS {
    palindrome(2, 3)
    execute(1)
    if timer() > 4 {
        break
    }
}
"""

LIBRARY = """\
[goals.1]
x = 2.0
y = 2.0

[goals.2]
x = 18.0
y = 2.0

[goals.3]
x = 18.0
y = 18.0

[[controllers]]
from = "origin"
to = "1"

[[controllers]]
from = "1"
to = "2"

[[controllers]]
from = "2"
to = "3"

[[controllers]]
from = "3"
to = "2"

[[controllers]]
from = "2"
to = "1"
"""


def _inspectlang() -> list[str]:
    """The installed console script beside this Python, as users run it (else ``-m``)."""
    script = Path(sys.executable).with_name("inspectlang")
    return [str(script)] if script.exists() else [sys.executable, "-m", "inspectlang"]


BASELINE = "base "  # prefix of the baseline's commands in the report


def commands(folder: Path, baseline: str | None = None) -> dict[str, tuple[list[str], dict]]:
    """Each command's argv and the environment it adds (the baseline's PYTHONPATH)."""
    program = str(folder / "route.insp")
    tool = _inspectlang()
    mine = {
        "fmt --check": tool + ["fmt", "--check", "-q", program],
        "check": tool + ["check", "-q", program],
        "expand": tool + ["expand", program],
    }
    cmds = {"import lark": ([sys.executable, "-c", "import lark"], {})}
    for name, argv in mine.items():
        if baseline:
            cmds[BASELINE + name] = (argv, {"PYTHONPATH": baseline})
        cmds[name] = (argv, {})
    return cmds


def measure(cmds: dict[str, tuple[list[str], dict]], env: dict, rounds: int) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {name: [] for name in cmds}
    for round_ in range(rounds + 1):
        for name, (argv, extra) in cmds.items():
            start = time.perf_counter()
            subprocess.run(argv, env=dict(env, **extra), check=True, stdout=subprocess.DEVNULL)
            if round_:  # round 0 writes bytecode and the parse tables
                times[name].append(time.perf_counter() - start)
    return times


def report(title: str, times: dict[str, list[float]]) -> None:
    base = statistics.median(times["import lark"])
    print(f"\n{title}")
    print(f"{'command':<18} {'median':>8} {'fastest':>8} {'x import lark':>14}")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:<18} {median * 1000:6.0f} ms {min(values) * 1000:5.0f} ms "
              f"{median / base:13.2f}x")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=21, help="timed rounds (default 21)")
    parser.add_argument("--baseline", metavar="DIR",
                        help="also run the commands of the code in DIR (PYTHONPATH), interleaved")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "route.insp").write_text(PROGRAM, encoding="utf-8")
        (folder / "library.toml").write_text(LIBRARY, encoding="utf-8")
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(PYTHONPYCACHEPREFIX=str(folder / "pycache"),
                   INSPECTLANG_CACHE_DIR=str(folder / "cache"))
        baseline = str(Path(args.baseline).resolve()) if args.baseline else None
        cmds = commands(folder, baseline)
        print(f"Python {platform.python_version()} on {platform.machine()}, "
              f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; "
              f"{args.rounds} rounds" + (f"; baseline {baseline}" if baseline else ""))
        report("parse tables cached (normal)", measure(cmds, env, args.rounds))
        report("no cache (INSPECTLANG_CACHE_DIR=)",
               measure(cmds, dict(env, INSPECTLANG_CACHE_DIR=""), max(args.rounds // 3, 3)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
