"""``dataclasses.dataclass``, with the methods it generates compiled once per machine, not at every start.

The dataclass module writes each method it generates (``__init__``; ``__setattr__`` and
``__delattr__`` of a frozen class; ``__eq__``, ``__repr__``...) as source text and compiles it
with ``exec`` when the class is defined, about 0.3 ms a method on the 2-core machine. For the
classes that ``fmt``, ``check`` and ``expand`` import (the AST's 17, the errors', the library's,
the checker's) that compiling was the largest part of their start-up beyond ``import lark``
(docs/benchmarks.md, "Start-up, tenth session").

:func:`dataclass` is ``dataclasses.dataclass`` with one difference: while it defines a class,
the dataclass module's ``exec`` takes the code object compiled from the same text from a file
in the user's cache folder (:mod:`inspectlang.cachedir`, beside the parse tables), keyed by the
text itself. The classes are the same ones: the text is compiled as ``exec`` compiles it called
from dataclasses.py (no ``__future__`` flags, this interpreter's optimisation level) and runs
with the globals and locals the dataclass module gives. A text not in the file is compiled
then, and the file is rewritten when the process exits; a file that is missing, damaged or
written by another Python only means compiling. With the cache switched off
(``INSPECTLANG_CACHE_DIR=``) nothing changes at all. The file holds code that runs, as the
parse tables' pickle does: the folder is the user's own.
"""

from __future__ import annotations

import dataclasses
import marshal
import os
import sys
import threading
from types import CodeType

__all__ = ["dataclass"]

_ENTRIES = 4096  # past this many texts the file keeps only the ones of the process writing it


class _CodeCache:
    """Code objects by source text, loaded from ``path`` at first use and saved at exit. The file
    holds each code object marshalled on its own, read back only when its class is defined (a
    command defines some of the classes only)."""

    def __init__(self, path):
        self.path = path
        self.codes: dict | None = None
        self.used: dict[str, CodeType] = {}
        self.missed = False

    def code(self, text: str) -> CodeType:
        """The code ``exec(text)`` would compile, from the file when it is there."""
        if self.codes is None:
            self.codes = _read(self.path)
        code = self.codes.get(text)
        if type(code) is bytes:
            try:
                code = marshal.loads(code)
            except (EOFError, ValueError, TypeError):
                code = None
        if type(code) is not CodeType:
            code = compile(text, "<string>", "exec", dont_inherit=True)
            self.codes[text] = code
            if not self.missed:
                self.missed = True
                import atexit

                atexit.register(self.save)
        self.used[text] = code
        return code

    def save(self) -> None:
        """Write the texts met to the file (with the ones another process wrote meanwhile); a
        folder that cannot be written is left as it is."""
        codes = _read(self.path)
        codes.update(self.used)
        if len(codes) > _ENTRIES:
            codes = dict(self.used)
        codes = {text: code if type(code) is bytes else marshal.dumps(code)
                 for text, code in codes.items()}
        temp = f"{self.path}.{os.getpid()}.tmp"
        try:
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
            with open(temp, "wb") as file:
                file.write(marshal.dumps(codes))
            os.replace(temp, self.path)
        except (OSError, ValueError):
            try:
                os.unlink(temp)
            except OSError:
                pass


def _read(path) -> dict:
    try:
        with open(path, "rb") as file:
            data = file.read()  # marshal.load(file) reads it in many small pieces: slower
        codes = marshal.loads(data)
    except (OSError, EOFError, ValueError, TypeError):
        return {}
    return codes if isinstance(codes, dict) else {}


def _cache_path() -> str | None:
    from inspectlang.cachedir import user_cache_dir

    try:
        folder = user_cache_dir()
    except RuntimeError:  # no home folder to be found
        return None
    if folder is None:
        return None
    # code objects are read back by the same Python only: its exact version (the bytecode's magic
    # number changes with it, between feature releases and their alphas), and its -O level
    tag = f"{sys.implementation.cache_tag}-{sys.hexversion:x}-O{sys.flags.optimize}"
    return os.path.join(folder, f"dataclass-code-{tag}.marshal")


_CACHE: _CodeCache | None = None
_CACHE_READY = False
_LOCK = threading.RLock()
_owner: int | None = None  # the thread defining a class through dataclass() now


def _cache() -> _CodeCache | None:
    global _CACHE, _CACHE_READY
    if not _CACHE_READY:
        path = _cache_path()
        _CACHE = _CodeCache(path) if path else None
        _CACHE_READY = True
    return _CACHE


def _exec(source, globals=None, locals=None, /, **options):
    """``exec``, with the code for a text taken from the cache in the thread that defines a
    class through :func:`dataclass` (another thread's dataclasses are compiled as usual)."""
    if globals is None:  # as exec does: the caller's namespace
        frame = sys._getframe(1)
        globals = frame.f_globals
        if locals is None:
            locals = frame.f_locals
    if isinstance(source, str) and _owner == threading.get_ident() and _CACHE is not None:
        source = _CACHE.code(source)
    return exec(source, globals, locals, **options)


def _define(cls, options: dict):
    global _owner
    if _cache() is None:
        return dataclasses.dataclass(cls, **options)
    with _LOCK:
        outer = _owner
        installed = "exec" in vars(dataclasses)
        if not installed:
            dataclasses.exec = _exec
        _owner = threading.get_ident()
        try:
            return dataclasses.dataclass(cls, **options)
        finally:
            _owner = outer
            if not installed:
                del dataclasses.exec


def dataclass(cls=None, /, **options):
    """``@dataclass`` or ``@dataclass(frozen=True, ...)``: ``dataclasses.dataclass`` with its
    generated methods' code from the cache (the module docstring says why)."""
    if cls is None:
        return lambda cls: _define(cls, options)
    return _define(cls, options)
