"""The user's cache folder, and the parse tables kept there so that commands start fast.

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
    """``Lark(grammar, **options)``, with its tables loaded from the user's cache folder, or
    built and saved there (atomically) when missing or unreadable. The file's name is a
    hash of the grammar, the options, Lark's and Python's versions, so a change to any of
    them makes a new file rather than loading stale tables."""
    from lark import Lark

    try:
        folder = user_cache_dir()
    except RuntimeError:  # no home folder to be found
        folder = None
    if folder is None:
        return Lark(grammar, **options)
    path = folder / f"grammar-{cache_key(grammar, options)}.lark-cache"
    loadable = {k: v for k, v in options.items() if k in _LOADABLE}
    try:
        with path.open("rb") as handle:
            return Lark.load(handle, **loadable)
    except Exception:  # missing, or damaged: build it and (re)write it
        pass
    parser = Lark(grammar, **options)
    _save(parser, path)
    return parser


# options Lark.load accepts on top of the saved tables (lark.lark._LOAD_ALLOWED_OPTIONS)
_LOADABLE = frozenset({"postlex", "transformer", "lexer_callbacks", "use_bytes", "debug",
                       "g_regex_flags", "regex", "propagate_positions", "tree_class"})


def _save(parser, path: Path) -> None:
    """Write ``parser``'s tables to ``path`` through a temporary file; failing is not an error."""
    partial = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # readers never see half a file
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with partial.open("wb") as handle:
            parser.save(handle)
        os.replace(partial, path)
    except OSError:
        try:
            partial.unlink(missing_ok=True)
        except OSError:
            pass
