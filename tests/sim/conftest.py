"""Small hand-made rigs for sim tests."""

import pytest

from inspectlang.sim.rig import Rig

# A 10 m x 10 m room: outer walls 0.5 m thick, one area, a barrel, a crate.
ROOM = """
name = "room"
width = 10.0
height = 10.0

[start]
x = 5.0
y = 5.0
theta = 0.0

[[walls]]
points = [[0.0, 0.0], [0.5, 0.0], [0.5, 10.0], [0.0, 10.0]]
[[walls]]
points = [[9.5, 0.0], [10.0, 0.0], [10.0, 10.0], [9.5, 10.0]]
[[walls]]
points = [[0.5, 0.0], [9.5, 0.0], [9.5, 0.5], [0.5, 0.5]]
[[walls]]
points = [[0.5, 9.5], [9.5, 9.5], [9.5, 10.0], [0.5, 10.0]]

[areas.A]
x = 2.0
y = 8.0
radius = 1.0

[waypoints]
W = [8.0, 2.0]

[[obstacles]]
id = "barrel-1"
class = "barrel"
x = 8.0
y = 5.0

[[obstacles]]
id = "crate-1"
class = "crate"
x = 5.0
y = 2.0
"""


@pytest.fixture(scope="session")
def room() -> Rig:
    return Rig.from_toml(ROOM, file="room.toml")


@pytest.fixture(scope="session")
def default_rig() -> Rig:
    return Rig.load("default")
