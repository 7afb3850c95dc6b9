"""The interpreter with the proportional controller as a real stand-in: semantics, faults, traces."""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from inspectlang.control.controllers import ProportionalController
from inspectlang.errors import CheckError
from inspectlang.interpreter import Limits, run
from inspectlang.language.ast import (
    Break, Call, Compare, Const, Def, Execute, If, Palindrome, Program, Repeat,
)
from inspectlang.language.expand import expand
from inspectlang.language.parser import parse
from inspectlang.library import ControllerSpec, Goal, Library
from inspectlang.sim.rig import Obstacle, Rig

RING = ["1", "2", "3", "4"]  # adjacent corners are joined by a straight hall


@pytest.fixture(scope="module")
def rig():
    return Rig.load("default")


def ring_library(rig, durations=None):
    """Every hall in both directions, staying put, and origin (area 1) to anywhere adjacent."""
    goals = {n: Goal(n, a.x, a.y, radius=a.radius) for n, a in rig.areas.items()}
    pairs = [(a, b) for i, a in enumerate(RING) for b in (RING[i - 1], RING[(i + 1) % 4], a)]
    pairs += [("origin", "1"), ("origin", "2"), ("origin", "4")]
    durations = durations or {}
    return Library(goals=goals, controllers={p: ControllerSpec(*p, duration=durations.get(p))
                                             for p in pairs})


PROGRAMS = [
    Program([Execute("2"), Execute("3"), Execute("4")]),
    Program([Palindrome(["1", "2", "3"])]),
    Program([Execute("1"), Repeat(2, [Palindrome(["2", "3"]), Execute("1")])]),
    Program([Const("N", 2), Def("west", [Execute("2"), Execute("1")]),
             Repeat("N", [Call("west"), Repeat(2, [Execute("4"), Execute("1")])])]),
]


@pytest.mark.parametrize("program", PROGRAMS, ids=["sequence", "palindrome", "nested", "procedure"])
def test_arrival_order_is_the_dry_run(rig, program):
    result = run(program, ring_library(rig), rig, controller="proportional")
    assert result.completed and result.fault is None
    assert list(result.arrivals) == expand(program)
    assert result.collisions == 0


@st.composite
def ring_walks(draw):
    """A walk along the ring from area 1: each step to a neighbour or staying put."""
    walk, here = [], 0
    for _ in range(draw(st.integers(1, 5))):
        here = (here + draw(st.sampled_from([-1, 0, 1]))) % 4
        walk.append(RING[here])
    return walk


@settings(max_examples=6, deadline=None)
@given(walk=ring_walks(), repeats=st.integers(1, 2))
def test_arrival_order_is_the_dry_run_for_random_walks(rig, walk, repeats):
    # repeat n { palindrome(walk) } comes back to walk[0] each round, so every move is a hall.
    program = Program([Execute("1"), Execute(walk[0]), Repeat(repeats, [Palindrome(walk)])])
    result = run(program, ring_library(rig), rig, controller="proportional")
    assert result.completed
    assert list(result.arrivals) == expand(program)


TIMER = """\
const T = 40
repeat 10 {
    execute(2)
    execute(1)
    if timer() > T {
        break
    }
}
execute(4)
"""


def test_break_on_a_timer_leaves_the_loop_once_time_is_up(rig):
    result = run(parse(TIMER, filename="timer.insp"), ring_library(rig), rig,
                 controller="proportional")
    assert result.completed
    conditions = [e for e in result.events if e["event"] == "condition"]
    assert [c["value"] for c in conditions] == [c["time"] > 40 for c in conditions]
    assert conditions[-1]["value"] and not any(c["value"] for c in conditions[:-1])
    rounds = len(conditions)
    assert list(result.arrivals) == ["2", "1"] * rounds + ["4"]
    assert [e["line"] for e in result.events if e["event"] == "break"] == [6]


def test_events_and_stages_say_what_ran_where(rig):
    program = parse("execute(2)\nexecute(3)\n", filename="two.insp")
    result = run(program, ring_library(rig), rig, controller="proportional")
    kinds = [e["event"] for e in result.events]
    assert kinds == ["program_started", "controller_started", "controller_ended",
                     "controller_started", "controller_ended", "finished"]
    started = [e for e in result.events if e["event"] == "controller_started"]
    assert [(e["from"], e["to"], e["line"]) for e in started] == [("origin", "2", 1), ("2", "3", 2)]
    # Every recorded step after the first belongs to a stage, in order.
    stage_of_step = [result.events[i]["to"] for i in result.stages[1:]]
    assert stage_of_step == sorted(stage_of_step) and set(stage_of_step) == {"2", "3"}
    assert len(result.path) == len(result.times) == len(result.stages)
    assert np.hypot(*(result.path[-1, :2] - [17.5, 17.5])) <= 1.0


def test_checker_rejection_refuses_to_start(rig):
    program = parse("execute(3)\n", filename="diag.insp")  # origin -> 3 was never demonstrated
    with pytest.raises(CheckError) as info:
        run(program, ring_library(rig), rig, controller="proportional")
    assert info.value.line == 1 and "--unchecked" in info.value.hint


def test_time_limit_fault_writes_the_partial_trace(rig, tmp_path):
    library = ring_library(rig, durations={("2", "3"): 2.0})  # limit 6 s for a 15 s hall
    program = parse("execute(2)\nexecute(3)\nexecute(4)\n", filename="slow.insp")
    trace = tmp_path / "run.jsonl"
    result = run(program, library, rig, controller="proportional", trace=trace)
    assert not result.completed and result.fault.reason == "time_limit"
    assert result.fault.line == 2 and result.fault.stage.destination == "3"
    assert "2 -> 3" in str(result.fault) and "6.0 s" in str(result.fault)
    assert result.fault.message.count("2 -> 3 (line 2)") == 1  # the stage is named once
    assert "--limit-factor F" in result.fault.hint
    assert result.arrivals == ("2",)
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert [e["event"] for e in events][-2:] == ["fault", "finished"]
    assert events[-2]["reason"] == "time_limit" and events[-2]["to"] == "3"
    poses = np.load(trace.with_suffix(".npz"))
    assert poses["pose"].shape == (len(result.path), 3)
    assert np.array_equal(poses["pose"], result.path)


def _with(rig, obstacles):
    import dataclasses

    return dataclasses.replace(rig, obstacles=tuple(obstacles), name="blocked")


def test_driving_into_a_wall_is_a_stuck_fault(rig):
    # origin -> 3 goes straight through the central module: the baseline pushes at its wall.
    library = ring_library(rig)
    library = Library(goals=library.goals, controllers={("origin", "3"): ControllerSpec("origin", "3")})
    result = run(Program([Execute("3")]), library, rig, controller="proportional",
                 limits=Limits(stuck_after=5.0))
    assert result.fault.reason == "stuck"
    assert result.collisions >= 1 and result.time < 60


def test_collision_budget_stops_the_run(rig):
    blocked = _with(rig, [Obstacle.make(f"c{i}", "crate", x, 10.0) for i, x in enumerate((1.2, 2.4, 3.6))])
    result = run(Program([Execute("2")]), ring_library(rig), blocked, controller="proportional",
                 limits=Limits(collision_budget=0))
    assert result.fault.reason == "collisions" and result.collisions == 1
    assert result.path[-1, 1] < 10.0


def test_ctrl_c_is_a_clean_fault_with_the_stage(rig):
    def interrupt_second(event):
        if event["event"] == "controller_started" and event["to"] == "3":
            raise KeyboardInterrupt

    result = run(Program([Execute("2"), Execute("3")]), ring_library(rig), rig,
                 controller="proportional", on_event=interrupt_second)
    assert result.fault.reason == "interrupted" and result.arrivals == ("2",)
    assert result.events[-1]["event"] == "finished" and not result.events[-1]["completed"]


def test_unchecked_run_of_an_unknown_goal_faults_clearly(rig):
    result = run(Program([Execute("9")]), ring_library(rig), rig, controller="proportional",
                 unchecked=True)
    assert result.fault.reason == "no_controller" and "'9'" in result.fault.message


def test_custom_controller_factory_is_used(rig):
    made = []

    def factory(transition, target, library):
        made.append(transition)
        return ProportionalController(target)

    result = run(Program([Execute("2"), Execute("1")]), ring_library(rig), rig, controller=factory)
    assert result.completed and made == [("origin", "2"), ("2", "1")]


def test_same_seed_same_run(rig):
    program = Program([Palindrome(["2", "3"])])
    a = run(program, ring_library(rig), rig, controller="proportional", seed=4)
    b = run(program, ring_library(rig), rig, controller="proportional", seed=4)
    assert np.array_equal(a.path, b.path) and a.events == b.events
