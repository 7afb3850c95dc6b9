"""The scripted operator: plans a clear path and drives it through the discrete actions like a person.

Planning: Dijkstra on a 0.1 m grid of the deck (scipy), keeping ``clearance`` metres from every
wall and obstacle and preferring the middle of the corridor; the grid path is then pulled
straight wherever that keeps at least the clearance the grid path had. Driving: turn-then-go
toward a point ``lookahead`` metres ahead on the path, with hysteresis (turn when the heading
error passes ``turn_on``, go again once it is under ``turn_off``), a slowly wandering heading
misjudgement, short random hesitations, and a pause in every area. All randomness comes from
``numpy.random.default_rng(seed)``.

``operator_future`` replays the operator's intent from any sample of its own recording, without
its noise, on the same rig or an edited copy: the ground truth that explanations are checked
against ("would it have driven differently without that barrier?").
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, replace
from typing import Sequence

import numpy as np

from inspectlang.errors import SimulationError
from inspectlang.sim.demo import Demonstration, Truth
from inspectlang.sim.geometry import wrap_angle
from inspectlang.sim.physics import CONTROL_DT, Action, Simulator, seeded_rng
from inspectlang.sim.rig import Rig
from inspectlang.sim.sensors import CLASS_COLOURS, render_top_view

GRID = 0.1  # m per planning cell: the top view's pixels


@dataclass(frozen=True)
class OperatorStyle:
    """How the scripted operator drives; the defaults look like a careful teleoperator."""

    clearance: float = 0.8  # m kept between the robot's centre and anything solid
    preferred_clearance: float = 1.6  # m: closer than this costs extra, so paths keep central
    lookahead: float = 1.2  # m ahead on the path the operator aims at
    turn_on: float = 0.15  # rad of heading error that makes the operator stop and turn
    turn_off: float = 0.04  # rad: turning stops once the error is this small
    heading_noise: float = 0.03  # rad: std of the operator's wandering misjudgement of heading
    noise_time: float = 3.0  # s: how slowly that misjudgement wanders
    hesitation_rate: float = 0.01  # chance per control step of a short hesitation
    hesitation: tuple[float, float] = (0.3, 1.0)  # s, uniform
    # m beyond an area's rim inside which it never hesitates (None: anywhere, as every
    # recording so far). A hesitation inside an area the route drives through is the same motion
    # as a short inspection there (docs/benchmarks.md, issue 17), so a benchmark may keep them apart.
    hesitation_clear: float | None = None
    pause: tuple[float, float] = (1.5, 3.0)  # s spent inspecting each area, uniform
    arrive_radius: float = 0.3  # m from an area's centre where the operator stops
    pass_radius: float = 0.6  # m from a waypoint where the operator heads for the next goal


def parse_route(route: str | Sequence[str]) -> list[str]:
    """``"1 2 3 4 1"`` or ``["1", "2W", ...]`` -> goal names."""
    goals = route.replace(",", " ").split() if isinstance(route, str) else [str(g) for g in route]
    if not goals:
        raise SimulationError("the route is empty", hint='give goals like "1 2 3 4 1"')
    return goals


def record_demo(rig: Rig | str, route: str | Sequence[str], seed: int = 0, *,
                keep_left: bool = False, time_limit: float | None = None,
                style: OperatorStyle = OperatorStyle(), start: tuple[float, float, float] | None = None,
                progress: bool = False, interruptible: bool = False, driver=None) -> Demonstration:
    """Drive ``route`` (areas and lane waypoints) on ``rig`` and return the demonstration.

    ``keep_left`` routes each leg between neighbouring areas through the lane on the
    operator's left (the other lane when that one is blocked). ``time_limit`` (s, default
    120 s per goal) bounds the run. Raises SimulationError when a goal is unknown or cannot be
    reached with the style's clearance, or the time runs out. With ``interruptible``, Ctrl-C
    returns what was recorded so far (``options["interrupted"]`` is True). ``driver`` (a
    subclass of the scripted driver, e.g. ``sim.human``'s) drives instead of the script.
    """
    rig = rig if isinstance(rig, Rig) else Rig.load(rig)
    goals = parse_route(route)
    for goal in goals:
        rig.goal_position(goal)  # unknown names fail before any driving
    limit = float(time_limit) if time_limit is not None else 120.0 * len(goals)
    driver = (driver or _Driver)(rig, goals, seed, keep_left, style, start)
    bar = _progress_bar(progress, goals)
    interrupted = False
    try:
        driver.run(limit, bar)
    except KeyboardInterrupt:
        if not interruptible:
            raise
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    options = {"route": " ".join(goals), "keep_left": keep_left, "time_limit": limit,
               "style": asdict(style)}
    if interrupted:
        options["interrupted"] = True
    return driver.demonstration(options)


def _progress_bar(progress: bool, goals):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=len(goals), desc="recording", unit="goal", leave=False)


def operator_future(demo: Demonstration, index: int, steps: Sequence[int], rig: Rig | None = None
                    ) -> np.ndarray:
    """Where the scripted operator would be ``steps`` control steps after sample ``index`` of its
    own recording ``demo``, as (len(steps), 2) positions in metres.

    It starts from that sample's pose and velocity, replans on ``rig`` (default the recording's own;
    an edited copy answers "what if that object were not there?") toward the goal it was
    heading for, through its keep-left lane if it had not passed it yet, and drives with its
    recorded style less the heading noise and the hesitations, so the answer is deterministic.
    Raises SimulationError for a recording the scripted operator did not make.
    """
    if demo.operator != "scripted":
        raise SimulationError("only a recording by the scripted operator can say what the operator "
                              f"would have done (this one is by '{demo.operator}')",
                              hint="record one with `inspectlang demo record` or `demo batch`")
    if not demo.truth.route or not demo.truth.arrivals:
        raise SimulationError("this recording keeps no route the operator drove, so its goals are "
                              "unknown", hint="record it again with `inspectlang demo record`")
    steps = [int(s) for s in steps]
    style = _steady(demo.options.get("style", {}))
    goals, previous, keep_left = _leg_at(demo, index, style)
    driver = _Driver(rig or demo.rig, goals, 0, keep_left, style, tuple(demo.pose[index]),
                     tuple(demo.velocity[index]))
    driver.stop_after = max(steps)
    driver.replay = True
    try:
        driver.wait(_pause_left(demo, index, previous, style))
        for goal in goals:
            driver.drive_leg(previous, goal, math.inf)
            previous = goal
    except _Horizon:
        pass
    positions = np.array([s[1:3] for s in driver.samples])
    return positions[np.minimum(steps, len(positions) - 1)]  # a finished route stands still


def _leg_at(demo: Demonstration, index: int, style: OperatorStyle
            ) -> tuple[list[str], str | None, bool]:
    """The goals left at sample ``index`` (the one being driven to first), the goal the leg set
    out from (None once its keep-left lane is behind, so no lane is driven), and keep-left."""
    route, arrivals = demo.truth.route, demo.truth.arrivals
    now = float(demo.t[index])
    k = next((i for i, (_, at) in enumerate(arrivals) if at > now), len(arrivals) - 1)
    goals = list(route[k:len(arrivals)])
    keep_left = bool(demo.options.get("keep_left", False))
    if k == 0:
        return goals, None, keep_left
    previous, set_out = route[k - 1], arrivals[k - 1][1]
    if keep_left:
        planner = Planner(demo.rig, style.clearance, style.preferred_clearance)
        lane = _leg_targets(demo.rig, planner, True, previous, goals[0])
        since = (demo.t >= set_out) & (demo.t <= now)
        passed = np.hypot(*(demo.pose[since, :2] - lane[0]).T) <= style.pass_radius
        if len(lane) == 2 and passed.any():
            previous = None
    return goals, previous, keep_left


def _pause_left(demo: Demonstration, index: int, previous: str | None, style: OperatorStyle) -> float:
    """Seconds the operator still stood in the area it had reached, as recorded (0 when moving)."""
    area = demo.rig.areas.get(previous) if previous is not None else None
    if area is None or math.dist(demo.pose[index, :2], (area.x, area.y)) > style.arrive_radius:
        return 0.0
    moving = np.flatnonzero(demo.action[index:] != Action.IDLE)
    return float(demo.t[index + moving[0]] - demo.t[index]) if len(moving) else 0.0


def _steady(recorded: dict) -> OperatorStyle:
    """The recorded style without its randomness: no heading noise, no hesitations, mean pauses."""
    style = OperatorStyle(**{k: tuple(v) if isinstance(v, list) else v for k, v in recorded.items()
                             if k in OperatorStyle.__dataclass_fields__})
    pause = sum(style.pause) / 2
    return replace(style, heading_noise=0.0, hesitation_rate=0.0, pause=(pause, pause))


def next_turn(turning: bool, side: float, error: float, style: OperatorStyle,
              replay: bool = False) -> tuple[bool, float]:
    """Turn-then-go's hysteresis, one step: (turning, side) after a heading error of ``error``
    rad. A turn starts over ``turn_on`` and ends under ``turn_off``; ``side`` is the sign of the
    error the turn set out to close.

    With ``replay`` (a noise-free replay: ``operator_future``, ``Expert``) a turn also ends where
    the error has changed sign from ``side``. At the full turn rate the heading moves 0.1 rad a
    step, more than the ``turn_off`` band is wide, so a turn can step over the band and swing
    back, to and fro on the spot. The recorded operator's heading noise breaks that swing; a
    replay without noise could swing for good, and from almost a third of the headings in a
    test hall it had barely moved after 8 s. Ending the turn where it overshoots keeps the rest
    of turn-then-go as it is, braking overshoot and all, and is the closest of the replays tried
    to the recordings (docs/benchmarks.md, seventeenth session). Recordings never use it.
    """
    if turning and (abs(error) < style.turn_off or (replay and error * side < 0)):
        return False, side
    if not turning and abs(error) > style.turn_on:
        return True, math.copysign(1.0, error)
    return turning, side


class _Horizon(Exception):
    """Ends an ``operator_future`` rollout once it has driven the steps asked for."""


class _Driver:
    """The operator's state through one recording."""

    operator = "scripted"  # what the recording says drove it

    def __init__(self, rig, goals, seed, keep_left, style, start, velocity=None):
        self.rig, self.goals, self.style, self.keep_left = rig, goals, style, keep_left
        self.seed = seed
        self.rng = seeded_rng(seed)
        self.sim = Simulator(rig, seed=seed, start=start, velocity=velocity)
        self.planner = Planner(rig, style.clearance, style.preferred_clearance)
        self.samples: list[tuple] = []
        self.arrivals: list[tuple[str, float]] = []
        self.turning = False
        self.turn_side = 0.0  # the sign of the heading error the current turn set out to close
        self.replay = False  # operator_future: a turn also ends where it overshoots (next_turn)
        self.noise = 0.0
        self.busy_until = -1.0  # hesitating or pausing until this time
        self.stop_after: int | None = None  # operator_future: steps to drive, then stop

    # ----- the route ----------------------------------------------------------------------

    def run(self, limit: float, bar) -> None:
        """Drive the whole route, then record the final sample."""
        previous = None
        for goal in self.goals:
            self.drive_leg(previous, goal, limit)
            previous = goal
            if bar is not None:
                bar.update(1)
        self.record(Action.IDLE, final=True)

    def drive_leg(self, previous: str | None, goal: str, limit: float) -> None:
        """Drive to ``goal`` (through its lane waypoint, if any), then pause if it is an area."""
        targets = self.leg_targets(previous, goal)
        is_area = goal in self.rig.areas
        radius = self.rig.areas[goal].radius if is_area else 1.0
        goal_xy = self.rig.goal_position(goal)
        arrived = False
        for i, target in enumerate(targets):
            final = i == len(targets) - 1
            path = self.planner.path(self.sim.pose[:2], target, goal if final else target)
            follower = _Follower(path)
            stop = self.arrive_distance(final, is_area)
            while True:
                x, y, _ = self.sim.pose
                if not arrived and math.dist((x, y), goal_xy) <= radius and (final or is_area):
                    self.arrivals.append((goal, round(self.sim.time, 6)))
                    arrived = True
                if math.dist((x, y), target) <= stop:
                    break
                if self.sim.time > limit:
                    raise SimulationError(
                        f"the operator did not finish the route within {limit:g} s "
                        f"(stuck on the way to '{goal}')",
                        hint="raise the time limit (--time-limit S, time_limit= in the API), or check "
                             "that the layout leaves room to pass")
                self.record(self.choose(follower))
        if not arrived:
            self.arrivals.append((goal, round(self.sim.time, 6)))
        if is_area:
            self.wait(self.rng.uniform(*self.style.pause))

    def leg_targets(self, previous: str | None, goal: str) -> list[tuple[float, float]]:
        """The points one leg drives through: the keep-left waypoint if any, then the goal."""
        return _leg_targets(self.rig, self.planner, self.keep_left, previous, goal)

    def arrive_distance(self, final: bool, is_area: bool) -> float:
        """How close to a target the operator drives before it counts as reached."""
        return self.style.arrive_radius if final and is_area else self.style.pass_radius

    # ----- acting -------------------------------------------------------------------------

    def choose(self, follower: "_Follower") -> Action:
        """One control step of turn-then-go toward the point ahead on the path."""
        style = self.style
        x, y, theta = self.sim.pose
        t = self.sim.time
        decay = CONTROL_DT / style.noise_time
        self.noise += -decay * self.noise + style.heading_noise * math.sqrt(2 * decay) * \
            self.rng.standard_normal()
        if t < self.busy_until:
            return Action.IDLE
        if not self.turning and self.rng.random() < style.hesitation_rate and \
                (style.hesitation_clear is None or self.away_from_areas(x, y, style.hesitation_clear)):
            self.busy_until = t + self.rng.uniform(*style.hesitation)
            return Action.IDLE
        aim = follower.aim((x, y), style.lookahead)
        error = wrap_angle(math.atan2(aim[1] - y, aim[0] - x) - theta + self.noise)
        self.turning, self.turn_side = next_turn(self.turning, self.turn_side, error, style,
                                                 self.replay)
        if self.turning:
            return Action.LEFT if error > 0 else Action.RIGHT
        return Action.FORWARD

    def away_from_areas(self, x: float, y: float, clear: float) -> bool:
        """Whether (x, y) is more than ``clear`` m outside every area's rim (out in a hall)."""
        return all(math.hypot(x - a.x, y - a.y) > a.radius + clear for a in self.rig.areas.values())

    def wait(self, seconds: float) -> None:
        """Stand idle for ``seconds`` (an inspection)."""
        end = self.sim.time + seconds
        while self.sim.time < end - 1e-9:
            self.record(Action.IDLE)

    def record(self, action: Action, final: bool = False) -> None:
        """Log the current sample with ``action``, then step the simulator (unless ``final``)."""
        code = int(action) if isinstance(action, (int, np.integer)) else int(Action.CONTINUOUS)
        self.samples.append((self.sim.time, *self.sim.pose, *self.sim.velocity, code))
        if self.stop_after is not None and len(self.samples) > self.stop_after:
            raise _Horizon
        if not final:
            self.sim.step(action)

    def demonstration(self, options) -> Demonstration:
        """The recording so far as a Demonstration, with its ground truth and ``options``."""
        if not self.samples or self.samples[-1][0] != self.sim.time:
            self.record(Action.IDLE, final=True)
        data = np.array(self.samples, dtype=np.float64)
        truth = Truth(tuple(self.goals), tuple(self.arrivals), self.sim.collisions,
                      tuple(self.sim.collision_events))
        return Demonstration(data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7].astype(np.int8),
                             self.rig, self.seed, self.operator, truth, options)


def _leg_targets(rig: Rig, planner: "Planner", keep_left: bool, previous: str | None,
                 goal: str) -> list[tuple[float, float]]:
    """Points to drive through for one leg: the keep-left lane waypoint, then the goal."""
    goal_xy = rig.goal_position(goal)
    if not keep_left or previous is None:
        return [goal_xy]
    for leg in ((previous, goal), (goal, previous)):  # left lane, else the other lane
        lane = rig.keep_left.get(leg)
        if lane is not None and planner.reachable(rig.waypoints[lane]):
            return [rig.waypoints[lane], goal_xy]
    return [goal_xy]


class _Follower:
    """Progress along a dense path: the nearest point so far and the point ``lookahead`` beyond."""

    def __init__(self, path: np.ndarray):
        self.path = path
        self.index = 0

    def aim(self, xy, lookahead: float) -> tuple[float, float]:
        """The point ``lookahead`` m ahead on the path of the nearest point reached so far."""
        window = self.path[self.index:self.index + 40]
        d2 = ((window - xy) ** 2).sum(axis=1)
        self.index += int(np.argmin(d2))
        ahead = min(len(self.path) - 1, self.index + int(round(lookahead / GRID)))
        return (float(self.path[ahead, 0]), float(self.path[ahead, 1]))


# ----- planning ------------------------------------------------------------------------------


class Planner:
    """Clear paths on a rig: Dijkstra over a grid of free cells, then pulled straight."""

    def __init__(self, rig: Rig, clearance: float = 0.8, preferred: float = 1.6):
        self.rig = rig
        self.clearance = clearance
        self.distance, self.graph = _grid(rig, clearance, preferred)
        self.rows, self.cols = self.distance.shape

    def cell(self, xy) -> tuple[int, int]:
        """The grid cell (row, column; row 0 north) holding point ``xy``, clipped to the deck."""
        row = int(np.clip((self.rig.height - xy[1]) / GRID, 0, self.rows - 1))
        col = int(np.clip(xy[0] / GRID, 0, self.cols - 1))
        return row, col

    def centre(self, row: int, col: int) -> tuple[float, float]:
        """The deck point (m) at the centre of grid cell (row, col)."""
        return ((col + 0.5) * GRID, self.rig.height - (row + 0.5) * GRID)

    def reachable(self, xy) -> bool:
        """Whether a point keeps the clearance (a blocked lane waypoint does not)."""
        return bool(self.distance[self.cell(xy)] >= self.clearance)

    def path(self, start, goal, name: str = "goal") -> np.ndarray:
        """A dense (N, 2) path from start to goal, points 0.1 m apart."""
        from scipy.sparse.csgraph import dijkstra

        if not self.reachable(goal):
            raise SimulationError(
                f"'{name}' at ({goal[0]:.2f}, {goal[1]:.2f}) is blocked in rig '{self.rig.name}': "
                f"nothing there leaves {self.clearance:g} m of clearance",
                hint="choose another route or layout; a lane covered by an obstacle cannot be driven")
        source = self._entry(start)
        target = self._index(self.cell(goal))
        dist, pred = dijkstra(self.graph, indices=source, return_predecessors=True)
        if not np.isfinite(dist[target]):
            raise SimulationError(
                f"no clear path to '{name}' in rig '{self.rig.name}' "
                f"(the robot needs {self.clearance:g} m of clearance)",
                hint="the obstacles close every way there; choose another route or layout")
        cells = [target]
        while cells[-1] != source:
            cells.append(int(pred[cells[-1]]))
        cells.reverse()
        rows, cols = np.divmod(np.asarray(cells), self.cols)
        points = np.column_stack([(cols + 0.5) * GRID, self.rig.height - (rows + 0.5) * GRID])
        corners = self._pull_straight(points)
        corners = np.vstack([np.asarray(start[:2], float), corners[1:-1], np.asarray(goal, float)])
        return _resample(corners)

    def _index(self, cell) -> int:
        return cell[0] * self.cols + cell[1]

    def _entry(self, start) -> int:
        """The grid node to plan from: the start cell, or the clearest cell near it."""
        row, col = self.cell(start)
        if self.distance[row, col] >= self.clearance:
            return self._index((row, col))
        r0, c0 = max(0, row - 10), max(0, col - 10)
        patch = self.distance[r0:row + 11, c0:col + 11]
        if patch.max() < self.clearance:
            raise SimulationError(
                f"the robot at ({start[0]:.2f}, {start[1]:.2f}) is boxed in: no clear cell within 1 m",
                hint="start the recording in open floor")
        r, c = np.unravel_index(int(np.argmax(patch)), patch.shape)
        return self._index((r0 + r, c0 + c))

    def _pull_straight(self, points: np.ndarray) -> np.ndarray:
        """Keep only the corners needed: a shortcut may not come closer to things than the path did.

        Greedy from each kept corner: the farthest point whose line from the corner, and every
        line before it, keeps the least clearance the path had up to there (less 0.05 m, never
        under the planner's clearance). All candidate lines from one corner are checked in one
        vectorised batch, each sampled every 0.05 m as ``_clear_line`` samples it.
        """
        keep = [0]
        clear = self.distance[self._cells(points)]
        i, n = 0, len(points)
        while i < n - 1:
            j = i + 1  # the line to the next point is always taken
            while j < n - 1:  # candidates in chunks: most corners are found in the first one
                ends = np.arange(j + 1, min(n, j + 1 + _CHUNK))
                needed = np.maximum(np.minimum(np.minimum.accumulate(clear[i + 1:ends[-1] + 1]),
                                               clear[i])[ends - i - 1] - 0.05, self.clearance)
                bad = np.flatnonzero(~self._clear_lines(points[i], points[ends], needed))
                if len(bad):
                    j = int(ends[bad[0]]) - 1
                    break
                j = int(ends[-1])
            keep.append(j)
            i = j
        return points[keep]

    def _cells(self, xy: np.ndarray):
        rows = np.clip(((self.rig.height - xy[..., 1]) / GRID).astype(int), 0, self.rows - 1)
        cols = np.clip((xy[..., 0] / GRID).astype(int), 0, self.cols - 1)
        return rows, cols

    def _clear_lines(self, a, ends: np.ndarray, needed: np.ndarray) -> np.ndarray:
        """For each end point, whether the line from ``a`` keeps ``needed`` metres everywhere."""
        lengths = np.sqrt(((ends - a) ** 2).sum(axis=1))
        steps = np.maximum(2, (lengths / (GRID / 2)).astype(int) + 1)
        k = np.arange(int(steps.max()))[:, None]
        s = k * (1.0 / (steps - 1))[None, :]
        s = np.where(k == steps - 1, 1.0, s)  # as np.linspace: the last sample exactly at the end
        valid = k < steps
        pts = a + s[..., None] * (ends - a)[None]
        along = np.where(valid, self.distance[self._cells(pts)], np.inf)
        return along.min(axis=0) >= needed

    def _clear_line(self, a, b, needed: float) -> bool:
        steps = max(2, int(math.dist(a, b) / (GRID / 2)) + 1)
        s = np.linspace(0.0, 1.0, steps)[:, None]
        pts = a + s * (b - a)
        rows = np.clip(((self.rig.height - pts[:, 1]) / GRID).astype(int), 0, self.rows - 1)
        cols = np.clip((pts[:, 0] / GRID).astype(int), 0, self.cols - 1)
        return bool(self.distance[rows, cols].min() >= max(needed, self.clearance))


_CHUNK = 32  # candidate shortcuts checked per batch in Planner._pull_straight


def _resample(corners: np.ndarray) -> np.ndarray:
    pieces = [corners[:1]]
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(math.dist(a, b) / GRID)))
        pieces.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(pieces)


@functools.lru_cache(maxsize=16)
def _grid(rig: Rig, clearance: float, preferred: float):
    """Clearance map (m to the nearest solid cell) and the 8-connected cost graph of free cells."""
    from scipy import ndimage, sparse

    image = render_top_view(rig, GRID)
    floor_like = [np.array(CLASS_COLOURS[k], np.float32) for k in ("floor", "area", "marker")]
    free = np.zeros(image.shape[:2], bool)
    for colour in floor_like:
        free |= (image == colour).all(axis=2)
    padded = np.pad(free, 1, constant_values=False)  # beyond the deck is solid
    distance = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * GRID
    ok = distance >= clearance
    rows, cols = ok.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    # Cost of entering a cell: its length, more where it is closer than preferred to things.
    penalty = 1.0 + 3.0 * np.clip((preferred - distance) / preferred, 0.0, None)
    heads, tails, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, rows - dr), slice(max(0, -dc), cols - max(0, dc)))
        b = (slice(dr, rows), slice(max(0, dc), cols + min(0, dc)))
        both = ok[a] & ok[b]
        length = math.hypot(dr, dc) * GRID
        cost = length * 0.5 * (penalty[a] + penalty[b])
        heads += [index[a][both], index[b][both]]
        tails += [index[b][both], index[a][both]]
        weights += [cost[both], cost[both]]
    graph = sparse.csr_matrix((np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))),
                              shape=(rows * cols, rows * cols))
    return distance, graph
