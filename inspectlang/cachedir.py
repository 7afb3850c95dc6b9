"""The user's cache folder, and what is kept there so that commands start fast: the parse
tables, parsed TOML files (:func:`cached_data`) and compiled dataclass methods (_dataclasses.py).

Building the LALR tables of the grammar costs about 60 ms on every start;
Lark can save them (its ``cache=`` option) and load them in a fraction of
that. The folder is ``$INSPECTLANG_CACHE_DIR`` when set (empty: no cache),
else the platform's user cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``,
``~/Library/Caches``, ``%LOCALAPPDATA%``) plus ``inspectlang``. A folder that
cannot be written only means no cache: nothing fails because of it.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

ENV = "INSPECTLANG_CACHE_DIR"


def user_cache_dir() -> Path | None:
    """Where inspectlang keeps files it can rebuild; None when caching is switched off."""
    override = os.environ.get(ENV)
    if override is not None:
        return Path(override).expanduser() if override else None
    home = Path.home()
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = home / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache")
    return base / "inspectlang"


def cache_key(grammar: str, options: dict) -> str:
    """A name for the tables of ``grammar`` under ``options``, this Lark and this Python."""
    import lark

    plain = sorted((k, v) for k, v in options.items() if isinstance(v, (str, int, bool)))
    text = f"{grammar}\0{lark.__version__}\0{sys.version_info[:2]}\0{plain}"
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def cached_lark(grammar: str, **options):
    """``Lark(grammar, **options)`` with Lark's ``cache=`` option pointed at the user's cache
    folder. Lark checks the saved tables against the grammar, the options and its version, and
    rebuilds (and rewrites) them when they do not match or cannot be read; the file's name
    holds the same hash, so versions side by side do not overwrite each other."""
    from lark import Lark

    try:
        folder = user_cache_dir()
    except RuntimeError:  # no home folder to be found
        folder = None
    if folder is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            folder = None
    if folder is None or not os.access(folder, os.W_OK | os.X_OK):
        return Lark(grammar, **options)
    path = folder / f"grammar-{cache_key(grammar, options)}.lark-cache"
    return Lark(grammar, cache=str(path), **options)


DATA_ENTRIES = 64  # files kept per kind of cached data; the oldest written go first


def cached_data(kind: str, text: str, make):
    """``make(text)``, kept in the user's cache folder (``KIND/HASH.marshal``, by the text's hash)
    so that a later call with the same text reads it instead of making it again.

    For a pure function of ``text`` whose value is plain data (dicts, lists, strings, numbers,
    booleans, None: what ``marshal`` writes and reads back equal, in the same order). A value
    ``marshal`` cannot write (a datetime) is returned and not kept; an error from ``make`` goes
    to the caller, and nothing is kept. A file that cannot be read or written means calling
    ``make``, as with the cache switched off.
    """
    import marshal

    try:
        folder = user_cache_dir()
    except RuntimeError:
        folder = None
    if folder is None:
        return make(text)
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:32]
    path = folder / kind / f"{digest}.marshal"
    try:
        return marshal.loads(path.read_bytes())
    except (OSError, EOFError, ValueError, TypeError):
        pass
    value = make(text)
    try:
        data = marshal.dumps(value)
    except ValueError:  # not plain data
        return value
    _write_entry(path, data)
    return value


def _write_entry(path: Path, data: bytes) -> None:
    temp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temp.write_bytes(data)
        os.replace(temp, path)
        kept = sorted(path.parent.glob("*.marshal"), key=lambda p: p.stat().st_mtime_ns)
        for old in kept[:-DATA_ENTRIES]:
            old.unlink()
    except OSError:
        try:
            temp.unlink()
        except OSError:
            pass
