"""Rigs: the deck, its walls, inspection areas, lane waypoints and obstacles, read from TOML."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from inspectlang import tomlfile
from inspectlang.errors import RigError, SimulationError
from inspectlang.sim import geometry
from inspectlang.sim.geometry import Point, Polygon

SPLITS = ("default", "train", "heldout")
# Class -> (shape, default dims): circles carry (radius,), boxes (length, width), metres.
OBSTACLE_CLASSES: dict[str, tuple[str, tuple[float, ...]]] = {
    "barrel": ("circle", (0.35,)),
    "crate": ("box", (1.0, 1.0)),
    "barrier": ("box", (3.0, 0.3)),
}
ROBOT_LENGTH = 1.0
ROBOT_WIDTH = 0.67
OVERLAP_TOLERANCE = 1e-6  # touching is allowed (a barrier against a wall), overlapping is not

_TOP_KEYS = {"name", "description", "split", "width", "height", "start", "walls", "areas",
             "waypoints", "keep_left", "obstacles"}
_TOP_REQUIRED = ("width", "height", "start", "walls", "areas")


@dataclass(frozen=True)
class Area:
    """An inspection area: a disc on the floor with a marker the operator inspects."""

    name: str
    x: float
    y: float
    radius: float = 1.0
    marker: str = "gauge"


@dataclass(frozen=True)
class Obstacle:
    """A barrel, barrier or crate: a circle (dims = (radius,)) or box (dims = (length, width))."""

    id: str
    cls: str
    x: float
    y: float
    theta: float = 0.0
    shape: str = "circle"
    dims: tuple[float, ...] = (0.35,)

    @classmethod
    def make(cls, id: str, kind: str, x: float, y: float, theta: float = 0.0,
             dims: tuple[float, ...] | None = None) -> "Obstacle":
        """An obstacle of a known class, with that class's default shape and size."""
        shape, default_dims = OBSTACLE_CLASSES[kind]
        return cls(id, kind, float(x), float(y), float(theta), shape,
                   tuple(float(d) for d in (dims or default_dims)))

    @property
    def radius(self) -> float:
        """Radius of the circle enclosing the obstacle."""
        if self.shape == "circle":
            return self.dims[0]
        return math.hypot(self.dims[0], self.dims[1]) / 2.0

    def footprint(self) -> Polygon:
        """Convex outline (circles as a circumscribed 24-gon) for physics and ray casting."""
        if self.shape == "circle":
            return geometry.circle_polygon(self.x, self.y, self.dims[0])
        return geometry.box_polygon(self.x, self.y, self.theta, *self.dims)

    def penetration(self, polygon: Polygon) -> float:
        """How deep this obstacle overlaps a convex polygon (<= 0 when apart)."""
        if self.shape == "circle":
            return geometry.circle_polygon_penetration((self.x, self.y), self.dims[0], polygon)
        return geometry.polygon_penetration(self.footprint(), polygon)

    def distance(self, points) -> np.ndarray:
        """Distance from (..., 2) points to the true outline, circle or rotated box (0 inside)."""
        offset = np.asarray(points, dtype=np.float64) - np.array([self.x, self.y])
        if self.shape == "circle":
            return np.maximum(np.linalg.norm(offset, axis=-1) - self.dims[0], 0.0)
        cos, sin = math.cos(self.theta), math.sin(self.theta)
        local = np.stack([offset[..., 0] * cos + offset[..., 1] * sin,
                          -offset[..., 0] * sin + offset[..., 1] * cos], axis=-1)
        outside = np.maximum(np.abs(local) - np.array(self.dims[:2]) / 2, 0.0)
        return np.linalg.norm(outside, axis=-1)

    def overlap(self, other: "Obstacle") -> float:
        """How deep two obstacles overlap (<= 0 when apart)."""
        if self.shape == "circle" and other.shape == "circle":
            return self.dims[0] + other.dims[0] - math.hypot(self.x - other.x, self.y - other.y)
        if other.shape == "circle":
            return other.penetration(self.footprint())
        return self.penetration(other.footprint())

    def moved(self, x: float, y: float, theta: float | None = None) -> "Obstacle":
        """A copy at (x, y), turned to ``theta`` when given (otherwise keeping its heading)."""
        return dataclasses.replace(self, x=float(x), y=float(y),
                                   theta=self.theta if theta is None else float(theta))


@dataclass(frozen=True)
class Rig:
    """A deck layout. Immutable and hashable; edit copies with dataclasses.replace or the helpers.

    ``areas`` and ``waypoints`` are dicts: treat them as read-only (the rig's hash is computed
    once, and renderings are cached by it).
    """

    name: str
    width: float
    height: float
    walls: tuple[Polygon, ...]
    areas: dict[str, Area]
    waypoints: dict[str, Point]
    obstacles: tuple[Obstacle, ...]
    start: tuple[float, float, float]
    split: str = "default"
    keep_left: dict[tuple[str, str], str] = field(default_factory=dict)
    description: str = ""
    _hash: int = field(default=0, init=False, repr=False, compare=False)

    def __post_init__(self):
        # Normalise containers so equal rigs compare and hash equal however they were built.
        set_ = functools.partial(object.__setattr__, self)
        set_("width", float(self.width))
        set_("height", float(self.height))
        set_("walls", tuple(geometry.counter_clockwise(w) for w in self.walls))
        set_("areas", dict(self.areas))
        set_("waypoints", {k: (float(v[0]), float(v[1])) for k, v in self.waypoints.items()})
        set_("obstacles", tuple(self.obstacles))
        set_("start", tuple(float(v) for v in self.start))
        set_("keep_left", {tuple(k): v for k, v in self.keep_left.items()})
        set_("_hash", hash((self.name, self.width, self.height, self.walls,
                            tuple(self.areas.items()), tuple(self.waypoints.items()),
                            self.obstacles, self.start, self.split,
                            tuple(sorted(self.keep_left.items())))))

    def __hash__(self) -> int:
        return self._hash

    # ----- loading and saving -------------------------------------------------------------

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Rig":
        """A shipped rig by name (``default``) or a rig TOML file by path."""
        path = _resolve(name_or_path)
        try:
            text = path.read_text(encoding="utf-8-sig")  # tolerate an editor's BOM
        except UnicodeDecodeError as err:
            raise RigError(f"not a rig file: not UTF-8 text (byte {err.start})", file=str(path),
                           hint="a rig is a TOML text file, like those `inspectlang rigs` "
                                "lists") from None
        except OSError as err:
            raise RigError(f"cannot read rig file ({err.strerror or err})", file=str(path),
                           hint="check the path and its permissions") from None
        return cls.from_toml(text, file=str(path), default_name=path.stem)

    @classmethod
    def from_toml(cls, text: str, file: str | None = None, default_name: str = "rig") -> "Rig":
        """Parse and validate rig TOML text; errors name the file and the key."""
        return _parse_cached(text, file, default_name)

    def to_dict(self) -> dict[str, Any]:
        """The rig as plain TOML-ready data (inverse of from_toml)."""
        data: dict[str, Any] = {"name": self.name}
        if self.description:
            data["description"] = self.description
        data.update(split=self.split, width=self.width, height=self.height,
                    start={"x": self.start[0], "y": self.start[1], "theta": self.start[2]},
                    walls=[{"points": [list(p) for p in w]} for w in self.walls],
                    areas={a.name: {"x": a.x, "y": a.y, "radius": a.radius, "marker": a.marker}
                           for a in self.areas.values()},
                    waypoints={k: list(v) for k, v in self.waypoints.items()})
        if self.keep_left:
            data["keep_left"] = {f"{a}-{b}": w for (a, b), w in self.keep_left.items()}
        if self.obstacles:
            data["obstacles"] = [_obstacle_dict(o) for o in self.obstacles]
        return data

    def to_toml(self) -> str:
        """Canonical TOML text; ``Rig.from_toml(rig.to_toml()) == rig``."""
        return tomlfile.dumps(self.to_dict())

    def validate(self, file: str | None = None) -> "Rig":
        """Raise RigError if the layout is physically inconsistent; return self."""
        _validate_layout(self, file or self.name)
        return self

    # ----- queries and counterfactual edits --------------------------------------------------

    @property
    def goal_names(self) -> tuple[str, ...]:
        """Every name a route may use: areas, then lane waypoints."""
        return (*self.areas, *self.waypoints)

    def goal_position(self, name: str) -> Point:
        """Centre of an area or position of a waypoint."""
        if name in self.areas:
            return (self.areas[name].x, self.areas[name].y)
        if name in self.waypoints:
            return self.waypoints[name]
        raise SimulationError(f"rig '{self.name}' has no area or waypoint named '{name}'",
                              hint=f"known goals: {' '.join(self.goal_names)}")

    def obstacle(self, obstacle_id: str) -> Obstacle:
        """The obstacle with this id; RigError naming the rig's obstacles when there is none."""
        for o in self.obstacles:
            if o.id == obstacle_id:
                return o
        raise RigError(f"rig '{self.name}' has no obstacle '{obstacle_id}'",
                       hint=f"obstacles: {' '.join(o.id for o in self.obstacles) or '(none)'}")

    def with_obstacle(self, obstacle: Obstacle) -> "Rig":
        """A copy with one obstacle added (or replaced, when its id exists)."""
        rest = tuple(o for o in self.obstacles if o.id != obstacle.id)
        return dataclasses.replace(self, obstacles=rest + (obstacle,))

    def fresh_obstacle_id(self, prefix: str) -> str:
        """``prefix`` + the smallest whole number >= 1 that no obstacle's id uses yet."""
        taken = {o.id for o in self.obstacles}
        return next(f"{prefix}{n}" for n in range(1, len(taken) + 2) if f"{prefix}{n}" not in taken)

    def without_obstacle(self, obstacle_id: str) -> "Rig":
        """A copy without the obstacle ``obstacle_id`` (RigError when the rig has none such)."""
        self.obstacle(obstacle_id)
        return dataclasses.replace(
            self, obstacles=tuple(o for o in self.obstacles if o.id != obstacle_id))

    def with_obstacle_moved(self, obstacle_id: str, x: float, y: float,
                            theta: float | None = None) -> "Rig":
        """A copy with obstacle ``obstacle_id`` moved to (x, y), turned to ``theta`` if given."""
        moved = self.obstacle(obstacle_id).moved(x, y, theta)
        return dataclasses.replace(
            self, obstacles=tuple(moved if o.id == obstacle_id else o for o in self.obstacles))


def robot_polygon(x: float, y: float, theta: float) -> Polygon:
    """The robot's footprint at a pose."""
    return geometry.box_polygon(x, y, theta, ROBOT_LENGTH, ROBOT_WIDTH)


def rigs_folder():
    """The shipped rigs (a Traversable inside the installed package)."""
    return resources.files("inspectlang.stdlib") / "rigs"


def list_rigs(split: str | None = None) -> list[str]:
    """Names of the shipped rigs, optionally only one split (``train``, ``heldout``, ``default``)."""
    names = sorted(p.name[:-5] for p in rigs_folder().iterdir() if p.name.endswith(".toml"))
    if split is None:
        return names
    if split not in SPLITS:
        raise RigError(f"unknown split '{split}'", hint=f"use one of {', '.join(SPLITS)}")
    return [n for n in names if Rig.load(n).split == split]


def training_rigs() -> list[str]:
    """The rigs training code may use: ``default`` and the ``train`` split (never held-out)."""
    return list_rigs("default") + list_rigs("train")


def _resolve(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    path = Path(text)
    if path.is_dir():
        raise RigError("a folder, not a rig file", file=text,
                       hint="give a shipped rig name (see `inspectlang rigs`) or a .toml path")
    if path.suffix == ".toml" or "/" in text or path.is_file():
        if not path.is_file():
            raise RigError("rig file not found", file=text,
                           hint="give a shipped rig name (see `inspectlang rigs`) or a .toml path")
        return path
    shipped = rigs_folder() / f"{text}.toml"
    if not shipped.is_file():
        raise RigError(f"no shipped rig named '{text}'", file=text,
                       hint=f"shipped rigs: {', '.join(list_rigs())}")
    return Path(str(shipped))


# ----- parsing ---------------------------------------------------------------------------


_DEFAULT_HINT = ("fix the marked key; stdlib/rigs/default.toml is a complete rig to copy from "
                 "(`inspectlang render RIG.toml -o rig.png` shows a rig that loads)")


class _Context:
    """Where the parser is: the file and its text, for messages that name both."""

    def __init__(self, file: str | None, text: str):
        self.file = file or "<rig>"
        self.locator = tomlfile.Locator(text)

    def error(self, message: str, key: str | None = None, hint: str | None = None,
              at: str | None = None) -> RigError:
        """A RigError naming ``key``; its line is that of ``at`` (default: the key itself)."""
        where = key if at is None else at
        line, _, source = self.locator.find(tomlfile.key_path(where)) if where else (None, None, None)
        if key:
            message = f"{message} (key '{key}')"
        hint = hint or _DEFAULT_HINT
        return RigError(message, file=self.file, line=line, hint=hint, source_line=source,
                        column=1 if line else None, label=key)

    def line_of(self, key: str) -> int | None:
        """The line of a dotted key path such as ``obstacles[2].x`` or ``areas.1``."""
        return self.locator.find(tomlfile.key_path(key))[0]


@functools.lru_cache(maxsize=256)
def _parse_cached(text: str, file: str | None, default_name: str) -> Rig:
    ctx = _Context(file, text)
    data = tomlfile.loads(text, lambda problem: RigError(
        f"invalid TOML: {problem.text}", file=ctx.file, line=problem.line, column=problem.column,
        source_line=problem.source_line, hint="fix the TOML syntax at the marked place (the "
                                              "shipped rigs under stdlib/rigs are examples)"))
    rig = _build(data, ctx, default_name)
    try:
        _validate_layout(rig, ctx.file)
    except RigError as err:
        raise ctx.error(err.message.rsplit(" (key ", 1)[0], err.label, err.hint) from None
    return rig


def _keys(table: Any, key: str, ctx: _Context, allowed: set[str], required: tuple[str, ...]):
    if not isinstance(table, dict):
        raise ctx.error("expected a table", key)
    for name in table:
        if name not in allowed:
            full = f"{key}.{name}" if key else name
            raise ctx.error("unknown key", full, hint=f"allowed here: {', '.join(sorted(allowed))}")
    for name in required:
        if name not in table:
            full = f"{key}.{name}" if key else name
            raise ctx.error("missing required key", full, at=key or None)


def _number(value: Any, key: str, ctx: _Context, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ctx.error("expected a finite number", key)
    if positive and value <= 0:
        raise ctx.error("expected a positive number", key)
    return float(value)


def _string(value: Any, key: str, ctx: _Context) -> str:
    if not isinstance(value, str) or not value:
        raise ctx.error("expected a non-empty string", key)
    return value


def _point(value: Any, key: str, ctx: _Context) -> Point:
    if not isinstance(value, list) or len(value) != 2:
        raise ctx.error("expected a point [x, y]", key)
    return (_number(value[0], key, ctx), _number(value[1], key, ctx))


def _build(data: dict, ctx: _Context, default_name: str) -> Rig:
    _keys(data, "", ctx, _TOP_KEYS, _TOP_REQUIRED)
    split = data.get("split", "default")
    if split not in SPLITS:
        raise ctx.error(f"unknown split '{split}'", "split", hint=f"use one of {', '.join(SPLITS)}")
    start_table = data["start"]
    _keys(start_table, "start", ctx, {"x", "y", "theta"}, ("x", "y"))
    start = tuple(_number(start_table.get(k, 0.0), f"start.{k}", ctx) for k in ("x", "y", "theta"))
    areas = _areas(data["areas"], ctx)
    waypoints = _waypoints(data.get("waypoints", {}), ctx, areas)
    return Rig(
        name=_string(data.get("name", default_name), "name", ctx),
        width=_number(data["width"], "width", ctx, positive=True),
        height=_number(data["height"], "height", ctx, positive=True),
        walls=_walls(data["walls"], ctx),
        areas=areas,
        waypoints=waypoints,
        obstacles=_obstacles(data.get("obstacles", []), ctx),
        start=start,
        split=split,
        keep_left=_keep_left(data.get("keep_left", {}), ctx, areas, waypoints),
        description=data.get("description", ""),
    )


def _walls(value: Any, ctx: _Context) -> tuple[Polygon, ...]:
    if not isinstance(value, list):
        raise ctx.error("expected an array of tables [[walls]]", "walls")
    walls = []
    for i, table in enumerate(value):
        key = f"walls[{i}]"
        _keys(table, key, ctx, {"points", "name"}, ("points",))
        points = table["points"]
        if not isinstance(points, list):
            raise ctx.error("expected an array of points", f"{key}.points")
        poly = [_point(p, f"{key}.points", ctx) for p in points]
        if not geometry.is_convex(poly):
            raise ctx.error("wall polygon must be convex with at least 3 corners", f"{key}.points",
                            hint="split a concave wall into several convex [[walls]]")
        walls.append(geometry.counter_clockwise(poly))
    return tuple(walls)


def _areas(value: Any, ctx: _Context) -> dict[str, Area]:
    if not isinstance(value, dict) or not value:
        raise ctx.error("expected at least one [areas.NAME] table", "areas")
    areas = {}
    for name, table in value.items():
        key = f"areas.{name}"
        _keys(table, key, ctx, {"x", "y", "radius", "marker"}, ("x", "y"))
        areas[name] = Area(name, _number(table["x"], f"{key}.x", ctx),
                           _number(table["y"], f"{key}.y", ctx),
                           _number(table.get("radius", 1.0), f"{key}.radius", ctx, positive=True),
                           _string(table.get("marker", "gauge"), f"{key}.marker", ctx))
    return areas


def _waypoints(value: Any, ctx: _Context, areas: Mapping[str, Area]) -> dict[str, Point]:
    if not isinstance(value, dict):
        raise ctx.error("expected a table of NAME = [x, y]", "waypoints")
    for name in value:
        if name in areas:
            raise ctx.error(f"waypoint '{name}' has the name of an area", f"waypoints.{name}")
    return {name: _point(p, f"waypoints.{name}", ctx) for name, p in value.items()}


def _keep_left(value: Any, ctx: _Context, areas, waypoints) -> dict[tuple[str, str], str]:
    if not isinstance(value, dict):
        raise ctx.error('expected a table of "A-B" = "WAYPOINT"', "keep_left")
    lanes = {}
    for leg, waypoint in value.items():
        key = f"keep_left.{leg}"
        parts = leg.split("-")
        if len(parts) != 2 or not all(p in areas for p in parts):
            raise ctx.error(f"'{leg}' is not a leg between two areas", key,
                            hint='write "FROM-TO", e.g. "1-2"')
        if waypoint not in waypoints:
            raise ctx.error(f"'{waypoint}' is not a waypoint", key)
        lanes[(parts[0], parts[1])] = waypoint
    return lanes


def _obstacles(value: Any, ctx: _Context) -> tuple[Obstacle, ...]:
    if not isinstance(value, list):
        raise ctx.error("expected an array of tables [[obstacles]]", "obstacles")
    obstacles, seen = [], set()
    for i, table in enumerate(value):
        key = f"obstacles[{i}]"
        _keys(table, key, ctx, {"id", "class", "x", "y", "theta", "radius", "length", "width"},
              ("id", "class", "x", "y"))
        ident = _string(table["id"], f"{key}.id", ctx)
        if ident in seen:
            raise ctx.error(f"duplicate obstacle id '{ident}'", f"{key}.id")
        seen.add(ident)
        kind = table["class"]
        if kind not in OBSTACLE_CLASSES:
            raise ctx.error(f"unknown obstacle class '{kind}'", f"{key}.class",
                            hint=f"use one of {', '.join(OBSTACLE_CLASSES)}")
        shape, dims = OBSTACLE_CLASSES[kind]
        if "radius" in table and ("length" in table or "width" in table):
            raise ctx.error("give either radius (circle) or length/width (box), not both",
                            f"{key}.radius")
        if "radius" in table:
            shape, dims = "circle", (_number(table["radius"], f"{key}.radius", ctx, True),)
        elif "length" in table or "width" in table:
            base = dims if shape == "box" else (2 * dims[0], 2 * dims[0])
            shape = "box"
            dims = (_number(table.get("length", base[0]), f"{key}.length", ctx, True),
                    _number(table.get("width", base[1]), f"{key}.width", ctx, True))
        obstacles.append(Obstacle(ident, kind, _number(table["x"], f"{key}.x", ctx),
                                  _number(table["y"], f"{key}.y", ctx),
                                  _number(table.get("theta", 0.0), f"{key}.theta", ctx),
                                  shape, dims))
    return tuple(obstacles)


def _obstacle_dict(o: Obstacle) -> dict[str, Any]:
    data: dict[str, Any] = {"id": o.id, "class": o.cls, "x": o.x, "y": o.y, "theta": o.theta}
    if o.shape == "circle":
        data["radius"] = o.dims[0]
    else:
        data["length"], data["width"] = o.dims
    return data


# ----- physical consistency --------------------------------------------------------------


def _inside_deck(rig: Rig, x: float, y: float, margin: float = 0.0) -> bool:
    return margin <= x <= rig.width - margin and margin <= y <= rig.height - margin


MAX_DECK_SIDE = 200.0  # metres; a 0.1 m raster of this deck is 2000 x 2000 pixels


def _validate_layout(rig: Rig, file: str) -> None:
    def fail(message: str, key: str, hint: str | None = None):
        raise RigError(f"{message} (key '{key}')", file=file, label=key,
                       hint=hint or "move it into free space on the deck, or change the deck's "
                                    "width and height")

    for side in ("width", "height"):  # sensors rasterise the deck at 0.1 m: bound the memory
        if getattr(rig, side) > MAX_DECK_SIDE:
            fail(f"the deck's {side} of {getattr(rig, side):g} m is over the "
                 f"{MAX_DECK_SIDE:g} m this simulator handles", side,
                 hint="sizes are in metres (the default deck is 20 m x 20 m)")
    for i, wall in enumerate(rig.walls):
        if not all(_inside_deck(rig, x, y) for x, y in wall):
            fail(f"wall {i} reaches outside the {rig.width:g} x {rig.height:g} m deck",
                 f"walls[{i}].points")
    for name, area in rig.areas.items():
        key = f"areas.{name}"
        if not _inside_deck(rig, area.x, area.y, area.radius):
            fail(f"area '{name}' does not fit inside the deck", key)
        for i, wall in enumerate(rig.walls):
            if geometry.circle_polygon_penetration((area.x, area.y), area.radius, wall) > OVERLAP_TOLERANCE:
                fail(f"area '{name}' overlaps wall {i}", key,
                     hint="move the area's centre into the corridor or shrink its radius")
        for o in rig.obstacles:
            if o.penetration(geometry.circle_polygon(area.x, area.y, area.radius)) > OVERLAP_TOLERANCE:
                fail(f"obstacle '{o.id}' covers area '{name}'", key)
    for name, (x, y) in rig.waypoints.items():
        key = f"waypoints.{name}"
        if not _inside_deck(rig, x, y):
            fail(f"waypoint '{name}' is outside the deck", key)
        if any(geometry.polygon_signed_distance(w, (x, y)) < 0 for w in rig.walls):
            fail(f"waypoint '{name}' is inside a wall", key)
    for i, o in enumerate(rig.obstacles):
        key = f"obstacles[{i}]"
        if not all(_inside_deck(rig, x, y) for x, y in o.footprint()):
            fail(f"obstacle '{o.id}' reaches outside the deck", key)
        for j, wall in enumerate(rig.walls):
            if o.penetration(wall) > OVERLAP_TOLERANCE:
                fail(f"obstacle '{o.id}' overlaps wall {j}", key)
        for other in rig.obstacles[:i]:
            if o.overlap(other) > OVERLAP_TOLERANCE:
                fail(f"obstacles '{other.id}' and '{o.id}' overlap", key,
                     hint="move one of them; obstacles may touch but not overlap")
    robot = robot_polygon(*rig.start)
    if not all(_inside_deck(rig, x, y) for x, y in robot) or any(
            geometry.polygon_penetration(robot, w) > OVERLAP_TOLERANCE for w in rig.walls) or any(
            o.penetration(robot) > OVERLAP_TOLERANCE for o in rig.obstacles):
        fail("the robot's start pose overlaps a wall or obstacle", "start")
