"""Write a set of fresh held-out layouts: obstacles scattered on the ring route of held-out rigs.

    python benchmarks/make_fresh_rigs.py fresh4     # benchmarks/rigs/fresh/fresh4_00.toml ...
    python benchmarks/make_fresh_rigs.py fresh4 --picture docs/bench/fresh4.png

Each layout is ``inspectlang.sim.scatter.scattered_rig(BASE, RING, COUNT, seed=SEED)``, the
recipe of the earlier fresh sets (benchmarks/rigs/fresh/README.md), which keeps the route
drivable by the scripted operator. A set is written once, before any model runs on it, so
that it checks a choice instead of guiding one.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from inspectlang.fileio import atomic_path, write_atomic
from inspectlang.sim.rig import Rig
from inspectlang.sim.scatter import scattered_rig

RING = "1 2 3 4 1 4 3 2 1"
HELD_OUT = ("heldout_crossing", "hard_halls", "hard_keepleft_inner", "heldout_clutter",
            "hard_mixed", "hard_keepleft_outer", "hard_weave", "hard_approach", "hard_clutter")

# name: (bases, obstacle counts, first seed). fresh4 (twenty-fourth session): the density of
# fresh_* (4-6 scattered; 7-19 obstacles in all, the most on hard_clutter), on every held-out
# base.
SETS = {
    "fresh4": (HELD_OUT + ("heldout_clutter", "hard_weave", "hard_mixed"),
               (5, 4, 6, 5, 4, 6, 5, 4, 6, 5, 4, 6), 9400),
    # fresh5 (twenty-fourth session): the same recipe, new seeds, written with fresh4 and kept
    # unrun until a choice guided by fresh4 was made, to check it.
    "fresh5": (HELD_OUT + ("heldout_crossing", "hard_halls", "hard_keepleft_inner"),
               (4, 6, 5, 4, 6, 5, 4, 6, 5, 4, 6, 5), 9500),
    # fresh6 (twenty-fifth session): denser, as fresh3_* is (6-8 scattered), the held-out bases
    # in reverse order; written before any model ran on it, to check the choice of standstill
    # rule for `mpc-raw` (docs/benchmarks.md, twenty-fifth session).
    "fresh6": (tuple(reversed(HELD_OUT))
               + ("hard_clutter", "hard_keepleft_outer", "heldout_crossing"),
               (6, 7, 8, 6, 7, 8, 6, 7, 8, 6, 7, 8), 9600),
    # fresh7 (twenty-fifth session): fresh6_*'s recipe, new seeds, the bases in turn from the
    # middle; written with nothing run on it, to check a choice that fresh6_* guides.
    "fresh7": (HELD_OUT[4:] + HELD_OUT[:4] + ("hard_weave", "heldout_clutter", "hard_approach"),
               (7, 8, 6, 7, 8, 6, 7, 8, 6, 7, 8, 6), 9700),
}


def write_set(name: str, folder: Path) -> list[Path]:
    bases, counts, first_seed = SETS[name]
    written = []
    for index, (base, count) in enumerate(zip(bases, counts)):
        stem = f"{name}_{index:02d}"
        layout = scattered_rig(Rig.load(base), RING, count, seed=first_seed + index)
        description = (f"{layout.description} Plus {count} obstacles scattered on the route "
                       f"{RING} (seed {first_seed + index}; benchmarks/make_fresh_rigs.py).")
        layout = replace(layout, name=f"{stem}_{base}", description=description).validate()
        path = folder / f"{stem}.toml"
        write_atomic(path, layout.to_toml())
        written.append(path)
        print(f"{path}: {base}, {count} scattered, {len(layout.obstacles)} obstacles in all")
    return written


def picture(paths: list[Path], out: Path) -> None:
    """Every layout with the scripted operator's keep-left drive of the ring (seed 0) on it."""
    import matplotlib.pyplot as plt
    from render_hard_rigs import panels  # this folder's; selects matplotlib's Agg backend

    fig = panels([(path.stem, Rig.load(str(path))) for path in paths], route=RING)
    fig.suptitle(f"Fresh held-out layouts (evaluation only), with the scripted operator's "
                 f"keep-left drive of \"{RING}\" (seed 0)", fontsize=12)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("set", choices=sorted(SETS))
    parser.add_argument("--picture", type=Path, metavar="OUT.png",
                        help="also draw the set with the operator's drive on each layout")
    args = parser.parse_args()
    paths = write_set(args.set, Path(__file__).parent / "rigs" / "fresh")
    if args.picture:
        picture(paths, args.picture)
        print(args.picture)


if __name__ == "__main__":
    main()
