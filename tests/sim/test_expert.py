"""The scripted operator as an expert asked from any state (DAgger's labels)."""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from inspectlang.sim.expert import Expert, expert_for
from inspectlang.sim.operator import Planner
from inspectlang.sim.rig import Obstacle, Rig


def test_labels_go_round_an_obstacle_on_the_straight_line_without_touching_it():
    rig = Rig.load("default").with_obstacle(Obstacle.make("b", "barrel", 2.5, 9.0))
    expert = Expert(rig, rig.goal_position("2"))
    future = expert.future((2.5, 6.0, math.pi / 2), (0.0, 0.5, 0.0), range(1, 80))
    barrel = np.array([2.5, 9.0])
    # The robot's half-width (0.34 m) and a margin: the operator aims 1.2 m ahead on its path,
    # so it cuts a little inside the planner's 0.8 m, as the recorded operator does.
    assert np.linalg.norm(future - barrel, axis=1).min() > rig.obstacle("b").radius + 0.45
    assert future[-1, 1] > 10.0  # and it keeps going north, past the barrel


def test_labels_follow_the_planners_own_path_and_timing_is_physical():
    rig = Rig.load("default")
    goal = rig.goal_position("2")
    expert = Expert(rig, goal)
    path = expert.path((2.5, 5.0))
    planned = Planner(rig).path((2.5, 5.0), goal)
    assert np.abs(path[:40] - planned[:40]).max() < 0.25  # the same way, up to grid ties
    future = expert.future((2.5, 5.0, math.pi / 2), (0.0, 0.0, 0.0), [10, 20, 30])
    steps = np.linalg.norm(np.diff(np.vstack([[2.5, 5.0], future]), axis=0), axis=1)
    assert np.all(steps <= 1.0 + 1e-6)  # never faster than the robot's 1 m/s
    assert steps[0] < steps[1]  # and it starts from rest


def test_facing_away_the_expert_turns_before_it_drives():
    rig = Rig.load("default")
    expert = Expert(rig, rig.goal_position("2"))
    future = expert.future((2.5, 5.0, -math.pi / 2), (0.0, 0.0, 0.0), [10, 20, 50])
    assert np.linalg.norm(future[0] - (2.5, 5.0)) < 0.3  # turning in place for the first second
    assert future[-1][1] > 5.5


def test_the_same_question_gets_the_same_answer():
    rig = Rig.load("heldout_crossing")
    a = Expert(rig, rig.goal_position("2")).future((2.6, 4.0, 1.0), (0.2, 0.3, 0.1), [10, 50])
    b = Expert(rig, rig.goal_position("2")).future((2.6, 4.0, 1.0), (0.2, 0.3, 0.1), [10, 50])
    assert np.array_equal(a, b)


def test_from_any_heading_the_label_gets_going_within_five_seconds():
    # Without the operator's heading noise, turn-then-go could step over its turn_off band and
    # swing to and fro on the spot for good; before the expert ended a turn where it overshoots,
    # the 5 s label here stood still from 17 headings of 72: DAgger taught standing still.
    rig = Rig.load("default")
    expert = Expert(rig, rig.goal_position("2"))
    still = []
    for heading in np.linspace(-math.pi, math.pi, 72, endpoint=False):
        future = expert.future((2.5, 5.0, heading), (0.0, 0.0, 0.0), [50])
        if np.linalg.norm(future[0] - (2.5, 5.0)) < 0.5:
            still.append(round(math.degrees(heading)))
    assert not still


@settings(max_examples=150, deadline=None)
@given(rig_name=st.sampled_from(["default", "heldout_clutter", "hard_weave"]),
       goal=st.sampled_from(["1", "2", "3", "4"]),
       where=st.tuples(st.floats(0.02, 0.98), st.floats(0.02, 0.98)),
       heading=st.floats(-math.pi, math.pi), speed=st.floats(0.0, 1.0), turn=st.floats(-1.0, 1.0))
def test_from_any_state_on_clear_floor_away_from_the_goal_the_label_moves(rig_name, goal, where,
                                                                           heading, speed, turn):
    # The same on any deck, from any pose and velocity: a 5 s label that stands still would teach
    # the model to hesitate. With the swinging replay, 356 of 1,547 such states on four decks stood
    # still.
    rig = Rig.load(rig_name)
    target = rig.goal_position(goal)
    xy = (where[0] * rig.width, where[1] * rig.height)
    expert = expert_for(rig, tuple(target))
    assume(expert.reachable_from(xy) and math.dist(xy, target) >= 3.0)
    velocity = (speed * math.cos(heading), speed * math.sin(heading), turn)
    future = expert.future((*xy, heading), velocity, [50])
    assert np.linalg.norm(future[0] - xy) > 0.5
