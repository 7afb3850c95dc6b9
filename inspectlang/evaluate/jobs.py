"""The job loop of an evaluation: run each job, stream each record, and let Ctrl-C keep what finished.

A job's record is a dataclass. Every finished record is appended to the result, written as
one JSON line to the records file (flushed, so an interrupted evaluation keeps it) and ticks
the progress bar. Jobs run in this process, in order, or in spawned worker processes, in
the order they finish. Ctrl-C stops the loop: the records so far come back, marked
interrupted.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable, Sequence


def run_jobs(jobs: Sequence, run: Callable[[Any], Any], make_bar: Callable[[], Any], *,
             records_file: str | Path | None = None, workers: int | None = None,
             worker_init: Callable[[], None] | None = None) -> tuple[list, bool]:
    """Run ``run(job)`` for every job; returns (records, interrupted).

    ``make_bar()`` makes the progress bar (after the records file is open). With ``workers``
    the jobs go to that many spawned processes (``run`` and ``worker_init`` must be picklable)
    and Ctrl-C cancels the jobs not yet started; without, they run here one after another.
    """
    records: list = []
    sink = open(records_file, "w", encoding="utf-8") if records_file is not None else None
    bar = make_bar()

    def finished(record) -> None:
        records.append(record)
        if sink is not None:
            sink.write(json.dumps(asdict(record)) + "\n")
            sink.flush()
        bar.update(1)

    try:
        if workers is None:
            interrupted = _in_process(jobs, run, finished)
        else:
            interrupted = _in_pool(jobs, run, finished, workers, worker_init)
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return records, interrupted


def _in_process(jobs, run, finished) -> bool:
    try:
        for job in jobs:
            finished(run(job))
    except KeyboardInterrupt:
        return True
    return False


def _in_pool(jobs, run, finished, workers: int, worker_init) -> bool:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    interrupted = False
    context = multiprocessing.get_context("spawn")  # never fork a process that holds torch threads
    with ProcessPoolExecutor(max_workers=workers, initializer=worker_init, mp_context=context) as pool:
        pending = {pool.submit(run, job) for job in jobs}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    finished(future.result())
        except KeyboardInterrupt:
            interrupted = True
            for future in pending:
                future.cancel()
    return interrupted
