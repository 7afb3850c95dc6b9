"""The run's settings away from their defaults: the goal's radius and every ``Limits`` field.

Written against the public ``run()`` API with the proportional controller, so they
hold whatever controller or runner sits behind it.
"""

import math

import pytest

from inspectlang.interpreter import Limits, run
from inspectlang.language.ast import Execute, Program
from inspectlang.library import ControllerSpec, Goal, Library
from inspectlang.sim.rig import Rig
from tests.interpreter.test_interpreter import ring_library

AREA_2 = (2.5, 17.5)  # 15 m north of the start in area 1, straight up the west hall


@pytest.fixture(scope="module")
def rig():
    return Rig.load("default")


def with_radius(library: Library, goal: str, radius: float) -> Library:
    goals = dict(library.goals)
    g = goals[goal]
    goals[goal] = Goal(goal, g.x, g.y, radius=radius)
    return Library(goals=goals, controllers=library.controllers, start=library.start)


def drive_to_2(rig, library, **options):
    return run(Program([Execute("2")]), library, rig, controller="proportional", **options)


@pytest.mark.parametrize("radius", [0.3, 2.5])
def test_a_controller_stops_at_the_first_step_within_the_goals_radius(rig, radius):
    result = drive_to_2(rig, with_radius(ring_library(rig), "2", radius))
    assert result.completed and result.arrivals == ("2",)
    distances = [math.dist(p, AREA_2) for p in result.path[:, :2]]
    assert distances[-1] <= radius < distances[-2]  # stopped as soon as it was inside, no later


def test_a_wider_goal_is_reached_sooner(rig):
    library = ring_library(rig)
    times = [drive_to_2(rig, with_radius(library, "2", r)).time for r in (0.3, 1.0, 2.5)]
    assert times[0] > times[1] > times[2]
    assert times[1] - times[2] == pytest.approx(1.5, abs=0.3)  # 1.5 m less to drive at 1 m/s


def blocked_library(rig) -> Library:
    # origin -> 3 goes straight through the central module: the baseline pushes into its wall.
    goals = ring_library(rig).goals
    return Library(goals=goals, controllers={("origin", "3"): ControllerSpec("origin", "3")})


def test_stuck_after_is_how_long_the_robot_may_make_no_progress(rig):
    faults = {}
    for stuck_after in (3.0, 8.0):
        result = run(Program([Execute("3")]), blocked_library(rig), rig, controller="proportional",
                     limits=Limits(stuck_after=stuck_after))
        assert result.fault.reason == "stuck"
        assert f"moved less than 0.3 m in {stuck_after:.0f} s" in result.fault.message
        # In the last stuck_after seconds the robot stayed within 0.3 m of where they began.
        window = result.path[result.times >= result.time - stuck_after, :2]
        assert max(math.dist(p, window[0]) for p in window) <= 0.3
        faults[stuck_after] = result.time
    # The robot stops making progress at the same instant in both runs; the fault comes
    # stuck_after seconds later.
    assert faults[8.0] - faults[3.0] == pytest.approx(5.0, abs=0.25)


def test_stuck_distance_is_the_progress_that_counts(rig):
    # Driving 1 m/s is no progress when 100 m are asked for within 2 s.
    result = drive_to_2(rig, ring_library(rig), limits=Limits(stuck_after=2.0, stuck_distance=100.0))
    assert result.fault.reason == "stuck" and result.time == pytest.approx(2.1, abs=0.15)
    assert "moved less than 100.0 m in 2 s during origin -> 2" in result.fault.message
    assert drive_to_2(rig, ring_library(rig), limits=Limits(stuck_after=2.0)).completed


def time_limits(result) -> list[float]:
    return [e["time_limit"] for e in result.events if e["event"] == "controller_started"]


def test_default_time_limit_bounds_a_controller_with_no_demonstrated_duration(rig):
    result = drive_to_2(rig, ring_library(rig), limits=Limits(default_time_limit=4.0))
    assert time_limits(result) == [4.0]
    assert result.fault.reason == "time_limit" and result.time == pytest.approx(4.1, abs=0.15)
    assert "time limit of 4.0 s" in result.fault.message


def test_limit_factor_scales_the_demonstrated_duration(rig):
    library = ring_library(rig, durations={("origin", "2"): 4.0})
    slow = drive_to_2(rig, library, limits=Limits(limit_factor=1.5))
    assert time_limits(slow) == [6.0]
    assert slow.fault.reason == "time_limit" and slow.time == pytest.approx(6.1, abs=0.15)
    assert "time limit of 6.0 s" in slow.fault.message
    roomy = drive_to_2(rig, library, limits=Limits(limit_factor=5.0))  # 20 s for a 15 m hall
    assert time_limits(roomy) == [20.0] and roomy.completed


def test_a_collision_budget_above_zero_allows_that_many_contacts(rig):
    # Sliding along the module's wall is one long contact: a budget of 1 is not exceeded.
    result = run(Program([Execute("3")]), blocked_library(rig), rig, controller="proportional",
                 limits=Limits(collision_budget=1, stuck_after=3.0))
    assert result.collisions == 1 and result.fault.reason == "stuck"
    zero = run(Program([Execute("3")]), blocked_library(rig), rig, controller="proportional",
               limits=Limits(collision_budget=0, stuck_after=3.0))
    assert zero.fault.reason == "collisions" and zero.time < result.time
