"""Training demonstrations for the attribution network, recorded on the training layouts.

The shipped layouts all keep the four areas at the corners, so a network trained on them
alone never needs to look at an area's marker (walls predict every turn): its saliency
would ignore the areas. Half of the recordings therefore run on copies of a training
layout with the areas moved to random free spots of the corridor (a counterfactual edit of
the layout, obstacles untouched): there the operator stops where the marker is and
nowhere else, so predicting the motion requires the marker, and saliency learns to light
up areas. Only ``default`` and ``train`` layouts are used, never held-out ones.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from inspectlang.errors import RigError, SimulationError, UsageError

MIN_AREA_GAP = 5.0  # m between moved areas: each leg is a real drive


def random_route(areas, rng: np.random.Generator, length: int = 5, start: str | None = None,
                 diagonal: float = 0.0) -> list[str]:
    """``length`` areas, no two consecutive alike, not starting where the robot stands.

    ``diagonal`` (0..1) is the least share of legs that join opposite corners: that many
    legs, at seeded random places in the route, go to the area farthest from the one before
    (a first leg from outside every area has no opposite and is drawn freely); the others go
    to any other area, so the share can come out higher. Opposite legs are the hard case for
    inference: they pass the corners in between.
    """
    if not 0.0 <= diagonal <= 1.0:
        raise UsageError(f"the share of diagonal legs must lie in [0, 1], not {diagonal:g}")
    names = sorted(areas)
    forced = set(rng.permutation(length)[:int(np.ceil(diagonal * length - 1e-9))].tolist())
    route, current = [], start
    for leg in range(length):
        if leg in forced and current is not None:
            current = farthest_area(areas, current)
        else:
            current = str(rng.choice([a for a in names if a != current]))
        route.append(current)
    return route


def farthest_area(areas, name: str) -> str:
    """The area farthest (straight line) from area ``name``: its opposite corner."""
    here = areas[name]
    return max((a for a in sorted(areas) if a != name),
               key=lambda a: np.hypot(areas[a].x - here.x, areas[a].y - here.y))


def diagonal_share(areas, route, start: str | None = None) -> float:
    """The share of the route's legs that go to the area farthest from the one before."""
    legs = list(zip([start] + list(route[:-1]), route))
    legs = [(a, b) for a, b in legs if a is not None and a in areas and b in areas]
    return sum(farthest_area(areas, a) == b for a, b in legs) / len(legs) if legs else 0.0


def moved_areas(rig, rng: np.random.Generator, tries: int = 200):
    """A copy of ``rig`` with every area at a random free spot (the start area keeps the start)."""
    from inspectlang.sim.rig import Area

    start_area = _area_at(rig, rig.start[:2])
    for _ in range(tries):
        placed: dict[str, Area] = {}
        for name, area in rig.areas.items():
            if name == start_area:
                placed[name] = area
                continue
            spot = _free_spot(rig, area.radius, rng, [(a.x, a.y) for a in placed.values()])
            if spot is None:
                break
            placed[name] = dataclasses.replace(area, x=spot[0], y=spot[1])
        if len(placed) != len(rig.areas):
            continue
        moved = dataclasses.replace(rig, name=f"{rig.name}-moved", areas=placed)
        try:
            return moved.validate()
        except RigError:
            continue
    return rig


def _area_at(rig, xy):
    for name, a in rig.areas.items():
        if np.hypot(a.x - xy[0], a.y - xy[1]) <= a.radius:
            return name
    return None


def _free_spot(rig, radius, rng, taken, tries: int = 400):
    from inspectlang.sim import geometry

    margin = radius + 0.6  # room for the robot to stand on the area's centre
    for _ in range(tries):
        x = rng.uniform(margin, rig.width - margin)
        y = rng.uniform(margin, rig.height - margin)
        if any(np.hypot(x - a, y - b) < MIN_AREA_GAP for a, b in taken):
            continue
        if any(geometry.polygon_signed_distance(w, (x, y)) < margin for w in rig.walls):
            continue
        if any(np.hypot(x - o.x, y - o.y) < o.radius + margin for o in rig.obstacles):
            continue
        return (float(x), float(y))
    return None


def training_corpus(rigs, per_rig: int = 4, seed: int = 0, progress: bool = True,
                    route_length: int = 5) -> list:
    """Record ``per_rig`` demonstrations on each rig (half with moved areas)."""
    from inspectlang.progress import bar
    from inspectlang.sim.operator import record_demo
    from inspectlang.sim.rig import Rig

    rng = np.random.default_rng(seed)
    jobs = [(Rig.load(r) if isinstance(r, str) else r, k) for r in rigs for k in range(per_rig)]
    demos = []
    for rig, k in bar(jobs, enabled=progress, desc="recording", unit="demo", leave=False):
        layout = moved_areas(rig, rng) if k % 2 else rig
        start = _area_at(layout, layout.start[:2])
        for _ in range(5):  # a random route can be unreachable on a moved layout: draw again
            route = random_route(layout.areas, rng, route_length, start)
            try:
                demos.append(record_demo(layout, route, seed=int(rng.integers(2**31))))
                break
            except SimulationError:
                continue
    return demos
