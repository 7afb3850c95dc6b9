"""Why a run failed: the last moments before a fault, and which obstacle's removal lets it go on.

The paper promises "post hoc discovery of the causes of a failure". When a run
ends in a controller fault (``stuck``, ``collisions`` or ``time_limit``) the
interpreter calls :func:`explain_run`, which does three things:

1. **The last moments: the candidates.** The obstacles that could have caused
   it: those whose outline came within ``NEAR`` m of the robot's body on the
   stretch re-simulated below, those the on-board camera sees from where the
   robot stopped (within ``SEEN_RANGE`` m), and, when the stage's controller
   steers by a behaviour model, those the model's occlusion explanation
   (:func:`inspectlang.explain.explain`) finds salient and in view at the rewind
   point below, ``LEAD`` s before the fault and at the fault. A controller without a model (the proportional
   baseline) looks at nothing, so only the physical criteria apply to it. At
   most ``MAX_CANDIDATES``: salient first (hottest first), then nearest. Walls are
   never candidates: they cannot be taken away.
2. **Re-simulation.** The stage in progress runs again from the *rewind point*
   with the same controller, built by the interpreter's own
   ``Runner.make_controller`` and driven by ``Runner.drive``, so the same limits
   and faults apply: once in the scene as it was (does the fault reproduce?) and
   once with each candidate removed (``Rig.without_obstacle``). The robot starts
   at the recorded pose, moving at the recorded velocity (central differences of
   the poses, as ``explain`` reads traces); the stage keeps its deadline and the
   run's remaining collision budget. The rewind point is ``LEAD`` s before the
   trouble began: the fault itself for ``collisions``, the last time the robot
   made progress for ``stuck`` (``stuck_after`` s before the fault), and the
   start of the stage for ``time_limit`` (the whole stage ran out of time); never
   before the stage started.
3. **The finding.** A removal *helps* when the robot then reaches the stage's
   goal. ``FaultExplanation.headline()`` says it in one line, e.g. "stuck at
   t = 28.6 s on 2 -> 3 (line 11); without barrel-1 the robot reaches 3 at
   t = 41.2 s"; when no removal helps, or the fault does not reproduce from the
   rewind point, it says so.

The re-run is an approximation of the run: the controller starts afresh (its
steering memory and any warm start are lost), pymunk's contact state is rebuilt,
wheel noise is drawn again from the run's seed, and obstacles stand where the
simulator had them at the fault (from a trace: where the rig puts them, since
traces do not record pushes). The baseline re-run is what makes this honest: an
obstacle is only blamed when the fault reproduces without removing anything.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inspectlang.errors import ExplainError

VERSION = 1
EXPLAINED = ("stuck", "collisions", "time_limit")  # the faults of driving, not of the program
LEAD = 3.0  # s re-simulated before the trouble began
NEAR = 1.0  # m between the robot's body and an obstacle's outline: near enough to be a cause
SEEN_RANGE = 5.0  # m: obstacles the camera sees from the fault pose within this range
MAX_CANDIDATES = 6  # removals tried, at most
TOUCHING = 0.05  # m: a gap this small is contact (the outline is sampled every OUTLINE_STEP)
OUTLINE_STEP = 0.05  # m between the points of the robot's outline the gaps are measured from
REASON_TEXT = {"stuck": "stuck", "collisions": "over the collision budget",
               "time_limit": "out of time"}


# ----- results --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Candidate:
    """An obstacle that may have caused the fault and why it is suspected.

    ``distance`` is the nearest its outline came to the robot's body on the
    re-simulated stretch (m, 0 touching); ``seen`` whether the camera sees it from where the
    robot stopped; ``heat`` its largest salience to the behaviour model (None
    when no model explained the last moments); ``why`` a subset of
    ("salient", "near", "seen").
    """

    id: str
    cls: str
    distance: float
    seen: bool
    heat: float | None
    why: tuple[str, ...]

    def describe(self) -> str:
        """The candidate in words: id, class, how near it came, whether in view and its heat."""
        gap = "touching" if self.distance < TOUCHING else f"{self.distance:.1f} m away"
        parts = [gap] + (["in view"] if self.seen else [])
        if self.heat is not None:
            parts.append(f"salient, heat {self.heat:.2f}")
        return f"{self.id} ({self.cls}; {', '.join(parts)})"

    def to_json(self) -> dict:
        """The candidate as the trace's ``fault`` event stores it."""
        return {"id": self.id, "class": self.cls, "distance": round(self.distance, 3),
                "seen": self.seen, "heat": None if self.heat is None else round(self.heat, 4),
                "why": list(self.why)}


@dataclass(frozen=True)
class Rerun:
    """One re-simulation of the stage: with ``removed`` taken away (None: the scene as it was).
    ``time`` is program seconds at arrival (``reached``) or at the fault (``fault``, a reason)."""

    removed: str | None
    reached: bool
    time: float
    fault: str | None = None

    def outcome(self, goal: str) -> str:
        """How the re-run ended, in words: reaching ``goal`` or its fault, and when."""
        if self.reached:
            return f"reaches {goal} at t = {self.time:.1f} s"
        return f"{REASON_TEXT.get(self.fault, self.fault)} at t = {self.time:.1f} s"

    def to_json(self) -> dict:
        """The re-run as the trace's ``fault`` event stores it."""
        return {"removed": self.removed, "reached": self.reached, "time": round(self.time, 3),
                "fault": self.fault}


@dataclass(frozen=True)
class FaultExplanation:
    """What stopped a run and which single removal would have let it go on (times in program
    seconds, rounded to the millisecond as the trace stores them, so ``from_json`` round-trips)."""

    reason: str
    time: float  # program seconds at the fault
    origin: str
    destination: str
    line: int | None
    controller: str
    rewind: float  # program seconds the re-runs start from
    candidates: tuple[Candidate, ...]
    baseline: Rerun
    removals: tuple[Rerun, ...]
    model: str | None = None  # "a-b": the behaviour model that explained the last moments

    @property
    def reproduced(self) -> bool:
        """The re-run with nothing removed faults too: the re-simulation stands for the run."""
        return not self.baseline.reached

    @property
    def helped(self) -> tuple[Rerun, ...]:
        """The removals after which the robot reaches the stage's goal."""
        return tuple(r for r in self.removals if r.reached)

    @property
    def stage(self) -> str:
        """The stage in words: ``origin -> destination`` and its program line."""
        return f"{self.origin} -> {self.destination}" + (f" (line {self.line})" if self.line else "")

    def headline(self) -> str:
        """One line: the fault, where, and the finding."""
        fault = f"{REASON_TEXT.get(self.reason, self.reason)} at t = {self.time:.1f} s on {self.stage}"
        return f"{fault}; {self._finding()}"

    def _finding(self) -> str:
        goal = self.destination
        if not self.reproduced:
            return (f"re-run from t = {self.rewind:.1f} s with nothing removed, the robot "
                    f"{self.baseline.outcome(goal)}: the fault did not reproduce, so no obstacle "
                    "is blamed")
        if not self.candidates:
            return ("no obstacle was near the robot or in view, so there is nothing to remove "
                    "(walls stay)")
        if not self.helped:
            tried = _or_list([c.id for c in self.candidates])
            return f"no single removal helps: without {tried} the robot still does not reach {goal}"
        first, *others = self.helped
        text = f"without {first.removed} the robot {first.outcome(goal)}"
        if others:
            text += " (also " + ", ".join(f"without {r.removed}, at t = {r.time:.1f} s"
                                          for r in others) + ")"
        return text

    def describe(self) -> str:
        """The headline, the candidates and every re-run, as ``run`` and ``explain --fault`` print."""
        lines = [self.headline()]
        if self.candidates:
            model = f" (salience from model {self.model})" if self.model else ""
            lines.append(f"  last moments{model}: " + ", ".join(c.describe() for c in self.candidates))
        lines.append(f"  re-run of {self.origin} -> {self.destination} from t = {self.rewind:.1f} s "
                     f"with the {self.controller} controller:")
        lines.append(f"    as it was: {self.baseline.outcome(self.destination)}")
        lines += [f"    without {r.removed}: {r.outcome(self.destination)}" for r in self.removals]
        return "\n".join(lines)

    def to_json(self) -> dict:
        """The explanation as the trace's ``fault`` event stores it (``from_json`` reads it back)."""
        return {"version": VERSION, "reason": self.reason, "time": round(self.time, 3),
                "from": self.origin, "to": self.destination, "line": self.line,
                "controller": self.controller, "rewind": round(self.rewind, 3), "model": self.model,
                "candidates": [c.to_json() for c in self.candidates],
                "baseline": self.baseline.to_json(),
                "removals": [r.to_json() for r in self.removals],
                "helped": [r.removed for r in self.helped], "summary": self.headline()}

    @classmethod
    def from_json(cls, data, file: str | None = None) -> "FaultExplanation":
        """The explanation ``to_json`` wrote; ExplainError (naming ``file``) when it is not one."""
        try:
            if data.get("version") != VERSION:
                raise ExplainError(f"fault explanation version {data.get('version')!r} is not "
                                   f"{VERSION}", file=file,
                                   hint="re-run the program with this version of inspectlang")
            return cls(str(data["reason"]), float(data["time"]), str(data["from"]), str(data["to"]),
                       None if data["line"] is None else int(data["line"]), str(data["controller"]),
                       float(data["rewind"]), tuple(_candidate(c) for c in data["candidates"]),
                       _rerun(data["baseline"]), tuple(_rerun(r) for r in data["removals"]),
                       data.get("model"))
        except (AttributeError, KeyError, TypeError, ValueError) as err:
            raise ExplainError(f"the trace's fault explanation is malformed ({type(err).__name__}: "
                               f"{err})", file=file,
                               hint="re-run the program with --trace to write it afresh") from None


def _candidate(data: dict) -> Candidate:
    heat = data["heat"]
    return Candidate(str(data["id"]), str(data["class"]), float(data["distance"]), bool(data["seen"]),
                     None if heat is None else float(heat), tuple(str(w) for w in data["why"]))


def _rerun(data: dict) -> Rerun:
    return Rerun(data["removed"], bool(data["reached"]), float(data["time"]), data["fault"])


def _or_list(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


# ----- the faulted run, from a live runner or a trace -----------------------------------------


@dataclass(frozen=True, eq=False)
class FaultCase:
    """A faulted run as the re-simulation needs it: what ran, where, and the recorded path.

    ``times`` are program seconds of each recorded step and ``poses`` (T, 3) the poses
    then; ``collisions`` the (time, running count) of each ``collision`` event;
    ``history`` the events before the stage's ``controller_started``: a re-run's event log
    starts from them, as the run's did when it built the stage's controller (a controller
    seeded by the stage's place in the log draws the same numbers again).
    """

    program: object
    library: object
    rig: object  # the scene: obstacles where they stood at the fault
    controller: object  # a controller kind or a factory, as ``run`` takes it
    seed: int
    actuation_noise: float
    limits: object
    stage: object  # interpreter.Stage
    stage_limit: float  # s the stage's controller was allowed
    reason: str
    time: float
    times: np.ndarray
    poses: np.ndarray
    collisions: tuple[tuple[float, int], ...] = ()
    history: tuple[dict, ...] = ()  # the events before the stage started

    @property
    def transition(self) -> tuple[str, str]:
        """The stage's (origin, destination)."""
        return (self.stage.origin, self.stage.destination)

    def index_at(self, time: float) -> int:
        """The first recorded step at or after ``time`` (the last step when none is)."""
        return min(int(np.searchsorted(self.times, time - 1e-6)), len(self.times) - 1)

    def collisions_by(self, time: float) -> int:
        """The collision count at ``time``: the last one recorded then or before (0 before any)."""
        return max((count for at, count in self.collisions if at <= time + 1e-6), default=0)


def case_from_events(events, times, poses, fault: dict, *, program, library, rig, controller=None,
                     limits=None) -> FaultCase:
    """A FaultCase from a run's events, its recorded steps and its fault (the ``fault`` event's
    fields: reason, time, from, to). ``controller`` and ``limits`` default to what the
    ``program_started`` event says; ExplainError when the events do not describe the stage."""
    try:
        return _case(events, times, poses, fault, program, library, rig, controller, limits)
    except (KeyError, TypeError, ValueError) as err:
        raise ExplainError(f"the trace's events are incomplete ({type(err).__name__}: {err})",
                           hint="re-run the program with --trace to write a complete trace") from None


def _case(events, times, poses, fault, program, library, rig, controller, limits) -> FaultCase:
    from inspectlang.interpreter import Limits, Stage

    started = next((e for e in events if e.get("event") == "program_started"), {})
    index = _stage_event(events, fault)
    stage_event = events[index]
    times = np.asarray(times, float)
    if limits is None:
        limits = _limits(started.get("limits"), Limits)
    stage = Stage(str(fault["from"]), str(fault["to"]), stage_event.get("line"),
                  float(stage_event["time"]))
    collisions = tuple((float(e["time"]), int(e["count"])) for e in events
                       if e.get("event") == "collision")
    return FaultCase(program, library, rig, controller or started.get("controller", "mpc"),
                     int(started.get("seed", 0)), float(started.get("actuation_noise") or 0.0),
                     limits, stage, float(stage_event["time_limit"]), str(fault["reason"]),
                     float(fault["time"]), times - times[0], np.asarray(poses, float), collisions,
                     tuple(events[:index]))


def _stage_event(events, fault: dict) -> int:
    """The index of the ``controller_started`` event of the stage the fault stopped."""
    stage = None
    for i, event in enumerate(events):
        if event.get("event") == "controller_started" and float(event["time"]) <= fault["time"] + 1e-6:
            stage = i
    if stage is None or (events[stage].get("from"), events[stage].get("to")) != (fault.get("from"),
                                                                               fault.get("to")):
        raise ExplainError("the trace does not say which controller was running at the fault",
                           hint="re-run the program with --trace to write a complete trace")
    return stage


def _limits(recorded, limits_type):
    """The run's Limits from the trace (older traces do not record them: the defaults)."""
    if not isinstance(recorded, dict):
        return limits_type()
    names = {f.name for f in dataclasses.fields(limits_type)}
    return limits_type(**{k: v for k, v in recorded.items() if k in names})


# ----- the explanation ------------------------------------------------------------------------


def explain_run(runner, fault):
    """The FaultExplanation of a live run's fault, or None for a fault that is not the
    controller's (Ctrl-C, a missing goal) or when Ctrl-C stops the explanation itself."""
    if fault.reason not in EXPLAINED or fault.stage is None:
        return None
    times, poses = runner._record.arrays()[:2]
    stage = fault.stage
    case = case_from_events(runner.events, times, poses,
                            {"reason": fault.reason, "time": fault.time, "from": stage.origin,
                             "to": stage.destination},
                            program=runner.program, library=runner.library, rig=runner.sim.scene,
                            controller=runner.controller, limits=runner.limits)
    try:
        return explain_fault(case, models=runner._models)
    except KeyboardInterrupt:
        return None


def explain_fault(case: FaultCase, *, lead: float = LEAD, near: float = NEAR,
                  seen_range: float = SEEN_RANGE, max_candidates: int = MAX_CANDIDATES,
                  models: dict | None = None) -> FaultExplanation:
    """Explain ``case``'s fault: the candidates, the re-run as it was and one per removal.
    ``models`` caches behaviour models across the re-runs (the runner's own, when live)."""
    if case.reason not in EXPLAINED:
        raise ExplainError(f"a {case.reason!r} fault is not the controller's, so there is nothing "
                           "to re-simulate", hint="faults explained: " + ", ".join(EXPLAINED))
    models = {} if models is None else models
    start = case.index_at(rewind_time(case, lead))
    model = _behaviour_model(_replay(case, case.rig, start, models).make_controller(case.transition)[0])
    explanations = _last_moments(case, model, start, lead)
    found = candidates(case, start, explanations, near=near, seen_range=seen_range,
                       limit=max_candidates)
    baseline = rerun(case, case.rig, start, models)
    removals = () if baseline.reached else tuple(
        rerun(case, case.rig.without_obstacle(c.id), start, models, removed=c.id) for c in found)
    return FaultExplanation(case.reason, round(case.time, 3), case.stage.origin,
                            case.stage.destination, case.stage.line,
                            _controller_name(case.controller), round(float(case.times[start]), 3),
                            found, baseline, removals,
                            "-".join(model.spec.transition) if model is not None else None)


def rewind_time(case: FaultCase, lead: float = LEAD) -> float:
    """Program seconds the re-runs start from: ``lead`` s before the trouble began (the fault
    for collisions, the last progress for stuck, the stage's start for time_limit)."""
    trouble = {"stuck": case.time - case.limits.stuck_after,
               "time_limit": case.stage.started}.get(case.reason, case.time)
    return max(case.stage.started, trouble - lead)


def _behaviour_model(controller):
    """The behaviour model a controller steers by, if it has one (duck-typed, whatever its kind)."""
    model = getattr(controller, "model", None)
    return model if hasattr(model, "spec") and hasattr(model, "predict") else None


def _last_moments(case: FaultCase, model, start: int, lead: float) -> list:
    """The model's explanations at the rewind point, ``lead`` s before the fault and at the
    fault (none without a model): what it saw as the trouble began and as it ended."""
    if model is None:
        return []
    from inspectlang.artefacts.trace import finite_velocity
    from inspectlang.explain import explain, goal_of

    moments = sorted({start, case.index_at(max(case.stage.started, case.time - lead)),
                      case.index_at(case.time)})
    transition = (case.stage.origin, case.stage.destination)
    goal = goal_of(case.library, transition) if getattr(case, "library", None) is not None else None
    return [explain(model, case.rig, case.poses[i], finite_velocity(case.times, case.poses, i),
                    time=float(case.times[i]), goal=goal, transition=transition) for i in moments]


def candidates(case: FaultCase, start: int, explanations=(), *, near: float = NEAR,
               seen_range: float = SEEN_RANGE, limit: int = MAX_CANDIDATES) -> tuple[Candidate, ...]:
    """The obstacles suspected of the fault, salient first (hottest first), then nearest."""
    from inspectlang.sim.sensors import CAMERA, onboard

    end = case.index_at(case.time)
    body = robot_outline(case.poses[start:end + 1])
    seen = {s.id: s.distance for s in onboard(case.rig, case.poses[end], include_areas=False, **CAMERA)}
    heat: dict[str, float] = {}
    for explanation in explanations:
        for obj in explanation.explained:
            heat[obj.id] = max(heat.get(obj.id, 0.0), obj.heat)
    found = []
    for obstacle in case.rig.obstacles:
        distance = float(obstacle.distance(body).min())
        why = tuple(w for w, holds in (("salient", obstacle.id in heat), ("near", distance <= near),
                                       ("seen", seen.get(obstacle.id, math.inf) <= seen_range))
                    if holds)
        if why:
            hottest = heat.get(obstacle.id)
            found.append(Candidate(obstacle.id, obstacle.cls, round(distance, 3), obstacle.id in seen,
                                   None if hottest is None else round(hottest, 4), why))
    found.sort(key=lambda c: (c.heat is None, -(c.heat or 0.0), c.distance, c.id))
    return tuple(found[:limit])


def robot_outline(poses: np.ndarray, step: float = OUTLINE_STEP) -> np.ndarray:
    """(T, K, 2) points every ``step`` m round the robot's rectangular outline at each pose."""
    from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH

    half_l, half_w = ROBOT_LENGTH / 2, ROBOT_WIDTH / 2
    corners = np.array([(half_l, half_w), (-half_l, half_w), (-half_l, -half_w), (half_l, -half_w)])
    local = np.concatenate([
        a + (b - a) * np.linspace(0, 1, max(2, int(math.ceil(np.linalg.norm(b - a) / step))),
                                  endpoint=False)[:, None]
        for a, b in zip(corners, np.roll(corners, -1, axis=0))])
    poses = np.asarray(poses, float).reshape(-1, 3)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = poses[:, :1] + c * local[:, 0] - s * local[:, 1]
    y = poses[:, 1:2] + s * local[:, 0] + c * local[:, 1]
    return np.stack([x, y], axis=-1)


def rerun(case: FaultCase, scene, start: int, models: dict | None = None,
          removed: str | None = None) -> Rerun:
    """Drive the stage again on ``scene`` from recorded step ``start`` until it arrives or faults."""
    from inspectlang.interpreter import ControllerFault

    replay = _replay(case, scene, start, {} if models is None else models)
    controller = replay.make_controller(case.transition)[0]
    deadline = case.stage.started + case.stage_limit - float(case.times[start])
    try:
        replay.drive(controller, deadline)
    except ControllerFault as fault:
        return Rerun(removed, False, round(fault.time, 3), fault.reason)
    return Rerun(removed, True, round(replay.time, 3))


def _replay(case: FaultCase, scene, start: int, models: dict):
    """The interpreter's Runner on ``scene``, mid-stage: the robot at recorded step ``start``,
    moving as it was, the clock at that step's program time, the run's remaining budget."""
    from inspectlang.artefacts.trace import finite_velocity
    from inspectlang.interpreter import Runner
    from inspectlang.sim.physics import Simulator

    at = float(case.times[start])
    pose = tuple(float(v) for v in case.poses[start])
    budget = max(0, case.limits.collision_budget - case.collisions_by(at))
    limits = dataclasses.replace(case.limits, collision_budget=budget)
    replay = Runner(case.program, case.library, scene, case.controller, case.seed, limits,
                    actuation_noise=case.actuation_noise, start=pose)
    replay.sim = Simulator(scene, seed=case.seed, start=pose, actuation_noise=case.actuation_noise,
                           velocity=finite_velocity(case.times, case.poses, start))
    replay.t0 = replay.sim.time - at
    replay._models = models  # the behaviour models load once for every re-run
    replay.events = [dict(e) for e in case.history]
    replay.stage = case.stage
    return replay


def _controller_name(controller) -> str:
    return controller if isinstance(controller, str) else getattr(controller, "__name__", "custom")


# ----- traces ---------------------------------------------------------------------------------


def recorded_explanation(trace: str | Path) -> FaultExplanation | None:
    """The explanation a run wrote into its trace's ``fault`` event (None when it wrote none);
    ExplainError when the trace is missing, unreadable or ended without a controller fault."""
    from inspectlang.artefacts.trace import read_events

    path = Path(trace)
    events = read_events(path)
    fault = _fault_event(events, path)
    recorded = fault.get("explanation")
    return None if recorded is None else FaultExplanation.from_json(recorded, file=str(path))


def explain_trace(trace: str | Path, library, *, rig=None, lead: float = LEAD) -> FaultExplanation:
    """Work the explanation out again from a trace (its .jsonl and the .npz beside it), for a
    run that did not record one; ``rig`` overrides the rig the trace names."""
    from inspectlang.artefacts.trace import arrays_path, read_arrays, read_events
    from inspectlang.explain.moment import _as_rig, _named_rig
    from inspectlang.language.ast import Program

    path = Path(trace)
    events = read_events(path)
    fault = _fault_event(events, path)
    started = next((e for e in events if e.get("event") == "program_started"), {})
    if rig is None:
        if not started.get("rig"):
            raise ExplainError("the trace does not name its rig", file=str(path),
                               hint="pass --rig NAME_OR_FILE")
        rig = _named_rig(started["rig"], path)
    times, poses = read_arrays(arrays_path(path))
    program = Program((), filename=started.get("program"))
    try:
        case = case_from_events(events, times, poses, fault, program=program, library=library,
                                rig=_as_rig(rig))
        return explain_fault(case, lead=lead)
    except ExplainError as err:
        raise ExplainError(err.message, file=str(path), hint=err.hint) from None
    except ValueError as err:  # a controller kind this version does not know
        raise ExplainError(f"cannot rebuild the run's controller: {err}", file=str(path),
                           hint="a run with a custom controller factory can be explained from "
                                "Python only: inspectlang.faults.explain_fault") from None


def _fault_event(events: list[dict], path: Path) -> dict:
    """The trace's fault event, when it is a fault the controllers can be blamed for."""
    fault = next((e for e in events if e.get("event") == "fault"), None)
    if fault is None:
        raise ExplainError("the run ended without a fault, so there is none to explain",
                           file=str(path), hint="use --at SECONDS to explain a moment of the run")
    if fault.get("reason") not in EXPLAINED:
        raise ExplainError(f"the run stopped with {fault.get('reason')!r}, which is not a fault of "
                           "driving, so there is nothing to re-simulate", file=str(path),
                           hint="faults explained: " + ", ".join(EXPLAINED))
    for key in ("time", "from", "to"):
        if key not in fault:
            raise ExplainError(f"the trace's fault event has no {key!r}", file=str(path),
                               hint="re-run the program with --trace to write a complete trace")
    return fault
