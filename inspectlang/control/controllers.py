"""Controllers behind one interface: learned model-predictive control and the proportional baseline.

Every controller drives the robot from wherever it is to one goal ``b``:
``act(observation) -> (v, omega)`` once per 0.1 s control step, and ``done``
turns true when the robot is within ``b``'s radius. Both controllers share the
same low-level steering loop (a PD loop on heading, forward speed scaled by how
well the robot faces its target), so the comparison isolates where the target
point comes from: the behaviour model's prediction (MPC) or ``b`` itself
(baseline).
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from inspectlang.sim.physics import CONTROL_DT

MAX_SPEED = 1.0  # m/s, the robot's top speed (docs/rigs.md)
MAX_TURN = 1.0  # rad/s


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one control step; ``crop`` only for controllers that ask for it."""

    time: float
    pose: tuple[float, float, float]  # x, y, theta (world frame)
    velocity: tuple[float, float, float]  # vx, vy, omega (world frame)
    crop: np.ndarray | None = None  # north-up, 0.1 m per pixel, centred on the robot
    scene: object | None = None  # the rig as it stands (sim.Simulator.scene), to render other views


@dataclass(frozen=True)
class Target:
    """A goal position a controller must reach: within ``radius`` metres of (x, y)."""

    name: str
    x: float
    y: float
    radius: float = 1.0


def wrap_angle(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Steering:
    """PD loop on the heading error toward a point; turns in place when facing away from it.

    ``turn_in_place`` mirrors how the demonstrations were driven (the operator
    rotates, then drives), which keeps the robot out of walls when it must turn
    around at a goal.
    """

    kp: float = 2.0
    kd: float = 0.3
    turn_in_place: float = 1.0  # rad of heading error above which the robot does not advance
    max_speed: float = MAX_SPEED
    max_turn: float = MAX_TURN
    _last_error: float | None = None

    def command(self, pose, point) -> tuple[float, float]:
        """(v, omega) that turn the robot at ``pose`` toward ``point`` and drive it there."""
        x, y, theta = pose
        dx, dy = point[0] - x, point[1] - y
        error = wrap_angle(math.atan2(dy, dx) - theta)
        rate = 0.0 if self._last_error is None else wrap_angle(error - self._last_error) / CONTROL_DT
        self._last_error = error
        omega = float(np.clip(self.kp * error + self.kd * rate, -self.max_turn, self.max_turn))
        if abs(error) > self.turn_in_place:
            return 0.0, omega
        facing = math.cos(error) ** 2
        speed = self.max_speed * facing * min(1.0, math.hypot(dx, dy) / 0.5)
        return float(speed), omega


class Controller(ABC):
    """Drives toward one ``target``; ``needs_crop`` says whether observations must carry the crop."""

    needs_crop = False
    needs_scene = False  # the scene without a crop (to render only the views it needs)
    crop_size = 100
    kind = "controller"

    def __init__(self, target: Target):
        self.target = target
        self.done = False
        self.aim: tuple[float, float] | None = None  # the point steered to at the last step
        self.predicted: np.ndarray | None = None  # (H, 2) world points predicted at the last step

    def arrived(self, pose) -> bool:
        """Whether ``pose`` lies within the target's radius."""
        return math.hypot(pose[0] - self.target.x, pose[1] - self.target.y) <= self.target.radius

    def act(self, observation: Observation) -> tuple[float, float]:
        """The (v, omega) command for this step; (0, 0) from arrival on."""
        if self.done or self.arrived(observation.pose):
            self.done = True
            return 0.0, 0.0
        return self.command(observation)

    @abstractmethod
    def command(self, observation: Observation) -> tuple[float, float]:
        """The (v, omega) command for a robot that has not arrived yet."""


class ProportionalController(Controller):
    """The baseline: steer straight at the goal's inferred position, blind to obstacles.

    ``avoid=True`` ("proportional-clear") adds the same clearance constraint as
    the MPC controller, to measure what the learned reference path adds on top.
    """

    kind = "proportional"

    def __init__(self, target: Target, steering: Steering | None = None, avoid: bool = False):
        super().__init__(target)
        self.steering = steering or Steering()
        self.avoid = avoid
        self.needs_crop = avoid
        self.kind = "proportional-clear" if avoid else "proportional"
        self.avoidance = Avoidance()

    def command(self, observation: Observation) -> tuple[float, float]:
        """Steer straight at the target (or the clear aim next to it, with ``avoid``)."""
        goal = (self.target.x, self.target.y)
        self.aim = goal
        if self.avoid:
            if observation.crop is None:
                raise ValueError("ProportionalController(avoid=True) needs observations with a crop")
            clearance = Clearance(observation.crop, observation.pose)
            self.aim = self.avoidance.aim(observation.pose, goal, clearance, goal, 1.2)
        return self.steering.command(observation.pose, self.aim)


OCCUPIED_CLASSES = ("wall", "barrel", "barrier", "crate")
ROBOT_CLEARANCE = 0.55  # m: the robot's half-width (0.34) plus room for its corners when turning
PROBE = 2.5  # m: how far ahead a line must be clear (reaction distance at 1 m/s)
DEFLECTIONS = np.radians([10, 20, 30, 40, 50, 60, 75, 90])


def _occupied(image: np.ndarray) -> np.ndarray:
    """Pixels of walls and obstacles in a class-coloured image (see sim.sensors.CLASS_COLOURS)."""
    lo, hi = _BLUE_BAND
    if lo is not None:
        blue = image[..., 2]
        return (blue > lo) & (blue < hi)
    from inspectlang.sim.sensors import CLASS_COLOURS

    occupied = np.zeros(image.shape[:2], dtype=bool)
    for name in OCCUPIED_CLASSES:
        occupied |= np.abs(image - np.asarray(CLASS_COLOURS[name], np.float32)).sum(-1) < 0.06
    return occupied


def _blue_band():
    """A band of the blue channel holding every occupied class and no free one, if there is one.

    With the sensors' palette one comparison on one channel classifies a pixel,
    which keeps the clearance check far cheaper than the network.
    """
    from inspectlang.sim.sensors import CLASS_COLOURS

    occupied = [CLASS_COLOURS[n][2] for n in OCCUPIED_CLASSES]
    free = [c[2] for n, c in CLASS_COLOURS.items() if n not in OCCUPIED_CLASSES]
    lo, hi = min(occupied) - 0.04, max(occupied) + 0.04
    if any(lo < b < hi for b in free):
        return None, None
    return lo, hi


class Clearance:
    """The occupied pixels of a north-up crop centred on the robot, as world points.

    ``clear(a, b)`` says whether the robot's footprint (a disc of
    ``ROBOT_CLEARANCE``) can slide from a to b without touching any of them.
    """

    def __init__(self, crop: np.ndarray, pose, resolution: float = 0.1, reach: float = PROBE):
        crop = np.asarray(crop, dtype=np.float32)
        half = crop.shape[0] // 2
        window = min(half, int(math.ceil((reach + ROBOT_CLEARANCE) / resolution)) + 1)
        near = crop[half - window:half + window + 1, half - window:half + window + 1]
        rows, cols = np.nonzero(_occupied(near))
        self.points = np.column_stack([pose[0] + (cols - window) * resolution,
                                       pose[1] - (rows - window) * resolution])

    def clear(self, a, b, radius: float = ROBOT_CLEARANCE, skip: float = 0.3) -> bool:
        """No occupied point within ``radius`` of the segment a-b (its first ``skip`` m ignored)."""
        if len(self.points) == 0:
            return True
        a, b = np.asarray(a[:2], float), np.asarray(b[:2], float)
        length = float(np.linalg.norm(b - a))
        if length <= skip:
            return True
        direction = (b - a) / length
        rel = self.points - a
        along = np.clip(rel @ direction, skip, length)
        gap = np.linalg.norm(rel - along[:, None] * direction, axis=1)
        return bool(gap.min() >= radius)


_BLUE_BAND = _blue_band()
FIELD_WINDOW = 80  # px at 0.1 m: the north-up window the planner's distance field covers


def occupied_window(scene, pose, size: int, resolution: float = 0.1) -> np.ndarray:
    """``_occupied(crop(scene, pose, size))`` without rendering the crop: a slice of the scene's
    occupancy, computed once per rendered view (the robot is never occupied)."""
    from inspectlang.sim.sensors import top_view

    view = top_view(scene, resolution)
    return _window(view, _view_occupancy(view), pose, size)


def field_window(scene, pose, size: int, resolution: float = 0.1) -> np.ndarray:
    """Metres to the nearest occupied pixel over the north-up window ``occupied_window`` covers:
    a slice of the scene's distance field, computed once per rendered view (the deck does not
    move), where a distance transform of the window every step cost 0.4 ms of a 2.8 ms step.

    Near the window's edge the scene's field also sees what lies just outside the window, which
    the window's own transform would not; the planner only reads distances under
    ``CostWeights.safe`` (0.25 m), so that differs only 3.75 m and more from the robot."""
    from inspectlang.sim.sensors import top_view

    view = top_view(scene, resolution)
    return np.ascontiguousarray(_window(view, _view_field(view), pose, size))


def _window(view, grid: np.ndarray, pose, size: int) -> np.ndarray:
    """The size x size slice of a padded-view ``grid`` centred on ``pose``'s pixel."""
    row, col = view.to_pixel(float(pose[0]), float(pose[1]))
    margin = (view.padded.shape[0] - view.image.shape[0]) // 2
    r0, c0 = row - size // 2 + margin, col - size // 2 + margin
    if r0 < 0 or c0 < 0 or r0 + size > grid.shape[0] or c0 + size > grid.shape[1]:
        from inspectlang.errors import SimulationError

        raise SimulationError(f"pose ({pose[0]:.2f}, {pose[1]:.2f}) is too far outside the deck to crop")
    return grid[r0:r0 + size, c0:c0 + size]


@functools.lru_cache(maxsize=32)
def _view_occupancy(view) -> np.ndarray:
    """The occupied pixels of a whole padded top view (``TopView`` compares by identity)."""
    return _occupied(view.padded)


@functools.lru_cache(maxsize=8)
def _view_field(view) -> np.ndarray:
    """Metres from every pixel of a whole padded top view to the nearest occupied one."""
    from inspectlang.control.mppi import _edt_metres

    field = _edt_metres(_view_occupancy(view), float(view.resolution))
    field.flags.writeable = False
    return field


@dataclass
class Avoidance:
    """Swings an aim point sideways until the line toward it is clear (the clearance constraint).

    The least deflection (0°, then 10° … 90° either side) whose line, probed
    from the robot up to ``PROBE`` m (no further than ``ahead``, the point the
    robot is heading for in the end), is clear of occupied crop pixels. Ties go
    to the side ``ahead`` bends to, and once a side is chosen it is kept until
    the way has been clear for 20 steps, so the robot does not dither.
    """

    deflected: bool = False
    _side: float = 0.0  # + left, - right
    _clear_steps: int = 0

    def aim(self, pose, aim, clearance: Clearance, ahead, lookahead: float) -> tuple[float, float]:
        """The aim point swung sideways as little as the way clear of ``clearance`` needs."""
        pose = np.asarray(pose, dtype=np.float64)
        offset = np.asarray(aim) - pose[:2]
        reach = max(float(np.linalg.norm(offset)), 1e-6)
        heading = math.atan2(offset[1], offset[0])
        probe = float(np.clip(np.linalg.norm(np.asarray(ahead) - pose[:2]), reach, PROBE))
        sides = self._sides(pose, offset, ahead)
        for length in (probe, reach):
            for delta in (0.0, *DEFLECTIONS):
                for side in sides if delta else (0.0,):
                    angle = heading + side * delta
                    direction = np.array([math.cos(angle), math.sin(angle)])
                    if clearance.clear(pose, pose[:2] + length * direction):
                        self._remember(side)
                        point = pose[:2] + (max(reach, lookahead) if delta else reach) * direction
                        return float(point[0]), float(point[1])
        return tuple(aim)  # boxed in: keep the aim; the stuck fault will say so

    def _remember(self, side: float) -> None:
        self.deflected = bool(side)
        if side:
            self._side, self._clear_steps = side, 0
        else:
            self._clear_steps += 1
            if self._clear_steps > 20:
                self._side = 0.0

    def _sides(self, pose, offset, ahead) -> tuple[float, float]:
        if self._side:
            return self._side, -self._side
        bend = np.asarray(ahead) - pose[:2]
        cross = offset[0] * bend[1] - offset[1] * bend[0]
        return (1.0, -1.0) if cross >= 0 else (-1.0, 1.0)


# With several hypotheses the path followed last is kept while its probability is within this
# much of the most probable one's: flipping between round-the-left and round-the-right from
# one step to the next would drive straight at the obstacle between them.
HYSTERESIS = 0.2


class HypothesisChoice:
    """Which of a multi-hypothesis model's predicted paths the robot follows, step to step."""

    def __init__(self, hysteresis: float = HYSTERESIS):
        self.hysteresis = hysteresis
        self.previous: np.ndarray | None = None  # (H, 2) world points of the path followed last
        self.probability = 1.0  # of the path chosen last

    def choose(self, paths: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
        """The path (H, 2) to follow of ``paths`` (K, H, 2, world frame) with ``probabilities``
        (K,): the most probable, unless the one nearest the path followed last is nearly as
        probable."""
        best = int(np.argmax(probabilities))
        if self.previous is not None and len(paths) > 1:
            kept = int(np.argmin(np.linalg.norm(paths - self.previous, axis=-1).mean(axis=-1)))
            if probabilities[kept] >= probabilities[best] - self.hysteresis:
                best = kept
        self.previous, self.probability = paths[best], float(probabilities[best])
        return paths[best]


# The headings, relative to the robot's own, at which ``HeadingProbe`` asks the model: every
# 30 degrees round but the one it faces.
PROBE_TURNS = np.radians(np.arange(30, 360, 30))
# The probed heading followed last is kept while its path gets within this many metres as near
# the goal as the best one's: the way round the left of a crate and the way round its right
# are often about as good, and flipping between them drives at the crate.
PROBE_HYSTERESIS = 0.5
# A reference ending nearer the robot than this (m) says "stand still": the threshold of the
# planner's own standstill rule (``MPPIConfig.standstill``), which `mpc-strict` sets to 0.
PROBE_BELOW = 0.5
PROBE_MEMORY = 2.0  # s: a heading probed longer ago than this is forgotten


class HeadingProbe:
    """The way out of a predicted standstill, asked of the model itself.

    A robot-centred model that predicts standing still in front of an obstacle has most often
    averaged going round it one way and the other. Had the robot faced either way round, the
    same model would say which: so it is asked with the crop turned to each of ``PROBE_TURNS``,
    and the path whose end comes nearest the goal is followed, delayed by the time the robot
    needs to turn to it. No obstacle information but the model's own: the crop is what the
    model reads anyway, turned. Where no turned crop gives a way, the controller follows the
    standstill (``MPPIController``: the probe replaces the planner's standstill rule).
    """

    def __init__(self, turns=PROBE_TURNS, hysteresis: float = PROBE_HYSTERESIS):
        self.turns = np.asarray(turns, dtype=np.float64)
        self.hysteresis = hysteresis
        self.heading: float | None = None  # world heading of the path followed last
        self.time = -math.inf  # when it was probed

    def path(self, model, observation: Observation, goal, moving: float
             ) -> tuple[np.ndarray, float] | None:
        """(the path (H, 2, world) to follow, the turn in radians to face it), or None when no
        probed heading's path ends at least ``moving`` metres ahead of that heading and nearer
        the goal."""
        from inspectlang.control.ego import predict_world_facing

        pose = np.asarray(observation.pose, dtype=np.float64)
        headings = pose[2] + self.turns
        paths = predict_world_facing(model, observation.scene, pose, observation.velocity, goal,
                                     headings)
        ends = paths[:, -1]
        gain = math.dist(pose[:2], goal) - np.linalg.norm(ends - np.asarray(goal, float), axis=1)
        # Only a path that drives ahead of the heading it was asked for is a way out: one that
        # ends behind it turns the robot round, back to where the model stood still.
        facing = np.column_stack([np.cos(headings), np.sin(headings)])
        gain[((ends - pose[:2]) * facing).sum(axis=1) < moving] = -np.inf
        best = int(np.argmax(gain))
        if not gain[best] > 0:
            self.heading = None
            return None
        if self.heading is not None and observation.time - self.time <= PROBE_MEMORY:
            off = (headings - self.heading + math.pi) % (2 * math.pi) - math.pi  # wrap_angle, vectorised
            kept = int(np.argmin(np.abs(off)))
            if gain[kept] >= gain[best] - self.hysteresis:
                best = kept
        self.heading, self.time = float(headings[best]), observation.time
        return paths[best], float(wrap_angle(self.turns[best]))


def predict_points(model, observation: Observation, goal, choice: HypothesisChoice | None = None
                   ) -> np.ndarray:
    """The model's predicted positions (H, 2), world frame, from what the robot observes now.

    A world-frame model (the paper's) reads the north-up crop and the pose; a robot-centred
    one its own heading-up crop (rendered from the scene) and the goal in the robot's frame.
    With several hypotheses, ``choice`` picks the path (the most probable one without it).
    """
    pose = np.asarray(observation.pose, dtype=np.float64)
    velocity = np.asarray(observation.velocity, dtype=np.float64)
    if model.spec.frame == "robot":
        from inspectlang.control.ego import predict_world, predict_world_hypotheses

        if observation.scene is None:
            raise ValueError("a robot-centred model needs observations with the scene")
        if choice is None or model.spec.hypotheses == 1:
            return predict_world(model, observation.scene, pose, velocity, goal)
        return choice.choose(*predict_world_hypotheses(model, observation.scene, pose, velocity, goal))
    from inspectlang.control.features import state_features

    if observation.crop is None:
        raise ValueError("the model needs observations with a crop")
    from inspectlang.control.models import one_thread

    state = state_features(pose[None], velocity[None])
    with one_thread():  # the same run on any machine
        return pose[:2] + model.predict(observation.crop[None], state)[0]


# `mpc` asks the model every other step (5 Hz) and re-plans every step: on the held-out rigs it
# completed 90 of 90 runs with no contact either way, and the loop runs about 1.3 times as fast.
# `mpc-raw`, the measure of the models alone, asks every step: with nothing else to steer by, a
# reference 0.1 s old cost it about 5 of 90 runs (docs/benchmarks.md, ninth session).
MPC_PREDICT_EVERY = 2
# The models alone have no recovery (``MPPIConfig.recover_after``): recovery drives at the goal
# for 3 s after a stall, which with the collision term finds a detour but without it, as here,
# drives straight into the obstacle the model was slowing down for. On the 9 held-out rigs, whole
# programs, one library: 74 % completed and 0.97 collisions per run with it, 83 % and 0.77
# without (docs/benchmarks.md, tenth session). It is also the truer measure: recovery is the
# one rule by which the planner overrules the models.
RAW_RECOVER_AFTER = math.inf
# `mpc-strict` drops the planner's standstill rule (``MPPIConfig.standstill``): a predicted
# standstill away from the goal then stands still instead of driving at the goal. On the denser
# held-out sets, 176 of the 204 moments the goal rule (then `mpc-raw`, now `mpc-goal`) touched
# something came within a second of such a prediction; without the rule the collisions fall to a
# quarter, fewer runs complete, and as many complete without touching anything
# (docs/benchmarks.md, seventeenth session).
STRICT_STANDSTILL = 0.0
# What the models alone do where the model predicts standing still away from the goal, and the
# controller each rule makes. `mpc-raw` asks the model the way out ("probe", ``HeadingProbe``):
# until the twenty-fifth session it drove at the goal instead ("goal", now `mpc-goal`), a rule
# that overrules the model with the straight line to the goal. On `fresh6_*`, twelve denser
# layouts written before any model ran on them (192 runs, the default path's library), the
# probe completed 173 runs with 47 contacts against the goal rule's 140 with 199; over the six
# earlier held-out sets it touched things a tenth as often for as many runs completed
# (docs/benchmarks.md, twenty-fifth session). `mpc-probe` names the same controller as
# `mpc-raw`, so that earlier commands still run.
STANDSTILL_RULES = {"goal": "mpc-goal", "probe": "mpc-raw", "stand": "mpc-strict"}
# The models alone (`mpc-raw`, `mpc-strict`, `mpc-goal`) also want the robot to face along the
# model's own path over its first ``PATH_HEADING_FOR`` s, wherever it moves faster than
# ``PATH_HEADING_SPEED`` m/s (the heading term, ``CostWeights.heading``): tracking positions alone
# let the plan cut round a barrier's end sideways-on. Wanted over the whole 5 s, a bending path
# turned the robot early in tight turns and its corners swung into the barriers (`hard_weave`,
# `fresh3_05`); over the first second it faces the way the path runs now (docs/benchmarks.md,
# twenty-first session, `mpc-raw`'s probe). Under the goal rule (`mpc-goal`), with the default
# path's library, 1,344 runs on six held-out sets touched something 176 times against 218 and
# completed as many (1,309 against 1,308); `mpc-strict` did no better (twenty-fourth session).
# The heading is read off the model's own prediction, so it adds no obstacle information. A path
# that backs up slowly, under the robot's 0.3 m/s reverse, would read as "turn round": 0.3 % of
# the wanted knots over 5 s, measured.
PATH_HEADING_SPEED = 0.2
PATH_HEADING_FOR = 1.0
# The models alone (`mpc-raw`, `mpc-strict`, `mpc-goal`) plan with twice the rollouts of `mpc`
# (``MPPIConfig.samples``). With 80, the plan (the weighted mean of the rollouts) came 0.1 m or
# more nearer the obstacle than the model's own path before most contacts on the denser
# held-out sets; with 160 it keeps to the path. On the 672 runs of the held-out sets the contacts
# fell from 205 to 136 under the goal rule and from 32 to 11 under the probe, for about a fifth
# more time a step (docs/benchmarks.md, twenty-second session). `mpc` keeps 80: its obstacle
# term keeps the plan clear anyway (80 did as well as 128, ``MPPIConfig.samples``).
MODELS_ALONE_SAMPLES = 160


def models_alone_config(samples: int = MODELS_ALONE_SAMPLES):
    """The planner's settings for the models alone (``avoid=False``): the model asked every
    step, no recovery, ``samples`` rollouts."""
    from inspectlang.control.mppi import MPPIConfig

    return MPPIConfig(predict_every=1, recover_after=RAW_RECOVER_AFTER, samples=samples)


class MPPIController(Controller):
    """Receding-horizon control (MPPI, ``control.mppi``) toward the model's predicted path.

    The model predicts where the robot will be 1-5 s ahead (the learned reference; every
    ``predict_every``-th step, the last prediction standing in between); every step the planner
    samples control sequences over the robot's dynamics and keeps
    the weighted best, scored on tracking that reference, keeping the robot's rectangle clear
    of the occupied pixels of the north-up crop, progress to ``b`` and smoothness. Within the
    capture radius it drives at ``b`` itself.

    ``avoid=False`` drops the collision term: the models alone. ``standstill`` says what they do
    where the model predicts standing still away from ``b`` (``STANDSTILL_RULES``): "probe"
    (``mpc-raw``, the default) asks the model the way out (``HeadingProbe``) and stands where
    it has none, or where the model is the paper's world-frame one, which cannot be asked;
    "stand" (``mpc-strict``) stands; "goal" (``mpc-goal``, which DAgger drives) drives at
    ``b`` (``MPPIConfig.standstill``). Wherever the models
    alone follow the model's own path, the robot is also wanted facing along it for its first
    second (``PATH_HEADING_FOR``; ``face_path=False``: not, as DAgger drives). The models alone
    sample ``MODELS_ALONE_SAMPLES`` rollouts, not 80.
    ``model=None`` plans straight at ``b`` with the collision term (``proportional-mppi``, a
    baseline).
    """

    needs_crop = True

    def __init__(self, target: Target, model=None, avoid: bool = True, seed: int = 0, config=None,
                 standstill: str | None = None, face_path: bool = True):
        super().__init__(target)
        from inspectlang.control.mppi import MPPI, MPPIConfig

        if standstill is not None and (avoid or model is None):
            raise ValueError("a standstill rule is the models alone's: it needs a model and "
                             "avoid=False")
        if standstill is not None and standstill not in STANDSTILL_RULES:
            raise ValueError(f"unknown standstill rule {standstill!r}: one of "
                             f"{', '.join(STANDSTILL_RULES)}")
        self.model = model
        self.avoid = avoid
        if config is None:
            config = MPPIConfig(predict_every=MPC_PREDICT_EVERY) if avoid else models_alone_config()
        self.standstill = None if avoid or model is None else standstill or "probe"
        # The probe replaces the planner's standstill rule, so that a probed path is followed
        # even where its delayed end lies near the robot; where no probed heading gives a way,
        # or the model cannot be asked (world frame), it stands, as "stand" does.
        probe = self.standstill == "probe" and model.spec.frame == "robot"
        if self.standstill in ("probe", "stand"):
            config = replace(config, standstill=STRICT_STANDSTILL)
        self.config = config
        self.planner = MPPI(self.config, seed)
        self.probe = HeadingProbe() if probe else None
        # The models alone face along the model's path (``PATH_HEADING_FOR``); DAgger drives
        # `mpc-goal` without it, as every shipped prior was trained (``shared.DAGGER_SAMPLES``).
        self.face_path = face_path and not avoid
        if model is None:
            self.kind = "proportional-mppi"
        else:
            self.kind = "mpc" if avoid else STANDSTILL_RULES[self.standstill]
        # The planner reads only the distance field round the robot, which it slices from the
        # scene's (``field_window``); only the paper's world-frame network reads the
        # class-coloured crop, with the robot painted in.
        self.needs_crop = model is not None and model.spec.frame != "robot"
        self.needs_scene = True
        self.plan_xy: np.ndarray | None = None  # (K, 2) the chosen plan at the last step
        self.rollouts_xy: np.ndarray | None = None  # (N, K, 2) the rollouts sampled then
        self._anchor: tuple[float, float, float] | None = None  # (x, y, time) last moved from
        self._recover_until = -math.inf
        self._age: int | None = None  # control steps since the model last predicted
        self.choice = HypothesisChoice()

    def command(self, observation: Observation) -> tuple[float, float]:
        """Re-plan over the horizon (tracking the model's predicted path, when there is a model)
        and return the plan's first command."""
        from inspectlang.control.mppi import path_heading, reference_path

        pose = np.asarray(observation.pose, dtype=np.float64)
        goal = (self.target.x, self.target.y)
        reference = heading = None
        if self.model is not None:
            horizons = self._predict(observation, goal)
            if not self._recovering(pose, observation.time):
                reference = reference_path(pose, self.predicted, horizons, self.config.horizon,
                                           self.config.dt)
                if self.probe is not None:
                    reference, heading = self._probed(observation, pose, goal, reference)
                if heading is None and self.face_path:  # the model's own path: face along it
                    heading = path_heading(pose, reference, self.config.dt, PATH_HEADING_SPEED,
                                           PATH_HEADING_FOR)
        field = self._field_near(observation, pose) if self.avoid else None
        vx, vy, omega = observation.velocity
        state = (pose[0], pose[1], pose[2], vx * math.cos(pose[2]) + vy * math.sin(pose[2]), omega)
        v, w = self.planner.step(state, reference, goal, self.target.radius, field, heading)
        self.plan_xy = self.planner.plan[:, :2]
        self.rollouts_xy = self.planner.rollouts[:, :, :2]
        plan = self.planner.plan  # the point the plan reaches in 1 s stands for "the aim"
        ahead = min(len(plan) - 1, max(0, int(round(1.0 / self.config.dt)) - 1))
        self.aim = (float(plan[ahead, 0]), float(plan[ahead, 1]))
        return v, w

    def _probed(self, observation: Observation, pose, goal, reference: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """(``reference``, no heading), or where it says "stand still" away from the goal, the
        path the model predicts for a heading the robot could turn to (``HeadingProbe``),
        delayed by the turn, with that heading wanted at the knots of the turn."""
        from inspectlang.control.mppi import reference_path

        cfg = self.config
        if (math.dist(reference[-1], pose[:2]) >= PROBE_BELOW
                or math.dist(pose[:2], goal) <= cfg.capture * self.target.radius):
            return reference, None
        found = self.probe.path(self.model, observation, goal, PROBE_BELOW)
        if found is None:
            return reference, None
        path, turn = found
        seconds = abs(turn) / MAX_TURN  # spent turning to face it
        delayed = reference_path(pose, path, np.asarray(self.model.spec.horizons)
                                 + seconds / CONTROL_DT, cfg.horizon, cfg.dt)
        # The delayed path stands still while the robot turns, which tracking alone cannot tell
        # from waiting: the heading is wanted at every knot of the turn and the one after it.
        knots = np.arange(1, cfg.horizon + 1) * cfg.dt
        heading = np.where(knots <= seconds + cfg.dt, self.probe.heading, np.nan)
        return delayed, heading

    def _predict(self, observation: Observation, goal) -> np.ndarray:
        """Refresh ``predicted`` every ``predict_every``-th step; the horizons (control steps from
        now) its points stand for."""
        if self._age is None or self._age + 1 >= self.config.predict_every:
            self.predicted, self._age = predict_points(self.model, observation, goal, self.choice), 0
        else:
            self._age += 1
        return np.asarray(self.model.spec.horizons) - self._age

    @staticmethod
    def _field_near(observation: Observation, pose):
        """The distance field of the north-up window round the robot: a slice of the scene's
        (or, when an observation carries only a crop, the crop's own)."""
        from inspectlang.control.mppi import DistanceField

        if observation.scene is not None:
            return DistanceField.of(field_window(observation.scene, pose, FIELD_WINDOW), pose, 0.1)
        if observation.crop is None:
            raise ValueError("MPPIController(avoid=True) needs observations with the scene or a crop")
        return DistanceField(_occupied(observation.crop), pose, 0.1)

    def _recovering(self, pose: np.ndarray, time: float) -> bool:
        """Whether the robot is in recovery (``MPPIConfig.recover_after``): it has hardly moved
        for a while, so the plan drives to the goal instead of tracking the model."""
        cfg = self.config
        if self._anchor is None or math.dist(pose[:2], self._anchor[:2]) > cfg.recover_distance:
            self._anchor = (float(pose[0]), float(pose[1]), time)
        elif time - self._anchor[2] >= cfg.recover_after:
            self._recover_until = time + cfg.recover_for
            self._anchor = (float(pose[0]), float(pose[1]), time)
        return time < self._recover_until


class MPCController(Controller):
    """Predict the robot's future positions from the crop every step and steer toward them.

    The aim is the first predicted point at least ``lookahead`` metres away
    (pure-pursuit style; the farthest prediction when none is that far).
    Within ``capture`` goal radii of ``b`` the robot aims at ``b`` itself, whose
    position the library knows: the models' last-second predictions are the
    least certain and the goal is in plain view.

    With ``avoid`` (the default) the aim is also a constraint-satisfying one:
    when the straight line to it crosses an occupied pixel of the same crop
    the model sees, the aim swings sideways (10° to 90°, toward the side the
    predictions bend to, keeping the side chosen last time) until the line is
    clear. The model sets the reference path; the crop only vetoes moves into
    things. This was ``mpc`` before the receding-horizon planner (``MPPIController``); it is
    kept as the ``mpc-veto`` ablation, and ``avoid=False`` as ``pursuit-raw``.
    """

    needs_crop = True
    kind = "mpc-veto"

    def __init__(self, target: Target, model, steering: Steering | None = None,
                 lookahead: float = 1.2, capture: float = 2.5, avoid: bool = True):
        super().__init__(target)
        from inspectlang.control.features import state_features

        self.model = model
        self.crop_size = model.spec.crop_size
        self.steering = steering or Steering()
        self.lookahead = lookahead
        self.capture = capture
        self.avoid = avoid
        self.kind = "mpc-veto" if avoid else "pursuit-raw"
        self._features = state_features
        self.avoidance = Avoidance()
        self.choice = HypothesisChoice()

    def command(self, observation: Observation) -> tuple[float, float]:
        """Pursue the model's predicted path (deflected off obstacles, with ``avoid``)."""
        if observation.crop is None:
            raise ValueError("MPCController needs observations with a crop")
        pose = np.asarray(observation.pose, dtype=np.float64)
        self.predicted = predict_points(self.model, observation, (self.target.x, self.target.y),
                                        self.choice)
        self.aim = self._aim(pose)
        if self.avoid:
            clearance = Clearance(observation.crop, pose, self.model.spec.crop_resolution or 0.1)
            self.aim = self.avoidance.aim(pose, self.aim, clearance, self.predicted[-1], self.lookahead)
        return self.steering.command(pose, self.aim)

    @property
    def deflected(self) -> bool:
        """Whether the last aim was swung off the predicted path to keep clear."""
        return self.avoidance.deflected

    def _aim(self, pose: np.ndarray) -> tuple[float, float]:
        goal = np.array([self.target.x, self.target.y])
        if np.linalg.norm(goal - pose[:2]) <= self.capture * self.target.radius:
            return float(goal[0]), float(goal[1])
        distance = np.linalg.norm(self.predicted - pose[:2], axis=1)
        far = np.flatnonzero(distance >= self.lookahead)
        point = self.predicted[far[0] if len(far) else -1]
        return float(point[0]), float(point[1])
