"""The library's transition graph on the deck, with a program's moves overlaid (main, conditional, violation)."""

from __future__ import annotations

import sys
from pathlib import Path

from inspectlang.library import ORIGIN

LIBRARY_EDGE = "#9a9a9a"
MAIN = "#2ca02c"
CONDITIONAL = "#f2c200"
VIOLATION = "#d62728"
VISITING = "#d62728"
TRANSIT = "#f2c200"


def _load_rig(library):
    """The library's rig when it names one that loads, else None (the picture then shows goals only)."""
    if library.rig is None:
        return None
    try:
        from inspectlang.errors import InspectError
        from inspectlang.sim.rig import Rig
    except ImportError:
        return None
    candidates = [library.rig]
    if library.root is not None and (library.root / library.rig).is_file():
        candidates.insert(0, str(library.root / library.rig))
    for candidate in candidates:
        try:
            return Rig.load(candidate)
        except InspectError:
            continue
    print(f"inspectlang graph: rig {library.rig!r} did not load; drawing the goals only", file=sys.stderr)
    return None


def _positions(library, rig) -> dict[str, tuple[float, float]]:
    positions = {name: (goal.x, goal.y) for name, goal in library.goals.items()}
    if ORIGIN not in positions:
        if rig is not None:
            positions[ORIGIN] = (float(rig.start[0]), float(rig.start[1]))
        elif positions:
            xs, ys = zip(*positions.values())
            positions[ORIGIN] = (min(xs) - 1.5, min(ys) - 1.5)
        else:
            positions[ORIGIN] = (0.0, 0.0)
    return positions


def _arrow(ax, start, end, color, width, style="-", zorder=3, rad=0.15):
    from matplotlib.patches import FancyArrowPatch

    if abs(start[0] - end[0]) + abs(start[1] - end[1]) < 0.1:
        return  # the robot starts on that goal: nothing to draw

    ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=12 + 2 * width,
                                 color=color, linewidth=width, linestyle=style, zorder=zorder,
                                 shrinkA=9, shrinkB=9, connectionstyle=f"arc3,rad={rad}"))


DPI = 110
MOVE_STYLES = {"main": (MAIN, 2.8, "-", "main sequence (dry run)"),
               "conditional": (CONDITIONAL, 2.4, "-", "only under a condition"),
               "violation": (VIOLATION, 2.4, "--", "no controller seen (checker error)")}


def plot_transition_graph(library, path, moves: dict[tuple[str, str], str] | None = None, *,
                          name: str | None = None, title: str | None = None) -> Path:
    """Draw ``library``'s goals and controllers to a PNG (SVG, PDF), with a program's ``moves``
    overlaid when given: what ``inspectlang.checker.classify_moves(program, library)`` returns
    (each move a->b -> "main", "conditional" or "violation"). ``name`` (the program's file)
    goes into the default title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from inspectlang.plots import save_png

    rig = _load_rig(library)
    positions = _positions(library, rig)
    fig, ax = plt.subplots(figsize=(7, 7))
    _draw_ground(ax, rig, positions)
    for a, b in library.transitions:
        if a != b:
            _arrow(ax, positions[a], positions[b], LIBRARY_EDGE, 1.0, zorder=2)
    handles = [Line2D([], [], color=LIBRARY_EDGE, lw=1.0, label="controller seen in a demonstration")]
    if moves is not None:
        handles += _draw_moves(ax, moves, positions)
    handles += _draw_goals(ax, library, positions)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, framealpha=0.9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or ("transition graph" + (f" with {name}" if moves is not None and name
                                                  else "")))
    return save_png(fig, path, dpi=DPI)


def _draw_ground(ax, rig, positions) -> None:
    """The deck when the rig loads (and the deck pictures are importable), else a grid round the goals."""
    try:
        from inspectlang.plots.deck import draw_deck
    except ImportError:
        draw_deck = None
    if rig is not None and draw_deck is not None:
        draw_deck(ax, rig)
        ax.set_xlim(0, rig.width)
        ax.set_ylim(0, rig.height)
    else:
        xs, ys = zip(*positions.values())
        ax.set_xlim(min(xs) - 2, max(xs) + 2)
        ax.set_ylim(min(ys) - 2, max(ys) + 2)
        ax.grid(True, color="#eeeeee", zorder=0)


def _draw_moves(ax, moves, positions) -> list:
    """The program's moves as coloured arrows; the legend entries of the kinds drawn."""
    from matplotlib.lines import Line2D

    shown, unplaced = set(), set()
    for (a, b), kind in sorted(moves.items()):
        unplaced |= {g for g in (a, b) if g not in positions}
        if a == b or a not in positions or b not in positions:
            continue
        color, width, style, _ = MOVE_STYLES[kind]
        _arrow(ax, positions[a], positions[b], color, width, style, zorder=4)
        shown.add(kind)
    if unplaced:  # a picture cannot show a goal with no position: say so instead
        print(f"inspectlang graph: goal{'s' * (len(unplaced) > 1)} "
              f"{', '.join(sorted(unplaced))} not in the library; moves to or from "
              f"{'them' if len(unplaced) > 1 else 'it'} are not drawn (see `inspectlang check`)",
              file=sys.stderr)
    return [Line2D([], [], color=c, lw=w, ls=s, label=label)
            for kind, (c, w, s, label) in MOVE_STYLES.items() if kind in shown]


def _draw_goals(ax, library, positions) -> list:
    """Every goal as a labelled marker (origin a star); the legend entries of the kinds drawn."""
    from matplotlib.lines import Line2D

    for goal_name, (x, y) in positions.items():
        goal = library.goals.get(goal_name)
        if goal is None:  # origin: wherever the robot starts (often on a goal, so drawn on top)
            ax.plot(x, y, marker="*", color="black", markersize=10, zorder=7)
            ax.annotate(goal_name, (x, y), xytext=(-12, -15), textcoords="offset points", fontsize=9,
                        style="italic", zorder=7)
            continue
        elif goal.kind == "visiting":
            ax.plot(x, y, marker="s", color=VISITING, markersize=11, markeredgecolor="black", zorder=5)
        else:
            ax.plot(x, y, marker="o", color=TRANSIT, markersize=8, markeredgecolor="black", zorder=5)
        ax.annotate(goal_name, (x, y), xytext=(7, 7), textcoords="offset points", fontsize=10,
                    fontweight="bold", zorder=6)
    handles = []
    kinds = {goal.kind for goal in library.goals.values()}
    if "visiting" in kinds:
        handles.append(Line2D([], [], marker="s", color=VISITING, ls="", markeredgecolor="black",
                              label="visiting goal"))
    if "transit" in kinds:
        handles.append(Line2D([], [], marker="o", color=TRANSIT, ls="", markeredgecolor="black",
                              label="transit goal"))
    handles.append(Line2D([], [], marker="*", color="black", ls="", label="origin (start)"))
    return handles
