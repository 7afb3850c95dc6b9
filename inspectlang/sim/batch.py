"""Many scripted demonstrations at once, one process per core or Ray tasks; finished files survive Ctrl-C."""

from __future__ import annotations

import os
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from inspectlang.errors import DemoError, SimulationError


@dataclass(frozen=True)
class Job:
    """One demonstration to record: where it goes and everything that decides it."""

    rig: str  # shipped name or path
    route: str
    seed: int
    keep_left: bool
    time_limit: float | None
    path: str
    scatter: int = 0  # obstacles dropped on the route, a layout per seed (sim.scatter)
    operator: str = "scripted"  # who drives (sim.human.OPERATORS)


def plan_batch(rigs: Sequence[str], route: str, count: int, out_dir: str | Path, *,
               seed: int = 0, keep_left: bool = False, time_limit: float | None = None,
               scatter: int = 0, operator: str = "scripted") -> list[Job]:
    """``count`` demonstrations per rig, seeds ``seed .. seed+count-1``, named RIG-sSEED.npz
    (RIG-scatterN-sSEED.npz when each runs on a layout with ``scatter`` obstacles added,
    RIG-human-sSEED.npz when the human-like operator drives)."""
    from inspectlang.sim.rig import Rig

    if count < 1:
        raise SimulationError(f"count must be at least 1, not {count}")
    jobs = []
    for rig in rigs:
        name = Rig.load(rig).name  # fail fast on unknown rigs
        if scatter:
            name = f"{name}-scatter{scatter}"
        if operator != "scripted":
            name = f"{name}-{operator}"
        for k in range(count):
            path = Path(out_dir) / f"{name}-s{seed + k}.npz"
            jobs.append(Job(str(rig), route, seed + k, keep_left, time_limit, str(path), scatter,
                            operator))
    return jobs


def record_batch(jobs: Sequence[Job], *, workers: int | None = None, overwrite: bool = False,
                 progress: bool = True, backend: str = "local",
                 address: str | None = None) -> list[Path]:
    """Record every job (skipping files that already hold a valid demonstration unless
    ``overwrite``); returns the paths, in job order. Each file is saved atomically as its
    recording finishes, so an interrupted batch keeps what it finished and resumes from there.

    The recordings go through the execution seam (``inspectlang.parallel``): ``workers``
    spawned processes (one per core by default; one records here), or Ray tasks with
    ``backend="ray"`` (at most ``workers`` at once; the output folder must then be shared
    storage that every worker sees at the same path). Ctrl-C stops the workers at once and
    removes the files they had not finished.
    """
    from dataclasses import replace

    from inspectlang import parallel

    todo = [job for job in jobs if overwrite or not _valid(job.path)]
    if backend == "ray":
        todo = [replace(job, rig=parallel.shared_rig(job.rig), path=parallel.shared_path(job.path))
                for job in todo]
    else:
        workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
        workers = None if workers == 1 else workers  # one: in this process
    bar = _bar(progress, len(jobs), len(jobs) - len(todo))
    try:
        with closing(parallel.imap(record_job, todo, backend=backend, workers=workers,
                                   address=address)) as recorded:
            for _ in recorded:  # re-raises a worker's SimulationError
                _tick(bar)
    except BaseException:
        with parallel.interrupts_ignored():  # the workers have stopped: nothing writes any more
            _remove_partial_files(todo)
        raise
    finally:
        if bar is not None:
            bar.close()
    return [Path(job.path) for job in jobs]


def _remove_partial_files(jobs: Sequence[Job]) -> None:
    """Temporary files of recordings a stopped worker was saving (fileio.atomic_path names)."""
    for job in jobs:
        path = Path(job.path)
        for partial in path.parent.glob(f".{path.name}.*.tmp{path.suffix}"):
            partial.unlink(missing_ok=True)


def record_job(job: Job) -> str:
    """Record and save one job (runs in a worker process)."""
    from inspectlang.sim.scatter import record_scattered

    try:
        demo = record_scattered(job.rig, job.route, job.scatter, job.seed, keep_left=job.keep_left,
                                time_limit=job.time_limit, operator=job.operator)
    except SimulationError as err:  # say which of many recordings failed
        if err.file is None:
            err.file = job.path
        raise
    demo.save(job.path)
    return job.path


def _valid(path: str) -> bool:
    from inspectlang.sim.demo import Demonstration

    if not Path(path).is_file():
        return False
    try:
        Demonstration.load(path)
    except DemoError:
        return False
    return True


def _bar(progress: bool, total: int, done: int):
    if not progress:
        return None
    from inspectlang.progress import bar

    return bar(total=total, initial=done, desc="demonstrations", unit="demo")


def _tick(bar) -> None:
    if bar is not None:
        bar.update(1)
