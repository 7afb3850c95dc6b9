"""Driving the robot: turning in place, arcs, wheel noise, command forms and their errors."""

import dataclasses
import math

import numpy as np
import pytest

from inspectlang.errors import SimulationError
from inspectlang.sim.physics import Action, Simulator
from inspectlang.sim.rig import Obstacle

CENTRE = (5.0, 5.0, 0.0)  # the middle of the 10 m room, facing east


def test_turning_in_place_does_not_move_the_robot(room):
    sim = Simulator(room, start=CENTRE)
    for _ in range(30):
        sim.step(Action.LEFT)
    x, y, theta = sim.pose
    assert math.dist((x, y), CENTRE[:2]) < 0.01
    assert theta == pytest.approx(3.0 - 0.125, abs=0.02)  # 1 rad/s after a 0.25 s ramp-up


def arc_radii(sim, steps=126):
    """Distance from the arc's centre, 1 m to the robot's left, after each step."""
    radii = []
    for _ in range(steps):
        sim.step((0.5, 0.5))  # 0.5 m/s at 0.5 rad/s: a circle of radius 1 m
        radii.append(math.dist(sim.pose[:2], (5.0, 6.0)))
    return np.array(radii[20:])  # after the ramp-up


def test_an_arc_command_drives_a_circle_of_radius_v_over_omega(room):
    sim = Simulator(room, start=CENTRE)
    radii = arc_radii(sim)
    assert np.all(np.abs(radii - 1.0) < 0.05)
    assert math.dist(sim.pose[:2], CENTRE[:2]) < 0.1  # once round (2 pi / 0.5 s): back at the start


def test_wheel_noise_perturbs_speed_and_turn_rate_independently(room):
    # Noise on v alone or on omega alone changes the turning radius; a common factor would not.
    radii = arc_radii(Simulator(room, start=CENTRE, seed=1, actuation_noise=0.3))
    assert np.abs(radii - 1.0).max() > 0.1


@pytest.mark.parametrize("action", [np.int64(1), np.int32(1), 1, Action.FORWARD])
def test_every_integer_form_of_an_action_drives(room, action):
    sim = Simulator(room, start=CENTRE)
    for _ in range(10):
        sim.step(action)
    assert sim.pose[0] - CENTRE[0] == pytest.approx(0.75, abs=0.05)


def test_a_bad_command_says_what_a_command_is(room):
    with pytest.raises(SimulationError) as info:
        Simulator(room).step("go")
    assert info.value.message == "unknown action 'go'"
    assert info.value.hint == "use Action.FORWARD/BACKWARD/LEFT/RIGHT/IDLE or (v, omega)"
    with pytest.raises(SimulationError) as info:
        Simulator(room).step((math.inf, 0.0))
    assert info.value.message == "command (inf, 0.0) is not finite"


def test_an_obstacle_against_a_wall_is_not_a_collision_of_the_robot(room):
    pressed = dataclasses.replace(room, obstacles=(Obstacle.make("b", "barrel", 9.2, 5.0),))
    sim = Simulator(pressed, start=CENTRE)
    for _ in range(10):
        sim.step(Action.IDLE)
    assert sim.collisions == 0 and sim.collision_events == []
