"""Output folders checked before any work starts, so a bad path fails fast with a clear message."""

from __future__ import annotations

import os
from pathlib import Path


def output_folder(path: str | os.PathLike, option: str) -> Path:
    """Create the results folder ``path`` (given with ``option``), or raise UsageError (exit 2).

    Called before the work: a path that is a file, lies under a file or cannot be created
    must not cost a long run and then a traceback.
    """
    from inspectlang.errors import UsageError

    folder = Path(path)
    hint = f"give {option} a folder path you can write to"
    blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        where = "it" if blocker == folder else str(blocker)
        raise UsageError(f"{option} must be a folder, but {where} is a file", file=str(folder),
                         hint=hint)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(f"cannot create the {option} folder: {err.strerror or err}",
                         file=str(folder), hint=hint) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"the {option} folder is not writable", file=str(folder), hint=hint)
    return folder
