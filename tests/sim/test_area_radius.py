"""An area's radius is where "arrived" begins, for the operator's ground truth and for teleop.

The shipped rigs all use 1 m; these tests widen one area so that a fixed 1 m
could not pass for the area's own radius.
"""

import dataclasses
import math

import numpy as np
import pytest

from inspectlang.sim.demo import area_visits
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Rig


def widened(rig: Rig, name: str, radius: float) -> Rig:
    areas = dict(rig.areas)
    areas[name] = dataclasses.replace(areas[name], radius=radius)
    return dataclasses.replace(rig, areas=areas)


@pytest.fixture(scope="module")
def default_rig():
    return Rig.load("default")


@pytest.mark.parametrize("radius", [1.0, 2.5])
def test_the_operator_arrives_where_the_area_begins(default_rig, radius):
    rig = widened(default_rig, "2", radius)
    demo = record_demo(rig, "2", seed=0)
    ((goal, t),) = demo.truth.arrivals
    area = rig.areas["2"]
    distance = [math.dist(p, (area.x, area.y)) for p in demo.pose[:, :2]]
    i = int(round(t / 0.1))
    assert goal == "2" and distance[i] <= radius < distance[i - 1]  # the first step inside


def test_a_wider_area_is_reached_sooner_by_the_width(default_rig):
    times = [record_demo(widened(default_rig, "2", r), "2", seed=0).truth.arrivals[0][1]
             for r in (1.0, 2.5)]
    assert times[0] - times[1] == pytest.approx(1.5, abs=0.25)  # 1.5 m at about 1 m/s


def test_teleop_visits_use_each_areas_radius(default_rig):
    rig = widened(default_rig, "2", 2.0)
    a1, a2 = rig.areas["1"], rig.areas["2"]
    # Up the west hall from area 1, stopping 1.8 m short of area 2's centre.
    ys = np.linspace(a1.y, a2.y - 1.8, 60)
    xy = np.column_stack([np.full_like(ys, a1.x), ys])
    t = 0.1 * np.arange(len(ys))
    visits = area_visits(rig, t, xy)
    assert [name for name, _ in visits] == ["1", "2"]
    entered = visits[1][1]
    first_inside = int(np.argmax(np.hypot(xy[:, 0] - a2.x, xy[:, 1] - a2.y) <= 2.0))
    assert entered == pytest.approx(t[first_inside])
    assert [name for name, _ in area_visits(default_rig, t, xy)] == ["1"]  # 1.8 m > 1 m: not there
