"""Sensors: known scene -> known pixels, crops, the on-board camera with occlusion."""

import dataclasses
import math
import time

import numpy as np
import pytest

from inspectlang.sim import sensors
from inspectlang.sim.rig import Obstacle
from inspectlang.sim.sensors import CLASS_COLOURS

C = {k: np.array(v, np.float32) for k, v in CLASS_COLOURS.items()}


def pixel(image, rig, x, y, res=0.1):
    return image[int((rig.height - y) / res), int(x / res)]


def test_top_view_colours_each_class(room):
    image = sensors.render_top_view(room)
    assert image.shape == (100, 100, 3) and image.dtype == np.float32
    assert np.array_equal(pixel(image, room, 0.25, 5.0), C["wall"])
    assert np.array_equal(pixel(image, room, 8.0, 5.0), C["barrel"])
    assert np.array_equal(pixel(image, room, 5.3, 2.3), C["crate"])
    assert np.array_equal(pixel(image, room, 2.0, 8.0), C["marker"])
    assert np.array_equal(pixel(image, room, 2.6, 8.0), C["area"])
    assert np.array_equal(pixel(image, room, 5.0, 7.0), C["floor"])
    assert not image.flags.writeable


def test_resolution_is_a_parameter(room):
    assert sensors.render_top_view(room, resolution=0.05).shape == (200, 200, 3)


def test_top_view_follows_edits_of_the_rig(room):
    before = sensors.render_top_view(room)
    assert sensors.render_top_view(room) is before  # cached by the rig value
    moved = room.with_obstacle_moved("barrel-1", 7.0, 7.0)
    after = sensors.render_top_view(moved)
    assert np.array_equal(pixel(after, room, 8.0, 5.0), C["floor"])
    assert np.array_equal(pixel(after, room, 7.0, 7.0), C["barrel"])
    assert np.array_equal(pixel(before, room, 8.0, 5.0), C["barrel"])


def test_crop_centres_the_robot_north_up(room):
    pose = (6.0, 5.0, 0.0)
    out = sensors.crop(room, pose)
    assert out.shape == (100, 100, 3) and out.dtype == np.float32
    assert np.array_equal(out[50, 50], C["robot"])
    assert np.array_equal(out[50, 54], C["robot_front"])  # facing east: front on the right
    assert np.array_equal(out[50, 70], C["barrel"])  # 2 m east
    assert np.array_equal(out[80, 40], C["crate"])  # 3 m south, 1 m west
    assert np.array_equal(out[50, 99], C["wall"])  # past the east wall: padding is wall
    bare = sensors.crop(room, pose, draw_robot=False)
    assert np.array_equal(bare[50, 50], C["floor"])


def test_aligned_crop_puts_the_heading_up(room):
    out = sensors.crop(room, (6.0, 5.0, 0.0), aligned=True)
    assert np.array_equal(out[30, 50], C["barrel"])  # ahead = up
    assert np.array_equal(out[60, 80], C["crate"])  # 1 m behind, 3 m to the right
    assert np.array_equal(out[46, 50], C["robot_front"])
    turned = sensors.crop(room, (6.0, 5.0, math.pi / 2), aligned=True)
    assert np.array_equal(turned[50, 30], C["floor"]) and np.array_equal(turned[50, 70], C["barrel"])


def test_crop_accepts_a_rendered_or_edited_image(room):
    pose = (4.0, 4.0, 0.3)
    image = sensors.render_top_view(room)
    assert np.array_equal(sensors.crop(image, pose), sensors.crop(room, pose))
    edited = image.copy()
    edited[45:47, 40:45] = C["crate"]  # paint a counterfactual crate 1.4 m north of the robot
    assert not np.array_equal(sensors.crop(edited, pose), sensors.crop(room, pose))


def test_crop_costs_well_under_a_millisecond(room):
    def cost(aligned):
        # Best of several batches: a busy shared machine slows some batches, not the code.
        batches = []
        for b in range(5):
            start = time.perf_counter()
            for i in range(40):
                sensors.crop(room, (3 + i * 0.01, 5, b + i * 0.05), aligned=aligned)
            batches.append((time.perf_counter() - start) / 40)
        return min(batches)

    assert cost(False) < 1e-3 and cost(True) < 1e-3


def test_onboard_camera_sees_what_is_in_front(room):
    seen = sensors.onboard(room, (5.0, 5.0, 0.0))
    assert [s.id for s in seen] == ["barrel-1"]
    assert seen[0].cls == "barrel" and seen[0].bearing == pytest.approx(0.0)
    assert seen[0].distance == pytest.approx(3.0)
    assert sensors.onboard(room, (5.0, 5.0, math.pi), include_areas=False) == []  # behind
    south = sensors.onboard(room, (5.0, 5.0, -math.pi / 2))
    assert [(s.id, round(s.bearing, 6)) for s in south] == [("crate-1", 0.0)]


def test_onboard_sees_areas_and_respects_range(room):
    seen = sensors.onboard(room, (5.0, 5.0, math.atan2(3, -3)))
    area = [s for s in seen if s.cls == "area"]
    assert area and area[0].id == "area-A" and area[0].distance == pytest.approx(math.hypot(3, 3))
    assert sensors.onboard(room, (5.0, 5.0, 0.0), range_m=2.5) == []
    assert sensors.onboard(room, (5.0, 5.0, math.atan2(3, -3)), include_areas=False) == []


def test_onboard_occlusion_by_objects_and_walls(room):
    blocker = Obstacle.make("crate-2", "crate", 6.5, 5.0)
    scene = room.with_obstacle(blocker)
    assert [s.id for s in sensors.onboard(scene, (5.0, 5.0, 0.0))] == ["crate-2"]
    # A small crate hides only part of the barrel: the barrel stays visible.
    small = room.with_obstacle(Obstacle.make("crate-2", "crate", 6.5, 5.2, dims=(0.3, 0.3)))
    assert {s.id for s in sensors.onboard(small, (5.0, 5.0, 0.0))} == {"barrel-1", "crate-2"}
    # A wall between the robot and the barrel hides it.
    walled = dataclasses.replace(room, walls=room.walls + (((7.0, 3.0), (7.2, 3.0), (7.2, 7.0), (7.0, 7.0)),))
    assert sensors.onboard(walled, (5.0, 5.0, 0.0)) == []
    # The field of view is a parameter: 30 degrees to the left misses the barrel at 45.
    assert sensors.onboard(room, (5.0, 5.0, math.pi / 4), fov_deg=30) == []
    assert [s.id for s in sensors.onboard(room, (5.0, 5.0, math.pi / 4), fov_deg=100)] == ["barrel-1"]
