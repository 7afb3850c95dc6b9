"""``goals.json``: the goals inference found and what each demonstration did with them.

Written by ``inspectlang infer -o FILE`` and by ``library build`` (into the library folder)
from an ``inference.build.InferenceResult``. Schema version 1::

    {"version": 1, "method": "ours" | "baseline", "rig": "default" | null,
     "goals": {"1": {"x": 2.0, "y": 2.0, "kind": "visiting" | "transit",
                     "spread": 0.31, "support": 12, "saliency": 0.87}, ...},
     "demos": [{"name": "d1", "sequence": ["1", "2"], "symbols": ["1", "1W", "2"],
                "peaks": [57, 140], "peak_labels": ["1", "2"], "neff": [99.1, ...],
                "segments": [{"from": "origin", "to": "1", "start": 0, "end": 57}, ...]}, ...],
     "sequence": ["1", "2"]}

``sequence`` is the one demonstration's goal sequence, or a list of them for several.
Positions are metres (4 decimals), ``neff`` per step (2 decimals).
"""

from __future__ import annotations

import json
from pathlib import Path

from inspectlang.errors import InferenceError
from inspectlang.fileio import write_atomic

FILENAME = "goals.json"
VERSION = 1


def document(result) -> dict:
    """The version-1 document of an ``InferenceResult`` (goals, demos, config, rig)."""
    return {
        "version": VERSION,
        "method": "baseline" if result.config.baseline else "ours",
        "rig": result.rig,
        "goals": {g.name: {"x": round(g.x, 4), "y": round(g.y, 4), "kind": g.kind,
                           "spread": round(g.spread, 4), "support": g.support,
                           "saliency": round(g.saliency, 4)} for g in result.goals.values()},
        "demos": [{
            "name": d.name,
            "sequence": list(d.sequence),
            "symbols": list(d.symbols),
            "peaks": [int(p) for p in d.peaks],
            "peak_labels": list(d.peak_labels),
            "neff": [round(float(v), 2) for v in d.neff],
            "segments": [{"from": s.from_, "to": s.to, "start": s.start, "end": s.end}
                         for s in d.segments],
        } for d in result.demos],
        "sequence": list(result.demos[0].sequence) if len(result.demos) == 1 else
        [list(d.sequence) for d in result.demos],
    }


def write_goals(path: str | Path, data, *, indent: int | None = None) -> Path:
    """Write ``data`` (an ``InferenceResult`` or its document) to ``path`` atomically, as
    one line of JSON unless ``indent`` is given; returns the path."""
    if not isinstance(data, dict):
        data = document(data)
    write_atomic(path, json.dumps(data, indent=indent) + "\n")
    return Path(path)


def load_goals(path: str | Path) -> dict:
    """Read a goals.json document, checking that it is one (InferenceError naming the file)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InferenceError("goals file not found", file=str(path),
                             hint="write one with `inspectlang infer DEMO... -o goals.json`") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise InferenceError(f"not a readable goals file ({type(err).__name__})",
                             file=str(path)) from None
    if not isinstance(data, dict) or data.get("version") != VERSION \
            or not isinstance(data.get("goals"), dict) or not isinstance(data.get("demos"), list):
        raise InferenceError(f"not a version-{VERSION} goals file", file=str(path),
                             hint="write it again with `inspectlang infer DEMO... -o goals.json`")
    return data
