"""Physics: determinism, limits, walls that hold at top speed, collision counting."""

import math

import numpy as np
import pytest

from inspectlang.errors import SimulationError
from inspectlang.sim.physics import MAX_SPEED, MAX_TURN, Action, Simulator


def drive(sim, actions):
    poses = []
    for action in actions:
        sim.step(action)
        poses.append((*sim.pose, *sim.velocity))
    return np.array(poses)


ACTIONS = [Action.FORWARD] * 20 + [Action.LEFT] * 8 + [(0.7, -0.4)] * 15 + [Action.BACKWARD] * 5


def test_same_seed_and_inputs_give_bit_identical_trajectories(room):
    a = drive(Simulator(room, seed=3, actuation_noise=0.05), ACTIONS)
    b = drive(Simulator(room, seed=3, actuation_noise=0.05), ACTIONS)
    assert a.tobytes() == b.tobytes()
    c = drive(Simulator(room, seed=4, actuation_noise=0.05), ACTIONS)
    assert not np.array_equal(a, c)


def test_time_advances_at_ten_hertz(room):
    sim = Simulator(room)
    for _ in range(7):
        sim.step(Action.IDLE)
    assert sim.time == pytest.approx(0.7) and sim.steps == 7


def test_speed_and_turn_rate_stay_within_limits(default_rig):
    sim = Simulator(default_rig)
    speeds = drive(sim, [Action.FORWARD] * 30)[:, 3:5]
    assert np.hypot(*speeds.T).max() <= MAX_SPEED + 1e-9
    assert np.hypot(*speeds[-1]) == pytest.approx(MAX_SPEED)
    start = sim.pose[2]
    turns = drive(sim, [Action.LEFT] * 20)
    assert np.abs(turns[:, 5]).max() <= MAX_TURN + 1e-9
    assert sim.pose[2] - start == pytest.approx(2.0 - 0.125, abs=0.02)  # 0.25 s ramp-up
    drive(sim, [(50.0, -50.0)] * 10)
    assert abs(sim.velocity[2]) <= MAX_TURN + 1e-9


def test_forward_moves_along_the_heading(default_rig):
    sim = Simulator(default_rig)  # faces north in area 1
    x0, y0, _ = sim.pose
    drive(sim, [Action.FORWARD] * 30)
    x, y, _ = sim.pose
    assert abs(x - x0) < 1e-6 and y - y0 == pytest.approx(3.0 - 0.25, abs=0.02)


def test_a_robot_can_start_already_moving(default_rig):
    start = (2.5, 5.0, math.pi / 2)
    rolling = Simulator(default_rig, start=start, velocity=(0.0, 0.8, 0.0))
    still = Simulator(default_rig, start=start)
    assert rolling.velocity[1] == pytest.approx(0.8)
    rolling.step(Action.FORWARD)
    still.step(Action.FORWARD)
    assert rolling.pose[1] - start[1] > still.pose[1] - start[1] + 0.02  # it did not start from rest


@pytest.mark.parametrize("heading", [math.pi, 0.0, math.pi / 2, -math.pi / 2, 0.7 * math.pi])
def test_robot_never_passes_through_walls_at_top_speed(room, heading):
    sim = Simulator(room, start=(5.0, 5.0, heading))
    track = drive(sim, [Action.FORWARD] * 120)
    # The robot's half-width (0.335 m) is the least its centre can come to a wall.
    assert track[:, 0].min() >= 0.5 + 0.3 - 0.02 and track[:, 0].max() <= 9.5 - 0.3 + 0.02
    assert track[:, 1].min() >= 0.5 + 0.3 - 0.02 and track[:, 1].max() <= 9.5 - 0.3 + 0.02
    assert sim.collisions >= 1


def test_collisions_are_counted_once_per_contact(room):
    sim = Simulator(room, start=(2.0, 5.0, math.pi))  # 1.5 m from the west wall, facing it
    drive(sim, [Action.FORWARD] * 40)
    assert sim.collisions == 1 and sim.collision_events[0][1] == "wall:0"
    drive(sim, [Action.BACKWARD] * 20 + [Action.FORWARD] * 40)
    assert sim.collisions == 2
    assert sim.collision_events[0][0] == pytest.approx(1.2, abs=0.3)


def test_no_collision_in_free_driving(default_rig):
    sim = Simulator(default_rig)
    drive(sim, [Action.FORWARD] * 50 + [Action.RIGHT] * 16)
    assert sim.collisions == 0 and sim.collision_events == []


def test_bumped_obstacles_move_and_the_scene_follows(room):
    sim = Simulator(room, start=(6.5, 5.0, 0.0))  # barrel-1 at (8, 5) ahead
    assert sim.scene is room
    drive(sim, [Action.FORWARD] * 30)
    assert sim.collisions == 1 and sim.collision_events[0][1] == "barrel-1"
    moved = sim.scene.obstacle("barrel-1")
    # The bump nudges the barrel; the wheels' traction cannot shove it further.
    assert 8.002 < moved.x < 8.1 and sim.scene != room and room.obstacle("barrel-1").x == 8.0
    assert sim.pose[0] < moved.x - 0.35 - 0.5 + 0.02


@pytest.mark.parametrize("seed", [-1, 1.5, "3", None])
def test_a_bad_seed_is_a_clear_error(room, seed):
    with pytest.raises(SimulationError, match="seed must be a whole number >= 0") as info:
        Simulator(room, seed=seed)
    assert info.value.hint
    assert Simulator(room, seed=np.int64(2)).seed == 2


def test_faster_physics_is_allowed_and_slow_physics_refused(room):
    sim = Simulator(room, physics_hz=200)
    drive(sim, [Action.FORWARD] * 10)
    assert sim.substeps == 20
    with pytest.raises(SimulationError, match="physics_hz"):
        Simulator(room, physics_hz=50)


@pytest.mark.parametrize("bad", [7, True, "go", (1.0,), (float("nan"), 0.0), Action.CONTINUOUS])
def test_unknown_actions_are_rejected(room, bad):
    with pytest.raises(SimulationError):
        Simulator(room).step(bad)


def test_sensor_shortcuts_use_the_current_pose(room):
    sim = Simulator(room)
    assert sim.render_top_view().shape == (100, 100, 3)
    assert sim.crop().shape == (100, 100, 3)
    assert [s.id for s in sim.onboard()] == ["barrel-1"]
