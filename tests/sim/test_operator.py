"""The scripted operator: reaches every area in order without collisions, reproducibly."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.errors import SimulationError
from inspectlang.sim import operator as operator_module
from inspectlang.sim.demo import Demonstration
from inspectlang.sim.operator import operator_future, record_demo
from inspectlang.sim.physics import Action
from inspectlang.sim.rig import Obstacle, Rig, list_rigs


def visited_in_order(demo):
    return [g for g, _ in demo.truth.arrivals] == list(demo.truth.route)


def assert_inside_each_area_in_order(demo):
    times = [t for _, t in demo.truth.arrivals]
    assert times == sorted(times)
    for goal, t in demo.truth.arrivals:
        i = int(round(t / 0.1))
        area = demo.rig.areas[goal]
        assert math.dist(demo.pose[i, :2], (area.x, area.y)) <= area.radius + 1e-9


@pytest.mark.parametrize("name", ["default"] + list_rigs("train"))
def test_operator_drives_the_ring_on_every_training_layout(name):
    for seed in (0, 1):
        demo = record_demo(name, "1 2 3 4 1", seed=seed, keep_left=bool(seed))
        assert visited_in_order(demo), demo.truth.arrivals
        assert_inside_each_area_in_order(demo)
        assert demo.truth.collisions == 0, demo.truth.collision_events


routes = st.lists(st.sampled_from("1234"), min_size=2, max_size=4).filter(
    lambda r: all(a != b for a, b in zip(r, r[1:])))


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), route=routes, keep_left=st.booleans())
def test_any_route_any_seed_on_default(default_rig, seed, route, keep_left):
    demo = record_demo(default_rig, route, seed=seed, keep_left=keep_left)
    assert visited_in_order(demo) and demo.truth.collisions == 0
    assert_inside_each_area_in_order(demo)


def test_same_seed_same_demo_different_seed_different(default_rig):
    a = record_demo(default_rig, "1 2", seed=11)
    b = record_demo(default_rig, "1 2", seed=11)
    c = record_demo(default_rig, "1 2", seed=12)
    assert a.pose.tobytes() == b.pose.tobytes() and np.array_equal(a.action, b.action)
    assert a.truth == b.truth
    assert len(a) != len(c) or not np.array_equal(a.pose, c.pose)


def test_velocities_match_the_motion(default_rig):
    demo = record_demo(default_rig, "1 2", seed=3)
    moved = np.diff(demo.pose, axis=0) / 0.1
    mean_velocity = 0.5 * (demo.velocity[1:] + demo.velocity[:-1])
    assert np.abs(moved - mean_velocity).max() < 0.1
    used = set(np.unique(demo.action))
    assert {Action.FORWARD, Action.IDLE} <= used and used <= {0, 1, 2, 3, 4}


def test_operator_pauses_in_each_area(default_rig):
    demo = record_demo(default_rig, "1 2", seed=4)
    arrive = int(round(demo.truth.arrivals[1][1] / 0.1))
    speed = np.hypot(*demo.velocity[arrive:, :2].T)
    assert (speed < 0.05).sum() >= 15  # at least 1.5 s still in area 2


def lane_pass(demo, waypoint):
    return np.min(np.hypot(*(demo.pose[:, :2] - demo.rig.waypoints[waypoint]).T))


def test_keep_left_takes_the_left_lane(default_rig):
    north = record_demo(default_rig, "1 2", seed=0, keep_left=True)
    south = record_demo(default_rig, "2 1", seed=0, keep_left=True, start=(2.5, 17.5, -math.pi / 2))
    assert lane_pass(north, "1W") < 0.7 and lane_pass(north, "1E") > 1.2
    assert lane_pass(south, "1E") < 0.7 and lane_pass(south, "1W") > 1.2


def test_blocked_lane_sends_the_operator_down_the_other(tmp_path):
    rig = Rig.load("east_barrier")  # a barrier covers waypoint 3E
    demo = record_demo(rig, "3 4", seed=0, keep_left=True, start=(17.5, 17.5, -math.pi / 2))
    assert demo.truth.collisions == 0 and visited_in_order(demo)
    assert lane_pass(demo, "3W") < 0.7
    with pytest.raises(SimulationError, match="'3E'.*blocked"):
        record_demo(rig, "3 3E 4", seed=0, start=(17.5, 17.5, 0.0))


def test_impossible_routes_fail_clearly(default_rig):
    with pytest.raises(SimulationError, match="no area or waypoint named '7'"):
        record_demo(default_rig, "1 7")
    with pytest.raises(SimulationError, match="empty"):
        record_demo(default_rig, "  ")
    # Barriers across the west and the south hall wall area 1 in.
    closed = default_rig.with_obstacle(Obstacle.make("w", "barrier", 2.5, 12.5, dims=(4.0, 0.3)))
    closed = closed.with_obstacle(Obstacle.make("s", "barrier", 10.0, 2.5, math.pi / 2, (4.0, 0.3)))
    with pytest.raises(SimulationError, match="no clear path to '2'"):
        record_demo(closed, "1 2")


def test_time_limit(default_rig):
    with pytest.raises(SimulationError, match="within 5 s"):
        record_demo(default_rig, "1 3", time_limit=5)


def test_interrupt_returns_what_was_recorded(default_rig, monkeypatch):
    real_step = operator_module.Simulator.step
    calls = {"n": 0}

    def step(self, action):
        calls["n"] += 1
        if calls["n"] > 50:
            raise KeyboardInterrupt
        real_step(self, action)

    monkeypatch.setattr(operator_module.Simulator, "step", step)
    demo = record_demo(default_rig, "1 2 3", interruptible=True)
    assert demo.options["interrupted"] and len(demo) == 51
    calls["n"] = 0
    with pytest.raises(KeyboardInterrupt):
        record_demo(default_rig, "1 2 3")


HORIZONS = (10, 20, 30, 40, 50)


@pytest.fixture(scope="module")
def hall_barrel():
    """The default deck with a barrel in the west hall (on the way from 1 to 2) and a crate far
    off in the east hall."""
    rig = Rig.load("default").with_obstacle(Obstacle.make("barrel-1", "barrel", 2.3, 10.0))
    return rig.with_obstacle(Obstacle.make("crate-1", "crate", 17.5, 10.0))


@pytest.mark.parametrize("keep_left", [False, True])
def test_operator_future_replays_the_recording(hall_barrel, keep_left):
    demo = record_demo(hall_barrel, "1 2 3", seed=3, keep_left=keep_left)
    errors = [np.linalg.norm(operator_future(demo, i, HORIZONS) - demo.pose[np.add(i, HORIZONS), :2],
                             axis=1).mean() for i in range(0, len(demo) - 50, 20)]
    # Off only by the recording's heading noise and hesitations, which the replay leaves out.
    assert np.median(errors) < 0.8, errors
    again = operator_future(demo, 100, HORIZONS)
    assert again.shape == (5, 2) and np.array_equal(again, operator_future(demo, 100, HORIZONS))
    # Past the end of the route it stands in the last area.
    end = operator_future(demo, len(demo) - 5, HORIZONS)
    assert np.allclose(end, demo.pose[-1, :2], atol=0.35)


@pytest.mark.parametrize("keep_left", [False, True])
def test_operator_future_answers_what_if(hall_barrel, keep_left):
    demo = record_demo(hall_barrel, "1 2", seed=3, keep_left=keep_left)
    before = int(np.argmax(demo.pose[:, 1] > 7.5))  # 2.5 m short of the barrel
    future = operator_future(demo, before, HORIZONS)
    without = {i: operator_future(demo, before, HORIZONS,
                                  dataclasses.replace(hall_barrel, obstacles=tuple(
                                      o for o in hall_barrel.obstacles if o.id != i)))
               for i in ("barrel-1", "crate-1")}
    assert np.linalg.norm(without["barrel-1"] - future) > 0.2  # it drives round the barrel
    assert np.array_equal(without["crate-1"], future)  # a crate in another hall changes nothing


def test_only_the_scripted_operator_can_answer(hall_barrel):
    demo = record_demo(hall_barrel, "1 2", seed=3)
    by_hand = Demonstration(demo.t, demo.pose, demo.velocity, demo.action, demo.rig, operator="teleop")
    with pytest.raises(SimulationError, match="only a recording by the scripted operator.*'teleop'"):
        operator_future(by_hand, 10, HORIZONS)
    no_route = Demonstration(demo.t, demo.pose, demo.velocity, demo.action, demo.rig)
    with pytest.raises(SimulationError, match="keeps no route"):
        operator_future(no_route, 10, HORIZONS)


def _idle_near_but_outside_areas(demo, margin):
    """Steps the operator stood idle (hesitating) within ``margin`` m outside an area's rim."""
    idle = demo.action == int(Action.IDLE)
    xy = demo.pose[:, :2]
    ring = np.zeros(len(xy), bool)
    for a in demo.rig.areas.values():
        d = np.hypot(xy[:, 0] - a.x, xy[:, 1] - a.y)
        ring |= (d > a.radius) & (d <= a.radius + margin)
    return int((idle & ring).sum())


def test_hesitation_clear_keeps_the_scripted_hesitations_out_of_the_areas():
    from inspectlang.sim.operator import OperatorStyle

    often = OperatorStyle(hesitation_rate=0.05)
    anywhere = record_demo("default", "1 2 3 4 1", seed=0, style=often)
    clear = record_demo("default", "1 2 3 4 1", seed=0,
                        style=dataclasses.replace(often, hesitation_clear=1.5))
    assert _idle_near_but_outside_areas(anywhere, 1.0) > 0  # the default hesitates by the areas
    assert _idle_near_but_outside_areas(clear, 1.0) == 0
    assert visited_in_order(clear) and clear.truth.collisions == 0


def test_the_replay_turns_and_drives_on_from_any_heading(hall_barrel):
    # Turn-then-go is bang-bang at 1 rad/s: the heading moves 0.1 rad a step, more than the
    # 0.08 rad band where a turn ends. The recorded operator's heading noise breaks the to-and-fro
    # that can start there; the noise-free replay ends a turn where it overshoots instead. Before
    # it did, from 22 headings in 72 here it had moved less than 0.5 m after 8 s.
    demo = record_demo(hall_barrel, "1 2", seed=3)
    index = int(np.argmax(demo.pose[:, 1] > 6.0))  # in the west hall, on the way to 2
    still = []
    for heading in np.linspace(-math.pi, math.pi, 72, endpoint=False):
        pose = demo.pose.copy()
        pose[index, 2] = heading
        turned = dataclasses.replace(demo, pose=pose, velocity=np.zeros_like(demo.velocity))
        future = operator_future(turned, index, [80])
        if np.linalg.norm(future[0] - pose[index, :2]) < 0.5:
            still.append(round(math.degrees(heading)))
    assert not still
