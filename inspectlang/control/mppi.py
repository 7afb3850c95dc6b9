"""A sampling-based receding-horizon controller (MPPI) over the robot's own dynamics.

Every 0.1 s control step the planner samples 80 control sequences (15 fixed
candidates and 65 drawn) around its previous solution (warm start, shifted by one step), rolls each one
out through the differential-drive model the simulator uses (acceleration-
limited speed and turn rate), scores the rollouts, and averages them with
weights ``exp(-cost / temperature)`` (Williams et al., 2017). The first control
of the average is applied; the rest warm-starts the next step.

The cost of a rollout (``CostWeights``; every weight documented there):

* **tracking** of the reference path, the points the learned model predicted
  1-5 s ahead (interpolated from the robot's position now), so the model sets
  where the robot goes;
* **collision**, from a distance field of the occupied pixels round the robot (walls,
  barrels, barriers, crates; the exact Euclidean transform, computed once per view of
  the scene since the deck does not move, read in an 8 m window) looked up at ten points
  on the outline of the robot's real 1.0 x 0.67 m rectangle at every other knot of the
  rollout;
* **progress** to the goal: the distance left at the end of the horizon,
  dominant once the goal is within the capture radius;
* **smoothness** and **effort**: changes of the command between steps, and
  turning;
* **heading**, only where one is wanted at some knots (``MPPI.step``'s ``heading``: the
  probe's "turn to face this way first", or the way the model's path runs, ``path_heading``),
  the squared heading error there.

``collision=0`` gives the planner with no obstacle information (the ``mpc-raw``
ablation: it follows the models' predictions and nothing else).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from inspectlang.sim.clock import CONTROL_DT
from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH

ACCELERATION = 2.0  # m/s^2: the simulator's drive limit (sim.physics.ACCELERATION)
TURN_ACCELERATION = 4.0  # rad/s^2 (sim.physics.TURN_ACCELERATION)
MAX_SPEED, MIN_SPEED, MAX_TURN = 1.0, -0.3, 1.0  # commands; the operator never reverses far


@dataclass(frozen=True)
class CostWeights:
    """Weights of the MPPI cost; each term is normalised so that 1 is 'one metre of trouble'."""

    # Mean squared distance (m^2) from the rollout to the reference path over the horizon: the
    # learned path is the main thing to follow.
    tracking: float = 1.0
    # How the distance to the reference is measured. ``None``: to the point the model predicts
    # for that time. A number: the squared distance to the reference *path* (the polyline from
    # the robot through the predicted points, nearest point within a few knots) plus ``lag``
    # times the squared arc length by which the rollout's nearest point trails (or leads) the
    # predicted point for that time (contouring control). Under 1, the plan keeps to the
    # path's shape when it runs late, instead of cutting across a corner to catch up.
    lag: float | None = None
    # Per outline point and checked step, squared shortfall (m^2) of its distance to the nearest
    # occupied pixel under ``safe``; large, so that no tracking gain buys a scrape.
    collision: float = 200.0
    # Added once per checked step where an outline point is closer than ``contact``: a hit.
    contact: float = 50.0
    safe: float = 0.25  # m wanted between the robot's outline and anything solid
    contact_distance: float = 0.08  # m: closer than this is a touch, given the 0.1 m pixels
    # Distance (m) to the goal at the end of the horizon; within capture it replaces tracking.
    progress: float = 0.3
    # Squared change of the command between steps, (m/s)^2 and (rad/s)^2: no jitter.
    smoothness: float = 0.5
    # Mean squared turn rate (rad/s)^2: turn only when it helps.
    effort: float = 0.02
    # Squared heading error (rad^2), summed over the knots where a heading is wanted and divided
    # by the horizon's knots: "face this way first" (``MPPI.step``'s ``heading``: under
    # `mpc-raw`, the probe's way out of a standstill, and under the models alone elsewhere
    # the way the model's own path runs). A reference of positions alone cannot say it: one
    # that waits while the robot turns reads as waiting, and one that runs sideways is cut
    # across.
    # 0.1 and 0.3 had about 50 contacts on the denser held-out sets, 1.0 and 3.0 about 70, with
    # as many runs completed (docs/benchmarks.md, twentieth session).
    heading: float = 0.3


@dataclass(frozen=True)
class MPPIConfig:
    """The receding-horizon planner's settings: horizon, samples, noise and cost weights."""

    horizon: int = 25  # knots of ``dt`` s: 5 s, as far as the models predict
    dt: float = 0.2  # s per knot; the command is held for two control steps between knots
    # Rollouts per step, the 15 fixed candidates among them (all 15 if fewer). 80 completed the
    # held-out evaluation as 128 did (90 of 90 runs each, no contact) in 80 % of the time a plan.
    samples: int = 80
    # In cost units; smaller follows the best rollout more greedily. Under `mpc-raw` on the denser
    # held-out sets 0.05 had 135 contacts in 384 runs; 0.02 had 238, 0.4 had 305 (and 49 fewer
    # runs completed), and 0.15 had 113 with as many completed: no clear gain (docs/benchmarks.md,
    # twenty-third session).
    temperature: float = 0.05
    noise: tuple[float, float] = (0.35, 0.6)  # std of the sampled (v, omega) perturbations
    smoothing: int = 5  # steps of the moving average the noise is smoothed with
    check_every: int = 2  # collision checked at every n-th knot of a rollout (every 0.4 s)
    capture: float = 2.5  # goal radii within which progress replaces tracking
    # A reference that ends within this many metres of the robot while the goal is beyond the
    # capture radius says "stand still", which is never how a controller reaches its goal (the
    # model averages turning one way and the other when the robot faces away from the goal):
    # then progress replaces tracking too.
    standstill: float = 0.5
    # Recovery: a robot that has moved less than ``recover_distance`` m in ``recover_after`` s
    # away from its goal is in a local minimum (a reference that runs into something, which the
    # collision term forbids, or a predicted standstill): for ``recover_for`` s progress to the
    # goal replaces tracking, so a detour round the obstacle wins. Obstacle-blind, so it adds no
    # obstacle information to ``mpc-raw``.
    recover_after: float = 3.0
    recover_distance: float = 0.3
    recover_for: float = 3.0
    # The model predicts every n-th step; in between, the last prediction is the reference, each
    # horizon shortened by the steps since (its points are world positions, still valid). The
    # plan itself is re-optimised every step either way.
    predict_every: int = 1
    weights: CostWeights = CostWeights()


# The robot's outline, 10 points in its own frame (x ahead, y left): the corners, the middles of
# all four sides and the thirds of the front. Neighbours are at most 0.5 m apart, so when every
# point is more than 0.25 m (``CostWeights.safe``) from every occupied pixel, so is the whole
# rectangle.
_L, _W = ROBOT_LENGTH / 2, ROBOT_WIDTH / 2
OUTLINE = np.array([(_L, _W), (_L, -_W), (-_L, _W), (-_L, -_W), (_L, 0.0), (-_L, 0.0),
                    (0.0, _W), (0.0, -_W), (_L, _W / 2), (_L, -_W / 2)])


_OUTLINE_REACH = float(np.hypot(OUTLINE[:, 0], OUTLINE[:, 1]).max())  # m, centre to a corner


class DistanceField:
    """Metres from each pixel of a crop to the nearest occupied one, with the crop's geometry.

    ``aligned`` crops face the robot's heading (row 0 ahead); north-up crops have row 0 north.
    The robot stands at pixel (size // 2, size // 2) either way (sim.sensors.crop).
    """

    def __init__(self, occupied: np.ndarray, pose, resolution: float, aligned: bool = False,
                 window: int | None = 80):
        occupied = np.asarray(occupied, bool)
        if window is not None and occupied.shape[0] > window:
            # The central window only (4 m each way at 0.1 m): what 4 s of driving can reach
            # at the speeds the plan uses near things; beyond it reads as clear.
            cut = (occupied.shape[0] - window) // 2
            occupied = occupied[cut:cut + window, cut:cut + window]
        if occupied.any():
            field = _edt_metres(occupied, float(resolution))
        else:
            field = np.full(occupied.shape, np.float32(occupied.shape[0] * resolution))
        self._hold(field, pose, resolution, aligned)

    @classmethod
    def of(cls, field: np.ndarray, pose, resolution: float, aligned: bool = False) -> "DistanceField":
        """A field already computed (metres, square, the robot at its centre pixel), such as a
        slice of the scene's (``controllers.field_window``)."""
        self = cls.__new__(cls)
        self._hold(field, pose, resolution, aligned)
        return self

    def _hold(self, field, pose, resolution, aligned) -> None:
        self.field = np.ascontiguousarray(field, np.float32)
        self.size, self.resolution = self.field.shape[0], float(resolution)
        self.pose, self.aligned = np.asarray(pose, float), aligned
        # Past the crop's edge nothing is known: treat it as half a crop away, i.e. clear.
        self.beyond = np.float32(self.size * resolution / 2)

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) at world points ``xy`` (..., 2); points off the crop read as clear."""
        half, res = self.size // 2, self.resolution
        if self.aligned:
            dx, dy = xy[..., 0] - self.pose[0], xy[..., 1] - self.pose[1]
            c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
            rows = np.rint(half - (c * dx + s * dy) / res).astype(np.intp)
            cols = np.rint(half - (-s * dx + c * dy) / res).astype(np.intp)
        else:
            # North-up: the robot's pixel holds its position; offsets in whole pixels from there.
            x0 = math.floor(self.pose[0] / res) - half
            y0 = math.floor(self.pose[1] / res) + half
            cols = np.floor(xy[..., 0] / res).astype(np.intp) - x0
            rows = y0 - np.floor(xy[..., 1] / res).astype(np.intp)
        inside = (rows >= 0) & (rows < self.size) & (cols >= 0) & (cols < self.size)
        top = self.size - 1
        rows, cols = np.minimum(np.maximum(rows, 0), top), np.minimum(np.maximum(cols, 0), top)
        return np.where(inside, self.field[rows, cols], self.beyond)


@njit(cache=True)
def _edt_metres(occupied, resolution):
    """Metres from every pixel to the nearest occupied one (float32), from ``_squared_edt``."""
    grid = _squared_edt(occupied)
    out = np.empty(grid.shape, np.float32)
    for r in range(grid.shape[0]):
        for c in range(grid.shape[1]):
            out[r, c] = math.sqrt(grid[r, c]) * resolution
    return out


@njit(cache=True)
def _squared_edt(occupied):
    """Squared Euclidean distance (pixels^2) from every pixel to the nearest occupied one: the
    exact two-pass transform of Felzenszwalb and Huttenlocher (2012), columns then rows. Same
    values as ``scipy.ndimage.distance_transform_edt(~occupied) ** 2``, without its per-call
    overhead, which dominated on 80 x 80 crops."""
    rows, cols = occupied.shape
    big = 1e20  # 'no occupied pixel in this column yet'; any real distance is far below it
    grid = np.empty((rows, cols), np.float64)
    for r in range(rows):
        for c in range(cols):
            grid[r, c] = 0.0 if occupied[r, c] else big
    _edt_columns(grid)
    _edt_columns(grid.T)  # the rows: the same pass on the transposed view
    return grid


@njit(cache=True)
def _edt_columns(grid):
    """The 1-D transform of every column of ``grid``, in place."""
    rows = grid.shape[0]
    f, d = np.empty(rows), np.empty(rows)
    v, z = np.empty(rows, np.int64), np.empty(rows + 1)
    for c in range(grid.shape[1]):
        f[:] = grid[:, c]
        _edt_1d(f, rows, d, v, z)
        grid[:, c] = d


@njit(cache=True)
def _edt_1d(f, n, d, v, z):
    """The lower envelope of the parabolas (q - p)^2 + f[p] over q in [0, n): into ``d``."""
    k = 0
    v[0] = 0
    z[0], z[1] = -np.inf, np.inf
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        while s <= z[k]:  # the new parabola hides the last one of the envelope: drop it
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        k += 1
        v[k] = q
        z[k], z[k + 1] = s, np.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d[q] = (q - v[k]) ** 2 + f[v[k]]


def footprint_distance(field: DistanceField, poses: np.ndarray) -> np.ndarray:
    """Distance (m) from the robot's outline at ``poses`` (..., 3) to the nearest occupied pixel,
    the least over the outline's points: (...)."""
    flat = np.ascontiguousarray(np.reshape(poses, (-1, 3)), dtype=np.float64)
    out = _footprint_kernel(flat, field.field, OUTLINE, field.pose, field.resolution,
                            field.size // 2, field.aligned, float(field.beyond))
    return out.reshape(np.shape(poses)[:-1])


@njit(cache=True)
def _footprint_kernel(poses, field, outline, origin, res, half, aligned, beyond):
    """The least distance-field value over the outline points of each pose (a fused loop: the
    numpy version allocated eight arrays of samples x knots x points per step)."""
    frame = _field_frame(origin, res, half)
    out = np.empty(poses.shape[0])
    for i in range(poses.shape[0]):
        out[i] = _outline_gap(poses[i, 0], poses[i, 1], poses[i, 2], field, outline, frame, res,
                              half, aligned, beyond)
    return out


@njit(cache=True, inline="always")
def _field_frame(origin, res, half):
    """What every lookup in a field needs: its north-west pixel offsets, the crop's heading."""
    return np.array([math.floor(origin[0] / res) - half, math.floor(origin[1] / res) + half,
                     math.cos(origin[2]), math.sin(origin[2]), origin[0], origin[1]])


@njit(cache=True, inline="always")
def _centre_clear(x, y, field, frame, res, half, aligned, clear):
    """Whether the pixel under (x, y) lies on the field and ``clear`` m or more from everything.

    The same pixel arithmetic as ``_outline_gap``, written out in both on purpose: one shared
    lookup returning the value or a fallback made the cost kernel three times slower."""
    size = field.shape[0]
    if aligned:
        dx, dy = x - frame[4], y - frame[5]
        row = int(round(half - (frame[2] * dx + frame[3] * dy) / res))
        col = int(round(half - (-frame[3] * dx + frame[2] * dy) / res))
    else:
        col = int(math.floor(x / res) - frame[0])
        row = int(frame[1] - math.floor(y / res))
    return 0 <= row < size and 0 <= col < size and field[row, col] >= clear


@njit(cache=True, inline="always")
def _outline_gap(x, y, theta, field, outline, frame, res, half, aligned, beyond):
    """The least distance-field value (m) over the robot's outline at pose (x, y, theta)."""
    size = field.shape[0]
    x0, y0, ca, sa, ox, oy = frame[0], frame[1], frame[2], frame[3], frame[4], frame[5]
    c, s = math.cos(theta), math.sin(theta)
    least = beyond
    for k in range(outline.shape[0]):
        px = x + c * outline[k, 0] - s * outline[k, 1]
        py = y + s * outline[k, 0] + c * outline[k, 1]
        if aligned:
            dx, dy = px - ox, py - oy
            row = int(round(half - (ca * dx + sa * dy) / res))
            col = int(round(half - (-sa * dx + ca * dy) / res))
        else:
            col = int(math.floor(px / res) - x0)
            row = int(y0 - math.floor(py / res))
        if 0 <= row < size and 0 <= col < size:
            value = field[row, col]
            if value < least:
                least = value
    return least  # a point off the field reads ``beyond``, where ``least`` started


def collision_cost(field: DistanceField | None, poses: np.ndarray, weights: CostWeights) -> np.ndarray:
    """(N, T, 3) poses -> (N,) collision cost of each rollout (0 without a field)."""
    if field is None or weights.collision == 0:
        return np.zeros(poses.shape[0])
    gap = footprint_distance(field, poses)
    short = np.clip(weights.safe - gap, 0.0, None)
    return (weights.collision * (short ** 2).sum(axis=1)
            + weights.contact * (gap < weights.contact_distance).sum(axis=1))


def rollout(state: np.ndarray, controls: np.ndarray, dt: float = 0.2) -> np.ndarray:
    """Poses (N, T, 3) after each of T commands (N, T, 2) from ``state`` (x, y, theta, v, omega).

    The simulator's model: the speed and turn rate move toward the command no faster than the
    acceleration limits, then the pose integrates them.
    """
    return _rollout_kernel(np.asarray(state, np.float64), np.ascontiguousarray(controls, np.float64),
                           float(dt), ACCELERATION * dt, TURN_ACCELERATION * dt)


@njit(cache=True)
def _rollout_kernel(state, controls, dt, dv, dw):
    n, steps = controls.shape[0], controls.shape[1]
    out = np.empty((n, steps, 3))
    for i in range(n):
        x, y, theta, v, w = state[0], state[1], state[2], state[3], state[4]
        for t in range(steps):
            v += min(max(controls[i, t, 0] - v, -dv), dv)
            w += min(max(controls[i, t, 1] - w, -dw), dw)
            mid = theta + 0.5 * w * dt  # heading at the middle of the step: exact enough on arcs
            theta += w * dt
            x += v * math.cos(mid) * dt
            y += v * math.sin(mid) * dt
            out[i, t, 0], out[i, t, 1], out[i, t, 2] = x, y, theta
    return out


def reference_path(position, predicted: np.ndarray, horizons, steps: int, dt: float = 0.2) -> np.ndarray:
    """The model's predicted points (H, 2) at ``horizons`` control steps (0.1 s) ahead,
    interpolated at each of ``steps`` knots of ``dt`` s from the robot's position now:
    (steps, 2); past the last horizon it stays at the last point."""
    knots = np.concatenate([[0], np.asarray(horizons, float) * CONTROL_DT])
    points = np.vstack([np.asarray(position, float)[None, :2], predicted])
    t = np.arange(1, steps + 1, dtype=float) * dt
    return np.column_stack([np.interp(t, knots, points[:, 0]), np.interp(t, knots, points[:, 1])])


def path_heading(position, reference: np.ndarray, dt: float, moving: float,
                 within: float = math.inf) -> np.ndarray:
    """(T,) the direction (rad) of each knot's step along ``reference`` (T, 2), the path from the
    robot's ``position`` through knots ``dt`` s apart: the way a robot that follows it faces.
    NaN where the step is slower than ``moving`` m/s, which says too little about which way,
    and at the knots more than ``within`` s ahead."""
    steps = np.diff(np.vstack([np.asarray(position, float)[None, :2], reference]), axis=0)
    fast = np.hypot(steps[:, 0], steps[:, 1]) > moving * dt
    soon = np.arange(1, len(steps) + 1) * dt <= within + 1e-9  # 3 * 0.2 is 0.6000000000000001
    return np.where(fast & soon, np.arctan2(steps[:, 1], steps[:, 0]), np.nan)


# Detours the noise around a warm start rarely finds once the robot stands in front of something
# (a local minimum: the reference runs into the obstacle and the collision term forbids it): face
# the goal turned by these angles, then drive at 0.6 m/s; the wider ones after backing up 1 s.
DETOURS = np.radians([30, -30, 60, -60, 90, -90])
BACKED_DETOURS = np.radians([60, -60, 120, -120])


def _fixed_candidates(state, goal, mean: np.ndarray, knots: int, dt: float) -> np.ndarray:
    """The candidates sampled every step besides the noise: the warm start itself, standing still,
    turning in place either way, straight ahead at full speed, facing the goal then driving at it,
    and the detours."""
    fixed = np.zeros((5 + len(_MOVES), knots, 2))
    fixed[0] = mean
    fixed[2, :, 1], fixed[3, :, 1] = MAX_TURN, -MAX_TURN
    fixed[4, :, 0] = MAX_SPEED
    bearing = math.atan2(goal[1] - state[1], goal[0] - state[0])
    _turn_then_go_kernel(fixed[5:], bearing - state[2], _MOVES, dt, MAX_TURN, MIN_SPEED)
    return fixed


# (offset rad, speed m/s, back s) of each turn-then-go candidate: straight at the goal, then the
# detours.
_MOVES = np.array([(0.0, MAX_SPEED, 0.0)] + [(a, 0.6, 0.0) for a in DETOURS]
                  + [(a, 0.6, 1.0) for a in BACKED_DETOURS])


@njit(cache=True, inline="always")
def _wrap(angle):
    """``angle`` wrapped to [-pi, pi), inside the kernels."""
    return angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))


@njit(cache=True)
def _turn_then_go_kernel(out, bearing, moves, dt, max_turn, reverse):
    """Controls that turn in place to face the goal turned by ``offset`` rad, then drive straight
    at ``speed`` (after reversing for ``back`` s first), for every row of ``moves``, into
    ``out``; the goal lies ``bearing`` rad off the robot's heading."""
    for m in range(moves.shape[0]):
        offset, speed, back = moves[m, 0], moves[m, 1], moves[m, 2]
        error = _wrap(bearing + offset)
        turn_end = back + abs(error) / max_turn
        for k in range(out.shape[1]):
            t = k * dt
            if t < back:
                out[m, k, 0], out[m, k, 1] = reverse, 0.0
            elif t < turn_end:
                out[m, k, 0], out[m, k, 1] = 0.0, max_turn if error > 0 else -max_turn
            else:
                out[m, k, 0], out[m, k, 1] = speed, 0.0


@njit(cache=True)
def _candidates_kernel(mean, noise, smoothing, std, fixed, limits):
    """Rows ``fixed``, then for each row of ``noise`` ``mean`` plus the moving sum of
    ``smoothing`` of its normal draws / sqrt(smoothing), scaled by ``std`` per control; every
    row clipped to the limits."""
    n_fixed, steps = fixed.shape[0], mean.shape[0]
    scale = 1.0 / math.sqrt(smoothing)
    out = np.empty((n_fixed + noise.shape[0], steps, 2))
    for i in range(out.shape[0]):
        k = i - n_fixed  # the row of ``noise``, for the noisy rows
        for j in range(2):
            window = 0.0
            if k >= 0:
                for t in range(smoothing - 1):
                    window += noise[k, t, j]
            for t in range(steps):
                if k < 0:
                    value = fixed[i, t, j]
                else:
                    window += noise[k, t + smoothing - 1, j]
                    value = mean[t, j] + window * scale * std[j]
                    window -= noise[k, t, j]
                if j == 0:
                    value = min(max(value, limits[0]), limits[1])
                else:
                    value = min(max(value, -limits[2]), limits[2])
                out[i, t, j] = value
    return out


class _NoField:
    """What the cost kernel reads when there is no collision term (its weight is then zero)."""

    field = np.zeros((1, 1), np.float32)
    pose = np.zeros(3)
    resolution, size, aligned, beyond = 1.0, 1, False, 1.0


_NO_FIELD = _NoField()
_NO_ARC = np.zeros(1)  # what the cost kernel reads for the arc length when it tracks by time
_NO_HEADING = np.zeros(1)  # what it reads for the wanted headings when there are none


class MPPI:
    """The planner's state between steps: the mean control sequence (warm start) and the RNG."""

    def __init__(self, config: MPPIConfig = MPPIConfig(), seed: int = 0):
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.mean = np.zeros((config.horizon, 2))
        self.rollouts: np.ndarray | None = None  # (N, T, 3) sampled at the last step, for pictures
        self.plan: np.ndarray | None = None  # (T, 3) the chosen plan's rollout
        self.costs: np.ndarray | None = None

    def step(self, state, reference: np.ndarray | None, goal, goal_radius: float,
             field: DistanceField | None, heading: np.ndarray | None = None) -> tuple[float, float]:
        """One receding-horizon step from ``state`` (x, y, theta, v, omega): the command to apply.

        ``reference`` (T, 2) is the path to track (None: drive at the goal), ``field`` the
        occupied pixels' distance field (None: no collision term), ``heading`` (T,) the world
        heading wanted at each knot while tracking, NaN where none (None: none at all).
        """
        cfg = self.config
        state = np.asarray(state, float)
        candidates = self._sample(state, goal)
        poses = rollout(state, candidates, cfg.dt)
        cost = self._cost(state, poses, candidates, reference, goal, goal_radius, field, heading)
        best = cost.min()
        weights = np.exp(-(cost - best) / cfg.temperature)
        weights /= weights.sum()
        self.mean = (weights @ candidates.reshape(len(weights), -1)).reshape(candidates.shape[1:])
        # The weighted mean of the rollouts stands for the mean's own rollout (they differ by
        # the curvature of the dynamics over the spread of the samples, a few cm).
        self.plan = (weights @ poses.reshape(len(weights), -1)).reshape(poses.shape[1:])
        self.rollouts, self.costs = poses, cost
        command = (float(self.mean[0, 0]), float(self.mean[0, 1]))
        self.mean = np.concatenate([self.mean[1:], self.mean[-1:]])  # shift: the warm start of next step
        return command

    def _sample(self, state, goal) -> np.ndarray:
        """(N, T, 2) control sequences: the warm start plus smoothed noise (smooth noise explores
        manoeuvres, not chatter), and the fixed candidates the noise may miss
        (``_fixed_candidates``)."""
        cfg = self.config
        steps = cfg.horizon
        fixed = _fixed_candidates(state, goal, self.mean, steps, cfg.dt)
        # Noise for the noisy rows only (drawing normals was a tenth of a step).
        noise = self.rng.standard_normal((max(0, cfg.samples - len(fixed)), steps + cfg.smoothing - 1, 2))
        return _candidates_kernel(self.mean, noise, max(1, cfg.smoothing), np.asarray(cfg.noise, float),
                                  fixed, np.array([MIN_SPEED, MAX_SPEED, MAX_TURN]))

    def _cost(self, state, poses, controls, reference, goal, goal_radius, field,
              heading=None) -> np.ndarray:
        """(N,) cost of each rollout (the terms of ``CostWeights``, in one fused kernel)."""
        cfg, w = self.config, self.config.weights
        goal = np.asarray(goal, float)
        near_goal = math.dist(state[:2], goal) <= cfg.capture * goal_radius
        if reference is not None and math.dist(reference[-1], state[:2]) < cfg.standstill:
            reference = None  # a predicted standstill away from the goal: drive to the goal
        tracking = reference is not None and not near_goal
        terms = np.array([w.tracking if tracking else 0.0,
                          w.progress if tracking else 1.0,  # progress: the goal's pull
                          0.0 if tracking else 0.1,  # "and get there soon", near the goal
                          w.smoothness, w.effort, goal_radius, state[3], state[4],
                          -1.0 if w.lag is None else w.lag,
                          w.heading if tracking and heading is not None else 0.0])
        wanted = _NO_HEADING if heading is None else np.ascontiguousarray(heading, np.float64)
        if heading is not None and wanted.shape != (poses.shape[1],):
            # The kernel reads one per knot, unchecked: a short array would read past its end.
            raise ValueError(f"heading needs one value per knot ({poses.shape[1]}), "
                             f"got shape {wanted.shape}")
        # The reference as a polyline from the robot, with the arc length at each of its points.
        path = np.zeros((poses.shape[1] + 1, 2))
        path[0] = state[:2]
        if tracking:
            path[1:] = reference
        arc = _NO_ARC if w.lag is None else np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        checked = field is not None and w.collision != 0
        collision = np.array([w.collision if checked else 0.0, w.contact, w.safe, w.contact_distance,
                              cfg.check_every])
        field = field if checked else _NO_FIELD
        return _cost_kernel(poses, controls, path, arc, goal, terms, field.field, OUTLINE, field.pose,
                            field.resolution, field.size // 2, field.aligned, float(field.beyond),
                            collision, wanted)


_CONTOUR_WINDOW = 6  # segments either side of knot t's own searched for the nearest point


@njit(cache=True, inline="always")
def _contour_error(x, y, path, arc, t, lag):
    """Squared distance from (x, y) to the nearest point of the polyline ``path`` among the
    segments near knot ``t``'s, plus ``lag`` times the squared arc length between that point
    and knot t's reference point ``path[t + 1]``."""
    best, along = np.inf, 0.0
    for k in range(max(0, t - _CONTOUR_WINDOW), min(path.shape[0] - 1, t + _CONTOUR_WINDOW + 1)):
        ax, ay = path[k, 0], path[k, 1]
        dx, dy = path[k + 1, 0] - ax, path[k + 1, 1] - ay
        length2 = dx * dx + dy * dy
        u = 0.0
        if length2 > 0.0:
            u = min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / length2))
        d2 = (x - ax - u * dx) ** 2 + (y - ay - u * dy) ** 2
        if d2 < best:
            best, along = d2, arc[k] + u * math.sqrt(length2)
    behind = along - arc[t + 1]
    return best + lag * behind * behind


@njit(cache=True)
def _cost_kernel(poses, controls, path, arc, goal, terms, field, outline, origin, res, half,
                 aligned, beyond, collision, wanted):
    """Every term of ``MPPI._cost`` for every rollout, in one pass (``collision_cost`` too, at
    every ``check_every``-th knot from the first). ``path`` is the reference as a polyline from
    the robot (knot t's reference point is ``path[t + 1]``), ``arc`` its arc length, ``wanted``
    the heading wanted at each knot (NaN: none; read only with a heading weight)."""
    tracking, progress, soon, smoothness, effort, radius, v0, w0, lag, facing = (
        terms[0], terms[1], terms[2], terms[3], terms[4], terms[5], terms[6], terms[7], terms[8],
        terms[9])
    scrape, contact, safe, touch, every = (collision[0], collision[1], collision[2], collision[3],
                                           int(collision[4]))
    n, steps = poses.shape[0], poses.shape[1]
    frame = _field_frame(origin, res, half)
    # A pose whose centre pixel is this far from everything has its whole outline at least
    # ``max(safe, touch)`` away (the field is 1-Lipschitz over pixel centres, and each point
    # is within half a pixel's diagonal of its pixel's centre): its outline need not be read.
    clear = max(safe, touch) + _OUTLINE_REACH + res * math.sqrt(2.0)
    out = np.empty(n)
    for i in range(n):
        hits = 0.0
        if scrape != 0.0:
            for t in range(0, steps, every):
                if _centre_clear(poses[i, t, 0], poses[i, t, 1], field, frame, res, half,
                                 aligned, clear):
                    continue
                gap = _outline_gap(poses[i, t, 0], poses[i, t, 1], poses[i, t, 2], field, outline,
                                   frame, res, half, aligned, beyond)
                if gap < safe:
                    hits += scrape * (safe - gap) ** 2
                if gap < touch:
                    hits += contact
        track = left_sum = jerk = turn = head = 0.0
        arrived = False
        left = 0.0
        pv, pw = v0, w0
        for t in range(steps):
            x, y = poses[i, t, 0], poses[i, t, 1]
            if tracking != 0.0:
                if lag < 0.0:
                    track += (x - path[t + 1, 0]) ** 2 + (y - path[t + 1, 1]) ** 2
                else:
                    track += _contour_error(x, y, path, arc, t, lag)
            if facing != 0.0 and not math.isnan(wanted[t]):
                off = _wrap(poses[i, t, 2] - wanted[t])
                head += off * off
            left = math.sqrt((x - goal[0]) ** 2 + (y - goal[1]) ** 2)
            left_sum += left
            arrived = arrived or left <= radius  # once inside the radius the controller stops
            cv, cw = controls[i, t, 0], controls[i, t, 1]
            jerk += (cv - pv) ** 2 + (cw - pw) ** 2
            turn += cw * cw
            pv, pw = cv, cw
        remaining = 0.0 if arrived else left
        out[i] = (tracking * track / steps + progress * remaining + soon * left_sum / steps
                  + hits + smoothness * jerk / steps + effort * turn / steps)
        if facing != 0.0:  # added only when wanted, so that every other cost is as it was
            out[i] += facing * head / steps
    return out
