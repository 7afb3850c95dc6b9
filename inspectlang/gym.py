"""A Gymnasium environment on the simulated rig: drive the robot along a route of goals.

``RigEnv(rig, route=..., observation="crop" | "state" | "both", actions="discrete" |
"continuous")`` is registered as ``inspectlang/Rig-v0`` when this module is imported
(``gymnasium.make("inspectlang.gym:inspectlang/Rig-v0")`` imports it for you). It needs
the ``[gym]`` extra. See docs/rigs.md ("A Gymnasium environment") for the spaces and
the reward.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from inspectlang.errors import SimulationError
from inspectlang.sim.physics import (
    CONTROL_DT, MAX_REVERSE, MAX_SPEED, MAX_TURN, Action, Simulator,
)
from inspectlang.sim.rig import Rig

ENV_ID = "inspectlang/Rig-v0"
OBSERVATIONS = ("crop", "state", "both")
ACTIONS = ("discrete", "continuous")
WAYPOINT_RADIUS = 1.0  # m: a lane waypoint counts as reached this close (areas: their radius)
MAX_VELOCITY = 3.0  # m/s or rad/s: the state observation's bound on velocities (clipped)
# Discrete action i is this Action: the scripted operator's five.
DISCRETE_ACTIONS = (Action.IDLE, Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT)


class RigEnv(gymnasium.Env):
    """The robot on a rig, rewarded for reaching the next goal of ``route``.

    Observations (``observation``): ``"state"`` is a float32 vector ``[x, y, cos θ, sin θ,
    vx, vy, ω, dx, dy]`` (metres, m/s, rad/s; ``dx, dy`` the world-frame offset to the next
    goal); ``"crop"`` the 100 × 100 × 3 robot-centred top-view crop the behaviour models see
    (float32 in [0, 1], north up); ``"both"`` a dict of the two.

    Actions (``actions``): ``"discrete"`` picks one of idle, forward, backward, left, right
    (the scripted operator's actions); ``"continuous"`` is a pair in [-1, 1]: the share of
    the top speed (forward up to 1 m/s, backward up to 0.5 m/s) and of the top turn rate
    (1 rad/s, positive counter-clockwise).

    Reward per 0.1 s step: ``goal_reward`` for reaching the next goal of the route, minus
    ``collision_penalty`` per new collision, plus ``progress_reward`` per metre gained
    towards the next goal, minus ``time_penalty``. The episode terminates when the route
    is complete and is truncated after ``max_steps`` steps.

    Seeding follows the Gymnasium API: ``reset(seed=...)`` seeds ``self.np_random``, which
    draws the simulator's seed (its actuation noise) and the start jitter.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / CONTROL_DT)}

    def __init__(self, rig: str | Rig = "default", route: Sequence[str] | str | None = None, *,
                 observation: str = "state", actions: str = "discrete", max_steps: int = 3000,
                 goal_reward: float = 10.0, collision_penalty: float = 1.0,
                 progress_reward: float = 0.1, time_penalty: float = 0.01,
                 actuation_noise: float = 0.05, start_jitter: float = 0.0,
                 crop_size: int = 100, render_mode: str | None = None):
        self.rig = rig if isinstance(rig, Rig) else Rig.load(rig)
        self.route = _route(self.rig, route)
        self.observation_kind = _choice(observation, OBSERVATIONS, "observation")
        self.action_kind = _choice(actions, ACTIONS, "actions")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SimulationError(f"render_mode must be 'rgb_array' or None, not {render_mode!r}")
        self.render_mode = render_mode
        self.max_steps = int(max_steps)
        self.goal_reward, self.collision_penalty = float(goal_reward), float(collision_penalty)
        self.progress_reward, self.time_penalty = float(progress_reward), float(time_penalty)
        self.actuation_noise, self.start_jitter = float(actuation_noise), float(start_jitter)
        self.crop_size = int(crop_size)
        self.action_space = _action_space(self.action_kind)
        self.observation_space = self._observation_space()
        self.sim: Simulator | None = None

    # --- the Gymnasium API ----------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode on a fresh simulator seeded from the env's generator; returns
        (observation, info)."""
        super().reset(seed=seed)
        start = self._start_pose()
        self.sim = Simulator(self.rig, seed=int(self.np_random.integers(2**31)), start=start,
                             actuation_noise=self.actuation_noise)
        self.next_goal = 0
        self.steps = 0
        self.collisions = 0
        self.distance = self._distance()
        return self._observation(), self._info()

    def step(self, action):
        """Drive one control step under ``action``; returns (observation, reward, terminated,
        truncated, info)."""
        if self.sim is None:
            raise SimulationError("call reset() before step()")
        self.sim.step(self._command(action))
        self.steps += 1
        reward = -self.time_penalty
        new_collisions = self.sim.collisions - self.collisions
        self.collisions = self.sim.collisions
        reward -= self.collision_penalty * new_collisions
        distance = self._distance()
        reward += self.progress_reward * (self.distance - distance)
        if self._at_next_goal():
            reward += self.goal_reward
            self.next_goal += 1
            distance = self._distance()
        self.distance = distance
        terminated = self.next_goal >= len(self.route)
        truncated = not terminated and self.steps >= self.max_steps
        return self._observation(), float(reward), terminated, truncated, self._info()

    def render(self):
        """The whole deck as an (H, W, 3) uint8 image, the robot drawn on it (``rgb_array``)."""
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from inspectlang.sim import sensors

        image = np.array(sensors.render_top_view(self.sim.scene))
        view = sensors.top_view(self.sim.scene)
        x, y, _ = self.sim.pose
        row, col = view.to_pixel(x, y)
        half = 3
        image[max(row - half, 0):row + half + 1, max(col - half, 0):col + half + 1] = \
            sensors.CLASS_COLOURS["robot"]
        return (np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)

    # --- pieces -----------------------------------------------------------------------------

    def _observation_space(self):
        crop = spaces.Box(0.0, 1.0, (self.crop_size, self.crop_size, 3), np.float32)
        width, height = self.rig.width, self.rig.height
        v = MAX_VELOCITY
        low = np.array([0, 0, -1, -1, -v, -v, -v, -width, -height], np.float32)
        high = np.array([width, height, 1, 1, v, v, v, width, height], np.float32)
        state = spaces.Box(low, high, dtype=np.float32)
        return {"crop": crop, "state": state,
                "both": spaces.Dict({"crop": crop, "state": state})}[self.observation_kind]

    def _observation(self):
        if self.observation_kind == "state":
            return self._state()
        if self.observation_kind == "crop":
            return self._crop()
        return {"crop": self._crop(), "state": self._state()}

    def _state(self) -> np.ndarray:
        x, y, theta = self.sim.pose
        vx, vy, omega = self.sim.velocity
        gx, gy = self._goal_xy()
        values = np.array([x, y, math.cos(theta), math.sin(theta), vx, vy, omega, gx - x, gy - y],
                          np.float32)
        space = self.observation_space if self.observation_kind == "state" else \
            self.observation_space["state"]
        return np.clip(values, space.low, space.high)

    def _crop(self) -> np.ndarray:
        try:
            crop = self.sim.crop(self.crop_size)
        except SimulationError:  # pushed off the deck: nothing but wall in sight
            crop = np.full((self.crop_size, self.crop_size, 3), 0.5, np.float32)
        return np.clip(np.asarray(crop, np.float32), 0.0, 1.0)

    def _command(self, action):
        if self.action_kind == "discrete":
            return DISCRETE_ACTIONS[int(action)]
        speed, turn = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        v = speed * (MAX_SPEED if speed >= 0 else MAX_REVERSE)
        return (float(v), float(turn * MAX_TURN))

    def _start_pose(self) -> tuple[float, float, float]:
        x, y, theta = self.rig.start
        if self.start_jitter > 0:
            dx, dy = self.np_random.uniform(-self.start_jitter, self.start_jitter, 2)
            theta += self.np_random.uniform(-math.pi, math.pi) * min(self.start_jitter, 1.0)
            x, y = x + dx, y + dy
        return (float(x), float(y), float(theta))

    def _goal_xy(self) -> tuple[float, float]:
        index = min(self.next_goal, len(self.route) - 1)
        return self.rig.goal_position(self.route[index])

    def _goal_radius(self) -> float:
        area = self.rig.areas.get(self.route[self.next_goal])
        return area.radius if area is not None else WAYPOINT_RADIUS

    def _distance(self) -> float:
        x, y, _ = self.sim.pose
        gx, gy = self._goal_xy()
        return math.hypot(gx - x, gy - y)

    def _at_next_goal(self) -> bool:
        return self.next_goal < len(self.route) and self._distance() <= self._goal_radius()

    def _info(self) -> dict[str, Any]:
        done = self.next_goal >= len(self.route)
        return {"next_goal": None if done else self.route[self.next_goal],
                "reached": self.next_goal, "collisions": self.collisions,
                "time": round(self.sim.time, 6)}


def _choice(value: str, choices: tuple[str, ...], name: str) -> str:
    if value not in choices:
        raise SimulationError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
    return value


def _route(rig: Rig, route) -> tuple[str, ...]:
    """The goals to visit in order: a sequence or a space-separated string; default the rig's
    areas in their order (the robot starts in the first, so it is left out)."""
    if route is None:
        names = list(rig.areas)
        goals = names[1:] + names[:1]
    else:
        goals = route.split() if isinstance(route, str) else [str(g) for g in route]
    if not goals:
        raise SimulationError("the route is empty", hint="give route=['2', '3', ...]")
    for goal in goals:
        rig.goal_position(goal)  # an unknown goal is a SimulationError naming the known ones
    return tuple(goals)


def _action_space(kind: str):
    if kind == "discrete":
        return spaces.Discrete(len(DISCRETE_ACTIONS))
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)  # shares of speed and turn rate


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="inspectlang.gym:RigEnv")
