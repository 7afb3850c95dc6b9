"""Rig TOML: shipped layouts, round trips, validation errors naming file and key."""

import dataclasses
import math

import pytest

from inspectlang.errors import RigError
from inspectlang.sim import geometry
from inspectlang.sim.rig import Obstacle, Rig, list_rigs, training_rigs

from .conftest import ROOM


def test_default_rig_follows_the_spec(default_rig):
    rig = default_rig
    assert (rig.width, rig.height) == (20.0, 20.0) and rig.split == "default"
    assert rig.obstacles == ()
    assert list(rig.areas) == ["1", "2", "3", "4"]
    assert set(rig.waypoints) == {"1W", "1E", "2N", "2S", "3E", "3W", "4S", "4N"}
    # Areas at the corners, visited clockwise 1 -> 2 -> 3 -> 4 around the deck centre.
    angles = [math.atan2(a.y - 10, a.x - 10) for a in rig.areas.values()]
    steps = [geometry.wrap_angle(b - a) for a, b in zip(angles, angles[1:] + angles[:1])]
    assert all(s < 0 for s in steps)
    # Lane waypoints sit in their hall: 1W west of 1E, 2N north of 2S, ...
    w = rig.waypoints
    assert w["1W"][0] < w["1E"][0] and w["2N"][1] > w["2S"][1]
    assert w["3E"][0] > w["3W"][0] and w["4S"][1] < w["4N"][1]
    assert rig.keep_left[("1", "2")] == "1W" and rig.keep_left[("2", "1")] == "1E"


def test_corridor_is_about_four_metres_wide(default_rig):
    module = max(default_rig.walls, key=lambda w: abs(geometry.signed_area(w)))
    xs = [p[0] for p in module]
    assert min(xs) - 0.5 == pytest.approx(4.0)


@pytest.mark.parametrize("name", list_rigs())
def test_every_shipped_rig_loads_and_round_trips(name):
    rig = Rig.load(name)
    again = Rig.from_toml(rig.to_toml())
    assert again == rig and hash(again) == hash(rig)
    assert again.to_toml() == rig.to_toml()


def test_splits_hold_training_and_held_out_layouts():
    train, heldout = list_rigs("train"), list_rigs("heldout")
    assert len(train) >= 5 and len(heldout) >= 2
    assert all(Rig.load(n).obstacles for n in train + heldout)
    assert not set(heldout) & set(training_rigs())
    assert "default" in training_rigs()
    classes = {o.cls for n in train for o in Rig.load(n).obstacles}
    assert classes == {"barrel", "barrier", "crate"}


def test_a_training_layout_blocks_a_lane():
    def blocked(rig):
        return [w for w, p in rig.waypoints.items()
                if any(o.penetration(geometry.circle_polygon(*p, 0.1)) > 0 for o in rig.obstacles)]
    assert any(blocked(Rig.load(n)) for n in list_rigs("train"))


def test_rig_is_hashable_and_edits_give_new_values(room):
    moved = room.with_obstacle_moved("barrel-1", 7.0, 7.0)
    assert moved != room and moved.obstacle("barrel-1").x == 7.0
    assert room.obstacle("barrel-1").x == 8.0
    removed = room.without_obstacle("crate-1")
    assert [o.id for o in removed.obstacles] == ["barrel-1"]
    added = removed.with_obstacle(room.obstacle("crate-1"))
    assert added == dataclasses.replace(room, obstacles=(room.obstacles[0], room.obstacles[1]))
    assert hash(added) == hash(room)
    with pytest.raises(RigError, match="no obstacle 'nope'"):
        room.without_obstacle("nope")


def test_obstacle_defaults_follow_the_class():
    assert Obstacle.make("b", "barrel", 1, 1).shape == "circle"
    crate = Obstacle.make("c", "crate", 1, 1)
    assert crate.shape == "box" and crate.dims == (1.0, 1.0)


def test_load_by_path(tmp_path):
    path = tmp_path / "room.toml"
    path.write_text(ROOM)
    assert Rig.load(path).name == "room"
    assert Rig.load(str(path)).obstacle("crate-1").cls == "crate"


def test_load_tolerates_a_byte_order_mark(tmp_path):
    path = tmp_path / "room.toml"
    path.write_bytes(b"\xef\xbb\xbf" + ROOM.encode())
    assert Rig.load(path).name == "room"


def test_unknown_rig_names_the_shipped_ones():
    with pytest.raises(RigError) as info:
        Rig.load("no_such_rig")
    assert "default" in str(info.value)
    with pytest.raises(RigError, match="not found"):
        Rig.load("missing/rig.toml")


def _replace(old: str, new: str) -> str:
    assert old in ROOM
    return ROOM.replace(old, new, 1)


BAD = {
    "unknown top-level key": ("colour = 1\n" + ROOM, "colour", "unknown key"),
    "unknown obstacle key": (_replace('class = "barrel"', 'class = "barrel"\ncolor = "red"'),
                             "obstacles[0].color", "unknown key"),
    "missing field": (_replace("width = 10.0\n", ""), "width", "missing"),
    "missing area coordinate": (_replace("x = 2.0\n", ""), "areas.A.x", "missing"),
    "overlapping obstacles": (_replace("x = 5.0\ny = 2.0", "x = 8.3\ny = 5.2"),
                              "obstacles[1]", "overlap"),
    "area inside a wall": (_replace("x = 2.0\ny = 8.0", "x = 1.2\ny = 8.0"), "areas.A", "wall"),
    "obstacle in a wall": (_replace("x = 8.0\ny = 5.0", "x = 9.4\ny = 5.0"), "obstacles[0]", "wall"),
    "unknown class": (_replace('"barrel"', '"boulder"'), "obstacles[0].class", "unknown obstacle"),
    "not a number": (_replace("radius = 1.0", 'radius = "big"'), "areas.A.radius", "number"),
    "concave wall": (_replace("[[0.0, 0.0], [0.5, 0.0], [0.5, 10.0], [0.0, 10.0]]",
                              "[[0.0, 0.0], [0.5, 0.0], [0.2, 5.0], [0.5, 10.0], [0.0, 10.0]]"),
                     "walls[0].points", "convex"),
    "start in an obstacle": (_replace("x = 5.0\ny = 5.0", "x = 5.0\ny = 2.2"), "start", "start"),
    "waypoint in a wall": (_replace("W = [8.0, 2.0]", "W = [9.8, 2.0]"), "waypoints.W", "wall"),
    "duplicate id": (_replace('id = "crate-1"', 'id = "barrel-1"'), "obstacles[1].id", "duplicate"),
    "deck too large": (_replace("width = 10.0", "width = 1e6"), "width", "over the 200 m"),
    "bad split": (_replace('name = "room"', 'name = "room"\nsplit = "test"'), "split", "split"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_validation_errors_name_file_and_key(case):
    text, key, words = BAD[case]
    with pytest.raises(RigError) as info:
        Rig.from_toml(text, file="bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml")
    assert f"'{key}'" in message and words in message
    assert info.value.hint, "every rig error says what to do"


def test_toml_syntax_error_has_a_line():
    with pytest.raises(RigError) as info:
        Rig.from_toml(ROOM.replace("width = 10.0", "width = = 10"), file="bad.toml")
    assert info.value.line == 3 and str(info.value).startswith("bad.toml:3")
    assert "fix the TOML syntax" in info.value.hint


def test_unknown_key_error_points_at_its_line():
    with pytest.raises(RigError) as info:
        Rig.from_toml("colour = 1\n" + ROOM, file="bad.toml")
    assert info.value.line == 1


@pytest.mark.parametrize("case,line", [("overlapping obstacles", 34), ("area inside a wall", 20),
                                       ("unknown obstacle key", 31), ("missing area coordinate", 20),
                                       ("start in an obstacle", 6)])
def test_layout_errors_point_at_the_table(case, line):
    with pytest.raises(RigError) as info:
        Rig.from_toml(BAD[case][0], file="bad.toml")
    assert info.value.line == line, str(info.value)
