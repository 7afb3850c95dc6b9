"""Explanation pictures: the paper's five panels (heat, objects, filtered, camera, answer) and counterfactuals."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from inspectlang.plots import save_png  # noqa: E402
from inspectlang.plots.deck import DECK_COLOURS, draw_robot  # noqa: E402
from inspectlang.sim.sensors import CAMERA_FOV_DEG  # noqa: E402

AREA_COLOUR = DECK_COLOURS["area"]
PREDICTION_COLOUR = "#00c8ff"
EDITED_COLOUR = "#ff3fd0"


DPI = 110  # explanation pictures (five panels side by side)


def _save(fig, out: str | Path) -> Path:
    """Save an explanation picture (``save_png`` at :data:`DPI`)."""
    return save_png(fig, out, dpi=DPI)


def _outline(ax, rig, ident: str, *, colour: str, linewidth: float = 1.5, label: bool = True):
    """Draw one object's outline (obstacle or ``area-NAME``) and its id."""
    if ident.startswith("area-") and ident[5:] in rig.areas:
        area = rig.areas[ident[5:]]
        ax.add_patch(Circle((area.x, area.y), area.radius, fill=False, edgecolor=colour,
                            linewidth=linewidth, zorder=5))
        x, y, reach = area.x, area.y, area.radius
    else:
        obstacle = next((o for o in rig.obstacles if o.id == ident), None)
        if obstacle is None:
            return
        patch = (Circle((obstacle.x, obstacle.y), obstacle.dims[0]) if obstacle.shape == "circle"
                 else Polygon(obstacle.footprint(), closed=True))
        patch.set(fill=False, edgecolor=colour, linewidth=linewidth, zorder=5)
        ax.add_patch(patch)
        x, y, reach = obstacle.x, obstacle.y, obstacle.radius
    if label:
        ax.text(x, y + reach + 0.25, ident, ha="center", va="bottom", fontsize=7, color=colour,
                zorder=6, bbox={"facecolor": "black", "alpha": 0.5, "pad": 1, "edgecolor": "none"})


def _crop_axes(ax, frame, title: str) -> None:
    left, right, bottom, top = frame.extent
    ax.set_xlim(left, right)
    ax.set_ylim(bottom, top)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.tick_params(labelsize=7)


def _predicted(ax, pose, points, horizons, *, colour: str, label: str | None = None,
               style: str = "-") -> None:
    path = np.vstack([np.asarray(pose[:2])[None], np.asarray(points)])
    ax.plot(path[:, 0], path[:, 1], style, color=colour, linewidth=1.5, zorder=7, label=label)
    ax.scatter(points[:, 0], points[:, 1], s=22, color=colour, edgecolor="black", linewidth=0.5,
               zorder=8)
    for h, (x, y) in zip(horizons, points):
        ax.text(x + 0.12, y + 0.12, f"{h * 0.1:g}s", fontsize=6, color=colour, zorder=8)


def _class_colour(cls: str) -> str:
    return AREA_COLOUR if cls == "area" else DECK_COLOURS.get(cls, "#bbbbbb")


def _onboard_view(ax, explanation, fov_deg: float = CAMERA_FOV_DEG) -> None:
    """A schematic of the forward camera: each seen object at its bearing, nearer is taller."""
    half = fov_deg / 2
    ax.set_facecolor("#20242a")
    ax.axhline(0, color="#555555", linewidth=0.8)
    rig = explanation.rig
    for seen in sorted(explanation.seen, key=lambda s: -s.distance):
        reach = _reach(rig, seen.id)
        width = math.degrees(2 * math.atan2(reach, max(seen.distance, 1e-3)))
        height = min(1.0, 1.5 / max(seen.distance, 0.3))
        bearing = math.degrees(seen.bearing)
        ax.add_patch(Rectangle((bearing - width / 2, -height / 2), width, height,
                               facecolor=_class_colour(seen.cls), edgecolor="white", linewidth=0.5))
        ax.text(bearing, height / 2 + 0.05, f"{seen.id}\n{seen.distance:.1f} m", ha="center",
                va="bottom", fontsize=6, color="white")
    ax.set_xlim(half, -half)  # left of the robot on the left of the picture
    ax.set_ylim(-0.7, 0.9)
    ax.set_yticks([])
    ax.set_xlabel("bearing (deg, left +)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(f"(d) on-board camera ({len(explanation.seen)} seen)", fontsize=10)


def _reach(rig, ident: str) -> float:
    if ident.startswith("area-") and ident[5:] in rig.areas:
        return rig.areas[ident[5:]].radius
    obstacle = next((o for o in rig.obstacles if o.id == ident), None)
    return obstacle.radius if obstacle is not None else 0.3


def plot_explanation(explanation, out: str | Path) -> Path:
    """The paper's five-panel explanation of one prediction, as a PNG."""
    e, rig, frame = explanation, explanation.rig, explanation.frame
    fig, axes = plt.subplots(1, 5, figsize=(22, 4.8))
    extent = frame.extent
    axes[0].imshow(e.heat.heat, cmap="gray", vmin=0, vmax=1, extent=extent, interpolation="nearest")
    _crop_axes(axes[0], frame, f"(a) heat map (peak change {e.heat.peak:.2f} m)")

    axes[1].imshow(e.crop, extent=extent, interpolation="nearest")
    for obj in e.objects:
        _outline(axes[1], rig, obj.id, colour="white", linewidth=1.0)
    _crop_axes(axes[1], frame, f"(b) detected objects ({len(e.objects)})")

    axes[2].imshow(e.heat.heat, cmap="gray", vmin=0, vmax=1, extent=extent, interpolation="nearest")
    by_pixels = e.saliency == "pixels"
    # The heat map's contour is the pixels rule's threshold; under the objects rule an object's
    # heat comes from taking it out of the scene, so the contour would mislead.
    if by_pixels and e.heat.heat.min() < e.threshold <= e.heat.heat.max():
        axes[2].contour(*frame.centres(), e.heat.heat, levels=[e.threshold], colors="#ffcc00",
                        linewidths=0.8)
    for obj in e.salient:
        _outline(axes[2], rig, obj.id, colour="#ff5533", linewidth=1.8)
    rule = (f"heat ≥ {e.threshold:g}" if by_pixels
            else f"removal moves it ≥ {e.threshold:g} of the most")
    _crop_axes(axes[2], frame, f"(c) filtered: {rule} ({len(e.salient)})")

    _onboard_view(axes[3], e)

    axes[4].imshow(e.crop * 0.55, extent=extent, interpolation="nearest")
    for obj in e.explained:
        _outline(axes[4], rig, obj.id, colour="#ff5533", linewidth=2.2)
    _predicted(axes[4], e.pose, e.predicted, e.horizons, colour=PREDICTION_COLOUR)
    draw_robot(axes[4], e.pose)
    _crop_axes(axes[4], frame, "(e) explanation")
    axes[4].text(0.02, 0.02, _explained_text(e), transform=axes[4].transAxes, fontsize=7,
                 color="white", va="bottom",
                 bbox={"facecolor": "black", "alpha": 0.6, "pad": 2, "edgecolor": "none"})
    when = "" if e.time is None else f"t = {e.time:.1f} s, "
    move = "" if e.transition is None else f"controller {e.transition[0]} -> {e.transition[1]}"
    fig.suptitle(f"What made the robot do that? {when}{move}", fontsize=11)
    return _save(fig, out)


def _explained_text(explanation) -> str:
    if not explanation.explained:
        return "no salient object in view"
    return "\n".join(f"{o.id} ({o.cls}): heat {o.heat:.2f}, {o.distance:.1f} m, "
                     f"{math.degrees(o.bearing):+.0f}°" for o in explanation.explained)


def plot_counterfactual(cf, out: str | Path) -> Path:
    """The scene as it was and as edited, each with its predicted path, and their divergence."""
    # constrained layout spaces the panels by their labels, so the bar chart's axis label
    # (wider as its tick labels get longer) never runs into the edited scene
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.8), gridspec_kw={"width_ratios": [1, 1, 0.8]},
                             layout="constrained")
    frame = cf.frame
    axes[0].imshow(cf.original_crop, extent=frame.extent, interpolation="nearest")
    _predicted(axes[0], cf.pose, cf.original, cf.horizons, colour=PREDICTION_COLOUR, label="original")
    draw_robot(axes[0], cf.pose)
    _crop_axes(axes[0], frame, "original scene")

    axes[1].imshow(cf.edited_crop, extent=frame.extent, interpolation="nearest")
    _predicted(axes[1], cf.pose, cf.original, cf.horizons, colour=PREDICTION_COLOUR,
               label="original", style="--")
    _predicted(axes[1], cf.pose, cf.edited, cf.horizons, colour=EDITED_COLOUR, label="edited")
    for edit in cf.edits:
        ident = getattr(edit, "id", None)
        if ident is not None and any(o.id == ident for o in cf.edited_rig.obstacles):
            _outline(axes[1], cf.edited_rig, ident, colour=EDITED_COLOUR)
    added = {o.id for o in cf.edited_rig.obstacles} - {o.id for o in cf.rig.obstacles}
    for ident in sorted(added):
        _outline(axes[1], cf.edited_rig, ident, colour=EDITED_COLOUR)
    draw_robot(axes[1], cf.pose)
    axes[1].legend(loc="upper right", fontsize=7)
    _crop_axes(axes[1], frame, "edited: " + "; ".join(e.describe() for e in cf.edits))

    seconds = np.asarray(cf.horizons) * 0.1
    axes[2].bar(seconds, cf.divergence, width=0.6, color=EDITED_COLOUR)
    for s, d in zip(seconds, cf.divergence):
        axes[2].text(s, d, f"{d:.2f}", ha="center", va="bottom", fontsize=7)
    axes[2].set_xlabel("horizon (s)")
    axes[2].set_ylabel("divergence (m)")
    axes[2].set_title("predicted positions apart", fontsize=10)
    if not cf.changed_pixels:
        axes[2].text(0.5, 0.5, "the edit lies outside\nthe robot's view", ha="center",
                     transform=axes[2].transAxes, fontsize=9)
    fig.suptitle("Counterfactual: what if the scene were different?", fontsize=11)
    return _save(fig, out)
