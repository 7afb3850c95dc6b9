"""The job loop of an evaluation: run each job, stream each record, and let Ctrl-C keep what finished.

A job's record is a dataclass. Every finished record is appended to the result, written as
one JSON line to the records file (one write, flushed, so an interrupted evaluation keeps
it) and ticks the progress bar. Jobs run through the execution seam (``inspectlang.parallel``):
in this process, in order, or in worker processes or Ray tasks, in the order they finish.
Ctrl-C stops the loop: the records so far come back, marked interrupted.

:func:`resume` makes a sweep resumable: it reads back the records of an earlier, interrupted
run of the same sweep (same settings) so the caller runs only the jobs still missing.
"""

from __future__ import annotations

import json
from contextlib import closing
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence


def run_jobs(jobs: Sequence, run: Callable[[Any], Any], make_bar: Callable[[], Any], *,
             records_file: str | Path | None = None, workers: int | None = None,
             worker_init: Callable[[], None] | None = None, backend: str = "local",
             address: str | None = None, done: Sequence = (),
             chunk: int | str = 1,
             on_record: Callable[[Any], None] | None = None) -> tuple[list, bool]:
    """Run ``run(job)`` for every job; returns (records, interrupted).

    ``make_bar()`` makes the progress bar (after the records file is open). With ``workers``
    (or ``backend="ray"``) the jobs go to worker processes or Ray tasks (``run`` and
    ``worker_init`` must be picklable), ``chunk`` jobs a task, and Ctrl-C stops them;
    without, they run here one after another. ``done`` are records of an earlier run (see
    :func:`resume`): they lead the result and the records file is appended to, not started
    afresh. ``on_record(record)`` is called for each new record as it arrives.
    """
    from inspectlang import parallel

    records: list = list(done)
    sink = open(records_file, "a" if done else "w", encoding="utf-8") \
        if records_file is not None else None
    bar = make_bar()
    if done:
        bar.update(len(done))

    def finished(record) -> None:
        records.append(record)
        if sink is not None:
            sink.write(json.dumps(asdict(record)) + "\n")  # one write: a whole line or none
            sink.flush()
        bar.update(1)
        if on_record is not None:
            on_record(record)

    interrupted = False
    try:
        with closing(parallel.imap(run, jobs, backend=backend, workers=workers,
                                   address=address, worker_init=worker_init,
                                   chunk=chunk)) as results:
            for _, record in results:
                finished(record)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return records, interrupted


def one_thread() -> None:
    """A worker's init: torch on one thread, as many workers share the cores."""
    import torch

    torch.set_num_threads(1)


def settings_path(records_file: str | Path) -> Path:
    """Where the settings of the sweep whose records are in ``records_file`` are kept."""
    path = Path(records_file)
    return path.with_name(f"{path.stem}.settings.json")


def resume(records_file: str | Path, settings: dict, record_type: type,
           key: Callable[[Any], Any], wanted: Iterable | None = None, keep: bool = True) -> list:
    """The records of an earlier run of this sweep, to be skipped; [] to start afresh.

    The records file is kept when its settings file holds the same ``settings`` (everything
    that decides a run besides the jobs themselves) and ``keep`` (False: start afresh
    whatever the file holds). Lines cut short by a kill and repeated records are dropped, and
    so are records whose ``key(record)`` is not in ``wanted`` (when given). The file is
    rewritten with the records kept, and the settings saved, before any job runs.
    """
    from inspectlang.fileio import write_atomic

    path = Path(records_file)
    meta = settings_path(path)
    text = json.dumps(settings, sort_keys=True, indent=1) + "\n"
    records: list = []
    if keep and path.is_file() and meta.is_file() and meta.read_text(encoding="utf-8") == text:
        wanted = None if wanted is None else set(wanted)
        seen = set()
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                record = from_json(record_type, json.loads(line))
            except (ValueError, TypeError):
                continue  # a line cut short when the process was killed
            k = key(record)
            if k in seen or (wanted is not None and k not in wanted):
                continue
            seen.add(k)
            records.append(record)
    write_records(path, records)  # first: a stale settings file then never vouches for new records
    write_atomic(meta, text)
    return records


def write_records(path: str | Path, records: Sequence) -> None:
    """The records file, one JSON line per record, written atomically (e.g. sorted, at the end)."""
    from inspectlang.fileio import write_atomic

    write_atomic(path, "".join(json.dumps(asdict(r)) + "\n" for r in records))


def from_json(record_type: type, data: dict):
    """A record from its JSON line (JSON lists back to the tuples the record holds). A record
    type with a ``from_json(data)`` class method (one that holds other records) reads itself."""
    reader = getattr(record_type, "from_json", None)
    if reader is not None:
        return reader(data)
    return flat_record(record_type, data)


def flat_record(record_type: type, data: dict):
    """A record of plain fields from its JSON data; TypeError when it is not one."""
    names = {f.name for f in fields(record_type)}
    if not isinstance(data, dict) or set(data) - names:
        raise TypeError(f"not a {record_type.__name__} record")
    return record_type(**{k: _tuples(v) for k, v in data.items()})


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def digest(*paths: str | Path) -> str:
    """A short digest of files' contents (missing files count as empty), for sweep settings."""
    import hashlib

    h = hashlib.sha256()
    for p in paths:
        p = Path(p)
        h.update(str(p.name).encode() + b"\0")
        if p.is_file():
            h.update(p.read_bytes())
        h.update(b"\1")
    return h.hexdigest()[:16]
