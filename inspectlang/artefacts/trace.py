"""The run trace: what `inspectlang run --trace OUT.jsonl` writes, and its one reader.

A trace is two files with one stem:

* ``OUT.jsonl`` (:data:`EVENTS_SUFFIX`): the run's events, one JSON object a line, each
  with ``event`` (one of :data:`EVENTS`) and ``time`` (program seconds, 3 decimals) and
  the event's own fields; ``program_started`` names the ``program``, ``rig``, ``seed``,
  ``start``, ``controller``, ``actuation_noise`` and ``limits``; ``controller_started``
  and ``controller_ended`` carry ``from`` and ``to``; ``fault`` its ``reason``,
  ``message``, ``from``, ``to``, ``line`` and, when explained, ``explanation``.
* ``OUT.npz`` (:data:`ARRAYS_SUFFIX`): the per-step arrays named in :data:`ARRAYS`:
  ``t`` (T,) simulator seconds, ``pose`` (T, 3), ``aim`` (T, 2), ``predicted``
  (T, H, 2), ``stage`` (T,) index into the events, ``plan`` (T, K, 2), and the
  sampled ``rollouts`` (S, N, K, 2) at steps ``rollout_step`` (S,).

A trace records poses, not velocities: :func:`finite_velocity` reads them off.
Readers raise :class:`~inspectlang.errors.ExplainError` (explanations are what
read traces) with a hint to write the trace again.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from inspectlang.errors import ExplainError

EVENTS_SUFFIX = ".jsonl"
ARRAYS_SUFFIX = ".npz"
EVENTS = ("program_started", "condition", "break", "controller_started", "controller_ended",
          "collision", "fault", "finished")
ARRAYS = ("t", "pose", "aim", "predicted", "stage", "plan", "rollout_step", "rollouts")
_REWRITE_HINT = ("a trace is the .jsonl written by `inspectlang run --trace` with its .npz beside "
                 "it; run the program again with --trace to write both afresh")


# ----- writing ----------------------------------------------------------------------------------


def write_trace(path: str | Path, events, *, t, pose, aim, predicted, stage, plan,
                rollouts: dict) -> Path:
    """Write ``events`` as JSON Lines at ``path`` and the per-step arrays beside it (.npz),
    each file atomically. ``rollouts`` maps a step to its (N, K, 2) sampled rollouts."""
    from inspectlang.fileio import atomic_path, write_atomic

    path = Path(path)
    write_atomic(path, "".join(json.dumps(e, default=_json_default) + "\n" for e in events))
    with atomic_path(arrays_path(path)) as tmp:
        with open(tmp, "wb") as f:
            steps = np.array(sorted(rollouts), dtype=int)
            sampled = (np.stack([rollouts[s] for s in steps]) if len(steps)
                       else np.zeros((0, 0, 0, 2), np.float32))
            np.savez_compressed(f, t=t, pose=pose, aim=aim, predicted=predicted, stage=stage,
                                plan=plan, rollout_step=steps, rollouts=sampled)
    return path


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to a trace")


# ----- reading ----------------------------------------------------------------------------------


def arrays_path(events_file: str | Path) -> Path:
    """The .npz of per-step arrays beside a trace's events file."""
    return Path(events_file).with_suffix(ARRAYS_SUFFIX)


def trace_file(path: Path) -> Path | None:
    """The trace's JSON Lines file when ``path`` is a trace (its .jsonl or the .npz beside it)."""
    if path.suffix == EVENTS_SUFFIX:
        return path
    events = path.with_suffix(EVENTS_SUFFIX)
    if path.suffix == ARRAYS_SUFFIX and events.is_file():
        return events
    return None


def read_events(path: Path) -> list[dict]:
    """The trace's events in order; ExplainError for a file that cannot be read or a line
    that is not a JSON object (blank lines are skipped)."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ExplainError(f"cannot read trace ({err})", file=str(path)) from None
    events = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as err:
            raise ExplainError(f"trace line is not JSON ({err.msg})", file=str(path), line=number,
                               source_line=line, column=err.colno) from None
        if not isinstance(event, dict):
            raise ExplainError("trace line is not a JSON object", file=str(path), line=number)
        events.append(event)
    return events


def read_arrays(arrays_file: Path, *, validate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) and poses (T, 3) from the .npz beside a trace; ExplainError when missing or
    damaged, and (with ``validate``) when there are fewer than two steps or the shapes differ."""
    import zipfile
    import zlib

    if not arrays_file.is_file():
        raise ExplainError("the trace's arrays file is missing", file=str(arrays_file),
                           hint=_REWRITE_HINT)
    try:
        with np.load(arrays_file, allow_pickle=False) as data:
            t, pose = np.asarray(data["t"], float), np.asarray(data["pose"], float)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        # truncated or empty files surface as any of these, depending on where they end
        raise ExplainError("trace arrays are corrupted", file=str(arrays_file),
                           hint=_REWRITE_HINT) from None
    if validate and (len(t) < 2 or pose.shape != (len(t), 3)):
        raise ExplainError("the trace's arrays are empty or malformed", file=str(arrays_file))
    return t, pose


def program_started(events: list[dict]) -> dict:
    """The trace's ``program_started`` event ({} when it has none)."""
    return next((e for e in events if e.get("event") == "program_started"), {})


def running_controller(events: list[dict], time: float) -> tuple[str, str] | None:
    """The (from, to) of the controller running at program second ``time`` (None: none was)."""
    running = None
    for event in events:
        if float(event.get("time", 0.0)) > time + 1e-9:
            break
        if event.get("event") == "controller_started":
            running = (str(event.get("from")), str(event.get("to")))
        elif event.get("event") in ("controller_ended", "fault", "finished"):
            running = None
    return running


def finite_velocity(t: np.ndarray, pose: np.ndarray, index: int) -> tuple[float, float, float]:
    """World-frame (vx, vy, ω) by central differences: a trace records poses, not velocities."""
    lo, hi = max(index - 1, 0), min(index + 1, len(t) - 1)
    dt = max(t[hi] - t[lo], 1e-9)
    dtheta = math.remainder(pose[hi, 2] - pose[lo, 2], math.tau)
    return ((pose[hi, 0] - pose[lo, 0]) / dt, (pose[hi, 1] - pose[lo, 1]) / dt, dtheta / dt)
