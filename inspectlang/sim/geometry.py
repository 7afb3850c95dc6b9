"""Planar geometry for rigs: convex polygons, circles, overlap tests and distances."""

from __future__ import annotations

import math
from typing import Sequence

Point = tuple[float, float]
Polygon = tuple[Point, ...]


def signed_area(poly: Sequence[Point]) -> float:
    """The polygon's signed area (positive when counter-clockwise)."""
    total = 0.0
    for (x0, y0), (x1, y1) in zip(poly, (*poly[1:], poly[0])):
        total += x0 * y1 - x1 * y0
    return total / 2.0


def counter_clockwise(poly: Sequence[Point]) -> Polygon:
    """The same polygon with its vertices in counter-clockwise order."""
    pts = tuple((float(x), float(y)) for x, y in poly)
    return pts if signed_area(pts) > 0 else pts[::-1]


def is_convex(poly: Sequence[Point]) -> bool:
    """True for a convex polygon with at least three vertices and non-zero area."""
    n = len(poly)
    if n < 3 or abs(signed_area(poly)) < 1e-12:
        return False
    sign = 0.0
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
        cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
        if abs(cross) < 1e-12:
            continue
        if sign and (cross > 0) != (sign > 0):
            return False
        sign = cross
    return True


def box_polygon(x: float, y: float, theta: float, length: float, width: float) -> Polygon:
    """The corners (counter-clockwise) of a length x width box centred at (x, y), rotated by theta."""
    c, s = math.cos(theta), math.sin(theta)
    hl, hw = length / 2.0, width / 2.0
    corners = ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    return counter_clockwise([(x + c * u - s * v, y + s * u + c * v) for u, v in corners])


def edges(poly: Polygon):
    """Consecutive vertex pairs, closing the loop."""
    return zip(poly, (*poly[1:], poly[0]))


def point_segment_distance(p: Point, a: Point, b: Point) -> float:
    """Distance from ``p`` to the segment from ``a`` to ``b``."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)


def polygon_signed_distance(poly: Polygon, p: Point) -> float:
    """Distance from p to a convex counter-clockwise polygon; negative inside (depth)."""
    inside_depth = -math.inf
    for (x0, y0), (x1, y1) in edges(poly):
        ex, ey = x1 - x0, y1 - y0
        norm = math.hypot(ex, ey)
        # Outward normal of a counter-clockwise edge is (ey, -ex).
        inside_depth = max(inside_depth, ((p[0] - x0) * ey - (p[1] - y0) * ex) / norm)
    if inside_depth <= 0:
        return inside_depth
    return min(point_segment_distance(p, a, b) for a, b in edges(poly))


def _projection(poly: Polygon, axis: Point) -> tuple[float, float]:
    values = [x * axis[0] + y * axis[1] for x, y in poly]
    return min(values), max(values)


def polygon_penetration(a: Polygon, b: Polygon) -> float:
    """Depth by which two convex polygons overlap (separating axis theorem); <= 0 when apart."""
    depth = math.inf
    for poly in (a, b):
        for (x0, y0), (x1, y1) in edges(poly):
            ex, ey = x1 - x0, y1 - y0
            norm = math.hypot(ex, ey)
            axis = (ey / norm, -ex / norm)
            amin, amax = _projection(a, axis)
            bmin, bmax = _projection(b, axis)
            depth = min(depth, min(amax, bmax) - max(amin, bmin))
            if depth <= 0:
                return depth
    return depth


def circle_polygon_penetration(centre: Point, radius: float, poly: Polygon) -> float:
    """Depth by which a circle enters a convex polygon; <= 0 when apart."""
    return radius - polygon_signed_distance(poly, centre)


def circle_polygon(x: float, y: float, radius: float, sides: int = 24) -> Polygon:
    """A regular polygon circumscribing a circle (for physics and ray casting)."""
    r = radius / math.cos(math.pi / sides)
    return tuple(
        (x + r * math.cos(2 * math.pi * k / sides), y + r * math.sin(2 * math.pi * k / sides))
        for k in range(sides)
    )


def wrap_angle(a: float) -> float:
    """An angle folded into [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
