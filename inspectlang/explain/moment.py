"""Moments of recordings, and everything at once (what the CLI calls).

``load_moment`` reads the robot's state at one instant of a demonstration (.npz) or of
an interpreter trace (read through :mod:`inspectlang.artefacts.trace`), with the
transition being driven then; ``explain_moment`` loads the library's model for that
transition and explains the moment, with a counterfactual when edits are given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from inspectlang.artefacts import segments, trace
from inspectlang.errors import ExplainError
from inspectlang.explain.counterfactuals import Counterfactual, Edit, apply_edits, counterfactual
from inspectlang.explain.explanation import DEFAULT_SALIENCY, DEFAULT_THRESHOLD, Explanation, explain


# ----- moments of demonstrations and traces ---------------------------------------------------


@dataclass(frozen=True)
class Moment:
    """The robot's state at one instant of a recording, and the controller active then."""

    source: str
    kind: str  # "demonstration" or "trace"
    time: float  # s since the recording began
    index: int
    rig: object
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    transition: tuple[str, str] | None


def load_moment(path: str | Path, at: float, library=None, rig=None) -> Moment:
    """The state at ``at`` seconds of a demonstration (.npz) or an interpreter trace (.jsonl).

    ``rig`` overrides the rig (needed for a trace of a rig that is not shipped).
    The transition is the labelled segment (demonstrations, with ``library``) or
    the running controller (traces) at that time, when known.
    """
    path = Path(path)
    events_file = trace.trace_file(path)
    if events_file is not None:
        return _trace_moment(events_file, at, rig)
    from inspectlang.sim.demo import Demonstration

    demo = Demonstration.load(path)
    index = _index_at(demo.t, at, path)
    scene = _as_rig(rig) if rig is not None else demo.rig
    transition = _demo_transition(path, demo, index, library)
    return Moment(str(path), "demonstration", float(demo.t[index] - demo.t[0]), index, scene,
                  tuple(map(float, demo.pose[index])), tuple(map(float, demo.velocity[index])),
                  transition)


def _as_rig(rig):
    """``rig`` itself when it is a Rig, else the rig it names (a shipped name or a TOML file)."""
    from inspectlang.sim.rig import Rig

    return rig if isinstance(rig, Rig) else Rig.load(rig)


def _index_at(times: np.ndarray, at: float, path: Path) -> int:
    rel = np.asarray(times, float) - float(times[0])
    if not (math.isfinite(at) and -1e-9 <= at <= rel[-1] + 0.05):
        raise ExplainError(f"--at {at:g} s is outside the recording, which lasts {rel[-1]:.1f} s",
                           file=str(path), hint=f"pick a time between 0 and {rel[-1]:.1f}")
    return int(np.argmin(np.abs(rel - at)))


def demo_segments(path: Path, demo, library) -> list[tuple[str, str, int, int]]:
    """(a, b, start, end) labels of a demonstration: the library's own (segments.json) when it
    is one of the library's demonstrations, else arrivals at the library's visiting goals."""
    labelled = _library_segments(Path(path), library)
    if labelled is not None:
        return labelled
    from inspectlang.control.dataset import arrival_segments

    goals = [g for g in library.goals.values() if g.kind == "visiting"] or list(library.goals.values())
    return arrival_segments(demo.pose, goals, start=library.start) if goals else []


def _demo_transition(path: Path, demo, index: int, library) -> tuple[str, str] | None:
    if library is None:
        return None
    labelled = demo_segments(path, demo, library)
    at_goal = library.start
    for a, b, start, end in labelled:
        if start <= index < end:
            return (a, b)
        if end <= index:
            at_goal = b
    # Past the last arrival the next goal is unknown, unless only one controller leaves this one.
    leaving = library.successors(at_goal)
    return (at_goal, leaving[0]) if len(leaving) == 1 else None


def _library_segments(path: Path, library):
    """The library's own labels for this file, when it is one of the library's demonstrations."""
    if library.root is None or not segments.path(library.root).is_file():
        return None
    target = path.resolve()
    mine = [s for s in segments.load_segments(library.root) if (Path(library.root) / s.demo).resolve() == target]
    return [(s.from_, s.to, s.start, s.end) for s in mine] or None


def _trace_moment(events_file: Path, at: float, rig) -> Moment:
    events = trace.read_events(events_file)
    t, pose = trace.read_arrays(trace.arrays_path(events_file))
    if rig is None:
        started = trace.program_started(events)
        if not started.get("rig"):
            raise ExplainError("the trace does not name its rig", file=str(events_file),
                               hint="pass --rig NAME_OR_FILE")
        rig = _named_rig(started["rig"], events_file)
    index = _index_at(t, at, events_file)
    time = float(t[index] - t[0])
    return Moment(str(events_file), "trace", time, index, _as_rig(rig), tuple(map(float, pose[index])),
                  trace.finite_velocity(t, pose, index), trace.running_controller(events, time))


def _named_rig(name: str, events_file: Path):
    """The shipped rig a trace names; a rig loaded from a file must be passed again."""
    from inspectlang.errors import RigError

    try:
        return _as_rig(name)
    except RigError:
        raise ExplainError(f"the trace was recorded on rig {name!r}, which is not a shipped rig",
                           file=str(events_file), hint="pass --rig with that rig's TOML file") from None


# ----- everything at once (what the CLI calls) ------------------------------------------------


def load_model(library, transition: tuple[str, str]):
    """The behaviour model of ``transition`` in ``library``, or an ExplainError saying what has one."""
    from inspectlang.control.models import BehaviourModel

    path = library.model_path(*transition)
    if path is None:
        with_models = sorted(f"{a}-{b}" for a, b in library.controllers if library.model_path(a, b))
        raise ExplainError(f"the library has no behaviour model for {transition[0]} -> {transition[1]}",
                           hint="pick one with --transition A-B: "
                                + (", ".join(with_models) if with_models else
                                   "none has a model; train them with `inspectlang train LIB`"))
    return BehaviourModel.load(path, transition)


def goal_of(library, transition) -> tuple[float, float] | None:
    """Where the transition's destination lies, from the library (None when it has no such goal)."""
    goal = library.goals.get(transition[1]) if transition is not None else None
    return None if goal is None else (goal.x, goal.y)


def explain_moment(path: str | Path, at: float, library, *, transition: tuple[str, str] | None = None,
                   edits: Sequence[Edit] = (), rig=None, threshold: float = DEFAULT_THRESHOLD,
                   saliency: str = DEFAULT_SALIENCY
                   ) -> tuple[Moment, Explanation, Counterfactual | None]:
    """Explain the moment ``at`` s of a recording with the library's model for its transition."""
    moment = load_moment(path, at, library, rig)
    transition = transition or moment.transition
    if transition is None:
        raise ExplainError(f"no controller is known to be running at {moment.time:.1f} s",
                           file=moment.source, hint="name one with --transition A-B")
    if edits:
        apply_edits(moment.rig, edits)  # a bad edit is reported before any work is done
    model = load_model(library, tuple(transition))
    goal = goal_of(library, transition)
    explanation = explain(model, moment.rig, moment.pose, moment.velocity, time=moment.time,
                          threshold=threshold, goal=goal, transition=tuple(transition),
                          saliency=saliency)
    edited = (counterfactual(model, moment.rig, moment.pose, moment.velocity, edits, time=moment.time,
                             goal=goal, transition=tuple(transition)) if edits else None)
    return moment, explanation, edited

