"""The execution seam's backends side by side (issue 20): `evaluate control` on local processes
and on Ray at 1 and 2 workers, in the same run, and the cost per task of each backend.

1. Speed-up. A tiny evaluation (a two-goal program on the `default` rig, the proportional
   controller, ``--seeds`` seeds (runs of about 0.1 s each); a library written by hand, so no inference or training
   runs first) through ``evaluate.control.evaluate`` with backend local at 1 and 2 workers
   and ray at 1 and 2 workers. A local run starts its processes (and so imports torch in
   each) every time, as the command does. For each ray row a fresh local Ray with 2 CPUs
   is started (its start is printed apart) and the evaluation run twice: cold (Ray's
   workers start and import everything on their first task) and warm (workers kept from
   the cold run, as on a cluster that runs sweep after sweep). Every row's runs.jsonl is checked to be
   the same file.
2. Overhead per task. ``abs`` over N integers and over 1: (time(N) - time(1)) / (N - 1) per
   backend (in this process, a local pool of 2, Ray with 2 workers), which leaves out each
   backend's start; for the pool and Ray, with one input a task and with ``chunk`` 16 and
   ``"auto"`` (several inputs a task, ``parallel.imap``), so the cost per input is compared.

    .venv/bin/python benchmarks/bench_parallel.py [--seeds 48] [--tasks 400] [--overhead-only]
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

LIBRARY = """start = "origin"
rig = "default"

[goals.1]
x = 2.512
y = 2.637
kind = "visiting"

[goals.2]
x = 2.488
y = 17.486
kind = "visiting"

[[controllers]]
from = "origin"
to = "1"

[[controllers]]
from = "1"
to = "2"
duration = 19.2
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=48, help="runs of the evaluation (default 48)")
    parser.add_argument("--tasks", type=int, default=400, help="short tasks per backend (default 400)")
    parser.add_argument("--overhead-only", action="store_true",
                        help="only the overhead per short task (part 2)")
    args = parser.parse_args()
    import ray

    from inspectlang.evaluate.control import evaluate

    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"ray {ray.__version__}, load average {os.getloadavg()[0]:.1f} at the start\n")
    if args.overhead_only:
        overhead(args.tasks)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "lib").mkdir()
        (tmp / "lib" / "library.toml").write_text(LIBRARY)
        program = tmp / "p.insp"
        program.write_text("execute(1)\nexecute(2)\n")

        def timed(backend: str, workers: int, name: str) -> tuple[float, bytes]:
            runs = tmp / f"{name}.jsonl"
            started = time.perf_counter()
            evaluate(tmp / "lib", ["default"], [program], args.seeds, ("proportional",),
                     workers=workers, runs_file=runs, progress=False, backend=backend, resume=False)
            return time.perf_counter() - started, runs.read_bytes()

        rows = [("local", 1, "", *timed("local", 1, "l1")), ("local", 2, "", *timed("local", 2, "l2"))]
        starts = []
        for workers in (1, 2):
            started = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
            starts.append(time.perf_counter() - started)
            rows.append(("ray", workers, "cold", *timed("ray", workers, f"r{workers}c")))
            rows.append(("ray", workers, "warm", *timed("ray", workers, f"r{workers}w")))
            if workers == 1:
                ray.shutdown()
        same = len({row[4] for row in rows}) == 1
        print(f"## evaluate control, {args.seeds} runs (proportional, default rig, two goals)\n")
        print("| backend | workers | Ray workers | wall (s) | runs / s | speed-up vs local 1 |")
        print("|---|---:|---|---:|---:|---:|")
        base = rows[0][3]
        for backend, workers, state, wall, _ in rows:
            print(f"| {backend} | {workers} | {state or '-'} | {wall:.1f} | {args.seeds / wall:.2f} | "
                  f"{base / wall:.2f} |")
        print(f"\nRay start (ray.init, local, 2 CPUs): {min(starts):.1f}-{max(starts):.1f} s, not in "
              f"the rows. "
              f"runs.jsonl the same file on every row: {same}\n")
        overhead(args.tasks)
        ray.shutdown()
    return 0 if same else 1


def overhead(n: int) -> None:
    """The cost per short input of each backend, one input a task or several (``chunk``):
    (wall for N inputs - wall for two tasks' worth) / the difference, so that both walls
    start the same two workers and the start is left out."""
    import ray

    from inspectlang import parallel

    def run(backend, workers, count, chunk) -> float:
        started = time.perf_counter()
        results = dict(parallel.imap(abs, range(count), backend=backend, workers=workers,
                                     chunk=chunk))
        assert results == {i: i for i in range(count)}
        return time.perf_counter() - started

    started = not ray.is_initialized()
    if started:  # once for every Ray row, its start left out as the local pool's is
        ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    print(f"## overhead per short input (abs of an integer), {n} inputs\n")
    print("| backend | workers | inputs a task | wall for 2 tasks (s) | wall for N (s) "
          "| per input (ms) |")
    print("|---|---|---:|---:|---:|---:|")
    for backend, workers, chunk in [("local", None, 1)] + [
            (backend, 2, chunk) for backend in ("local", "ray") for chunk in (1, 4, 16)]:
        run(backend, workers, 2 * chunk, chunk)  # warm: imports, Ray's workers
        few = run(backend, workers, 2 * chunk, chunk)
        many = run(backend, workers, n, chunk)
        label = "here" if workers is None else str(workers)
        print(f"| {backend} | {label} | {chunk} | {few:.3f} | {many:.3f} | "
              f"{1000 * (many - few) / (n - 2 * chunk):.3f} |")
    print(f"\n(chunk='auto' puts {parallel.auto_chunk(n, 2)} inputs in a task for {n} inputs on "
          "2 workers)")
    if started:
        ray.shutdown()


if __name__ == "__main__":
    sys.exit(main())
