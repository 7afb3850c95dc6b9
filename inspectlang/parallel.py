"""One execution seam for every parallel command: map a task over inputs, results as they finish.

:func:`imap` runs ``fn(item)`` for every item and yields ``(index, result)`` in the order
the runs finish. Two backends:

- ``local`` (the default; needs nothing beyond the standard library): with ``workers`` the
  items go to that many spawned processes, otherwise they run here one after another, in
  order.
- ``ray``: each item is a ``ray.remote`` task. It connects to the cluster at ``address``
  (or ``RAY_ADDRESS``), or else starts a local Ray with ``workers`` CPUs (every CPU when
  ``workers`` is None) and shuts it down when the map ends. Ray is imported only here and
  only then, so nothing else needs it (``pip install 'inspectlang[ray]'``). A worker that
  dies mid-task is replaced and its task run again (``RETRIES`` times), so nothing is lost;
  every index is yielded exactly once.

``fn`` and ``worker_init`` must be picklable (module-level functions) unless the map runs
in this process. ``worker_init`` runs once in each worker process before its first task.

``chunk`` puts several consecutive inputs in one task (a worker runs ``fn`` on each in turn),
for inputs so short that the cost of a task would dominate (about 1 ms a task locally, 5 ms
on Ray). Results are still yielded one per input, with its index, and do not depend on the
chunk size. ``chunk="auto"`` picks one from the inputs and the workers (:func:`auto_chunk`).
A task whose worker dies runs again whole.

Ctrl-C (or any exception, or closing the iterator) stops the map at once: worker processes
are stopped (local) or the tasks still running cancelled (ray), and whatever was yielded
before is the caller's to keep. Inside the pool's own code (a submit, a wait) Ctrl-C and
SIGTERM are held back and taken as that returns, at most ``POLL`` s later: raised there,
they could leave a lock held that the pool's thread, and Python's exit, wait on for ever.
Use it as ``with closing(imap(...)) as results`` so that an exception raised in the
caller's loop stops the workers too. An exception raised by ``fn`` is raised here, as
itself.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

BACKENDS = ("local", "ray")
RETRIES = 3  # Ray re-runs a task whose worker died this many times before giving up
AUTO_CHUNK_MOST = 16  # chunk="auto": at most this many inputs in one task
AUTO_TASKS_PER_WORKER = 4  # chunk="auto": at least this many tasks per worker, for balance


def imap(fn: Callable[[Any], Any], inputs: Sequence, *, backend: str = "local",
         workers: int | None = None, address: str | None = None,
         worker_init: Callable[[], None] | None = None,
         chunk: int | str = 1) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(inputs[index]))`` for every input, as each finishes (see the module)."""
    inputs = list(inputs)
    check_backend(backend, address)
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, not {workers}")
    if chunk != "auto" and (not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"chunk must be at least 1 or 'auto', not {chunk!r}")
    if backend == "ray":
        return _on_ray(fn, inputs, workers, address, worker_init, chunk)
    if workers is None:
        return _here(fn, inputs)
    return _in_processes(fn, inputs, workers, worker_init, chunk)


def auto_chunk(count: int, slots: int, most: int = AUTO_CHUNK_MOST) -> int:
    """Inputs per task for ``count`` inputs on ``slots`` workers: as many as leave each worker
    ``AUTO_TASKS_PER_WORKER`` tasks or more (so they finish together), at most ``most``."""
    return max(1, min(most, count // (AUTO_TASKS_PER_WORKER * max(slots, 1))))


def chunks(inputs: Sequence, size: int) -> list[tuple[int, list]]:
    """``(index of the first, items)`` of each run of ``size`` consecutive inputs."""
    return [(first, list(inputs[first:first + size])) for first in range(0, len(inputs), size)]


def run_chunk(fn: Callable[[Any], Any], items: Sequence) -> list:
    """One task: ``fn`` on each item of a chunk, in order."""
    return [fn(item) for item in items]


def check_backend(backend: str, address: str | None = None) -> None:
    """Refuse an unknown backend, an address without Ray, or Ray that is not installed."""
    from inspectlang.errors import UsageError

    if backend not in BACKENDS:
        raise UsageError(f"unknown backend {backend!r}", hint=f"use one of {', '.join(BACKENDS)}")
    if backend != "ray":
        if address:
            raise UsageError("--address names a Ray cluster", hint="add --backend ray")
        return
    try:
        import ray  # noqa: F401
    except ImportError:
        raise UsageError("the ray backend needs Ray, which is not installed",
                         hint="pip install 'inspectlang[ray]', or use --backend local") from None


def add_options(parser, workers_flag: str = "--workers") -> None:
    """``--backend`` and ``--address`` on a command whose processes ``workers_flag`` counts."""
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where the runs go: local processes (default) or Ray tasks")
    parser.add_argument("--address", metavar="ADDR",
                        help="the Ray cluster to connect to, e.g. auto or HOST:6379 (default: "
                             f"RAY_ADDRESS, else a new local Ray with {workers_flag} CPUs); "
                             "--backend ray only")


def add_chunk_option(parser, what: str, default: str = "1") -> None:
    """``--chunk N``: how many of the command's jobs (``what``) one task runs in turn."""
    parser.add_argument("--chunk", default=default, metavar="N",
                        help=f"{what} per task in worker processes or Ray tasks, for jobs so short "
                             f"that the cost of a task (about 1 ms locally, 5 ms on Ray) would "
                             f"dominate; 'auto': enough tasks for every worker, at most "
                             f"{AUTO_CHUNK_MOST} a task (default {default}; the results are the "
                             "same whatever it is)")


def parse_chunk(text: str) -> int | str:
    """The ``--chunk`` value: a whole number from 1, or ``auto``; else a UsageError."""
    from inspectlang.errors import UsageError

    if str(text) == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise UsageError(f"--chunk must be a whole number from 1, or auto, not {text!r}",
                         hint="e.g. --chunk 8, or --chunk auto")
    return value


def shared_path(path: str | os.PathLike) -> str:
    """``path`` as a task elsewhere opens it: absolute (a Ray worker's working folder is not
    the driver's; on a cluster the folder must be shared storage mounted at the same path)."""
    return str(Path(path).resolve())


def shared_rig(rig: str) -> str:
    """A rig argument for a task elsewhere: a shipped name as it is, a rig file absolute."""
    text = str(rig)
    if Path(text).suffix == ".toml" or "/" in text or Path(text).is_file():
        return shared_path(text)
    return text


# --- local -------------------------------------------------------------------------------


def _here(fn, inputs) -> Iterator[tuple[int, Any]]:
    for index, item in enumerate(inputs):
        yield index, fn(item)


def _in_processes(fn, inputs, workers: int, worker_init, chunk) -> Iterator[tuple[int, Any]]:
    """A spawned process pool (never fork a process that holds torch threads), one task per
    chunk of inputs. Workers ignore Ctrl-C: the main process alone handles it and stops them
    at once."""
    if not inputs:
        return
    size = auto_chunk(len(inputs), workers) if chunk == "auto" else chunk
    tasks = chunks(inputs, size)
    slots = min(workers, len(tasks))
    pool = None
    finished = False
    try:
        # The imports too: Python swallows a KeyboardInterrupt raised in the import system's
        # own clean-up (a weakref callback), and the batch would run on as if not pressed.
        with _workers_starting():
            from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

            context = _spawn_context()  # knows every worker the pool starts, half started too
            pool = ProcessPoolExecutor(max_workers=slots, initializer=_local_init,
                                       initargs=(worker_init,), mp_context=context)
        futures = {}
        for first, items in tasks:
            may_start_a_worker = len(context.processes) < slots
            with _workers_starting() if may_start_a_worker else _interrupts_deferred():
                futures[pool.submit(run_chunk, fn, items)] = first
        pending = set(futures)
        while pending:
            with _interrupts_deferred():
                done, pending = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
                outcomes = _outcomes(done, futures)
            for first, results, error in outcomes:
                if error is not None:
                    raise error  # the worker's exception, as itself
                for offset, result in enumerate(results):
                    yield first + offset, result
        finished = True
    finally:
        if finished:
            with _interrupts_deferred():
                pool.shutdown(wait=True)
        elif pool is not None:
            _stop_surely(pool, context)


POLL = 0.1  # seconds the pool waits at a time, so that a Ctrl-C held back is taken this soon


def _outcomes(done, futures) -> list[tuple[int, list, BaseException | None]]:
    """``(index of the first input, results, exception)`` of each finished task, in input
    order, read in one go (reading a future takes its lock: see :func:`_interrupts_deferred`)."""
    outcomes = []
    for future in sorted(done, key=futures.get):
        error = future.exception()
        outcomes.append((futures[future], [] if error else future.result(), error))
    return outcomes


def _local_init(worker_init) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if hasattr(signal, "pthread_sigmask"):  # it started blocked (_workers_starting)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if worker_init is not None:
        worker_init()


def _spawn_context():
    """The spawn context for one pool, with a list of every worker process made through it
    (``.processes``): the pool's own books miss a worker whose start was cut short."""
    from multiprocessing.context import SpawnContext, SpawnProcess

    class Context(SpawnContext):
        def __init__(self):
            super().__init__()
            self.processes: list = []

        def Process(self, *args, **kwargs):  # noqa: N802 (multiprocessing's name)
            process = SpawnProcess(*args, **kwargs)
            self.processes.append(process)
            return process

    return Context()


@contextmanager
def _workers_starting():
    """Around a step that may start a worker process. Ctrl-C and SIGTERM are held back and
    taken when the step ends (:func:`_interrupts_deferred`): cut short, the step would leave a
    worker running that the pool does not know of, which nothing stops (or which Python waits
    for at exit, for ever). And the worker starts with SIGINT blocked, until its init ignores
    it (``_local_init``): a terminal's Ctrl-C reaches the whole process group, a worker still
    starting up included."""
    with _interrupts_deferred():
        with _sigint_blocked():  # on leaving, a pending Ctrl-C comes (and is held back)
            yield


DEFERRED_SIGNALS = ("SIGINT", "SIGTERM")


@contextmanager
def _interrupts_deferred():
    """Ctrl-C and SIGTERM held back in the block and taken as it ends, however it ends. Their
    Python handlers raise (KeyboardInterrupt; the command line's Terminated) wherever the main
    thread is. Raised inside the pool's own code, between its taking a future's lock and its
    letting go, that leaves the lock held: the pool's manager thread waits on it for ever, and
    so does Python's exit, which joins that thread. Only handlers written in Python are held
    back; a signal left to the system's default is not Python's to hold."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():  # not raised here
        yield
        return
    noted: list = []
    previous: dict = {}
    try:
        for name in DEFERRED_SIGNALS:
            signum = getattr(signal, name, None)
            handler = signal.getsignal(signum) if signum is not None else None
            if callable(handler):
                previous[signum] = handler
                signal.signal(signum, lambda number, frame: noted.append(number))
        yield
    finally:
        _put_back_all(previous)  # runs a signal still pending (noted) first
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)  # as if it came now: its handler raises, as a rule


@contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread (so in the processes it starts) for the duration, where the
    platform can block signals; the mask as it was afterwards."""
    import signal

    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


STOP_GRACE = 3.0  # seconds a stopped worker has to exit after SIGTERM before it is killed


def _stop_surely(pool, context) -> None:
    """:func:`_stop` with Ctrl-C held off, carried through even when Ctrl-C is pressed again
    before it is held off; a press it had to catch is raised once the workers have stopped."""
    pressed = False
    while True:
        try:
            with interrupts_ignored():
                _stop(pool, context)
            break
        except KeyboardInterrupt:
            pressed = True  # _stop may run again: every step of it may
    if pressed:
        raise KeyboardInterrupt


def _stop(pool, context) -> None:
    """Cancel what has not started and stop the workers now (not after their current task):
    every worker made through ``context``, whether or not the pool knew of it; SIGTERM, then
    SIGKILL for one still running ``STOP_GRACE`` s later (it ignores or handles SIGTERM). The
    pool's manager thread is joined, so none is left to Python's exit, where a second Ctrl-C
    would interrupt Python's own shutdown with a traceback."""
    import time
    from multiprocessing.connection import wait

    manager = getattr(pool, "_executor_manager_thread", None)  # shutdown forgets it
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + STOP_GRACE
    stopped: list = []
    while True:
        new = [p for p in list(context.processes)  # a copy: the manager thread may add one
               if getattr(p, "_popen", None) is not None and p not in stopped]
        for process in new:
            process.terminate()  # nothing if it has exited
        running = {p.sentinel: p for p in new if p.exitcode is None}
        if running:
            exited = wait(list(running), max(0.0, deadline - time.monotonic()))
            for sentinel in set(running) - set(exited):
                running[sentinel].kill()
        for process in new:
            process.join(timeout=max(0.0, deadline - time.monotonic()) + 1.0)
        stopped += new
        if manager is not None:  # its workers gone, it ends at once
            manager.join(timeout=max(0.0, deadline - time.monotonic()) + 1.0)
        if not new:  # else the manager may have started a worker meanwhile: stop that one too
            break


@contextmanager
def interrupts_ignored():
    """Hold Ctrl-C off while cleaning up (only the main thread may change signal handlers).
    A Ctrl-C still pending as the block begins (pressed again while the first unwound to
    here) is taken as one pressed in the block."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    while True:
        try:
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # first runs one pending
            break
        except KeyboardInterrupt:
            continue
    try:
        yield
    finally:
        _put_back(previous)


def _put_back_all(handlers: dict) -> None:
    """Every signal's handler set back (``{signum: handler}``), even where putting one back
    raises; the first exception raised then goes on once all are back."""
    error = None
    for signum, handler in handlers.items():
        try:
            _put_back(handler, signum)
        except BaseException as raised:  # noqa: BLE001 (re-raised below)
            error = error or raised
    if error is not None:
        raise error


def _put_back(handler, signum=None) -> None:
    """The handler of ``signum`` (default SIGINT) set back to ``handler``. ``signal.signal``
    first runs the handlers of signals pending, and when one raises (a test's timeout, say) it
    sets nothing: set it then all the same, and let that exception go on, or the signal stays
    ignored (or held back) for good."""
    import signal

    signum = signal.SIGINT if signum is None else signum
    try:
        signal.signal(signum, handler)
    except BaseException:
        signal.signal(signum, handler)  # the handler that raised has run
        raise


# --- ray ---------------------------------------------------------------------------------

_remote = None  # the ray.remote wrapper of _call, made once per driver
_initialised: set = set()  # worker_init functions run in this (worker) process


def _on_ray(fn, inputs, workers, address, worker_init, chunk) -> Iterator[tuple[int, Any]]:
    """Tasks on Ray, one per chunk of inputs, at most ``workers`` in flight (every CPU of the
    cluster when None)."""
    import ray

    if not inputs:
        return
    started = connect(address, workers)
    try:
        remote = _remote_call(ray)
        limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        size = auto_chunk(len(inputs), limit) if chunk == "auto" else chunk
        fn_ref = ray.put(fn)  # once, not with every task
        waiting = iter(chunks(inputs, size))
        running: dict = {}

        def submit(count: int) -> None:
            for first, items in _take(waiting, count):
                running[remote.remote(fn_ref, items, worker_init)] = first

        submit(limit)
        try:
            while running:
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    first = running.pop(ref)
                    for offset, result in enumerate(_get(ray, ref)):
                        yield first + offset, result
                submit(limit - len(running))
        finally:
            if running:
                with interrupts_ignored():
                    for ref in running:
                        ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


def connect(address: str | None = None, workers: int | None = None) -> bool:
    """Connect to Ray unless this process already is: to ``address`` or ``RAY_ADDRESS``, else
    a new local Ray with ``workers`` CPUs. Returns whether this call connected (then the
    caller shuts it down)."""
    import logging

    import ray

    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    options = dict(logging_level=logging.WARNING, log_to_driver=True)
    if address:
        ray.init(address=address, **options)
    else:
        ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, **options)
    return True


def _remote_call(ray):
    global _remote
    if _remote is None:
        _remote = ray.remote(num_cpus=1, max_retries=RETRIES)(_call)
    return _remote


def _call(fn, items, worker_init):
    """One task in a Ray worker: the worker's init once, then ``fn`` on each item of the chunk."""
    if worker_init is not None and worker_init not in _initialised:
        worker_init()
        _initialised.add(worker_init)
    return run_chunk(fn, items)


def _get(ray, ref):
    """The task's result; the task's own exception raised as itself, not wrapped."""
    from ray.exceptions import RayTaskError

    try:
        return ray.get(ref)
    except RayTaskError as err:
        cause = getattr(err, "cause", None)
        if isinstance(cause, BaseException):
            raise cause from None
        raise


def _take(iterator, count: int):
    for _ in range(max(count, 0)):
        try:
            yield next(iterator)
        except StopIteration:
            return
