"""The same corner visited and driven past: docs/images/visit-or-pass.png (docs/method.md).

Left, the scripted operator drives "4 3" from area 1 and stops to inspect area 4; right, it
drives "3" and only turns at that corner. Both are inferred with the shipped attribution
network; each panel shows the path coloured by speed, where the robot stood, the goals at
the N_eff peaks, and the disc (``dwell_radius``) around the corner's goal in which standing
makes a visit. About 10 s on one core.
Run: .venv/bin/python benchmarks/render_visit_or_pass.py [-o docs/images/visit-or-pass.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from inspectlang.fileio import atomic_path
from inspectlang.inference.build import infer
from inspectlang.inference.segment import SegmentConfig, standing
from inspectlang.plots.deck import draw_deck  # selects matplotlib's Agg backend
from inspectlang.sim.operator import record_demo

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

CASES = (("4 3", 0, "visited"), ("3", 0, "driven past"))
CORNER = "4"


def panel(ax, route: str, seed: int, verdict: str, config: SegmentConfig) -> None:
    demo = record_demo("default", route, seed=seed)
    result = infer([demo], progress=False)
    info = result.demos[0]
    draw_deck(ax, demo.rig, labels=False)
    speed = np.hypot(*demo.velocity[:, :2].T)
    ax.scatter(demo.pose[:, 0], demo.pose[:, 1], c=speed, s=4, cmap="viridis", vmin=0, vmax=1,
               zorder=3)
    still = standing(demo.t, demo.pose, demo.velocity[:, :2], config)
    ax.scatter(demo.pose[still, 0], demo.pose[still, 1], s=30, facecolor="none",
               edgecolor="black", linewidth=0.8, zorder=4, label="standing")
    ax.scatter(info.peak_goals[:, 0], info.peak_goals[:, 1], marker="x", s=40, color="#d62728",
               zorder=5, label="goal at an N_eff peak")
    area = demo.rig.areas[CORNER]
    near = np.hypot(demo.pose[:, 0] - area.x, demo.pose[:, 1] - area.y) <= config.dwell_radius
    stood = float(np.sum(still & near) * 0.1)
    ax.add_patch(plt.Circle((area.x, area.y), config.dwell_radius, fill=False, linestyle="--",
                            color="#d62728", zorder=5))
    ax.annotate(f"area {CORNER}", (area.x, area.y - 1.3), ha="center", fontsize=8, zorder=6)
    sequence = " ".join(info.sequence)
    ax.set_title(f"{verdict}: stood {stood:.1f} s within {config.dwell_radius:g} m of {CORNER}\n"
                 f"route 1 {route} -> inferred {sequence}", fontsize=9)
    ax.set_xlim(9, 20)
    ax.set_ylim(0, 10)
    ax.set_aspect("equal")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--out", default="docs/images/visit-or-pass.png")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    config = SegmentConfig()
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.8))
    for ax, (route, seed, verdict) in zip(axes, CASES):
        panel(ax, route, seed, verdict, config)
    axes[0].legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    out = Path(args.out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
