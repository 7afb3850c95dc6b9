"""Atomic file writes: readers see the old file or the new one, never half of either."""

from __future__ import annotations

import os
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` in one step.

    For writers that want a file name (``numpy.savez``, ``torch.save``, matplotlib).
    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                   suffix=".tmp" + path.suffix)
    except OSError as err:
        raise _unwritable(path, err) from None
    os.close(fd)
    try:
        yield Path(tmp)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        os.chmod(tmp, _default_mode())  # mkstemp makes 0600; give what open() would have
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise _unwritable(path, err) from None


def _unwritable(path: Path, err: OSError) -> Exception:
    """The user-facing error for an output path that cannot be written (exit 2)."""
    from inspectlang.errors import UsageError

    blocker = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        reason = f"{blocker} is a file, not a folder"
    elif path.is_dir():
        reason = "it is a folder"
    else:
        reason = err.strerror or str(err)
    return UsageError(f"cannot write the output file: {reason}", file=str(path),
                      hint="choose an output path in a folder you can write to")


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: str | os.PathLike, data: str | bytes) -> None:
    """Write text (UTF-8) or bytes to ``path`` atomically."""
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")


# --- folder locks ------------------------------------------------------------------------

LOCK_FILE = ".inspectlang.lock"
_held: dict[Path, "_Held"] = {}  # folder -> this process's hold on it
_held_guard = threading.Lock()


@contextmanager
def folder_lock(folder: str | os.PathLike, *, wait: float = 60.0, purpose: str = "writing",
                error=None) -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (``fcntl.flock`` on ``folder/.inspectlang.lock``).

    Processes that write the same folder take turns: one waits up to ``wait`` seconds
    (0: not at all) for another to finish, then raises ``error`` (a class of the
    project's errors; UsageError by default) naming the process that holds the lock.
    The lock is reentrant within a process, so a function holding it may call one that
    takes it again. The lock file stays behind (deleting it would let a third process
    lock a different file); the kernel frees the lock when its holder exits or dies.
    """
    folder = Path(folder).resolve()
    with _held_guard:
        held = _held.setdefault(folder, _Held())
    if not held.thread_lock.acquire(timeout=max(wait, 0.0)):
        raise _busy(folder, "another thread of this process", wait, error)
    try:
        if held.depth == 0:
            held.handle = _flock(folder, wait, purpose, error)
        held.depth += 1
        try:
            yield folder
        finally:
            held.depth -= 1
            if held.depth == 0:
                held.handle.close()  # closing the file releases the flock
                held.handle = None
    finally:
        held.thread_lock.release()


class _Held:
    """This process's hold on one folder: a thread lock, how deep, the locked file."""

    def __init__(self):
        self.thread_lock = threading.RLock()
        self.depth = 0
        self.handle = None


def _flock(folder: Path, wait: float, purpose: str, error):
    """The lock file, opened and flock-ed (waiting up to ``wait`` s), with who holds it."""
    import fcntl
    import time

    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / LOCK_FILE, "a+", encoding="utf-8")
    except OSError as err:
        raise _unwritable(folder / LOCK_FILE, err) from None
    deadline = time.monotonic() + max(wait, 0.0)
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:
            if time.monotonic() >= deadline:
                handle.seek(0)
                holder = handle.read().strip() or "another process"
                handle.close()
                raise _busy(folder, holder, wait, error) from None
            time.sleep(0.05)
    handle.seek(0)
    handle.truncate()
    handle.write(f"pid {os.getpid()} ({purpose})\n")  # what a waiting process reports
    handle.flush()
    return handle


def _busy(folder: Path, holder: str, wait: float, error) -> Exception:
    from inspectlang.errors import UsageError

    waited = f"waited {wait:g} s; " if wait > 0 else ""
    return (error or UsageError)(
        f"the folder is in use by {holder}", file=str(folder),
        hint=f"{waited}let that command finish, then run this one again (two commands writing "
             "one library at once would lose each other's changes)")
