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

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

MAX_SPEED = 1.0  # m/s, the robot's top speed (SPEC §4)
MAX_TURN = 1.0  # rad/s
CONTROL_DT = 0.1  # s per control step


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one control step; ``crop`` only for controllers that ask for it."""

    time: float
    pose: tuple[float, float, float]  # x, y, theta (world frame)
    velocity: tuple[float, float, float]  # vx, vy, omega (world frame)
    crop: np.ndarray | None = None


@dataclass(frozen=True)
class Target:
    """A goal position a controller must reach: within ``radius`` metres of (x, y)."""

    name: str
    x: float
    y: float
    radius: float = 1.0


def wrap_angle(angle: float) -> float:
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
    crop_size = 100
    kind = "controller"

    def __init__(self, target: Target):
        self.target = target
        self.done = False
        self.aim: tuple[float, float] | None = None  # the point steered to at the last step
        self.predicted: np.ndarray | None = None  # (H, 2) world points predicted at the last step

    def arrived(self, pose) -> bool:
        return math.hypot(pose[0] - self.target.x, pose[1] - self.target.y) <= self.target.radius

    def act(self, observation: Observation) -> tuple[float, float]:
        if self.done or self.arrived(observation.pose):
            self.done = True
            return 0.0, 0.0
        return self.command(observation)

    @abstractmethod
    def command(self, observation: Observation) -> tuple[float, float]:
        """The (v, omega) command for a robot that has not arrived yet."""


class ProportionalController(Controller):
    """The baseline: steer straight at the goal's inferred position, blind to obstacles."""

    kind = "proportional"

    def __init__(self, target: Target, steering: Steering | None = None):
        super().__init__(target)
        self.steering = steering or Steering()

    def command(self, observation: Observation) -> tuple[float, float]:
        self.aim = (self.target.x, self.target.y)
        return self.steering.command(observation.pose, self.aim)


class MPCController(Controller):
    """Predict the robot's future positions from the crop every step and steer toward them.

    The aim is the first predicted point at least ``lookahead`` metres away
    (pure-pursuit style; the farthest prediction when none is that far).
    Within ``capture`` goal radii of ``b`` the robot aims at ``b`` itself, whose
    position the library knows: the models' last-second predictions are the
    least certain and the goal is in plain view.
    """

    needs_crop = True
    kind = "mpc"

    def __init__(self, target: Target, model, steering: Steering | None = None,
                 lookahead: float = 1.2, capture: float = 1.5):
        super().__init__(target)
        from inspectlang.control.dataset import state_features

        self.model = model
        self.crop_size = model.spec.crop_size
        self.steering = steering or Steering()
        self.lookahead = lookahead
        self.capture = capture
        self._features = state_features

    def command(self, observation: Observation) -> tuple[float, float]:
        if observation.crop is None:
            raise ValueError("MPCController needs observations with a crop")
        pose = np.asarray(observation.pose, dtype=np.float64)
        state = self._features(pose[None], np.asarray(observation.velocity)[None])
        offsets = self.model.predict(observation.crop[None], state)[0]
        self.predicted = pose[:2] + offsets
        self.aim = self._aim(pose)
        return self.steering.command(pose, self.aim)

    def _aim(self, pose: np.ndarray) -> tuple[float, float]:
        goal = np.array([self.target.x, self.target.y])
        if np.linalg.norm(goal - pose[:2]) <= self.capture * self.target.radius:
            return float(goal[0]), float(goal[1])
        distance = np.linalg.norm(self.predicted - pose[:2], axis=1)
        far = np.flatnonzero(distance >= self.lookahead)
        point = self.predicted[far[0] if len(far) else -1]
        return float(point[0]), float(point[1])
