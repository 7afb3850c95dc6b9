"""Blocked passages: copies of a rig with obstacles scattered on the route, so that they decide it.

On the shipped layouts the operator keeps to the middle of the corridor and the
walls alone say where it drives; a model trained on that learns the walls. The
paper adds demonstrations with blocked passages. ``scatter`` makes such a layout
from any rig: it plans the route on the rig as it is, then drops obstacles
(barrels, crates, barriers) on that path one at a time with a small sideways
offset, keeping each only if the layout stays valid and the operator can still
drive the whole route with no leg much longer than before (a swerve, not the
long way round the deck). Each demonstration gets its own draw, so where the robot swerves
changes from one to the next and only the obstacles explain it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from inspectlang.errors import RigError, SimulationError
from inspectlang.sim.rig import Obstacle, Rig
from inspectlang.words import plural


SCATTER_STREAM = 0x5CA77E4  # keeps layout draws apart from the operator's stream of the same seed


@dataclass(frozen=True)
class ScatterStyle:
    """Where obstacles go; the defaults leave every passage drivable by the operator."""

    classes: tuple[str, ...] = ("barrel", "crate", "barrier")
    lateral: float = 0.6  # m: std of the sideways offset from the planned path
    area_margin: float = 1.2  # m kept free beyond each area's radius (and round the start)
    spacing: float = 2.5  # m: the least distance between a new obstacle's centre and any other's
    max_detour: float = 1.3  # a leg may grow to this many times its length on the bare rig
    tries: int = 60  # draws for each obstacle before giving up

    @property
    def tag(self) -> str:
        """What a layout's name adds for this style: nothing for the default one, else the
        spacing and margin that differ (``-sp1.7-am0.4``)."""
        default = ScatterStyle()
        return (f"-sp{self.spacing:g}" if self.spacing != default.spacing else "") + \
            (f"-am{self.area_margin:g}" if self.area_margin != default.area_margin else "")


# Clutter with one way through: obstacle centres 1.7 m apart at the least, so that two barrels
# leave a 1 m gap for the 0.67 m robot and a crate beside anything closes the way, and obstacles
# up to 0.4 m beyond the areas, so that legs start and end beside them. Continuing the prior on
# such layouts made the held-out clutter worse (docs/benchmarks.md, fourteenth session).
TIGHT = ScatterStyle(spacing=1.7, area_margin=0.4)
# The default spacing, but obstacles up to 0.4 m beyond the areas.
NEAR = ScatterStyle(area_margin=0.4)
STYLES = {"spread": ScatterStyle(), "near": NEAR, "tight": TIGHT}  # by the names training uses


def scatter(rig: Rig, route, count: int, rng: np.random.Generator,
            style: ScatterStyle = ScatterStyle(), name: str | None = None) -> Rig:
    """A copy of ``rig`` with ``count`` extra obstacles on the path ``route`` takes.

    Obstacles are placed one at a time; raises SimulationError when one finds no place that
    keeps the layout valid and the route drivable in ``style.tries`` draws.
    """
    from inspectlang.sim.operator import Planner, parse_route

    if count < 0:
        raise SimulationError(f"the number of scattered obstacles must be at least 0, not {count}")
    goals = parse_route(route)
    if count == 0:
        return rig
    legs = _route_legs(rig, goals, Planner(rig))
    candidates = _candidate_points(rig, np.vstack(legs), style)
    limits = [style.max_detour * _length(leg) for leg in legs]
    if len(candidates) == 0:
        raise SimulationError(f"the route '{' '.join(goals)}' in rig '{rig.name}' has no stretch "
                              f"far enough from its areas to place obstacles on",
                              hint="use a longer route or a larger deck")
    layout = rig
    for k in range(count):
        layout = _add_one(layout, candidates, rng, style, goals, limits)
        if layout is None:
            raise SimulationError(f"could not scatter {plural(count, 'obstacle')} on rig '{rig.name}' and keep "
                                  f"the route '{' '.join(goals)}' drivable: obstacle {k + 1} found no "
                                  f"place in {style.tries} tries", hint="scatter fewer obstacles")
    return replace(layout, name=name or f"{rig.name}-scattered")


def scattered_rig(rig: Rig | str, route, count: int, seed: int, attempt: int = 0,
                  style: ScatterStyle = ScatterStyle()) -> Rig:
    """The layout a seeded recording with ``count`` scattered obstacles drives (the rig itself
    when ``count`` is 0). The draw's generator is derived from the seed (and the attempt, see
    ``record_scattered``), so the same seed gives the same layout while the operator's own
    noise stays as it was."""
    rig = rig if isinstance(rig, Rig) else Rig.load(rig)
    if not count:
        return rig
    return scatter(rig, route, count, np.random.default_rng([int(seed), SCATTER_STREAM, attempt]),
                   style, name=f"{rig.name}-scatter{count}{style.tag}-s{seed}")


def record_scattered(rig: Rig | str, route, count: int, seed: int = 0, *, attempts: int = 5,
                     operator: str = "scripted", scatter_style: ScatterStyle = ScatterStyle(),
                     **options):
    """Record a demonstration on ``scattered_rig(rig, route, count, seed)``; ``options`` go to
    ``record_demo``. The planner's check cannot promise the operator gets through (it keeps
    its lane with keep_left, it wobbles); when it does not, the next layout drawn from the
    same seed is tried, up to ``attempts`` layouts, so a seed always names one outcome.
    ``operator`` is who drives (``sim.human.OPERATORS``); ``scatter_style`` is where obstacles go
    (``style`` in ``options`` is the operator's own)."""
    from inspectlang.sim.human import record_with

    failure = None
    for attempt in range(attempts if count else 1):
        layout = scattered_rig(rig, route, count, seed, attempt, scatter_style)
        try:
            return record_with(operator, layout, route, seed=seed, **options)
        except SimulationError as err:
            if not count or "did not finish the route" not in err.message:
                raise
            failure = err
    failure.message = (f"{failure.message}, on each of {plural(attempts, 'layout')} with {plural(count, 'obstacle')} "
                       f"scattered")
    failure.hint = "scatter fewer obstacles, or raise the time limit"
    raise failure


def _route_legs(rig: Rig, goals, planner) -> list[np.ndarray]:
    """The operator's planned path to each of ``goals`` in turn from the rig's start, (N, 2) each."""
    position = rig.start[:2]
    legs = []
    for goal in goals:
        target = rig.goal_position(goal)
        legs.append(planner.path(position, target, goal))
        position = target
    return legs


def _length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0


def _candidate_points(rig: Rig, path: np.ndarray, style: ScatterStyle) -> np.ndarray:
    """Points of the path and their headings, away from the areas and the start: (M, 3)."""
    heading = np.arctan2(*np.gradient(path, axis=0)[:, ::-1].T)
    keep = np.hypot(path[:, 0] - rig.start[0], path[:, 1] - rig.start[1]) > style.area_margin + 1.0
    for area in rig.areas.values():
        keep &= np.hypot(path[:, 0] - area.x, path[:, 1] - area.y) > area.radius + style.area_margin
    return np.column_stack([path, heading])[keep]


def _add_one(rig: Rig, candidates: np.ndarray, rng: np.random.Generator, style: ScatterStyle,
             goals, limits) -> Rig | None:
    """``rig`` with one more obstacle that keeps it valid and the route drivable, or None."""
    for _ in range(style.tries):
        x, y, heading = candidates[rng.integers(len(candidates))]
        offset = rng.normal(0.0, style.lateral)
        x, y = x - math.sin(heading) * offset, y + math.cos(heading) * offset
        kind = style.classes[rng.integers(len(style.classes))]
        # Long barriers lie roughly along the way, as one put aside would; a crosswise one would
        # close a 4 m hall outright.
        theta = heading + rng.normal(0.0, 0.35) if kind == "barrier" else rng.uniform(-math.pi, math.pi)
        obstacle = Obstacle.make(rig.fresh_obstacle_id(f"{kind}-s"), kind, x, y, float(theta))
        if _near_an_area(rig, obstacle) or any(
                math.hypot(o.x - x, o.y - y) < style.spacing for o in rig.obstacles):
            continue
        layout = rig.with_obstacle(obstacle)
        try:
            layout.validate()
        except RigError:
            continue
        if _drivable(layout, goals, limits):
            return layout
    return None


def _near_an_area(rig: Rig, obstacle: Obstacle, gap: float = 0.3) -> bool:
    """Whether any part of ``obstacle`` may come within ``gap`` m of an area the operator stops in."""
    return any(math.hypot(obstacle.x - a.x, obstacle.y - a.y) < a.radius + obstacle.radius + gap
               for a in rig.areas.values())


def _drivable(rig: Rig, goals, limits) -> bool:
    """Whether the operator can drive every leg, none longer than its limit (+ 1 m of slack)."""
    from inspectlang.sim.operator import Planner

    try:
        legs = _route_legs(rig, goals, Planner(rig))
    except SimulationError:
        return False
    return all(_length(leg) <= limit + 1.0 for leg, limit in zip(legs, limits))
