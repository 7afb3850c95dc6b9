"""Objects in a crop: where a north-up crop lies on the deck, the robot's own pixels, and
every obstacle (and inspection area) with its heat, where it is from the robot and whether
the on-board camera sees it. Those whose heat reaches the threshold are salient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


# ----- the crop in world coordinates ----------------------------------------------------------


@dataclass(frozen=True)
class CropFrame:
    """Where a north-up crop lies on the deck: pixel (i, j) has its centre at ``centres()``."""

    left: float
    top: float
    size: int
    resolution: float

    @classmethod
    def of(cls, rig, pose, size: int, resolution: float) -> "CropFrame":
        """The frame of the ``size`` px crop at ``resolution`` m/px centred on ``pose``."""
        from inspectlang.sim.sensors import crop_corner

        return cls(*crop_corner(rig.height, pose, size, resolution), size, resolution)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) metres, as matplotlib's imshow takes it."""
        span = self.size * self.resolution
        return (self.left, self.left + span, self.top - span, self.top)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and y of every pixel centre, each (size, size)."""
        offsets = (np.arange(self.size) + 0.5) * self.resolution
        return np.meshgrid(self.left + offsets, self.top - offsets)


def _convex_mask(polygon, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pixels whose centres lie inside a convex counter-clockwise polygon."""
    mask = np.ones(X.shape, bool)
    for (x0, y0), (x1, y1) in zip(polygon, (*polygon[1:], polygon[0])):
        mask &= (x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0) >= 0
    return mask


def robot_mask(frame: CropFrame, pose) -> np.ndarray:
    """(size, size) bool: the crop pixels the robot's body is drawn on."""
    from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH

    X, Y = frame.centres()
    dx, dy = X - float(pose[0]), Y - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    return (np.abs(c * dx + s * dy) <= ROBOT_LENGTH / 2) & (np.abs(-s * dx + c * dy) <= ROBOT_WIDTH / 2)


# ----- salient objects ------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneObject:
    """An object in the crop: its heat (max over its footprint), where it is from the robot
    (``distance`` m to its centre, ``bearing`` rad, left positive), and whether the on-board
    camera sees it."""

    id: str
    cls: str
    x: float
    y: float
    heat: float
    distance: float
    bearing: float
    seen: bool
    pixels: int  # footprint pixels inside the crop
    # Metres the prediction moves with the object taken out of the scene (the "objects" rule;
    # None when the heat was read off the occlusion heat map).
    change: float | None = None

    def to_json(self) -> dict:
        """The object as explanation.json lists it (rounded, the bearing also in degrees)."""
        record = {"id": self.id, "class": self.cls, "heat": round(self.heat, 4),
                  "distance": round(self.distance, 3), "bearing": round(self.bearing, 4),
                  "bearing_deg": round(math.degrees(self.bearing), 1), "seen": self.seen,
                  "x": round(self.x, 3), "y": round(self.y, 3)}
        if self.change is not None:
            record["change_m"] = round(self.change, 4)
        return record


def _footprints(rig, X: np.ndarray, Y: np.ndarray, areas: bool):
    """(id, class, x, y, mask) of every obstacle (and area) with a pixel in the crop."""
    for obstacle in rig.obstacles:
        if obstacle.shape == "circle":
            mask = (X - obstacle.x) ** 2 + (Y - obstacle.y) ** 2 <= obstacle.dims[0] ** 2
        else:
            mask = _convex_mask(obstacle.footprint(), X, Y)
        yield obstacle.id, obstacle.cls, obstacle.x, obstacle.y, mask
    if areas:
        for area in rig.areas.values():
            mask = (X - area.x) ** 2 + (Y - area.y) ** 2 <= area.radius ** 2
            yield f"area-{area.name}", "area", area.x, area.y, mask


def detect_objects(rig, pose, heat: np.ndarray, frame: CropFrame, seen_ids, *,
                   areas: bool = True) -> tuple[SceneObject, ...]:
    """Every object with part of its footprint in the crop, hottest first."""
    X, Y = frame.centres()
    x, y, theta = (float(v) for v in pose[:3])
    found = []
    for ident, cls, ox, oy, mask in _footprints(rig, X, Y, areas):
        pixels = int(mask.sum())
        if pixels == 0:
            continue
        bearing = math.remainder(math.atan2(oy - y, ox - x) - theta, math.tau)
        found.append(SceneObject(ident, cls, float(ox), float(oy), float(heat[mask].max()),
                                 math.hypot(ox - x, oy - y), bearing, ident in seen_ids, pixels))
    return hottest_first(found)


def hottest_first(objects) -> tuple[SceneObject, ...]:
    """Objects ordered by heat, the nearest first among equals (then by id, so it is stable)."""
    return tuple(sorted(objects, key=lambda o: (-o.heat, o.distance, o.id)))

