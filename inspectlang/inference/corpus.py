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

from inspectlang.errors import RigError, SimulationError

MIN_AREA_GAP = 5.0  # m between moved areas: each leg is a real drive


def random_route(areas, rng: np.random.Generator, length: int = 5, start: str | None = None) -> list[str]:
    """``length`` areas, no two consecutive alike, not starting where the robot stands."""
    names = sorted(areas)
    route, current = [], start
    for _ in range(length):
        current = str(rng.choice([a for a in names if a != current]))
        route.append(current)
    return route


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
