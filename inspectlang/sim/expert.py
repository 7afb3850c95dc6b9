"""The scripted operator as an expert that can be asked from any state: where would it drive now?

``operator_future`` replays the operator from a sample of its own recording; a learner that
drives by itself (DAgger) reaches states no recording holds, such as half a metre off the lane
beside a barrel. ``Expert`` answers for any pose: one Dijkstra from the goal over the
operator's own planning grid (``operator.Planner``: its clearance, its preference for the
middle of a corridor) gives every cell's cheapest way to the goal at once, so a label costs a
walk down the predecessor tree, the operator's pull-straight, and a timing along the path.

The timing is the operator's own turn-then-go, replayed on the robot's acceleration-limited
model without the operator's noise (``Expert.future``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from inspectlang.sim.operator import GRID, OperatorStyle, Planner, _resample, next_turn
from inspectlang.sim.physics import (ACCELERATION, CONTROL_DT, MAX_SPEED, MAX_TURN,
                                     TURN_ACCELERATION)
from inspectlang.sim.rig import Rig

REACH = 7.0  # m of path walked per label: 5 s at full speed, with room for the pull-straight


class Expert:
    """Labels for one goal on one rig: ``future(pose, velocity, steps)`` -> (len(steps), 2)."""

    def __init__(self, rig: Rig, goal, style: OperatorStyle = OperatorStyle()):
        from scipy.sparse.csgraph import dijkstra

        self.rig, self.style = rig, style
        self.goal = np.asarray(goal, float)
        self.planner = _planner(rig, style.clearance, style.preferred_clearance)
        self.target = self.planner._index(self.planner.cell(self.goal))
        self.cost, self.pred = dijkstra(self.planner.graph, indices=self.target,
                                        return_predecessors=True)

    def reachable_from(self, xy) -> bool:
        """Whether the goal can be reached from ``xy`` on the planner's grid (False when the robot
        is boxed in)."""
        try:
            return bool(np.isfinite(self.cost[self.planner._entry(xy)]))
        except Exception:  # boxed in: no clear cell near the robot
            return False

    def path(self, xy) -> np.ndarray:
        """The operator's path (N, 2), 0.1 m apart, from ``xy`` toward the goal, at most REACH m."""
        node = self.planner._entry(xy)
        cols = self.planner.cols
        cells = [node]
        limit = int(REACH / GRID) + 1
        while cells[-1] != self.target and len(cells) < limit:
            nxt = int(self.pred[cells[-1]])
            if nxt < 0:
                break
            cells.append(nxt)
        rows, cols_ = np.divmod(np.asarray(cells), cols)
        points = np.column_stack([(cols_ + 0.5) * GRID, self.rig.height - (rows + 0.5) * GRID])
        if cells[-1] == self.target:
            points = np.vstack([points, self.goal[None]])
        if len(points) > 2:
            points = self.planner._pull_straight(points)
        return _resample(np.vstack([np.asarray(xy, float)[None, :2], points[1:]])
                         if len(points) > 1 else np.asarray(xy, float)[None, :2])

    def future(self, pose, velocity, steps) -> np.ndarray:
        """Positions (len(steps), 2) the operator would reach ``steps`` control steps from now.

        The operator's own turn-then-go (``operator._Driver.choose`` without its noise and
        hesitations: turn in place while the point ``lookahead`` ahead on the path is more than
        ``turn_on`` off the heading, until under ``turn_off`` or overshot; else drive forward),
        on the robot's acceleration-limited model (``sim.physics``), at the control rate.
        """
        x, y, theta = (float(v) for v in pose[:3])
        path = self.path((x, y))
        steps = np.asarray(steps, int)
        if len(path) < 2:
            return np.tile(path[:1], (len(steps), 1))
        style = self.style
        v = float(velocity[0] * math.cos(theta) + velocity[1] * math.sin(theta))
        w = float(velocity[2])
        dv, dw = ACCELERATION * CONTROL_DT, TURN_ACCELERATION * CONTROL_DT
        ahead_cells = int(round(style.lookahead / GRID))
        index, turning, side = 0, False, 0.0
        out = np.empty((int(steps.max()) + 1, 2))
        out[0] = x, y
        for k in range(1, len(out)):
            window = path[index:index + 40]
            index += int(np.argmin((window[:, 0] - x) ** 2 + (window[:, 1] - y) ** 2))
            aim = path[min(len(path) - 1, index + ahead_cells)]
            error = math.remainder(math.atan2(aim[1] - y, aim[0] - x) - theta, math.tau)
            # A replay, like operator_future: without the operator's heading noise a turn that
            # did not end where it overshoots could swing to and fro for good (from 17 headings
            # of 72 on open floor the 5 s label stood still).
            turning, side = next_turn(turning, side, error, style, replay=True)
            if index >= len(path) - 1 and math.hypot(path[-1, 0] - x, path[-1, 1] - y) < 0.15:
                command = (0.0, 0.0)  # at the end of the path: the goal
            elif turning:
                command = (0.0, MAX_TURN if error > 0 else -MAX_TURN)
            else:
                command = (MAX_SPEED, 0.0)
            v += min(max(command[0] - v, -dv), dv)
            w += min(max(command[1] - w, -dw), dw)
            theta += w * CONTROL_DT
            x += v * math.cos(theta) * CONTROL_DT
            y += v * math.sin(theta) * CONTROL_DT
            out[k] = x, y
        return out[steps]


@lru_cache(maxsize=32)
def _planner(rig: Rig, clearance: float, preferred: float) -> Planner:
    return Planner(rig, clearance, preferred)


@lru_cache(maxsize=256)
def expert_for(rig: Rig, goal: tuple[float, float]) -> Expert:
    """One Expert per (rig, goal), kept: labelling many states of one layout costs one Dijkstra."""
    return Expert(rig, goal)
