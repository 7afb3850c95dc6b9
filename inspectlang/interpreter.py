"""Runs a checked program on the simulated robot: walks the AST and dispatches controllers.

``execute(g)`` runs the controller for (current goal -> g) until the robot is
within g's radius; ``timer()`` is simulated seconds since the program began;
``repeat``, ``palindrome``, ``break``, ``if``/``else`` and procedures behave as
in ``expand`` (docs/language.md). A run stops with a fault, never hangs: each controller
has a time limit (default 3x its demonstrated duration), a robot that makes no
progress for ``stuck_after`` seconds is stuck, contacts beyond the collision
budget end the run, and Ctrl-C ends it cleanly. The trace (JSON Lines events
plus an .npz of poses) is written whatever the outcome, and ``stage`` always
says which controller is running.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from inspectlang.errors import CheckError, RuntimeFault
from inspectlang.language.ast import Break, If, Program
from inspectlang.language.walk import BreakSignal, Walker
from inspectlang.library import ORIGIN

DEFAULT_LIMIT_FACTOR = 3.0
DEFAULT_TIME_LIMIT = 120.0  # s, for a controller with no demonstrated duration
STUCK_AFTER = 10.0  # s without moving STUCK_DISTANCE
STUCK_DISTANCE = 0.3  # m
COLLISION_BUDGET = 5  # contacts allowed before the run is stopped
# mpc: behaviour models with the crop's clearance constraint; mpc-raw: the models alone;
# proportional: the baseline, straight at each goal; proportional-clear: the baseline with the
# clearance constraint (what the learned path adds on top of it).
# mpc: the models' path + receding-horizon control with the crop's obstacles (MPPI);
# mpc-raw: the same planner following the models alone, which asks them the way out of a
# predicted standstill (controllers.HeadingProbe; mpc-probe is another name for it); mpc-strict:
# the models alone standing still there; mpc-goal: driving at the goal there (mpc-raw until
# the twenty-fifth session, as DAgger drives); mpc-veto: pure
# pursuit of the models with the aim vetoed by the crop (the earlier mpc); pursuit-raw: pure
# pursuit of the models alone; proportional(-clear): the baseline, blind or with the veto;
# proportional-mppi: the planner driving straight at the goal with the obstacle term.
CONTROLLER_KINDS = ("mpc", "mpc-raw", "mpc-strict", "mpc-goal", "mpc-probe", "mpc-veto",
                    "pursuit-raw", "proportional", "proportional-clear", "proportional-mppi")
MODEL_KINDS = ("mpc", "mpc-raw", "mpc-strict", "mpc-goal", "mpc-probe", "mpc-veto", "pursuit-raw")
# The models alone under the planner, by the standstill rule each follows
# (``controllers.STANDSTILL_RULES``).
MODELS_ALONE = {"mpc-raw": "probe", "mpc-probe": "probe", "mpc-strict": "stand", "mpc-goal": "goal"}


class ControllerFault(RuntimeFault):
    """A run that stopped early; ``reason`` is one of the REASONS below, ``stage`` where it was."""

    REASONS = ("time_limit", "stuck", "collisions", "interrupted", "no_controller")

    def __init__(self, message: str, *, reason: str, stage: "Stage | None", time: float, **kw):
        super().__init__(message, **kw)
        self.reason = reason
        self.stage = stage
        self.time = time


@dataclass(frozen=True)
class Stage:
    """What the robot is doing: driving from ``origin`` to ``destination`` for a source line."""

    origin: str
    destination: str
    line: int | None
    started: float  # simulated seconds since the program began

    def describe(self) -> str:
        """``a -> b (line N)``, as fault messages name the stage."""
        where = f" (line {self.line})" if self.line else ""
        return f"{self.origin} -> {self.destination}{where}"


@dataclass(frozen=True)
class RunResult:
    """What happened. ``path`` (T, 3) poses and ``times`` (T,) every control step; ``aims``
    (T, 2) the point steered to and ``predicted`` (T, H, 2) the model's predictions (NaN
    where the controller predicts nothing); ``arrivals`` the goals reached, in order."""

    completed: bool
    fault: ControllerFault | None
    time: float
    collisions: int
    path: np.ndarray
    events: tuple[dict, ...]
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    aims: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    predicted: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    arrivals: tuple[str, ...] = ()
    stages: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # index into events
    trace: Path | None = None
    # The receding-horizon planner's chosen plan (T, K, 2) at every step (NaN for controllers
    # without one), and every SNAPSHOT_EVERY-th step the rollouts it sampled: {step: (N, K, 2)}.
    plans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    rollouts: dict = field(default_factory=dict)
    fault_explanation: object = None  # faults.FaultExplanation of a driving fault, when explained


@dataclass(frozen=True)
class Limits:
    """Bounds that turn a bad run into a fault instead of an endless one."""

    limit_factor: float = DEFAULT_LIMIT_FACTOR
    default_time_limit: float = DEFAULT_TIME_LIMIT
    stuck_after: float = STUCK_AFTER
    stuck_distance: float = STUCK_DISTANCE
    collision_budget: int = COLLISION_BUDGET

    def __post_init__(self):
        self.check(dataclasses.asdict(self))

    @staticmethod
    def check(values, name=lambda key: key, example=lambda key, value: f"{key}={value}") -> None:
        """UsageError for the first limit out of range: a limit factor that is not a positive
        number, a negative collision budget, a time limit or stuck rule that is not positive.

        ``values`` maps field names to values (None: not given, not checked); ``name(field)``
        and ``example(field, value)`` spell a limit in the caller's terms (the CLI's
        ``--limit-factor``; the field's own ``limit_factor``).
        """
        from inspectlang.errors import UsageError

        factor = values.get("limit_factor")
        if factor is not None and not (math.isfinite(factor) and factor > 0):
            raise UsageError(f"{name('limit_factor')} must be a positive number, not {factor:g}",
                             hint="it multiplies each controller's demonstrated duration; e.g. "
                                  f"{example('limit_factor', '3')} (the default)")
        budget = values.get("collision_budget")
        if budget is not None and budget < 0:
            raise UsageError(f"{name('collision_budget')} must be 0 or more, not {budget}",
                             hint="0 stops at the first contact; the default is 5")
        for key in ("default_time_limit", "stuck_after", "stuck_distance"):
            value = values.get(key)
            if value is not None and not value > 0:
                raise UsageError(f"{name(key)} must be a positive number of "
                                 f"{'metres' if key == 'stuck_distance' else 'seconds'}, "
                                 f"not {value:g}")


ControllerFactory = Callable[[tuple[str, str], object, object], object]


def run(program: Program | str, library, rig, controller: str | ControllerFactory = "mpc", seed: int = 0,
        *, unchecked: bool = False, trace: str | Path | None = None, limits: Limits = Limits(),
        on_event: Callable[[dict], None] | None = None, progress: bool = False,
        actuation_noise: float = 0.0, start: tuple[float, float, float] | None = None,
        explain_fault: bool = True) -> RunResult:
    """Run ``program`` on ``rig`` with the library's controllers; see the module docstring.

    ``controller`` is "mpc" (behaviour models where the library has them,
    the proportional controller elsewhere), "mpc-raw" (the same without the
    clearance constraint, the models alone, asking the models the way out where they predict
    standing still; "mpc-probe" is another name for it), "mpc-strict" (the models alone
    standing still there), "mpc-goal" (the models alone driving at the goal there),
    "proportional" (the baseline
    everywhere), "proportional-clear" (the baseline with the clearance
    constraint) or a factory ``(transition, target, library) -> Controller``.
    ``library`` and ``rig`` may be objects or paths/names. Refuses (CheckError)
    a program the checker rejects unless ``unchecked``. ``actuation_noise``
    (relative std of the wheel speeds, drawn from ``seed``) makes seeds differ;
    ``start`` overrides the robot's start pose (x, y, theta). A run that ends stuck, over
    its collision budget or out of time is explained (``RunResult.fault_explanation``, and
    the trace's ``fault`` event; see ``inspectlang.faults``) unless ``explain_fault`` is False.
    """
    from inspectlang.library import Library
    from inspectlang.sim.rig import Rig

    program = _as_program(program)
    library = library if isinstance(library, Library) else Library.load(library)
    rig = rig if isinstance(rig, Rig) else Rig.load(rig)
    if not unchecked:
        refuse_if_rejected(program, library)
    runner = Runner(program, library, rig, controller, seed, limits, on_event, progress,
                    actuation_noise, start, explain_fault)
    return runner.run(trace)


def _as_program(program) -> Program:
    if isinstance(program, Program):
        return program
    from inspectlang.language.parser import parse

    path = Path(program)
    if path.suffix == ".insp" and path.is_file():
        return parse(path.read_bytes(), filename=str(path))
    return parse(program)


RUN_ANYWAY_HINT = "fix the program (see `inspectlang check`), or pass --unchecked to run it anyway"


def refuse_if_rejected(program: Program, library, hint: str = RUN_ANYWAY_HINT) -> None:
    """Raise CheckError listing the checker's errors; ``hint`` fits the caller's command."""
    from inspectlang.checker import check

    errors = [d for d in check(program, library) if d.severity == "error"]
    if errors:
        first = errors[0]
        listing = "; ".join(f"line {d.line}: {d.message}" for d in errors)
        raise CheckError(f"the checker rejects this program ({len(errors)} error"
                         f"{'s' if len(errors) > 1 else ''}): {listing}",
                         file=program.filename, line=first.line, column=first.column,
                         hint=hint)


class Runner(Walker):
    """One run of one program: the simulator, the current goal and stage, the record."""

    def __init__(self, program: Program, library, rig, controller, seed: int, limits: Limits,
                 on_event=None, progress: bool = False, actuation_noise: float = 0.0,
                 start: tuple[float, float, float] | None = None, explain_fault: bool = False):
        from inspectlang.sim.physics import Simulator

        super().__init__(program)
        self.program = program
        self.library = library
        self.limits = limits
        self.controller = controller
        self.on_event = on_event
        self.position = library.start
        self.rig = rig
        self.sim = Simulator(rig, seed=seed, start=start or _start_pose(rig, library),
                             actuation_noise=actuation_noise)
        self.seed = seed
        self.explain_fault = explain_fault
        self.t0 = self.sim.time
        self.stage: Stage | None = None
        self._stage_event = -1
        self._node = None
        self.events: list[dict] = []
        self.arrivals: list[str] = []
        self._models: dict = {}
        self._record = _Record()
        self._bar = _progress_bar(progress)

    # --- the walk ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated seconds since the program began (what ``timer()`` reads)."""
        return float(self.sim.time - self.t0)

    def run(self, trace: str | Path | None = None) -> RunResult:
        """Walk the whole program and return what happened; a fault ends the run, never raises.
        With ``trace``, the events and arrays are written there whatever the outcome."""
        self.emit("program_started", program=self.program.filename, rig=self.rig.name,
                  seed=self.seed, start=self.position, controller=_controller_name(self.controller),
                  actuation_noise=self.sim.actuation_noise, limits=dataclasses.asdict(self.limits))
        self._record.add(self.sim, self.stage_index(), None, None)
        fault = None
        try:
            self.block(self.program.body)
        except BreakSignal:  # the language rules this out at top level
            pass
        except ControllerFault as err:
            fault = err
        except KeyboardInterrupt:
            fault = self.fault("interrupted", "run interrupted (Ctrl-C)")
        why = self._explain(fault)
        if fault is not None:
            self.emit("fault", reason=fault.reason, message=fault.message,
                      **self._stage_fields(), line=fault.line,
                      **({"explanation": why.to_json()} if why is not None else {}))
        self.emit("finished", completed=fault is None, collisions=self.collisions,
                  arrivals=list(self.arrivals))
        self._bar.close()
        result = dataclasses.replace(self._result(fault), fault_explanation=why)
        if trace is not None:
            result = dataclasses.replace(result, trace=write_trace(result, trace))
        return result

    def _explain(self, fault):
        """Why a driving fault happened (``faults.explain_run``); None when not asked or not one."""
        if fault is None or not self.explain_fault:
            return None
        from inspectlang.faults import explain_run

        return explain_run(self, fault)

    def choose(self, node: If) -> bool:
        """Whether the ``if`` takes its first branch now (an event records it)."""
        taken = self.holds(node.cond)
        self.emit("condition", line=_line(node), value=taken)
        return taken

    def on_break(self, node: Break) -> None:
        """Record the ``break`` the walk is taking."""
        self.emit("break", line=_line(node))

    # --- one controller ----------------------------------------------------------------------

    def execute(self, goal: str, node) -> None:
        """Drive from the current goal to ``goal`` with its controller; a fault raises."""
        transition = (self.position, goal)
        self.stage = Stage(self.position, goal, _line(node), self.time)
        self._node = node
        controller, kind, limit = self.make_controller(transition)
        self._stage_event = len(self.events)
        self.emit("controller_started", **self._stage_fields(), line=_line(node), kind=kind,
                  model=self._model_name(transition, kind), time_limit=round(limit, 3))
        self.drive(controller, limit)
        self.position = goal
        self.arrivals.append(goal)
        self.emit("controller_ended", **self._stage_fields(), line=_line(node),
                  duration=round(self.time - self.stage.started, 3))
        self.stage = None

    def make_controller(self, transition):
        """(controller, its kind, its time limit in s) for ``transition`` under this run's
        controller choice."""
        from inspectlang.control.controllers import ProportionalController, Target

        goal = self.library.goals.get(transition[1])
        if goal is None:
            raise self.fault("no_controller", f"goal {transition[1]!r} is not in the library, so "
                             "the robot has nowhere to drive", hint="add the goal to library.toml")
        target = Target(goal.name, goal.x, goal.y, goal.radius)
        spec = self.library.controllers.get(transition)
        limit = self.time_limit(spec)
        if callable(self.controller):
            made = self.controller(transition, target, self.library)
            return made, getattr(made, "kind", type(made).__name__), limit
        if self.controller not in CONTROLLER_KINDS:
            raise ValueError(f"unknown controller kind {self.controller!r}")
        seed = (int(self.seed), len(self.events))  # the planner's draws: per stage, reproducible
        has_model = spec is not None and spec.model is not None
        if (self.controller == "mpc" or self.controller in MODELS_ALONE) and has_model:
            from inspectlang.control.controllers import MPPIController

            made = MPPIController(target, self.model(transition), avoid=self.controller == "mpc",
                                  seed=seed, standstill=MODELS_ALONE.get(self.controller))
            return made, made.kind, limit
        if self.controller in ("mpc-veto", "pursuit-raw") and has_model:
            from inspectlang.control.controllers import MPCController

            made = MPCController(target, self.model(transition), avoid=self.controller == "mpc-veto")
            return made, made.kind, limit
        if self.controller in ("mpc", "proportional-mppi"):  # no model: the planner alone
            from inspectlang.control.controllers import MPPIController

            made = MPPIController(target, None, seed=seed)
            return made, made.kind, limit
        made = ProportionalController(target, avoid=self.controller in ("proportional-clear",
                                                                         "mpc-veto"))
        return made, made.kind, limit

    def time_limit(self, spec) -> float:
        """Seconds a controller may take: the limit factor times its demonstrated duration,
        else the default limit."""
        if spec is not None and spec.duration:
            return self.limits.limit_factor * spec.duration
        return self.limits.default_time_limit

    def model(self, transition):
        """The behaviour model of ``transition``, loaded once per run."""
        if transition not in self._models:
            from inspectlang.control.models import BehaviourModel

            self._models[transition] = BehaviourModel.load(self.library.model_path(*transition),
                                                           transition)
        return self._models[transition]

    def drive(self, controller, limit: float) -> None:
        """Step the simulator under ``controller`` until it is done; ControllerFault on too many
        collisions, past ``limit`` seconds or when the robot is stuck."""
        from inspectlang.control.controllers import Observation

        started = self.time
        anchor, anchor_time = self.sim.pose[:2], self.time
        while True:
            pose = tuple(float(v) for v in self.sim.pose)
            crop = self._crop(controller, pose)
            wants_scene = crop is not None or getattr(controller, "needs_scene", False)
            scene = self.sim.scene if wants_scene else None
            command = controller.act(Observation(self.time, pose, tuple(self.sim.velocity), crop,
                                                 scene))
            if controller.done:
                return
            before = self.collisions
            self.sim.step(command)
            self._record.add(self.sim, self.stage_index(), controller.aim, controller.predicted,
                             getattr(controller, "plan_xy", None),
                             getattr(controller, "rollouts_xy", None))
            self._bar.update(1)
            if self.collisions > before:
                self.emit("collision", count=self.collisions, x=round(self.sim.pose[0], 3),
                          y=round(self.sim.pose[1], 3))
            if self.collisions > self.limits.collision_budget:
                raise self.fault("collisions", f"{self.collisions} collisions exceed the budget of "
                                 f"{self.limits.collision_budget}",
                                 hint="the controller is driving into things; check the layout or "
                                      "retrain on demonstrations closer to it")
            if self.time - started > limit:
                raise self.fault("time_limit", f"the controller did not arrive within its time "
                                 f"limit of {limit:.1f} s",
                                 hint="the goal may be blocked; if the route is just slow, raise "
                                      "the limit with --limit-factor F on the command line "
                                      "(Limits(limit_factor=F) in the Python API)")
            if math.dist(self.sim.pose[:2], anchor) > self.limits.stuck_distance:
                anchor, anchor_time = self.sim.pose[:2], self.time
            elif self.time - anchor_time > self.limits.stuck_after:
                raise self.fault("stuck", f"robot stuck: it moved less than "
                                 f"{self.limits.stuck_distance} m in {self.limits.stuck_after:.0f} s",
                                 hint="something blocks the way to the goal")

    def _crop(self, controller, pose):
        if not getattr(controller, "needs_crop", False):
            return None
        return self.sim.crop(size=getattr(controller, "crop_size", 100))

    # --- record -------------------------------------------------------------------------------

    @property
    def collisions(self) -> int:
        """Contacts so far in this run."""
        return int(self.sim.collisions)

    def stage_index(self) -> int:
        """Index of the event that started the current stage (-1 between stages)."""
        return -1 if self.stage is None else self._stage_event

    def fault(self, reason: str, message: str, hint: str | None = None) -> ControllerFault:
        """The ControllerFault for ``reason``, naming the stage, time and source line."""
        stage = self.stage
        node = self._node if stage is not None else None
        pos = node.pos if node is not None else None
        where = f" during {stage.describe()}" if stage else ""
        return ControllerFault(f"{message}{where} at t = {self.time:.1f} s", reason=reason,
                               stage=stage, time=self.time, file=self.program.filename,
                               line=pos.line if pos else None, column=pos.column if pos else None,
                               hint=hint)

    def emit(self, event: str, **data) -> None:
        """Record one trace event (and hand it to ``on_event``)."""
        record = {"event": event, "time": round(self.time, 3), **data}
        self.events.append(record)
        if self.on_event is not None:
            self.on_event(record)

    def _stage_fields(self) -> dict:
        if self.stage is None:
            return {}
        return {"from": self.stage.origin, "to": self.stage.destination}

    def _model_name(self, transition, kind) -> str | None:
        spec = self.library.controllers.get(transition)
        return spec.model if kind in MODEL_KINDS and spec is not None else None

    def _result(self, fault) -> RunResult:
        times, poses, aims, predicted, stages = self._record.arrays()
        return RunResult(completed=fault is None, fault=fault, time=self.time,
                         collisions=self.collisions, path=poses, events=tuple(self.events),
                         times=times, aims=aims, predicted=predicted,
                         arrivals=tuple(self.arrivals), stages=stages,
                         plans=self._record.plan_array(), rollouts=dict(self._record.rollouts))


SNAPSHOT_EVERY = 50  # steps between kept samples of the planner's rollouts (5 s: for pictures)


class _Record:
    """Per-step arrays, kept as lists while running."""

    def __init__(self):
        self.times, self.poses, self.aims, self.predicted, self.stages = [], [], [], [], []
        self.plans, self.rollouts = [], {}

    def add(self, sim, stage: int, aim, predicted, plan=None, rollouts=None) -> None:
        """Record one step: time, pose, aim, prediction, stage and plan; the rollouts every
        SNAPSHOT_EVERY steps."""
        self.times.append(float(sim.time))
        self.poses.append(np.asarray(sim.pose, dtype=np.float64)[:3])
        self.aims.append((math.nan, math.nan) if aim is None else aim)
        self.predicted.append(predicted)
        self.stages.append(stage)
        self.plans.append(plan)
        if rollouts is not None and (len(self.times) - 1) % SNAPSHOT_EVERY == 0:
            self.rollouts[len(self.times) - 1] = np.asarray(rollouts, np.float32)

    def plan_array(self) -> np.ndarray:
        """The plans as one (steps, knots, 2) float32 array, NaN where a step has no plan or a
        shorter one."""
        knots = max((len(p) for p in self.plans if p is not None), default=0)
        plans = np.full((len(self.plans), knots, 2), np.nan, np.float32)
        for i, p in enumerate(self.plans):
            if p is not None:
                plans[i, :len(p)] = p
        return plans

    def arrays(self):
        """(times, poses, aims, predicted, stages) as arrays; predicted is NaN where a step has no
        prediction."""
        horizons = max((len(p) for p in self.predicted if p is not None), default=0)
        predicted = np.full((len(self.predicted), horizons, 2), np.nan)
        for i, p in enumerate(self.predicted):
            if p is not None:
                predicted[i] = p
        return (np.asarray(self.times), np.asarray(self.poses).reshape(-1, 3),
                np.asarray(self.aims, dtype=np.float64).reshape(-1, 2), predicted,
                np.asarray(self.stages, dtype=int))


def _start_pose(rig, library):
    """The library's start goal, facing as the rig's start does (the rig's own start for origin)."""
    if library.start == ORIGIN or library.start not in library.goals:
        return None
    goal = library.goals[library.start]
    return (goal.x, goal.y, rig.start[2])


def _line(node) -> int | None:
    return node.pos.line if node.pos is not None else None


def _controller_name(controller) -> str:
    return controller if isinstance(controller, str) else getattr(controller, "__name__", "custom")


def _progress_bar(enabled: bool):
    from tqdm import tqdm

    return tqdm(desc="running", unit="step", disable=not enabled, leave=False)


# --- trace files -------------------------------------------------------------------------------


def write_trace(result: RunResult, path: str | Path) -> Path:
    """Write the events as JSON Lines at ``path`` and the per-step arrays beside it (.npz),
    through the trace's own module (``inspectlang.artefacts.trace``)."""
    from inspectlang.artefacts import trace

    return trace.write_trace(path, result.events, t=result.times, pose=result.path, aim=result.aims,
                             predicted=result.predicted, stage=result.stages, plan=result.plans,
                             rollouts=result.rollouts)
