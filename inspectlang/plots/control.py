"""Pictures of program runs: the deck with predicted (yellow) and actual (red) positions, and a GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

PREDICTED = "#f2c200"
ACTUAL = "#d62728"
BASELINE = "#1f77b4"


def _figure(rig, size=6.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from inspectlang.plots.deck import draw_deck

    fig, ax = plt.subplots(figsize=(size, size * rig.height / rig.width))
    draw_deck(ax, rig)
    ax.set_xlim(0, rig.width)
    ax.set_ylim(0, rig.height)
    ax.set_aspect("equal")
    return fig, ax, plt


DPI = 120  # run pictures


def _save(fig, path) -> Path:
    """Save a run picture (``save_png`` at :data:`DPI`)."""
    from inspectlang.plots import save_png

    return save_png(fig, path, dpi=DPI)


def draw_run(ax, result, every: int = 5, color: str = ACTUAL, label: str | None = None,
             predictions: bool = True) -> None:
    """Actual positions (dots every ``every`` steps) and, for MPC runs, what the model predicted
    (yellow) and, where the controller plans (MPPI), the sampled rollouts (faint) and the chosen
    plan at the kept snapshots."""
    xy = result.path[::every, :2]
    ax.plot(result.path[:, 0], result.path[:, 1], color=color, lw=0.6, alpha=0.5)
    ax.scatter(xy[:, 0], xy[:, 1], s=6, color=color, zorder=4, label=label or "actual position")
    if predictions:
        _draw_plans(ax, result)
        _draw_predictions(ax, result, every)
    if result.fault is not None and len(result.path):
        x, y = result.path[-1, :2]
        ax.scatter([x], [y], marker="x", s=80, color="black", zorder=5,
                   label=f"fault: {result.fault.reason}")


def _draw_predictions(ax, result, every: int) -> None:
    predicted = getattr(result, "predicted", np.zeros((0, 0, 2)))
    if predicted.size and np.isfinite(predicted).any():
        points = predicted[::every * 2].reshape(-1, 2)
        points = points[np.isfinite(points).all(axis=1)]
        ax.scatter(points[:, 0], points[:, 1], s=4, color=PREDICTED, zorder=3, alpha=0.8,
                   label="the model's predicted positions (1-5 s ahead)")
        return
    aims = result.aims[::every]
    aims = aims[np.isfinite(aims).all(axis=1)]
    if len(aims):
        ax.scatter(aims[:, 0], aims[:, 1], s=6, color=PREDICTED, zorder=3, label="point steered to")


def _draw_plans(ax, result) -> None:
    rollouts = getattr(result, "rollouts", None) or {}
    plans = getattr(result, "plans", np.zeros((0, 0, 2)))
    for k, step in enumerate(sorted(rollouts)):
        for sample in rollouts[step][::4]:  # a quarter of them is enough to see the spread
            ax.plot(sample[:, 0], sample[:, 1], color="#555555", lw=0.3, alpha=0.12, zorder=2)
        if step < len(plans) and np.isfinite(plans[step]).all():
            ax.plot(plans[step][:, 0], plans[step][:, 1], color="#1b9e77", lw=1.2, zorder=3,
                    label="chosen plan (MPPI)" if k == 0 else None)
    if rollouts:
        ax.plot([], [], color="#555555", lw=0.6, alpha=0.5, label="sampled rollouts")


def plot_run(result, rig, path, title: str | None = None, library=None,
             controller: str | None = None) -> Path:
    """The deck with the run, in the paper's style (Fig. 7): the model's predicted points in
    yellow, actual positions in red; for the planner, sampled rollouts faint and the chosen plan."""
    from inspectlang.words import plural

    fig, ax, plt = _figure(rig)
    if library is not None:
        _draw_goals(ax, library)
    draw_run(ax, result)
    outcome = "completed" if result.completed else f"fault: {result.fault.reason}"
    who = controllers_used(result, controller) or controller
    head = f"{who} on {rig.name}" if who else rig.name
    tail = f"{outcome}, {result.time:.0f} s, {plural(result.collisions, 'collision')}"
    ax.set_title(title or (f"{head}:\n{tail}" if len(head) + len(tail) > 70 else f"{head}: {tail}"),
                 fontsize=9)
    _legend_below(ax)
    return _save(fig, path)


def _legend_below(ax) -> None:
    """The legend under the deck, where it hides no area or path (inside, it covered area 3)."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7, frameon=False)


def controllers_used(result, chosen: str | None = None, most: int = 2) -> str:
    """The controllers a run drove with, as its trace's events name them: ``chosen`` (the one
    asked for) or else the one used most, then each other one with the moves it drove (at most
    ``most`` named), e.g. ``"mpc (proportional-mppi for origin → 1)"``; empty when no
    controller started."""
    moves: dict[str, list[str]] = {}
    for event in result.events:
        if event.get("event") == "controller_started":
            moves.setdefault(str(event.get("kind")), []).append(f"{event.get('from')} → {event.get('to')}")
    if not moves:
        return ""
    main = chosen if chosen in moves else max(moves, key=lambda kind: len(moves[kind]))
    others = []
    for kind, taken in moves.items():
        if kind != main:
            named = ", ".join(taken[:most]) + (f" and {len(taken) - most} more" if len(taken) > most else "")
            others.append(f"{kind} for {named}")
    return main + (f" ({'; '.join(others)})" if others else "")


def plot_comparison(runs: dict, rig, path, title: str | None = None) -> Path:
    """Several runs on one deck (e.g. MPC in red, the proportional baseline in blue)."""
    fig, ax, plt = _figure(rig)
    colours = [ACTUAL, BASELINE, "#2ca02c", "#9467bd"]
    for (name, result), colour in zip(runs.items(), colours):
        draw_run(ax, result, color=colour, label=name, predictions=False)
    ax.set_title(title or rig.name, fontsize=9)
    _legend_below(ax)
    return _save(fig, path)


def _draw_goals(ax, library) -> None:
    for goal in library.goals.values():
        ax.annotate(goal.name, (goal.x, goal.y), fontsize=7, ha="center", va="center",
                    color="black", zorder=6)


def animate_run(result, rig, path, frames: int = 120, fps: int = 12) -> Path:
    """A GIF of the robot's path growing over time, with the current aim point."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from inspectlang.fileio import atomic_path

    fig, ax, plt = _figure(rig, size=4.5)
    steps = np.unique(np.linspace(0, max(len(result.path) - 1, 0), frames).round().astype(int))
    trail, = ax.plot([], [], color=ACTUAL, lw=1.2)
    robot = ax.scatter([], [], s=40, color=ACTUAL, zorder=5)
    aim = ax.scatter([], [], s=30, color=PREDICTED, zorder=5)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)

    def frame(i):
        step = steps[i]
        trail.set_data(result.path[: step + 1, 0], result.path[: step + 1, 1])
        robot.set_offsets(result.path[step : step + 1, :2])
        point = result.aims[step : step + 1]
        aim.set_offsets(point if np.isfinite(point).all() else np.empty((0, 2)))
        clock.set_text(f"t = {result.times[step] - result.times[0]:.1f} s" if len(result.times) else "")
        return trail, robot, aim, clock

    animation = FuncAnimation(fig, frame, frames=len(steps), blit=False)
    path = Path(path)
    with atomic_path(path) as tmp:
        animation.save(str(tmp), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path


def plot_evaluation(evaluation, path) -> Path:
    """Completion rate and collisions per run, per split and controller (MPC vs the baseline)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = evaluation.summary()
    splits = list(dict.fromkeys(r["split"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    width = 0.8 / max(len(controllers), 1)
    for i, controller in enumerate(controllers):
        for ax, key, scale in ((axes[0], "completion", 100), (axes[1], "collisions", 1)):
            values = [next((r[key] * scale for r in rows
                            if r["split"] == s and r["controller"] == controller), np.nan)
                      for s in splits]
            ax.bar(np.arange(len(splits)) + i * width, values, width,
                   color=EVALUATION_COLOURS.get(controller, "grey"), label=controller)
    for ax, title in zip(axes, ("runs completed (%)", "collisions per run")):
        ax.set_xticks(np.arange(len(splits)) + width * (len(controllers) - 1) / 2, splits)
        ax.set_title(title, fontsize=9)
    axes[0].set_ylim(0, 105)
    # One colour per controller, the legend under both panels, where it hides no bar.
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=7,
               frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return _save(fig, path)


EVALUATION_COLOURS = {"mpc": ACTUAL, "mpc-raw": "#ff9896", "mpc-strict": "#8c564b",
                      "mpc-goal": "#bcbd22", "mpc-probe": "#e377c2",
                      "mpc-veto": "#9467bd", "pursuit-raw": "#c5b0d5", "proportional": BASELINE,
                      "proportional-clear": "#aec7e8", "proportional-mppi": "#17becf",
                      "operator": "#2ca02c"}
