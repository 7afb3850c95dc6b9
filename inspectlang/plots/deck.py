"""Deck pictures: the rig (walls, obstacles, areas, waypoints), demonstrated paths, animations."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from inspectlang.fileio import atomic_path  # noqa: E402
from inspectlang.plots import save_png  # noqa: E402

DECK_COLOURS = {
    "floor": "#f4f1ea", "wall": "#6b6b6b", "area": "#3b6fd6", "waypoint": "#444444",
    "barrel": "#d8432b", "barrier": "#2fae4a", "crate": "#c8922f", "robot": "#f2c200",
}


def draw_deck(ax, rig, *, labels: bool = True) -> None:
    """Walls, obstacles, inspection areas and lane waypoints of a rig, x east and y north."""
    ax.add_patch(Polygon([(0, 0), (rig.width, 0), (rig.width, rig.height), (0, rig.height)],
                         closed=True, facecolor=DECK_COLOURS["floor"], edgecolor="none", zorder=0))
    for wall in rig.walls:
        ax.add_patch(Polygon(wall, closed=True, facecolor=DECK_COLOURS["wall"], edgecolor="none",
                             zorder=1))
    for area in rig.areas.values():
        ax.add_patch(Circle((area.x, area.y), area.radius, facecolor=DECK_COLOURS["area"],
                            alpha=0.25, edgecolor=DECK_COLOURS["area"], linewidth=1.5, zorder=2))
        if labels:
            ax.text(area.x, area.y, area.name, ha="center", va="center", fontsize=12,
                    fontweight="bold", color=DECK_COLOURS["area"], zorder=6)
    for name, (x, y) in rig.waypoints.items():
        ax.plot([x], [y], marker="+", color=DECK_COLOURS["waypoint"], markersize=7, zorder=3)
        if labels:
            ax.text(x + 0.15, y + 0.15, name, fontsize=7, color=DECK_COLOURS["waypoint"], zorder=6)
    for obstacle in rig.obstacles:
        colour = DECK_COLOURS.get(obstacle.cls, "#888888")
        if obstacle.shape == "circle":
            patch = Circle((obstacle.x, obstacle.y), obstacle.dims[0])
        else:
            patch = Polygon(obstacle.footprint(), closed=True)
        patch.set(facecolor=colour, edgecolor="black", linewidth=0.5, zorder=4)
        ax.add_patch(patch)
        if labels:
            ax.text(obstacle.x, obstacle.y - obstacle.radius - 0.35, obstacle.id, ha="center",
                    fontsize=6, color="black", zorder=6)
    ax.set_xlim(0, rig.width)
    ax.set_ylim(0, rig.height)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_path(ax, xy, t=None, *, cmap: str = "viridis", linewidth: float = 2.0):
    """A path, coloured by time when ``t`` is given (returns the LineCollection for a colour bar)."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 2:
        return None
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    if t is None:
        lines = LineCollection(segments, colors="#1f4fbf", linewidths=linewidth, zorder=5)
    else:
        values = np.asarray(t, dtype=float)[:-1]
        lines = LineCollection(segments, cmap=cmap, linewidths=linewidth, zorder=5)
        lines.set_array(values)
    ax.add_collection(lines)
    return lines


def draw_robot(ax, pose, *, colour: str = DECK_COLOURS["robot"]):
    """The robot's footprint at a pose, its front marked by a line to the heading."""
    from inspectlang.sim.rig import robot_polygon

    x, y, theta = pose
    body = Polygon(robot_polygon(x, y, theta), closed=True, facecolor=colour, edgecolor="black",
                   linewidth=0.8, zorder=7)
    ax.add_patch(body)
    (nose,) = ax.plot([x, x + 0.6 * math.cos(theta)], [y, y + 0.6 * math.sin(theta)],
                      color="black", linewidth=1.2, zorder=8)
    return body, nose


def _figure(rig):
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * rig.height / rig.width + 0.4))
    return fig, ax


DPI = 120  # deck pictures (rigs, demonstrations, goal-inference figures)


def _save(fig, out: str | Path) -> Path:
    """Save a deck picture (``save_png`` at :data:`DPI`)."""
    return save_png(fig, out, dpi=DPI)


def rig_picture(rig, out: str | Path) -> Path:
    """PNG of a rig alone."""
    fig, ax = _figure(rig)
    draw_deck(ax, rig)
    ax.set_title(f"rig {rig.name} ({rig.split})")
    return _save(fig, out)


def demo_picture(demo, out: str | Path, *, title: str | None = None) -> Path:
    """PNG of a demonstration: the deck and the path coloured by time, as in the paper's figures."""
    fig, ax = _figure(demo.rig)
    draw_deck(ax, demo.rig)
    lines = draw_path(ax, demo.xy, demo.t)
    if lines is not None:
        fig.colorbar(lines, ax=ax, fraction=0.046, pad=0.04, label="time (s)")
    draw_robot(ax, demo.pose[-1])
    route = " ".join(demo.truth.route)
    ax.set_title(title or f"{demo.operator} demonstration on {demo.rig.name}"
                 + (f": {route}" if route else ""), fontsize=10)
    return _save(fig, out)


def demo_animation(demo, out: str | Path, *, fps: int = 10, speed: float = 10.0,
                   progress: bool = False, dpi: int = 100) -> Path:
    """GIF of a demonstration: the robot driving, its trail coloured by time, and a title
    (operator, rig, clock) as large as a figure title.

    ``speed`` is the multiple of real time (10 = one frame per second of demonstration at
    10 fps). The deck is drawn once by matplotlib at ``dpi``; each frame adds the new trail,
    the robot and the title with PIL, so long demonstrations animate in seconds.
    """
    from PIL import Image, ImageDraw

    from inspectlang.sim.rig import robot_polygon

    dt = float(np.median(np.diff(demo.t))) if len(demo) > 1 else 0.1
    step = max(1, int(round(speed / (fps * dt))))
    frames = list(range(0, len(demo), step))
    if frames[-1] != len(demo) - 1:
        frames.append(len(demo) - 1)
    fig, ax = _figure(demo.rig)
    fig.set_dpi(dpi)
    draw_deck(ax, demo.rig)
    ax.set_title(" ", fontsize=GIF_TITLE_PT, pad=8)  # room for the title drawn on each frame
    fig.tight_layout()
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    height, width = background.shape[:2]
    box = ax.get_window_extent()
    caption = f"{demo.operator} demonstration on {demo.rig.name}   t = {{:6.1f}} s"
    font = _title_font(round(GIF_TITLE_PT * dpi / 72), caption.format(demo.t[-1]), width - box.x0)
    caption_at = (float(box.x0), float(height - box.y1 - 6))  # its left end, just above the deck

    def to_pixels(xy):
        disp = ax.transData.transform(np.asarray(xy, float).reshape(-1, 2))
        return [(float(x), float(height - y)) for x, y in disp]

    points = to_pixels(demo.xy)
    span = max(float(demo.t[-1] - demo.t[0]), 1e-9)
    colours = (plt.get_cmap("viridis")((demo.t - demo.t[0]) / span)[:, :3] * 255).astype(int)
    plt.close(fig)
    trail = Image.fromarray(background)
    pen = ImageDraw.Draw(trail)
    images, drawn = [], 0
    bar = _bar(progress, len(frames))
    for i in frames:
        for k in range(drawn, i):
            pen.line([points[k], points[k + 1]], fill=tuple(colours[k]), width=3)
        drawn = i
        frame = trail.copy()
        ink = ImageDraw.Draw(frame)
        x, y, theta = demo.pose[i]
        ink.polygon(to_pixels(robot_polygon(x, y, theta)), fill=(242, 194, 0), outline=(0, 0, 0))
        ink.line(to_pixels([(x, y), (x + 0.6 * math.cos(theta), y + 0.6 * math.sin(theta))]),
                 fill=(0, 0, 0), width=2)
        ink.text(caption_at, caption.format(demo.t[i]), fill=(0, 0, 0), font=font, anchor="ld")
        images.append(frame.convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    out = Path(out)
    with atomic_path(out) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(round(1000 / fps)), loop=0)
    return out


GIF_TITLE_PT = 13  # the animation's title, in points (a figure title's size)


def _title_font(pixels: int, text: str, room: float):
    """Matplotlib's own sans-serif font at ``pixels``, made smaller only if ``text`` would not
    fit in ``room`` pixels (PIL's built-in bitmap font is too small to read)."""
    from matplotlib import font_manager
    from PIL import ImageFont

    path = font_manager.findfont(font_manager.FontProperties(family=["sans-serif"]))
    font = ImageFont.truetype(path, pixels)
    while pixels > 10 and font.getlength(text) > room - 4:
        pixels -= 1
        font = ImageFont.truetype(path, pixels)
    return font


def _bar(progress: bool, total: int):
    if not progress:
        return None
    from inspectlang.progress import bar

    return bar(total=total, desc="frames", unit="frame", leave=False)
