"""An operator who is not a script: the scripted operator's plans, driven the way people drive.

The scripted operator (``sim.operator``) drives at full speed, turns on the spot and pauses
1.5-3 s in every area; inference tuned on it alone could lean on that regularity. This one
keeps the same planner and route (lanes included) and varies everything a person varies:

* **speed**: a cruise speed that wanders (an Ornstein-Uhlenbeck process) between
  ``speed[0]`` and ``speed[1]`` of the robot's top speed, slower in tight turns;
* **steering**: arcs while moving for moderate heading errors; it stops to turn on the spot
  only for large ones;
* **reaction lag**: it steers on where the path was ``lag`` seconds ago, so it overshoots
  corners and comes back;
* **corrections**: now and then it over-turns and turns back, or backs up a little after
  stopping in an area;
* **stops away from areas**: short stops of ``stop`` seconds in the halls, never within
  ``stop_clear`` metres of an area's rim;
* **inspections** of ``pause`` seconds (1-10 s), at a distance from the area's centre that
  varies (``arrive_radius`` to ``arrive_far``).

All randomness comes from ``numpy.random.default_rng(seed)``; the recording says
``operator = "human"`` so nothing mistakes it for the scripted operator (its counterfactual
``operator_future`` is only defined for the script).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from inspectlang.sim.geometry import wrap_angle
from inspectlang.sim.operator import OperatorStyle, _Driver, _Follower
from inspectlang.sim.physics import CONTROL_DT, MAX_REVERSE, MAX_SPEED, MAX_TURN, Action
from inspectlang.sim.rig import Rig

OPERATORS = ("scripted", "human")


@dataclass(frozen=True)
class HumanStyle(OperatorStyle):
    """How the human-like operator varies; the defaults are a plausible, unhurried person."""

    speed: tuple[float, float] = (0.55, 1.0)  # cruise speed range, as shares of top speed
    speed_time: float = 4.0  # s: how slowly the cruise speed wanders
    arc_limit: float = 0.6  # rad: heading errors below this are steered out while moving
    steer_gain: float = 1.6  # rad/s of turn rate per rad of heading error
    lag: float = 0.4  # s of reaction lag: it steers on where it was this long ago
    stop_rate: float = 0.08  # chance per second of a short stop (taken only in a hall)
    stop: tuple[float, float] = (0.4, 2.5)  # s, uniform
    stop_clear: float = 1.5  # m beyond an area's rim where no short stop happens
    overturn_rate: float = 0.15  # chance that a turn on the spot overshoots and is corrected
    overturn: tuple[float, float] = (0.15, 0.4)  # rad past the aim before it notices
    backup_rate: float = 0.2  # chance of backing up a little after an inspection
    backup: tuple[float, float] = (0.3, 0.8)  # s of reversing
    pause: tuple[float, float] = (1.0, 10.0)  # s spent inspecting each area, uniform
    arrive_far: float = 0.6  # m: it stops between arrive_radius and this from the centre
    hesitation_rate: float = 0.0  # (the short stops above replace the script's hesitations)


class _HumanDriver(_Driver):
    """The scripted driver with a person's speed, steering, lag, stops and corrections."""

    operator = "human"

    def __init__(self, rig, goals, seed, keep_left, style: HumanStyle, start):
        super().__init__(rig, goals, seed, keep_left, style, start)
        self.cruise = float(np.mean(style.speed))
        self.history: list[tuple[float, float, float]] = []
        self.overturn = 0.0  # rad the current turn on the spot will go past its aim
        self._turn_sign = 1.0
        self.stop_distance = style.arrive_radius  # from the next area's centre, drawn per leg

    def drive_leg(self, previous, goal, limit) -> None:
        """The scripted leg, stopping at a distance drawn per area, maybe backing up after."""
        is_area = goal in self.rig.areas
        if is_area:  # where this person stops differs from area to area
            self.stop_distance = self.rng.uniform(self.style.arrive_radius, self.style.arrive_far)
        super().drive_leg(previous, goal, limit)
        if is_area and self.rng.random() < self.style.backup_rate:
            self.reverse(self.rng.uniform(*self.style.backup))

    def arrive_distance(self, final: bool, is_area: bool) -> float:
        """How close to an area's centre it stops: it varies from one visit to the next."""
        return self.stop_distance if final and is_area else self.style.pass_radius

    def reverse(self, seconds: float) -> None:
        """Back up slowly for ``seconds`` (a correction after stopping)."""
        end = self.sim.time + seconds
        while self.sim.time < end - 1e-9:
            self.record((-0.6 * MAX_REVERSE, 0.0))

    def choose(self, follower: _Follower):
        """One control step: a (v, omega) command toward the lagged aim point."""
        style, t = self.style, self.sim.time
        x, y, theta = self.sim.pose
        self.history.append((x, y, theta))
        self._wander_speed()
        if t < self.busy_until:
            return Action.IDLE
        if not self.turning and self.rng.random() < style.stop_rate * CONTROL_DT and \
                self.away_from_areas(x, y, style.stop_clear):
            self.busy_until = t + self.rng.uniform(*style.stop)
            return Action.IDLE
        lag = min(len(self.history), 1 + int(round(style.lag / CONTROL_DT)))
        seen_x, seen_y, seen_theta = self.history[-lag]
        aim = follower.aim((seen_x, seen_y), style.lookahead)
        error = wrap_angle(math.atan2(aim[1] - seen_y, aim[0] - seen_x) - seen_theta)
        return self._steer(error)

    def _steer(self, error: float):
        style = self.style
        if self.turning:
            if abs(error) + self.overturn < style.turn_off or error * self._turn_sign < -self.overturn:
                self.turning, self.overturn = False, 0.0
            else:
                return (0.0, self._turn_sign * MAX_TURN)
        if abs(error) > style.arc_limit:
            self.turning = True
            self._turn_sign = 1.0 if error > 0 else -1.0
            if self.rng.random() < style.overturn_rate:
                self.overturn = self.rng.uniform(*style.overturn)
            return (0.0, self._turn_sign * MAX_TURN)
        omega = float(np.clip(style.steer_gain * error, -MAX_TURN, MAX_TURN))
        slow = 1.0 - 0.6 * abs(error) / style.arc_limit  # slower in tight arcs
        return (self.cruise * slow * MAX_SPEED, omega)

    def _wander_speed(self) -> None:
        low, high = self.style.speed
        decay = CONTROL_DT / self.style.speed_time
        centre, spread = (low + high) / 2, (high - low) / 4
        self.cruise += decay * (centre - self.cruise) + spread * math.sqrt(2 * decay) * \
            self.rng.standard_normal()
        self.cruise = float(np.clip(self.cruise, low, high))


def record_human(rig: Rig | str, route: str | Sequence[str], seed: int = 0, *,
                 style: HumanStyle = HumanStyle(), **options):
    """Drive ``route`` on ``rig`` like a person and return the demonstration (``operator="human"``).

    Same planner, lanes, time limit, progress, Ctrl-C and errors as
    ``sim.operator.record_demo``, whose ``options`` it takes.
    """
    from inspectlang.sim.operator import record_demo

    return record_demo(rig, route, seed, style=style, driver=_HumanDriver, **options)


def record_with(operator: str, rig, route, seed: int = 0, **options):
    """Record with the named operator (one of ``OPERATORS``)."""
    from inspectlang.sim.operator import record_demo

    if operator == "scripted":
        return record_demo(rig, route, seed=seed, **options)
    if operator == "human":
        return record_human(rig, route, seed=seed, **options)
    from inspectlang.errors import UsageError

    raise UsageError(f"unknown operator '{operator}'", hint=f"use one of: {', '.join(OPERATORS)}")
