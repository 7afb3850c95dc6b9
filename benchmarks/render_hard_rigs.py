"""The harder held-out layouts (stdlib/rigs/hard_*.toml) in one picture: docs/images/hard-rigs.png.

Each panel is the project's own deck drawing (``inspectlang.plots.deck.draw_deck``) with, unless
``--no-paths``, the scripted operator's keep-left drive of "1 2 3 4 1 4 3 2 1" (seed 0) on it,
coloured by time, so the gaps it takes are visible. Held-out rigs are read here only to draw
them, never to train. About 15 s on one core.
Run: .venv/bin/python benchmarks/render_hard_rigs.py [-o docs/images/hard-rigs.png] [--no-paths]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from inspectlang.errors import SimulationError
from inspectlang.fileio import atomic_path
from inspectlang.plots.deck import draw_deck, draw_path  # selects matplotlib's Agg backend
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Rig, list_rigs

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

ROUTE = "1 2 3 4 1 4 3 2 1"
COLUMNS = 4
ORDER = ("hard_keepleft_outer", "hard_keepleft_inner", "hard_weave", "hard_approach",
         "hard_clutter", "hard_halls", "hard_mixed")  # the kinds in issue 15's order


def hard_rigs() -> list[str]:
    """The shipped hard_* layouts, in ORDER, then any others by name."""
    names = [name for name in list_rigs("heldout") if name.startswith("hard_")]
    return sorted(names, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))


def panels(named_rigs: list[tuple[str, Rig]], paths: bool = True, route: str = ROUTE,
           columns: int = COLUMNS):
    """A figure with one deck per (title, rig), each with the operator's keep-left drive of
    ``route`` (seed 0) unless not ``paths`` (also used by make_fresh_rigs.py)."""
    rows = math.ceil(len(named_rigs) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 4.4 * rows), squeeze=False)
    for ax, (name, rig) in zip(axes.flat, named_rigs):
        draw_deck(ax, rig)
        lane = ""
        if paths:
            try:
                demo = record_demo(rig, route, seed=0, keep_left=True)
            except SimulationError:  # a keep-left waypoint lies under an obstacle: the plain drive
                demo, lane = record_demo(rig, route, seed=0), ", no keep-left way: plain drive"
            draw_path(ax, demo.xy, demo.t, linewidth=1.2)
        ax.set_title(f"{name} ({len(rig.obstacles)} obstacles{lane})", fontsize=10)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(named_rigs):]:
        ax.axis("off")
    return fig


def render(out: Path, paths: bool = True) -> Path:
    fig = panels([(name, Rig.load(name)) for name in hard_rigs()], paths)
    note = (f"scripted operator, --keep-left, route \"{ROUTE}\", seed 0 (path coloured by time)"
            if paths else "")
    fig.suptitle("Harder held-out layouts (split = heldout, evaluation only)\n" + note, fontsize=12)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="docs/images/hard-rigs.png", type=Path)
    parser.add_argument("--no-paths", action="store_true", help="the decks alone")
    args = parser.parse_args()
    print(render(args.output, paths=not args.no_paths))


if __name__ == "__main__":
    main()
