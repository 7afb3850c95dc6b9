"""Plots people read: the run picture names its controllers, the counterfactual's axis label
stays clear of the edited scene, and the demonstration GIF's title is large enough to read."""

from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from inspectlang.sim.rig import Rig


def _started(kind, a, b):
    return {"event": "controller_started", "kind": kind, "from": a, "to": b, "time": 0.0}


def test_controllers_used_names_every_controller_and_what_it_drove():
    from inspectlang.plots.control import controllers_used

    events = [_started("proportional-mppi", "origin", "1")] + [
        _started("mpc", a, b) for a, b in (("1", "2"), ("2", "3"), ("3", "4"))]
    assert controllers_used(SimpleNamespace(events=events)) == "mpc (proportional-mppi for origin → 1)"
    events = [_started("proportional", a, b) for a, b in (("1", "2"), ("2", "3"))]
    assert controllers_used(SimpleNamespace(events=events)) == "proportional"
    events = [_started("mpc", "1", "2")] * 3 + [_started("proportional", a, b)
                                                for a, b in (("1", "4"), ("4", "3"), ("3", "2"))]
    assert controllers_used(SimpleNamespace(events=events)) == \
        "mpc (proportional for 1 → 4, 4 → 3 and 1 more)"
    assert controllers_used(SimpleNamespace(events=[])) == ""


def _captured(monkeypatch, module):
    """Replace ``module._save`` so the test gets the figure instead of a file."""
    figures = []
    monkeypatch.setattr(module, "_save", lambda fig, path: figures.append(fig) or path)
    return figures


def test_run_picture_title_names_the_controllers(monkeypatch, tmp_path):
    from inspectlang.plots import control

    figures = _captured(monkeypatch, control)
    path = np.column_stack([np.linspace(2.5, 2.5, 20), np.linspace(2.5, 17.5, 20), np.zeros(20)])
    result = SimpleNamespace(
        path=path, completed=True, fault=None, time=19.0, collisions=1, aims=np.full((20, 2), np.nan),
        events=(_started("proportional-mppi", "origin", "1"), _started("mpc", "1", "2")))
    control.plot_run(result, Rig.load("default"), tmp_path / "run.png", controller="mpc")
    title = figures[0].axes[0].get_title()
    assert "mpc" in title and "proportional-mppi for origin → 1" in title
    assert "completed, 19 s, 1 collision" in title and "collisions" not in title


def test_counterfactual_axis_label_clears_the_middle_panel(monkeypatch, tmp_path):
    from inspectlang.plots import explain

    figures = _captured(monkeypatch, explain)
    rig = Rig.load("default")
    frame = SimpleNamespace(extent=(-2.5, 7.5, 11.5, 21.5))
    crop = np.zeros((50, 50, 3))
    horizons = [10, 20, 30, 40, 50]
    line = np.column_stack([np.linspace(3, 5, 5), np.full(5, 17.0)])
    cf = SimpleNamespace(frame=frame, original_crop=crop, edited_crop=crop, pose=(2.6, 16.4, 1.2),
                         original=line, edited=line + 0.05, horizons=horizons,
                         edits=[SimpleNamespace(id="barrel-1", describe=lambda: "remove barrel-1")],
                         rig=rig, edited_rig=rig, changed_pixels=10,
                         divergence=np.array([0.0171, 0.0292, 0.0349, 0.0467, 0.0694]))
    explain.plot_counterfactual(cf, tmp_path / "cf.png")
    fig = figures[0]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    middle, bars = fig.axes[1], fig.axes[2]
    label = bars.yaxis.label.get_window_extent(renderer)
    ticks = [t.get_window_extent(renderer) for t in bars.get_yticklabels() if t.get_text()]
    right_of_middle = middle.get_tightbbox(renderer).x1
    assert label.x0 > right_of_middle and min(t.x0 for t in ticks) > label.x1


def _ink_rows(image: Image.Image, top: int) -> int:
    """How many pixel rows above ``top`` hold dark (text) pixels."""
    grey = np.asarray(image.convert("L"))[:top]
    return int((grey < 90).any(axis=1).sum())


@pytest.mark.parametrize("dpi", [100, 80])
def test_demo_gif_title_is_as_large_as_a_figure_title(tmp_path, dpi):
    from inspectlang.plots.deck import GIF_TITLE_PT, demo_animation
    from inspectlang.sim.operator import record_demo

    demo = record_demo("default", "1 4", seed=2)
    out = demo_animation(demo, tmp_path / "demo.gif", speed=200, dpi=dpi)
    with Image.open(out) as gif:
        width, height = gif.size
        assert (width, height) == (round(6.4 * dpi), round((6.4 * 20 / 20 + 0.4) * dpi))
        first = gif.convert("RGB")
    # the title band: above the deck's frame, which starts where the first dark row is long
    grey = np.asarray(first.convert("L"))
    frame_top = next(r for r in range(height) if (grey[r] < 90).sum() > width / 3)
    # from ascender to descender the title's ink spans most of its size in pixels (PIL's
    # built-in font, which it replaced, spans 10 rows at any dpi)
    assert _ink_rows(first, frame_top) >= 0.85 * GIF_TITLE_PT * dpi / 72
