"""Blocked passages: scattered layouts are valid, drivable, seeded, and put obstacles on the route."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from inspectlang.cli import main
from inspectlang.errors import SimulationError
from inspectlang.sim.demo import Demonstration
from inspectlang.sim.operator import Planner, record_demo
from inspectlang.sim.rig import Rig
from inspectlang.sim.scatter import TIGHT, ScatterStyle, scatter, scattered_rig

ROUTE = "1 2 3 4 1"


def _added(base: Rig, layout: Rig):
    return [o for o in layout.obstacles if o.id not in {b.id for b in base.obstacles}]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), count=st.integers(1, 5),
       rig=st.sampled_from(["default", "west_barrels", "mixed"]))
def test_scattered_layouts_are_valid_and_the_route_stays_drivable(seed, count, rig):
    base = Rig.load(rig)
    layout = scatter(base, ROUTE, count, np.random.default_rng(seed))
    added = _added(base, layout)
    assert len(added) == count and layout.obstacles[:len(base.obstacles)] == base.obstacles
    layout.validate()
    planner = Planner(layout)
    position = layout.start[:2]
    for goal in ROUTE.split():  # raises if a leg is closed
        planner.path(position, layout.goal_position(goal), goal)
        position = layout.goal_position(goal)
    for o in added:  # clear of the areas the operator stops in
        for area in layout.areas.values():
            assert math.hypot(o.x - area.x, o.y - area.y) > area.radius + o.radius


def test_obstacles_land_on_the_path_the_operator_would_drive():
    base = Rig.load("default")
    planner = Planner(base)
    path = np.vstack([planner.path(p, base.goal_position(g), g) for p, g in
                      zip([base.start[:2]] + [base.goal_position(g) for g in "1234"], "12341")])
    layout = scatter(base, ROUTE, 5, np.random.default_rng(3))
    for o in _added(base, layout):
        assert np.hypot(path[:, 0] - o.x, path[:, 1] - o.y).min() < 2.5  # 4 sd of the offset


def test_the_operator_swerves_round_them_without_touching_them():
    layout = scattered_rig("default", ROUTE, 4, seed=5)
    demo = record_demo(layout, ROUTE, seed=5)
    assert [g for g, _ in demo.truth.arrivals] == ROUTE.split()
    assert demo.truth.collisions == 0
    bare = record_demo("default", ROUTE, seed=5)
    assert demo.duration != bare.duration  # the obstacles changed the drive


def test_same_seed_same_layout_other_seed_other_layout():
    a, b = scattered_rig("mixed", ROUTE, 3, seed=1), scattered_rig("mixed", ROUTE, 3, seed=1)
    assert a == b and a.name == "mixed-scatter3-s1"
    assert scattered_rig("mixed", ROUTE, 3, seed=2).obstacles != a.obstacles
    assert scattered_rig("mixed", ROUTE, 0, seed=1) == Rig.load("mixed")


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), rig=st.sampled_from(["default", "south_barrels", "north_crates"]))
def test_tight_layouts_pack_obstacles_closer_and_keep_the_route_drivable(seed, rig):
    base = Rig.load(rig)
    layout = scattered_rig(base, ROUTE, 8, seed=seed, style=TIGHT)
    added = _added(base, layout)
    assert len(added) == 8 and layout.name == f"{rig}-scatter8-sp1.7-am0.4-s{seed}"
    layout.validate()
    for i, o in enumerate(added):  # the style's spacing, from every obstacle placed before it
        for other in list(base.obstacles) + added[:i]:
            assert math.hypot(o.x - other.x, o.y - other.y) >= TIGHT.spacing
    planner, position = Planner(layout), layout.start[:2]
    for goal in ROUTE.split():  # raises if a leg is closed
        planner.path(position, layout.goal_position(goal), goal)
        position = layout.goal_position(goal)


def _closest(base: Rig, style: ScatterStyle, seeds) -> tuple[float, float]:
    """The least distance from a scattered obstacle to one placed before it, and to an area's
    edge, over the layouts drawn with ``seeds``."""
    pair, area_edge = math.inf, math.inf
    for seed in seeds:
        layout = scattered_rig(base, ROUTE, 10, seed=seed, style=style)
        added = _added(base, layout)
        for i, o in enumerate(added):
            for other in list(base.obstacles) + added[:i]:
                pair = min(pair, math.hypot(o.x - other.x, o.y - other.y))
            for area in layout.areas.values():
                area_edge = min(area_edge, math.hypot(o.x - area.x, o.y - area.y) - area.radius)
    return pair, area_edge


def test_the_tight_style_places_obstacles_the_spread_one_may_not():
    base = Rig.load("south_barrels")
    spread, tight = _closest(base, ScatterStyle(), range(4)), _closest(base, TIGHT, range(4))
    assert spread[0] >= ScatterStyle().spacing > tight[0]  # closer together
    assert tight[1] < spread[1]  # and nearer the areas


def test_an_impossible_request_is_a_clear_error():
    with pytest.raises(SimulationError, match="could not scatter 40 obstacles.*drivable") as err:
        scatter(Rig.load("default"), ROUTE, 40, np.random.default_rng(0), ScatterStyle(tries=3))
    assert "fewer" in err.value.hint
    with pytest.raises(SimulationError, match="at least 0"):
        scatter(Rig.load("default"), ROUTE, -1, np.random.default_rng(0))


def test_demo_batch_scatter_records_one_layout_per_seed(tmp_path, capsys):
    out = tmp_path / "scattered"
    assert main(["demo", "batch", "--rigs", "default", "--route", "1 2", "--count", "2",
                 "--scatter", "2", "--jobs", "1", "--no-progress", "-o", str(out)]) == 0
    files = sorted(out.glob("*.npz"))
    assert [f.name for f in files] == ["default-scatter2-s0.npz", "default-scatter2-s1.npz"]
    demos = [Demonstration.load(f) for f in files]
    assert [len(d.rig.obstacles) for d in demos] == [2, 2]  # the default deck has none of its own
    assert demos[0].rig.obstacles != demos[1].rig.obstacles
    assert demos[0].rig == scattered_rig("default", "1 2", 2, seed=0)  # embedded: reproducible


def test_a_layout_the_operator_cannot_finish_is_redrawn_from_the_same_seed(monkeypatch):
    import inspectlang.sim.operator as operator
    from inspectlang.sim.scatter import record_scattered

    real, tried = operator.record_demo, []

    def stuck_on_the_first(rig, route, **options):
        tried.append(rig.obstacles)
        if len(tried) == 1:
            raise SimulationError("the operator did not finish the route within 1 s (stuck on the "
                                  "way to '2')")
        return real(rig, route, **options)

    monkeypatch.setattr(operator, "record_demo", stuck_on_the_first)
    demo = record_scattered("default", "1 2", 2, seed=4)
    assert len(tried) == 2 and tried[0] != tried[1]
    assert demo.rig == scattered_rig("default", "1 2", 2, seed=4, attempt=1)
    with pytest.raises(SimulationError, match="on each of 5 layouts with 2 obstacles") as err:
        record_scattered("default", "1 2", 2, seed=4, time_limit=0.5)
    assert "fewer" in err.value.hint


def test_a_scatter_style_and_an_operator_style_go_each_their_own_way():
    from inspectlang.sim.operator import OperatorStyle
    from inspectlang.sim.scatter import record_scattered

    style = OperatorStyle(hesitation_clear=1.5)
    demo = record_scattered("default", "1 2", 2, seed=3, scatter_style=TIGHT, style=style)
    assert demo.rig == scattered_rig("default", "1 2", 2, seed=3, style=TIGHT)
    assert np.array_equal(demo.pose, record_demo(demo.rig, "1 2", seed=3, style=style).pose)
