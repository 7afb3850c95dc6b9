"""Collision counting when contact is broken and made again: a bounce is one collision.

The count feeds the interpreter's collision budget, the evaluation's collision
figures and the operator's ground truth, so a robot that eases off a wall and rolls
straight back in must not be charged twice, while a real second approach must be.
"""

import math

import pytest

from inspectlang.sim.physics import REBOUND_WINDOW, Action, Simulator

FACING_WEST_WALL = (2.0, 5.0, math.pi)  # 1.5 m from the west wall (wall:0), facing it
PRESSED_X = 0.5 + 0.5  # the wall's face plus half the robot's length


def pressed_on_the_wall(room) -> Simulator:
    sim = Simulator(room, start=FACING_WEST_WALL)
    for _ in range(40):
        sim.step(Action.FORWARD)
    assert sim.collision_events == [(pytest.approx(1.3), "wall:0")]
    assert sim.pose[0] == pytest.approx(PRESSED_X, abs=0.01)
    return sim


def test_a_bounce_off_a_wall_is_one_collision(room):
    sim = pressed_on_the_wall(room)
    xs = []
    for action in [(-0.1, 0.0)] + [Action.FORWARD] * 10:  # eases off for 0.1 s, rolls back in
        sim.step(action)
        xs.append(sim.pose[0])
    assert max(xs) > PRESSED_X + 0.002  # it did come off the wall...
    assert xs[-1] == pytest.approx(PRESSED_X, abs=0.01)  # ...and is back on it within 0.2 s
    assert sim.collisions == 1
    assert sim.collision_events == [(pytest.approx(1.3), "wall:0")]


def test_coming_back_after_the_rebound_window_is_a_second_collision(room):
    sim = pressed_on_the_wall(room)  # t = 4.0 s
    for action in [Action.BACKWARD] * 2 + [Action.FORWARD] * 10:
        sim.step(action)
    # off the wall at 4.1 s, back on it at 4.7 s: 0.6 s later, more than the window
    assert 4.7 - 4.1 > REBOUND_WINDOW
    assert sim.collisions == 2
    assert [label for _, label in sim.collision_events] == ["wall:0", "wall:0"]
    assert sim.collision_events[1][0] == pytest.approx(4.7, abs=0.15)


def test_repeated_bounces_each_within_the_window_stay_one_collision(room):
    sim = pressed_on_the_wall(room)
    for _ in range(4):
        for action in [(-0.1, 0.0)] + [Action.FORWARD] * 5:
            sim.step(action)
    assert sim.collisions == 1

