"""Parse, format and expand throughput of the .insp language on generated programs.

Prints, for programs of 1k, 10k and 100k lines, lines per second of:
a bare Lark LALR parse of the same text with the same grammar and no
transformer (the floor this code stands on), ``parse`` (AST with positions,
comments, semantic checks), ``pretty``, parse + pretty, and ``expand``; the
ratio (parse + pretty) / bare (and against a bare parse that, like ``parse``,
pauses the garbage collector); and the peak memory of ``parse`` per line
(tracemalloc), which should stay flat as programs grow.

Then one long line: ``execute(1) `` repeated up to 1 MB on a single line, after a blank
line and without one, parsed at 1/4, 1/2 and 1 MB. Seconds per MB stay level when
parsing is linear (a blank line once made every statement search back to the line
start: 26 s for 1 MB, 127 s for 2 MB).

    .venv/bin/python benchmarks/bench_language.py [--sizes 1000 10000 100000] [--repeats 3]
        [--long-line 0.25 0.5 1] [--only-long-line]
"""

from __future__ import annotations

import argparse
import gc
import platform
import time
import tracemalloc

from lark import Lark

from inspectlang.language.expand import expand
from inspectlang.language.parser import grammar_text, parse
from inspectlang.language.printer import pretty

# 16 lines using every construct, a comment of each kind and a blank line
CHUNK = """# section {i}
const T{i} = {i}.5
def visit{i} {{
    execute({i})  # the area
    palindrome(1W, 2, 3)
}}

repeat 3 {{
    execute(2N)
    if timer() > T{i} and not timer() >= 9 {{
        visit{i}()
        break
    }} else {{
        execute(dock)
    }}
}}
"""


def generate(lines: int) -> str:
    """A valid program of about ``lines`` lines."""
    chunks, count, index = [], 0, 0
    while count < lines:
        chunk = CHUNK.format(i=index)
        chunks.append(chunk)
        count += chunk.count("\n")
        index += 1
    return "".join(chunks)


def best_time(function, repeats: int) -> float:
    """Least CPU time of ``repeats`` runs (CPU time: other load on a shared machine
    inflates wall time, much less this process's own time)."""
    best = float("inf")
    for _ in range(repeats):
        gc.collect()
        start = time.process_time()
        function()
        best = min(best, time.process_time() - start)
    return best


def _without_gc(function, *args):
    gc.disable()
    try:
        return function(*args)
    finally:
        gc.enable()


def peak_memory(function) -> int:
    gc.collect()
    tracemalloc.start()
    try:
        function()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def measure(lines: int, repeats: int, bare: Lark) -> dict:
    text = generate(lines)
    n = text.count("\n")
    program = parse(text)
    timings = {}
    # interleave the measurements so that load on a shared machine hits both alike
    for _ in range(repeats):
        timings["bare"] = min(timings.get("bare", 1e9), best_time(lambda: bare.parse(text), 1))
        timings["bare_nogc"] = min(timings.get("bare_nogc", 1e9),
                                   best_time(lambda: _without_gc(bare.parse, text), 1))
        timings["parse"] = min(timings.get("parse", 1e9), best_time(lambda: parse(text), 1))
        timings["parse+pretty"] = min(timings.get("parse+pretty", 1e9),
                                      best_time(lambda: pretty(parse(text)), 1))
    timings["pretty"] = best_time(lambda: pretty(program), repeats)
    goals = []
    timings["expand"] = best_time(lambda: goals.append(len(expand(program))), repeats)
    return {
        "lines": n,
        "timings": timings,
        "executes": goals[-1],
        "memory": peak_memory(lambda: parse(text)),
        "bare_memory": peak_memory(lambda: bare.parse(text)),
    }


def long_line(megabytes: float, blank: bool) -> str:
    """``execute(1) `` repeated to about ``megabytes`` MB on one line (after a blank line)."""
    statement = "execute(1) "
    return ("\n\n" if blank else "") + statement * int(megabytes * 1e6 / len(statement))


def long_line_table(sizes: list[float]) -> None:
    print("one line | statements | parse s, after a blank line | s/MB | parse s, no blank line "
          "| s/MB")
    for megabytes in sizes:
        cells = [f"{megabytes:g} MB", f"{int(megabytes * 1e6 / 11):,}"]
        for blank in (True, False):
            text = long_line(megabytes, blank)
            seconds = best_time(lambda: parse(text), 1)
            cells += [f"{seconds:.2f}", f"{seconds / (len(text) / 1e6):.2f}"]
        print(" | ".join(cells), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs per figure up to 20k lines (the best counts); 2 above")
    parser.add_argument("--long-line", type=float, nargs="+", default=[0.25, 0.5, 1.0],
                        metavar="MB", help="sizes of the one-line programs (default 0.25 0.5 1)")
    parser.add_argument("--only-long-line", action="store_true",
                        help="skip the table of generated programs")
    args = parser.parse_args()
    if args.only_long_line:
        parse("execute(1)")
        long_line_table(args.long_line)
        return
    bare = Lark(grammar_text(), parser="lalr")  # same grammar and lexer, builds a parse tree
    parse("execute(1)")  # build the real parser outside the timings
    print(f"python {platform.python_version()}, {platform.machine()}, "
          f"CPU time, best of {args.repeats} (2 above 20k lines)")
    header = ("lines", "bare l/s", "parse l/s", "pretty l/s", "parse+pretty l/s",
              "ratio to bare", "ratio to bare, gc paused", "expand l/s", "expand exec/s", "parse KiB peak", "B/line",
              "bare B/line")
    print(" | ".join(header))
    for size in args.sizes:
        repeats = args.repeats if size <= 20_000 else 2
        row = measure(size, repeats, bare)
        t, n = row["timings"], row["lines"]
        print(" | ".join([
            f"{n}",
            f"{n / t['bare']:,.0f}",
            f"{n / t['parse']:,.0f}",
            f"{n / t['pretty']:,.0f}",
            f"{n / t['parse+pretty']:,.0f}",
            f"{t['parse+pretty'] / t['bare']:.2f}x",
            f"{t['parse+pretty'] / t['bare_nogc']:.2f}x",
            f"{n / t['expand']:,.0f}",
            f"{row['executes'] / t['expand']:,.0f}",
            f"{row['memory'] / 1024:,.0f}",
            f"{row['memory'] / n:,.0f}",
            f"{row['bare_memory'] / n:,.0f}",
        ]), flush=True)
    long_line_table(args.long_line)


if __name__ == "__main__":
    main()
