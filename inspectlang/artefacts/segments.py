"""``segments.json``: which steps of each demonstration drive which transition.

Written by ``library build`` (from the goals inference found) into the library folder, read
by ``train`` (the behaviour models' labels), ``evaluate`` and ``explain``. Schema version 1::

    {"version": 1,
     "demos": [{"file": "demos/d1.npz",
                "segments": [{"from": "origin", "to": "1", "start": 0, "end": 57}, ...]},
               ...]}

``file`` is relative to the library folder and may not leave it; a segment covers the
demonstration's steps ``[start, end)`` (``0 <= start < end``), driven from goal ``from`` to
goal ``to``. Every problem with the file is a ModelError naming it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from inspectlang.errors import ModelError
from inspectlang.fileio import write_atomic

FILENAME = "segments.json"
VERSION = 1
REBUILD_HINT = "rebuild the library with `inspectlang library build`"


@dataclass(frozen=True)
class Segment:
    """One labelled stretch of a demonstration: steps [start, end) drive from ``from_`` to ``to``.

    ``demo`` is the demonstration's file, relative to the library folder; "" while the
    segment belongs to a demonstration not yet saved in a library (inference's own output).
    """

    from_: str
    to: str
    start: int
    end: int
    demo: str = ""


Labelled = Mapping[str, Sequence] | Iterable[tuple[str, Sequence]]


def path(root: str | Path) -> Path:
    """Where a library folder keeps its segments: ``root/segments.json``."""
    return Path(root) / FILENAME


def document(labelled: Labelled) -> dict:
    """The version-1 document for {demo file: segments} (or (file, segments) pairs, in order).

    A segment is a :class:`Segment` or a tuple ``(from, to, start, end)``.
    """
    items = labelled.items() if isinstance(labelled, Mapping) else labelled
    return {"version": VERSION, "demos": [
        {"file": name, "segments": [_entry(segment) for segment in segments]}
        for name, segments in items]}


def _entry(segment) -> dict:
    if isinstance(segment, Segment):
        segment = (segment.from_, segment.to, segment.start, segment.end)
    a, b, start, end = segment
    return {"from": a, "to": b, "start": start, "end": end}


def write_segments(root: str | Path, labelled: Labelled) -> Path:
    """Write ``root/segments.json`` atomically from {demo file: segments}; returns its path."""
    target = path(root)
    write_atomic(target, json.dumps(document(labelled), indent=1) + "\n")
    return target


def load_segments(root: str | Path) -> list[Segment]:
    """Read and validate ``root/segments.json``; demo paths must stay inside ``root``."""
    root = Path(root)
    where = path(root)
    try:
        data = json.loads(where.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"the library has no {FILENAME}: nothing labels the "
                         "demonstrations", file=str(where),
                         hint="build the library from demonstrations with `inspectlang library build`"
                         ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelError(f"{FILENAME} is not valid JSON ({err})", file=str(where)) from None
    except RecursionError:  # the JSON decoder recurses once per level of nesting
        raise ModelError(f"{FILENAME} is nested too deeply to read", file=str(where),
                         hint=REBUILD_HINT) from None
    if not isinstance(data, dict) or data.get("version") != VERSION or not isinstance(data.get("demos"), list):
        raise ModelError(f"{FILENAME} is not a version-1 segment file", file=str(where),
                         hint=REBUILD_HINT)
    segments = []
    for entry in data["demos"]:
        demo = _demo_file(entry, root, where)
        for seg in entry.get("segments", []):
            segments.append(_segment(seg, demo, where))
    return segments


def _demo_file(entry, root: Path, where: Path) -> str:
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        raise ModelError(f"a demo entry in {FILENAME} has no `file`", file=str(where))
    name = entry["file"]
    resolved = (root / name).resolve()
    if not resolved.is_relative_to(root.resolve()):
        raise ModelError(f"demo path {name!r} leaves the library folder", file=str(where),
                         hint="paths in a library are relative to its folder")
    return name


def _segment(seg, demo: str, where: Path) -> Segment:
    try:
        result = Segment(str(seg["from"]), str(seg["to"]), int(seg["start"]), int(seg["end"]), demo)
    except (TypeError, KeyError, ValueError):
        raise ModelError(f"a segment of {demo} is malformed (needs from, to, start, end)",
                         file=str(where)) from None
    if not 0 <= result.start < result.end:
        raise ModelError(f"segment {result.from_}->{result.to} of {demo} has an empty or negative "
                         f"range [{result.start}, {result.end})", file=str(where))
    return result
