"""Sensors rendered on demand from rig + pose: class-coloured top view, robot crop, on-board camera,
and the obstacles in the robot's way (simulator truth, what explanations are measured against).

Image convention: ``image[row, col]`` with row 0 at the north edge (y = height) and column 0 at
the west edge (x = 0); pixel (r, c) covers x in [c*res, (c+1)*res), y in
(height-(r+1)*res, height-r*res]. Images are float32 RGB in [0, 1], shape (H, W, 3).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from inspectlang.errors import SimulationError
from inspectlang.sim.geometry import box_polygon, wrap_angle
from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH, Rig

CLASS_COLOURS: dict[str, tuple[float, float, float]] = {
    "floor": (0.0, 0.0, 0.0),
    "wall": (0.5, 0.5, 0.5),
    "area": (0.15, 0.3, 0.8),
    "marker": (1.0, 1.0, 1.0),
    "barrel": (0.9, 0.2, 0.1),
    "barrier": (0.1, 0.8, 0.2),
    "crate": (0.85, 0.6, 0.2),
    "robot": (1.0, 0.9, 0.0),
    "robot_front": (1.0, 0.45, 0.0),
}
MARKER_RADIUS = 0.3  # m: the white marker at the centre of each area
ROBOT_FRONT = 0.25  # m of the robot's front painted in its own colour, so crops show heading
_MARGIN = 160  # px of wall colour padded around the deck for crops near the edge
# The on-board camera's field of view: the one definition (explanations, fault explanations and
# their pictures read it here). CAMERA holds it as ``onboard``'s keyword arguments.
CAMERA_FOV_DEG = 90.0  # degrees, centred on the robot's heading
CAMERA_RANGE_M = 8.0  # m: objects further away are not seen
CAMERA = MappingProxyType({"fov_deg": CAMERA_FOV_DEG, "range_m": CAMERA_RANGE_M})
# What lies in the robot's way (``obstacles_ahead``, the explanations' ground truth).
AHEAD_REACH = 3.0  # m ahead of the robot's centre that counts as "in its path"
AHEAD_CLEARANCE = 0.5  # m either side of the robot's body


@dataclass(frozen=True, eq=False)
class TopView:
    """A rendered deck: the image, its resolution, and a padded copy for cropping."""

    image: np.ndarray  # (H, W, 3) float32, read-only
    resolution: float
    height_m: float
    padded: np.ndarray  # image with _MARGIN px of wall colour on every side

    def to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the pixel containing a world point."""
        return (int(math.floor((self.height_m - y) / self.resolution)),
                int(math.floor(x / self.resolution)))


@dataclass(frozen=True)
class Seen:
    """One object the on-board camera sees: bearing (rad, left positive) and distance (m) of its centre."""

    id: str
    cls: str
    bearing: float
    distance: float


def render_top_view(rig: Rig, resolution: float = 0.1) -> np.ndarray:
    """The class-coloured raster of the whole deck (read-only; copy to edit)."""
    return top_view(rig, resolution).image


@functools.lru_cache(maxsize=32)
def top_view(rig: Rig, resolution: float = 0.1) -> TopView:
    """Render once per rig value and resolution; edited copies of a rig render afresh."""
    if not resolution > 0:
        raise SimulationError(f"resolution must be positive, not {resolution}")
    rows, cols = math.ceil(rig.height / resolution - 1e-9), math.ceil(rig.width / resolution - 1e-9)
    xs = (np.arange(cols) + 0.5) * resolution
    ys = rig.height - (np.arange(rows) + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)
    image = np.zeros((rows, cols, 3), np.float32)
    image[:] = CLASS_COLOURS["floor"]
    for area in rig.areas.values():
        d2 = (X - area.x) ** 2 + (Y - area.y) ** 2
        image[d2 <= area.radius ** 2] = CLASS_COLOURS["area"]
        image[d2 <= MARKER_RADIUS ** 2] = CLASS_COLOURS["marker"]
    for obstacle in rig.obstacles:
        if obstacle.shape == "circle":
            mask = (X - obstacle.x) ** 2 + (Y - obstacle.y) ** 2 <= obstacle.dims[0] ** 2
        else:
            mask = _polygon_mask(obstacle.footprint(), X, Y)
        image[mask] = CLASS_COLOURS[obstacle.cls]
    for wall in rig.walls:
        image[_polygon_mask(wall, X, Y)] = CLASS_COLOURS["wall"]
    padded = np.empty((rows + 2 * _MARGIN, cols + 2 * _MARGIN, 3), np.float32)
    padded[:] = CLASS_COLOURS["wall"]
    padded[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols] = image
    image = padded[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols]
    image.flags.writeable = False
    padded.flags.writeable = False
    return _remember(TopView(image, float(resolution), rig.height, padded))


_VIEWS_BY_IMAGE: dict[int, TopView] = {}


def _remember(view: TopView) -> TopView:
    # Lets crop() take the bare array render_top_view returned without re-padding it.
    if len(_VIEWS_BY_IMAGE) >= 64:
        _VIEWS_BY_IMAGE.pop(next(iter(_VIEWS_BY_IMAGE)))
    _VIEWS_BY_IMAGE[id(view.image)] = view
    return view


def as_top_view(source: "Rig | TopView | np.ndarray", resolution: float = 0.1) -> TopView:
    """A TopView from a rig, a TopView, or an (H, W, 3) image such as an edited top view.

    A bare image is taken to cover the deck from its north-west corner at ``resolution``;
    read-only images are remembered, writable ones are padded afresh on each call (so
    in-place edits are always seen).
    """
    if isinstance(source, TopView):
        return source
    if isinstance(source, Rig):
        return top_view(source, resolution)
    image = np.asarray(source)
    known = _VIEWS_BY_IMAGE.get(id(image))
    if known is not None and known.image is image:
        return known
    if image.ndim != 3 or image.shape[2] != 3:
        raise SimulationError(f"a top view must be an (H, W, 3) image, not shape {image.shape}")
    rows, cols = image.shape[:2]
    padded = np.empty((rows + 2 * _MARGIN, cols + 2 * _MARGIN, 3), np.float32)
    padded[:] = CLASS_COLOURS["wall"]
    padded[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols] = image
    view = TopView(image, float(resolution), rows * float(resolution), padded)
    return _remember(view) if not image.flags.writeable else view


@dataclass(frozen=True, eq=False)
class OccupancyView:
    """What is solid on a deck (walls and obstacles), rasterised at ``resolution`` and padded
    with ``_MARGIN`` solid pixels on every side, in ``TopView``'s pixel convention: a bool image
    (``occupancy_view``) or the solid share of each pixel's neighbourhood (``coverage_view``)."""

    padded: np.ndarray  # (H + 2 * _MARGIN, W + 2 * _MARGIN), bool or uint8 0..255, read-only
    resolution: float
    height_m: float


@functools.lru_cache(maxsize=64)
def occupancy_view(rig: Rig, resolution: float) -> OccupancyView:
    """The solid pixels of ``rig`` at ``resolution`` (cached per rig value and resolution): what
    ``control.controllers._occupied(top_view(rig, resolution).padded)`` holds, drawn from the
    geometry inside each shape's bounding box, so a fine raster costs milliseconds."""
    if not resolution > 0:
        raise SimulationError(f"resolution must be positive, not {resolution}")
    rows, cols = math.ceil(rig.height / resolution - 1e-9), math.ceil(rig.width / resolution - 1e-9)
    padded = np.ones((rows + 2 * _MARGIN, cols + 2 * _MARGIN), bool)
    deck = padded[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols]
    deck[:] = False
    for obstacle in rig.obstacles:
        if obstacle.shape == "circle":
            _paint_circle(deck, obstacle.x, obstacle.y, obstacle.dims[0], rig.height, resolution)
        else:
            _paint_polygon(deck, obstacle.footprint(), rig.height, resolution)
    for wall in rig.walls:
        _paint_polygon(deck, wall, rig.height, resolution)
    padded.flags.writeable = False
    return OccupancyView(padded, float(resolution), float(rig.height))


@functools.lru_cache(maxsize=64)
def coverage_view(rig: Rig, resolution: float, samples: int) -> OccupancyView:
    """For every pixel of a raster ``samples`` times finer than ``resolution``, the share of the
    square of side ``resolution`` centred on it that is solid, as uint8 0..255 (the square is
    ``samples`` x ``samples`` of ``occupancy_view``'s pixels; ``samples`` odd, so it is centred).
    A crop read from it at ``resolution`` shows where an edge lies to a fraction of a pixel."""
    if not 1 <= samples <= 9 or samples % 2 == 0:
        raise SimulationError(f"samples must be an odd number from 1 to 9, not {samples}")
    fine = occupancy_view(rig, resolution / samples)
    half = samples // 2
    solid = np.pad(fine.padded, half, mode="edge").view(np.uint8)
    rows, cols = fine.padded.shape
    # A box sum as two running sums of shifted slices (at most 9 x 9 = 81 points: uint8 holds it).
    across = sum(solid[:, k:k + cols] for k in range(samples))
    box = sum(across[k:k + rows] for k in range(samples))
    points = samples * samples
    share = ((box.astype(np.uint16) * 255 + points // 2) // points).astype(np.uint8)
    share.flags.writeable = False
    return OccupancyView(share, fine.resolution, fine.height_m)


def _paint_circle(deck: np.ndarray, x: float, y: float, r: float, height_m: float, resolution: float) -> None:
    """Mark the pixels whose centres lie in the circle (x, y, r)."""
    window = _window(deck, (x - r, x + r), (y - r, y + r), height_m, resolution)
    if window is not None:
        (r0, r1, c0, c1), X, Y = window
        deck[r0:r1, c0:c1] |= (X - x) ** 2 + (Y - y) ** 2 <= r ** 2


def _paint_polygon(deck: np.ndarray, polygon, height_m: float, resolution: float) -> None:
    """Mark the pixels whose centres lie in a convex counter-clockwise polygon."""
    points = np.asarray(polygon, float)
    window = _window(deck, (points[:, 0].min(), points[:, 0].max()),
                     (points[:, 1].min(), points[:, 1].max()), height_m, resolution)
    if window is not None:
        (r0, r1, c0, c1), X, Y = window
        deck[r0:r1, c0:c1] |= _polygon_mask(polygon, X, Y)


def _window(deck: np.ndarray, xs, ys, height_m: float, resolution: float):
    """The pixel rows and columns of ``deck`` that a box x in ``xs``, y in ``ys`` may cover, and
    their centres' world coordinates X, Y; None when the box misses the deck."""
    rows, cols = deck.shape
    c0, c1 = max(0, math.floor(xs[0] / resolution)), min(cols, math.ceil(xs[1] / resolution) + 1)
    r0 = max(0, math.floor((height_m - ys[1]) / resolution))
    r1 = min(rows, math.ceil((height_m - ys[0]) / resolution) + 1)
    if c0 >= c1 or r0 >= r1:
        return None
    X, Y = np.meshgrid((np.arange(c0, c1) + 0.5) * resolution,
                       height_m - (np.arange(r0, r1) + 0.5) * resolution)
    return (r0, r1, c0, c1), X, Y


def _polygon_mask(poly, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pixels whose centres lie inside a convex counter-clockwise polygon."""
    mask = np.ones(X.shape, bool)
    for (x0, y0), (x1, y1) in zip(poly, (*poly[1:], poly[0])):
        mask &= (x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0) >= 0
    return mask


def crop_corner(height_m: float, pose, size: int, resolution: float) -> tuple[float, float]:
    """World (x, y) of the north-west corner of the north-up crop ``crop`` cuts at ``pose`` on
    a deck ``height_m`` tall: pixel (i, j) covers x from left + j*res, y down from top - i*res.
    The same pixel arithmetic as ``crop``: the robot's pixel sits at (size//2, size//2)."""
    row = math.floor((height_m - float(pose[1])) / resolution)
    col = math.floor(float(pose[0]) / resolution)
    half = size // 2
    return (col - half) * resolution, height_m - (row - half) * resolution


def crop(rig_or_view: "Rig | TopView | np.ndarray", pose, size: int = 100, *, aligned: bool = False,
         draw_robot: bool = True, resolution: float = 0.1) -> np.ndarray:
    """The size x size crop of the top view centred on the robot, float32 (size, size, 3).

    ``rig_or_view`` is a rig, a TopView, or a top-view image (see :func:`as_top_view`).

    The robot stands at pixel (size // 2, size // 2). ``aligned=False`` keeps north up (a plain
    slice); ``aligned=True`` rotates the crop so the robot faces up (row 0). ``draw_robot``
    paints the robot, its front in ``robot_front`` colour.
    """
    view = as_top_view(rig_or_view, resolution)
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    if aligned:
        out = _aligned_crop(view, x, y, theta, size)
        if draw_robot:
            body, front = _aligned_robot_mask(size, view.resolution)
            out[body] = CLASS_COLOURS["robot"]
            out[front] = CLASS_COLOURS["robot_front"]
        return out
    row, col = view.to_pixel(x, y)
    half = size // 2
    r0, c0 = row - half + _MARGIN, col - half + _MARGIN
    if r0 < 0 or c0 < 0 or r0 + size > view.padded.shape[0] or c0 + size > view.padded.shape[1]:
        raise SimulationError(f"pose ({x:.2f}, {y:.2f}) is too far outside the deck to crop")
    out = view.padded[r0:r0 + size, c0:c0 + size].copy()
    if draw_robot:
        _paint_robot(out, view, x, y, theta, row, col, half)
    return out


def _paint_robot(out, view: TopView, x, y, theta, row, col, half) -> None:
    reach = int(math.ceil(math.hypot(ROBOT_LENGTH, ROBOT_WIDTH) / 2 / view.resolution)) + 1
    lo, hi = max(0, half - reach), min(out.shape[0], half + reach + 1)
    offsets = np.arange(lo, hi) - half
    px = (col + offsets + 0.5) * view.resolution - x  # pixel centres relative to the robot
    py = view.height_m - (row + offsets + 0.5) * view.resolution - y
    DX, DY = np.meshgrid(px, py)
    c, s = math.cos(theta), math.sin(theta)
    forward, left = c * DX + s * DY, -s * DX + c * DY
    body = (np.abs(forward) <= ROBOT_LENGTH / 2) & (np.abs(left) <= ROBOT_WIDTH / 2)
    window = out[lo:hi, lo:hi]
    window[body] = CLASS_COLOURS["robot"]
    window[body & (forward >= ROBOT_LENGTH / 2 - ROBOT_FRONT)] = CLASS_COLOURS["robot_front"]


@functools.lru_cache(maxsize=8)
def _crop_grid(size: int, resolution: float, shift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Metres ahead and to the left of the robot for each pixel of an aligned crop (flat) whose
    centre lies ``shift`` metres ahead of the robot."""
    half = size // 2
    idx = np.arange(size)
    ahead = (half - idx)[:, None] * resolution * np.ones((1, size)) + shift
    left = np.ones((size, 1)) * (half - idx)[None, :] * resolution
    return ahead.ravel(), left.ravel()


@functools.lru_cache(maxsize=8)
def _pixel_grid(size: int, resolution: float, view_resolution: float | None = None,
                shift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The aligned crop's offsets in pixels of a view at ``view_resolution`` (default: the
    crop's), float32 (the gather below runs in float32)."""
    ahead, left = _crop_grid(size, resolution, shift)
    per = view_resolution or resolution
    return (ahead / per).astype(np.float32), (left / per).astype(np.float32)


def _aligned_crop(view: TopView, x, y, theta, size) -> np.ndarray:
    flat = aligned_index(view, x, y, theta, size)
    return view.padded.reshape(-1, 3).take(flat, axis=0).reshape(size, size, 3)


def aligned_index(view: TopView, x, y, theta, size, resolution: float | None = None,
                  shift: float = 0.0) -> np.ndarray:
    """Flat indices into ``view.padded``'s pixels of the heading-up crop at (x, y, theta), row
    by row: what ``crop(aligned=True)`` gathers, for other per-pixel layers of the same view.
    ``resolution`` is the crop's metres per pixel (default: the view's; a finer view is read at
    each crop pixel's centre). ``shift`` puts the crop's centre that many metres ahead of the
    robot (a crop that sees further ahead than behind)."""
    crop_resolution = resolution or view.resolution
    ahead, left = _pixel_grid(size, crop_resolution, view.resolution, float(shift))
    c, s = np.float32(math.cos(theta)), np.float32(math.sin(theta))
    # Pixel coordinates in the padded image (+0.5 cancels: floor of the continuous position).
    col = (c * ahead - s * left) + np.float32(x / view.resolution + _MARGIN)
    row = np.float32((view.height_m - y) / view.resolution + _MARGIN) - (s * ahead + c * left)
    rows_p, cols_p = view.padded.shape[:2]
    if (size * crop_resolution * 0.72 + abs(shift)) / view.resolution + 2 > _MARGIN:  # past the padding
        np.clip(row, 0, rows_p - 1, out=row)
        np.clip(col, 0, cols_p - 1, out=col)
    return row.astype(np.intp) * cols_p + col.astype(np.intp)


@functools.lru_cache(maxsize=8)
def _aligned_robot_mask(size: int, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    ahead, left = _crop_grid(size, resolution)
    ahead, left = ahead.reshape(size, size), left.reshape(size, size)
    body = (np.abs(ahead) <= ROBOT_LENGTH / 2) & (np.abs(left) <= ROBOT_WIDTH / 2)
    return body, body & (ahead >= ROBOT_LENGTH / 2 - ROBOT_FRONT)


# ----- on-board camera ---------------------------------------------------------------------


@functools.lru_cache(maxsize=32)
def _occluders(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every wall and obstacle edge as segments (start, direction) and its owner (-1 for walls)."""
    starts, ends, owners = [], [], []
    outlines = [(-1, w) for w in rig.walls] + [(i, o.footprint()) for i, o in enumerate(rig.obstacles)]
    for owner, poly in outlines:
        for a, b in zip(poly, (*poly[1:], poly[0])):
            starts.append(a)
            ends.append(b)
            owners.append(owner)
    starts_arr = np.asarray(starts, float).reshape(-1, 2)
    return starts_arr, np.asarray(ends, float).reshape(-1, 2) - starts_arr, np.asarray(owners, int)


def _first_hits(origin: np.ndarray, directions: np.ndarray, rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """Distance to and owner of the first occluder along each ray (inf / -2 where none)."""
    starts, edges, owners = _occluders(rig)
    if len(starts) == 0:
        return np.full(len(directions), np.inf), np.full(len(directions), -2)
    rel = starts - origin  # (S, 2)
    dx, dy = directions[:, 0:1], directions[:, 1:2]  # (R, 1)
    ex, ey = edges[:, 0], edges[:, 1]  # (S,)
    denom = dx * ey - dy * ex  # (R, S)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[:, 0] * ey - rel[:, 1] * ex) / denom
        u = (rel[:, 0] * dy - rel[:, 1] * dx) / denom
    valid = (np.abs(denom) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    t = np.where(valid, t, np.inf)
    nearest = np.argmin(t, axis=1)
    distance = t[np.arange(len(directions)), nearest]
    return distance, np.where(np.isfinite(distance), owners[nearest], -2)


def onboard(rig: Rig, pose, fov_deg: float = CAMERA_FOV_DEG, range_m: float = CAMERA_RANGE_M,
            rays: int = 181, include_areas: bool = True) -> list[Seen]:
    """Objects the forward camera sees, nearest first.

    A fan of ``rays`` rays across the field of view stops at the first wall or obstacle edge;
    an obstacle is seen when some ray hits it first within ``range_m``. Area markers are flat:
    seen (id ``area-NAME``, class ``area``) when their centre is in view and unoccluded.
    """
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    origin = np.array([x, y])
    half = math.radians(fov_deg) / 2
    angles = theta + np.linspace(-half, half, rays)
    distance, owner = _first_hits(origin, np.stack([np.cos(angles), np.sin(angles)], 1), rig)
    hit = np.unique(owner[(owner >= 0) & (distance <= range_m)])
    seen = [_seen(o.id, o.cls, o.x - x, o.y - y, theta)
            for o in (rig.obstacles[i] for i in hit)]
    if include_areas and rig.areas:
        seen += _visible_areas(rig, origin, theta, half, range_m)
    return sorted(seen, key=lambda s: (s.distance, s.id))


def _visible_areas(rig: Rig, origin, theta, half, range_m) -> list[Seen]:
    names = list(rig.areas)
    centres = np.array([(rig.areas[n].x, rig.areas[n].y) for n in names]) - origin
    dist = np.hypot(centres[:, 0], centres[:, 1])
    bearing = np.angle(np.exp(1j * (np.arctan2(centres[:, 1], centres[:, 0]) - theta)))
    candidates = (dist <= range_m) & (np.abs(bearing) <= half) & (dist > 1e-9)
    if not candidates.any():
        return []
    directions = centres[candidates] / dist[candidates, None]
    blocked, _ = _first_hits(origin, directions, rig)
    visible = np.flatnonzero(candidates)[blocked >= dist[candidates]]
    return [Seen(f"area-{names[i]}", "area", float(bearing[i]), float(dist[i])) for i in visible]


def _seen(ident: str, cls: str, dx: float, dy: float, theta: float) -> Seen:
    return Seen(ident, cls, wrap_angle(math.atan2(dy, dx) - theta), math.hypot(dx, dy))


def obstacles_ahead(rig, pose, *, reach: float = AHEAD_REACH, clearance: float = AHEAD_CLEARANCE,
                    visible_only: bool = True) -> tuple[str, ...]:
    """Ids of obstacles in the corridor the robot faces: up to ``reach`` m ahead, the robot's
    width plus ``clearance`` either side; with ``visible_only``, those the camera also sees
    (one behind a wall is not in the robot's path). Nearest first. Simulator truth."""
    x, y, theta = (float(v) for v in pose[:3])
    centre = (x + math.cos(theta) * reach / 2, y + math.sin(theta) * reach / 2)
    corridor = box_polygon(*centre, theta, reach, ROBOT_WIDTH + 2 * clearance)
    inside = [o for o in rig.obstacles if o.penetration(corridor) > 0]
    if visible_only and inside:
        seen = {s.id for s in onboard(rig, pose, include_areas=False, **CAMERA)}
        inside = [o for o in inside if o.id in seen]
    return tuple(o.id for o in sorted(inside, key=lambda o: (math.hypot(o.x - x, o.y - y), o.id)))
