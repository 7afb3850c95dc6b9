"""What a run records and reports, read through the public ``run()`` API: the events and
their fields, the per-step arrays, the refusal and fault messages, and the run's inputs
(program file, seed, wheel noise, controller kind) reaching the simulation."""

import dataclasses
import json

import numpy as np
import pytest

from inspectlang.errors import CheckError
from inspectlang.interpreter import Limits, run
from inspectlang.language.ast import Execute, Program
from inspectlang.language.parser import parse
from inspectlang.sim.rig import Obstacle, Rig
from tests.interpreter.test_interpreter import ring_library


@pytest.fixture(scope="module")
def rig():
    return Rig.load("default")


def events(result, kind):
    return [e for e in result.events if e["event"] == kind]


def test_a_program_file_is_read_and_named(rig, tmp_path):
    path = tmp_path / "two.insp"
    path.write_text("execute(2)\nexecute(1)\n")
    result = run(str(path), ring_library(rig), rig, controller="proportional")
    assert result.completed and result.arrivals == ("2", "1")
    assert events(result, "program_started")[0]["program"] == str(path)


def test_the_start_event_records_the_runs_inputs(rig):
    result = run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional",
                 seed=7, actuation_noise=0.1)
    (started,) = events(result, "program_started")
    assert (started["seed"], started["actuation_noise"], started["controller"]) == (7, 0.1, "proportional")
    assert started["rig"] == rig.name and started["start"] == "origin"


def test_seed_and_wheel_noise_reach_the_simulation(rig):
    def drive(seed, noise):
        return run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional",
                   seed=seed, actuation_noise=noise).path

    quiet = drive(1, 0.0)
    assert np.array_equal(quiet, drive(2, 0.0))  # no noise: the seed does not matter
    noisy = drive(1, 0.2)
    assert not np.array_equal(noisy, quiet)
    assert np.array_equal(noisy, drive(1, 0.2)) and not np.array_equal(noisy, drive(2, 0.2))


def test_the_end_events_say_how_it_went(rig):
    result = run(parse("execute(2)\nexecute(3)\n"), ring_library(rig), rig, controller="proportional")
    (finished,) = events(result, "finished")
    assert finished["completed"] and finished["arrivals"] == ["2", "3"] and finished["collisions"] == 0
    durations = [e["duration"] for e in events(result, "controller_ended")]
    assert len(durations) == 2 and all(d == round(d, 3) and d > 10 for d in durations)
    assert durations[0] == pytest.approx(result.times[result.stages == 1][-1], abs=1e-9)


def test_per_step_arrays_line_up_with_the_stages(rig):
    result = run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional")
    steps = len(result.times)
    assert result.path.shape == (steps, 3) and result.aims.shape == (steps, 2)
    assert result.predicted.shape == (steps, 0, 2) and result.predicted.dtype == np.float64
    assert result.stages[0] == -1  # the start pose, before any controller runs
    assert np.all(result.stages[1:] == 1)  # the index of the controller_started event
    assert result.events[1]["event"] == "controller_started"
    assert np.all(np.isnan(result.aims[0]))  # nothing steered to before the first step
    np.testing.assert_array_equal(result.aims[1:], np.tile([2.5, 17.5], (steps - 1, 1)))  # goal 2


def test_a_refusal_lists_every_error_with_its_line(rig):
    program = parse("execute(3)\nexecute(4)\nexecute(2)\n", filename="bad.insp")
    with pytest.raises(CheckError) as info:
        run(program, ring_library(rig), rig, controller="proportional")
    err = info.value
    assert err.message == ("the checker rejects this program (2 errors): "
                           "line 1: no controller from origin to 3 was seen in the demonstrations; "
                           "line 3: no controller from 4 to 2 was seen in the demonstrations")
    assert (err.file, err.line, err.column) == ("bad.insp", 1, 1)
    with pytest.raises(CheckError, match=r"rejects this program \(1 error\): line 1"):
        run(parse("execute(3)\n"), ring_library(rig), rig, controller="proportional")


def test_a_fault_points_at_the_statement_and_is_in_the_events(rig):
    library = ring_library(rig, durations={("2", "3"): 2.0})
    result = run(parse("execute(2)\n    execute(3)\n"), library, rig, controller="proportional")
    fault = result.fault
    assert (fault.reason, fault.line, fault.column) == ("time_limit", 2, 5)
    (event,) = events(result, "fault")
    assert event["message"] == fault.message and event["reason"] == "time_limit"
    assert events(result, "finished")[0]["arrivals"] == ["2"]


def test_an_unknown_goal_fault_says_what_is_missing(rig):
    result = run(Program([Execute("9")]), ring_library(rig), rig, controller="proportional",
                 unchecked=True)
    assert result.fault.message.startswith(
        "goal '9' is not in the library, so the robot has nowhere to drive")
    assert result.fault.hint == "add the goal to library.toml"


def test_a_collision_is_an_event_at_the_robots_position(rig):
    blocked = dataclasses.replace(rig, obstacles=(Obstacle.make("c", "crate", 2.5, 10.0),), name="blocked")
    result = run(Program([Execute("2")]), ring_library(rig), blocked, controller="proportional",
                 limits=Limits(collision_budget=0))
    (hit,) = events(result, "collision")
    assert hit["count"] == 1
    assert (hit["x"], hit["y"]) == (round(result.path[-1, 0], 3), round(result.path[-1, 1], 3))
    assert result.fault.hint == ("the controller is driving into things; check the layout or "
                                 "retrain on demonstrations closer to it")


def test_the_clearance_baseline_sees_the_obstacle_the_plain_one_drives_into(rig):
    blocked = dataclasses.replace(rig, obstacles=(Obstacle.make("c", "crate", 2.5, 10.0),), name="blocked")
    paths = {}
    for kind in ("proportional", "proportional-clear"):
        result = run(Program([Execute("2")]), ring_library(rig), blocked, controller=kind,
                     limits=Limits(stuck_after=3.0))
        assert events(result, "controller_started")[0]["kind"] == kind
        paths[kind] = result.path
    assert np.abs(paths["proportional"][:, 0] - 2.5).max() < 0.01  # straight up the hall
    assert np.abs(paths["proportional-clear"][:, 0] - 2.5).max() > 0.2  # it swerves


def test_a_progress_bar_only_when_asked(rig, capfd):
    run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional")
    assert capfd.readouterr().err == ""
    run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional", progress=True)
    assert "running" in capfd.readouterr().err


def test_the_trace_file_holds_the_events(rig, tmp_path):
    result = run(Program([Execute("2")]), ring_library(rig), rig, controller="proportional",
                 trace=tmp_path / "run.jsonl")
    lines = [json.loads(line) for line in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert lines == [json.loads(json.dumps(e)) for e in result.events]


def test_mpc_falls_back_to_the_baseline_where_the_library_has_no_model(rig):
    result = run(Program([Execute("2")]), ring_library(rig), rig, controller="mpc")
    assert result.completed
    (started,) = events(result, "controller_started")
    assert started["kind"].startswith("proportional") and started["model"] is None


def test_the_baseline_ignores_a_model_the_library_names(rig):
    from inspectlang.library import ControllerSpec, Library

    library = ring_library(rig)
    controllers = dict(library.controllers)
    controllers[("origin", "2")] = ControllerSpec("origin", "2", model="models/origin-2.pt")
    library = Library(goals=library.goals, controllers=controllers)  # the file does not exist
    result = run(Program([Execute("2")]), library, rig, controller="proportional")
    assert result.completed
    (started,) = events(result, "controller_started")
    assert started["kind"] == "proportional" and started["model"] is None
