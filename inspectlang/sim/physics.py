"""The pymunk world: static walls, pushable obstacles, a differential-drive robot at 10 Hz control."""

from __future__ import annotations

import dataclasses
import math
from enum import IntEnum

import numpy as np
import pymunk

from inspectlang.errors import SimulationError
from inspectlang.sim.clock import CONTROL_DT
from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH, Rig

MAX_SPEED = 1.0  # m/s forward
MAX_REVERSE = 0.5  # m/s backward
MAX_TURN = 1.0  # rad/s
ROBOT_MASS = 50.0  # kg, a Husky-sized robot
ACCELERATION = 2.0  # m/s^2: the most the wheels can speed the robot up or slow it down
TURN_ACCELERATION = 4.0  # rad/s^2
# The wheels' traction: the drive joints' force caps make the acceleration limits physical.
DRIVE_FORCE = ROBOT_MASS * ACCELERATION  # N
DRIVE_TORQUE = ROBOT_MASS * (ROBOT_LENGTH ** 2 + ROBOT_WIDTH ** 2) / 12.0 * TURN_ACCELERATION  # N m
FRICTION = 0.6  # floor friction coefficient for obstacles
GRAVITY = 9.81

# Collision types (pymunk categories of shapes).
ROBOT, WALL, OBSTACLE = 1, 2, 3
OBSTACLE_MASS = {"barrel": 120.0, "crate": 250.0, "barrier": 400.0}
REBOUND_WINDOW = 0.3  # s: touching the same thing again this soon is the same collision


class Action(IntEnum):
    """The operator's discrete actions; CONTINUOUS marks steps driven by a (v, omega) command."""

    CONTINUOUS = -1
    IDLE = 0
    FORWARD = 1
    BACKWARD = 2
    LEFT = 3
    RIGHT = 4


ACTION_COMMANDS = {
    Action.IDLE: (0.0, 0.0),
    Action.FORWARD: (MAX_SPEED, 0.0),
    Action.BACKWARD: (-MAX_REVERSE, 0.0),
    Action.LEFT: (0.0, MAX_TURN),
    Action.RIGHT: (0.0, -MAX_TURN),
}


@dataclasses.dataclass(frozen=True)
class World:
    """A built pymunk space and the handles the simulator drives."""

    space: pymunk.Space
    robot: pymunk.Body
    control: pymunk.Body
    robot_shape: pymunk.Shape
    obstacle_bodies: tuple[pymunk.Body, ...]
    labels: dict  # shape -> "wall:i" / obstacle id


def build_world(rig: Rig, pose: tuple[float, float, float] | None = None) -> World:
    """The pymunk space of a rig: no gravity, friction through joints to the static body."""
    space = pymunk.Space()
    space.iterations = 10
    static = space.static_body
    labels = {}
    for i, wall in enumerate(rig.walls):
        shape = pymunk.Poly(static, wall)
        shape.collision_type, shape.friction, shape.elasticity = WALL, 0.5, 0.0
        space.add(shape)
        labels[shape] = f"wall:{i}"
    bodies = []
    for obstacle in rig.obstacles:
        body, shape = _obstacle_body(obstacle)
        space.add(body, shape)
        _add_floor_friction(space, static, body, OBSTACLE_MASS[obstacle.cls])
        labels[shape] = obstacle.id
        bodies.append(body)
    robot, control, robot_shape = _robot(space, pose or rig.start)
    return World(space, robot, control, robot_shape, tuple(bodies), labels)


def _obstacle_body(obstacle) -> tuple[pymunk.Body, pymunk.Shape]:
    mass = OBSTACLE_MASS[obstacle.cls]
    if obstacle.shape == "circle":
        radius = obstacle.dims[0]
        body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0, radius))
        shape = pymunk.Circle(body, radius)
    else:
        body = pymunk.Body(mass, pymunk.moment_for_box(mass, obstacle.dims))
        shape = pymunk.Poly.create_box(body, obstacle.dims)
    body.position = (obstacle.x, obstacle.y)
    body.angle = obstacle.theta
    shape.collision_type, shape.friction, shape.elasticity = OBSTACLE, 0.5, 0.0
    return body, shape


def _add_floor_friction(space, static, body, mass: float) -> None:
    # Planar friction: velocity-only joints (max_bias 0) whose force is capped at mu m g.
    pivot = pymunk.PivotJoint(static, body, (0, 0), (0, 0))
    pivot.max_bias, pivot.max_force = 0.0, FRICTION * mass * GRAVITY
    gear = pymunk.GearJoint(static, body, 0.0, 1.0)
    gear.max_bias, gear.max_force = 0.0, FRICTION * mass * GRAVITY * 0.5
    space.add(pivot, gear)


def _robot(space, pose) -> tuple[pymunk.Body, pymunk.Body, pymunk.Shape]:
    size = (ROBOT_LENGTH, ROBOT_WIDTH)
    robot = pymunk.Body(ROBOT_MASS, pymunk.moment_for_box(ROBOT_MASS, size))
    robot.position, robot.angle = (pose[0], pose[1]), pose[2]
    shape = pymunk.Poly.create_box(robot, size, radius=0.0)
    shape.collision_type, shape.friction, shape.elasticity = ROBOT, 0.5, 0.0
    # As in pymunk's tank example: the wheels are a kinematic control body the robot is
    # tied to by velocity joints, so contacts can stop the robot but commands move it.
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position, control.angle = robot.position, robot.angle
    pivot = pymunk.PivotJoint(control, robot, (0, 0), (0, 0))
    pivot.max_bias, pivot.max_force = 0.0, DRIVE_FORCE
    gear = pymunk.GearJoint(control, robot, 0.0, 1.0)
    gear.max_bias, gear.max_force = 0.0, DRIVE_TORQUE
    space.add(robot, shape, control, pivot, gear)
    return robot, control, shape


def seeded_rng(seed) -> np.random.Generator:
    """``numpy.random.default_rng(seed)`` for a seed a user gave: a whole number >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SimulationError(f"seed must be a whole number >= 0, not {seed!r}",
                              hint="seeds are 0, 1, 2, ... (--seed 0 is the default)")
    return np.random.default_rng(seed)


class Simulator:
    """The robot on a rig: ``step(action)`` advances 0.1 s with ``physics_hz`` physics steps inside.

    ``action`` is an :class:`Action` (or its int) or a ``(v, omega)`` command (m/s, rad/s),
    clipped to the robot's limits. The same rig, seed and inputs give bit-identical results.
    ``actuation_noise`` (relative std of the wheel speeds, default 0) draws from the seeded
    generator ``self.rng``. The robot starts at ``start`` (default the rig's), at rest or with
    world-frame ``velocity`` (vx, vy, omega).
    """

    def __init__(self, rig: Rig, seed: int = 0, *, physics_hz: int = 100,
                 start: tuple[float, float, float] | None = None, actuation_noise: float = 0.0,
                 velocity: tuple[float, float, float] | None = None):
        if physics_hz < 100 or physics_hz % 10:
            raise SimulationError(f"physics_hz must be a multiple of 10 and >= 100, not {physics_hz}")
        self.base_rig = rig
        self.seed = seed
        self.rng = seeded_rng(seed)
        self.actuation_noise = float(actuation_noise)
        self.substeps = physics_hz // 10
        self.dt = CONTROL_DT / self.substeps
        self.world = build_world(rig, start)
        if velocity is not None:  # already moving (vx, vy, omega), as at a sample of a recording
            self.world.robot.velocity = (float(velocity[0]), float(velocity[1]))
            self.world.robot.angular_velocity = float(velocity[2])
        self.steps = 0
        self.collisions = 0
        self.collision_events: list[tuple[float, str]] = []  # (time, what was hit)
        self._touching: dict[str, int] = {}
        self._last_separate: dict[str, float] = {}
        self._contact_time = 0.0
        for kind in (WALL, OBSTACLE):
            self.world.space.on_collision(ROBOT, kind, begin=self._begin, separate=self._separate)
        self._read_state()

    # ----- state --------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated seconds since the start (control steps x CONTROL_DT)."""
        return self.steps * CONTROL_DT

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, theta); theta is continuous (not wrapped), radians counter-clockwise from east."""
        if self._stale:
            self._read_state()
        return self._pose

    @property
    def velocity(self) -> tuple[float, float, float]:
        """(vx, vy, omega) in the world frame."""
        if self._stale:
            self._read_state()
        return self._velocity

    def _read_state(self) -> None:
        # At most once per control step, and only when asked: pymunk reads cross into C.
        self._stale = False
        body = self.world.robot
        x, y = body.position
        vx, vy = body.velocity
        self._pose = (x, y, body.angle)
        self._velocity = (vx, vy, body.angular_velocity)

    @property
    def scene(self) -> Rig:
        """The rig as it stands now: obstacles the robot pushed are where they ended up."""
        moved = []
        for obstacle, body in zip(self.base_rig.obstacles, self.world.obstacle_bodies):
            x, y, theta = body.position.x, body.position.y, body.angle
            if abs(x - obstacle.x) + abs(y - obstacle.y) + abs(theta - obstacle.theta) > 1e-3:
                moved.append(obstacle.moved(x, y, theta))
            else:
                moved.append(obstacle)
        if all(a is b for a, b in zip(moved, self.base_rig.obstacles)):
            return self.base_rig
        return dataclasses.replace(self.base_rig, obstacles=tuple(moved))

    # ----- stepping -----------------------------------------------------------------------

    def step(self, action) -> None:
        """Advance one control step (0.1 s) under a discrete action or a (v, omega) command."""
        v_target, omega_target = command_of(action)
        if self.actuation_noise:
            scale = 1.0 + self.actuation_noise * self.rng.standard_normal(2)
            v_target, omega_target = v_target * scale[0], omega_target * scale[1]
        space, robot, control, dt = self.world.space, self.world.robot, self.world.control, self.dt
        # Contacts are stamped with the end of the control step they happen in (0.1 s).
        self._contact_time = (self.steps + 1) * CONTROL_DT
        # The control body moves at the commanded velocity; the capped drive joints pull the
        # robot toward it no faster than the acceleration limits, so the wheels need setting
        # only once per control step -- except on an arc, where the drive direction turns
        # with the robot and is re-aimed every physics step.
        arc = v_target != 0.0 and omega_target != 0.0
        angle = robot.angle
        control.velocity = (v_target * math.cos(angle), v_target * math.sin(angle))
        control.angular_velocity = omega_target
        for _ in range(self.substeps):
            if arc:
                angle = robot.angle
                control.velocity = (v_target * math.cos(angle), v_target * math.sin(angle))
            space.step(dt)
        self.steps += 1
        self._stale = True

    def _begin(self, arbiter, space, data) -> None:
        label = self._label(arbiter)
        touching = self._touching.get(label, 0)
        last = self._last_separate.get(label, -math.inf)
        if touching == 0 and self._contact_time - last > REBOUND_WINDOW:
            self.collisions += 1
            self.collision_events.append((round(self._contact_time, 6), label))
        self._touching[label] = touching + 1

    def _separate(self, arbiter, space, data) -> None:
        label = self._label(arbiter)
        self._touching[label] = max(0, self._touching.get(label, 0) - 1)
        self._last_separate[label] = self._contact_time

    def _label(self, arbiter) -> str:
        a, b = arbiter.shapes
        other = b if a is self.world.robot_shape else a
        return self.world.labels.get(other, "?")

    # ----- sensors ------------------------------------------------------------------------

    def render_top_view(self, resolution: float = 0.1) -> np.ndarray:
        """The scene as it is now as a top-view image (``sensors.render_top_view``)."""
        from inspectlang.sim import sensors

        return sensors.render_top_view(self.scene, resolution)

    def crop(self, size: int = 100, **options) -> np.ndarray:
        """The robot-centred crop of the scene as it is now (``sensors.crop``)."""
        from inspectlang.sim import sensors

        return sensors.crop(self.scene, self.pose, size=size, **options)

    def onboard(self, **options):
        """What the on-board camera sees from the robot's pose (``sensors.onboard``)."""
        from inspectlang.sim import sensors

        return sensors.onboard(self.scene, self.pose, **options)


def command_of(action) -> tuple[float, float]:
    """The (v, omega) target of a discrete action or a continuous command, within limits."""
    is_int = isinstance(action, int) and type(action) is not bool
    command = ACTION_COMMANDS.get(action) if is_int else None
    if command is not None:  # the common case: an Action member (or its int)
        return command
    if isinstance(action, (int, np.integer)) and not isinstance(action, bool):
        try:
            return ACTION_COMMANDS[Action(int(action))]
        except (ValueError, KeyError):
            raise SimulationError(f"unknown action {action!r}",
                                  hint="use Action.FORWARD/BACKWARD/LEFT/RIGHT/IDLE or (v, omega)"
                                  ) from None
    try:
        v, omega = (float(a) for a in action)
    except (TypeError, ValueError):
        raise SimulationError(f"unknown action {action!r}",
                              hint="use Action.FORWARD/BACKWARD/LEFT/RIGHT/IDLE or (v, omega)"
                              ) from None
    if not (math.isfinite(v) and math.isfinite(omega)):
        raise SimulationError(f"command {action!r} is not finite")
    return (min(max(v, -MAX_SPEED), MAX_SPEED), min(max(omega, -MAX_TURN), MAX_TURN))
