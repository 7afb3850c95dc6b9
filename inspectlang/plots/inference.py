"""Goal-inference figures: goals on the deck with N_eff, attribution training, evaluation bars."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from inspectlang.plots.deck import _save, draw_deck, draw_path  # noqa: E402


def goals_figure(result, traces, out: str | Path, *, title: str | None = None) -> Path:
    """The paper's figure: deck, path coloured by time, visiting goals red, transit white,
    and below it N_eff over time with the peaks marked (one row per demonstration)."""
    rig = next((t.rig for t in traces if t.rig is not None), None)
    fig = plt.figure(figsize=(7.0, 7.0 + 1.6 * len(traces)))
    grid = fig.add_gridspec(1 + len(traces), 1, height_ratios=[4.5] + [1.0] * len(traces))
    ax = fig.add_subplot(grid[0])
    if rig is not None:
        draw_deck(ax, rig, labels=False)
    for trace in traces:
        lines = draw_path(ax, trace.xy, trace.t, linewidth=1.5)
    if traces and lines is not None:
        fig.colorbar(lines, ax=ax, fraction=0.046, pad=0.04, label="time (s)")
    for demo in result.demos:
        kinds = [result.goals[n].kind for n in demo.peak_labels]
        colours = ["#d62728" if k == "visiting" else "white" for k in kinds]
        if len(demo.peak_goals):
            ax.scatter(demo.peak_goals[:, 0], demo.peak_goals[:, 1], s=22, c=colours,
                       edgecolors="black", linewidths=0.5, zorder=9, alpha=0.8)
    for goal in result.goals.values():
        face = "#d62728" if goal.kind == "visiting" else "white"
        ax.scatter([goal.x], [goal.y], s=150, c=face, edgecolors="black", linewidths=1.4, zorder=10)
        ax.annotate(goal.name, (goal.x, goal.y), xytext=(6, 6), textcoords="offset points",
                    fontsize=9, weight="bold", zorder=11)
    width, height = traces[0].deck
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    method = "baseline (Burke 2019)" if result.config.baseline else "ours"
    ax.set_title(title or f"inferred goals, {method}: red visiting, white transit", fontsize=10)
    for row, (demo, trace) in enumerate(zip(result.demos, traces), start=1):
        axn = fig.add_subplot(grid[row])
        axn.plot(trace.t, demo.neff, color="#1f4fbf", linewidth=0.8)
        if len(demo.peaks):
            axn.plot(trace.t[demo.peaks], demo.neff[demo.peaks], "v", color="#d62728", markersize=4)
        axn.set_xlim(trace.t[0], trace.t[-1])
        axn.set_ylabel("N_eff")
        axn.set_title(f"{demo.name}: {' '.join(demo.sequence) or '(no visiting goal)'}", fontsize=9)
    axn.set_xlabel("time (s)")
    fig.tight_layout()
    return _save(fig, out)


def training_figure(report, out: str | Path, *, title: str = "attribution network") -> Path:
    """Training and validation RMS error per epoch."""
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    epochs = np.arange(1, len(report.train_rmse) + 1)
    ax.plot(epochs, report.train_rmse, label="training", color="#1f4fbf")
    ax.plot(epochs, report.val_rmse, label="validation (held back)", color="#d62728")
    ax.set_xlabel("epoch")
    ax.set_ylabel("RMS error of future positions (m)")
    ax.set_title(f"{title}: {report.pairs} pairs, {report.seconds:.0f} s", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, out)


def saliency_figure(rig, maps, poses, out: str | Path, *, grid=None, title: str = "saliency") -> Path:
    """Saliency maps at a few poses over the deck, the robot marked."""
    n = len(maps)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 2.9), squeeze=False)
    for ax, m, pose in zip(axes[0], maps, poses):
        extent = (0, m.shape[1] * grid.resolution, 0, m.shape[0] * grid.resolution)
        ax.imshow(m, origin="lower", extent=extent, cmap="magma", vmin=0, vmax=1)
        ax.plot([pose[0]], [pose[1]], "o", color="cyan", markersize=4)
        ax.set_xlim(0, rig.width)
        ax.set_ylim(0, rig.height)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


def evaluation_figure(rows, out: str | Path) -> Path:
    """Ours vs baseline: exact-match rate, edit distance, position error, goals in walls."""
    metrics = [("exact_match", "exact match rate"), ("edit_distance", "mean edit distance"),
               ("position_error", "visiting-goal error (m)"), ("in_solid", "goals in walls/obstacles")]
    labels = [r["method"] if r.get("operator", "scripted") == "scripted"
              else f"{r['method']}\n({r['operator']})" for r in rows]
    colours = [{"ours": "#d62728", "baseline": "#7f7f7f"}.get(r["method"], "#bdbdbd") for r in rows]
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.0 * len(metrics), 3.2))
    for ax, (key, label) in zip(axes, metrics):
        values = [r[key] if r[key] is not None else np.nan for r in rows]
        ax.bar(labels, values, color=colours)
        ax.tick_params(axis="x", labelsize=7)
        top = np.nanmax(values) if np.isfinite(values).any() else 0.0
        ax.set_ylim(0, 1.0 if key == "exact_match" else max(top * 1.15, 0.05))
        ax.set_title(label, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out)


def throughput_figure(rows, out: str | Path) -> Path:
    """SIS particle-steps per second, ours vs the per-step numpy reference, per particle count.

    ``rows``: (N, ours per second, reference per second) triples.
    """
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    sizes = [str(r[0]) for r in rows]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r[1] / 1e6 for r in rows], 0.4, label="ours (numba kernel)", color="#d62728")
    ax.bar(x + 0.2, [r[2] / 1e6 for r in rows], 0.4, label="per-step numpy reference", color="#7f7f7f")
    for i, r in enumerate(rows):
        ax.annotate(f"{r[1] / r[2]:.1f}x", (i - 0.2, r[1] / 1e6), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, sizes)
    ax.set_xlabel("particles N (3,000-step trace)")
    ax.set_ylabel("M particle-steps / s")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out)
