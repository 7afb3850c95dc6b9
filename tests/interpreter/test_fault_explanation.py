"""When a run fails, say why: the obstacle whose removal lets the stage reach its goal.

Layouts are built here so that exactly one obstacle causes the fault: the
proportional baseline drives straight at the goal, so a barrel on that line
stops it, while a crate off the line (a decoy the camera sees) does not.
"""

import dataclasses
import json

import pytest

from inspectlang.cli import main
from inspectlang.control.controllers import ProportionalController
from inspectlang.errors import ExplainError
from inspectlang.faults import (
    FaultExplanation, explain_trace, recorded_explanation, rewind_time,
)
from inspectlang.interpreter import Limits, run
from inspectlang.language.parser import parse
from inspectlang.library import ControllerSpec, Goal, Library
from inspectlang.sim.rig import Area, Obstacle, Rig

GOAL = (11.0, 4.0)
BARREL = Obstacle.make("barrel-1", "barrel", 6.0, 4.0)  # on the line from the start to the goal
DECOY = Obstacle.make("crate-1", "crate", 8.0, 6.6)  # in view, off the line
LIMITS = Limits(stuck_after=3.0)  # a quick stuck verdict keeps every run under a second


def _box(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def hall(*obstacles, walls=()) -> Rig:
    """A 14 m x 8 m room; the robot starts at (2, 4) facing the goal at (11, 4)."""
    outer = (_box(0, 0, 14, 0.5), _box(0, 7.5, 14, 8), _box(0, 0.5, 0.5, 7.5),
             _box(13.5, 0.5, 14, 7.5))
    return Rig("fault-hall", 14.0, 8.0, outer + tuple(walls), {"2": Area("2", *GOAL, 0.8)}, {},
               tuple(obstacles), (2.0, 4.0, 0.0))


def library(duration=None) -> Library:
    return Library(goals={"2": Goal("2", *GOAL, radius=0.8)},
                   controllers={("origin", "2"): ControllerSpec("origin", "2", duration=duration)})


PROGRAM = parse("execute(2)\n", filename="hall.insp")


@pytest.fixture(scope="module")
def blocked():
    """The barrel stops the baseline; its explanation and trace (written by the run)."""
    return hall(BARREL, DECOY)


@pytest.fixture(scope="module")
def stuck_run(blocked, tmp_path_factory):
    trace = tmp_path_factory.mktemp("fault") / "run.jsonl"
    return run(PROGRAM, library(), blocked, controller="proportional", limits=LIMITS, trace=trace)


def test_the_barrel_in_the_way_is_named_and_without_it_the_robot_arrives(stuck_run):
    assert stuck_run.fault.reason == "stuck"
    found = stuck_run.fault_explanation
    assert found.reproduced and [r.removed for r in found.helped] == ["barrel-1"]
    arrival = found.helped[0].time
    assert found.time < 10 and arrival > found.rewind
    assert found.headline() == (f"stuck at t = {found.time:.1f} s on origin -> 2 (line 1); "
                                f"without barrel-1 the robot reaches 2 at t = {arrival:.1f} s")
    # The decoy is a candidate (the camera sees it) and was tried, but is not blamed.
    assert [c.id for c in found.candidates] == ["barrel-1", "crate-1"]
    assert "near" in found.candidates[0].why and found.candidates[0].distance < 0.05
    assert {r.removed: r.reached for r in found.removals} == {"barrel-1": True, "crate-1": False}
    assert found.model is None and all(c.heat is None for c in found.candidates)  # no model
    assert found.controller == "proportional"


def test_stuck_rewinds_before_the_robot_stopped_making_progress(stuck_run):
    found = stuck_run.fault_explanation
    # lead (3 s) before the last progress, stuck_after (3 s) before the fault; not before 0.
    assert found.rewind == pytest.approx(max(0.0, found.time - 6.0), abs=0.11)


def test_the_trace_holds_the_explanation_in_its_fault_event(stuck_run):
    events = [json.loads(line) for line in stuck_run.trace.read_text().splitlines()]
    assert [e["event"] for e in events][-2:] == ["fault", "finished"]
    recorded = events[-2]["explanation"]
    assert recorded["helped"] == ["barrel-1"] and recorded["summary"] == \
        stuck_run.fault_explanation.headline()
    assert FaultExplanation.from_json(recorded) == stuck_run.fault_explanation
    assert recorded_explanation(stuck_run.trace) == stuck_run.fault_explanation


def test_worked_out_again_from_a_trace_it_is_the_same_finding(blocked, tmp_path):
    trace = tmp_path / "quiet.jsonl"
    result = run(PROGRAM, library(), blocked, controller="proportional", limits=LIMITS,
                 trace=trace, explain_fault=False)
    assert result.fault.reason == "stuck" and result.fault_explanation is None
    assert recorded_explanation(trace) is None
    again = explain_trace(trace, library(), rig=blocked)
    reference = run(PROGRAM, library(), blocked, controller="proportional", limits=LIMITS)
    assert again == reference.fault_explanation


def test_when_no_removal_helps_it_says_so(tmp_path):
    # A wall right across the room: the barrel beside the robot is tried, and nothing helps.
    rig = hall(Obstacle.make("barrel-1", "barrel", 6.6, 5.6), walls=[_box(7.0, 0.5, 7.3, 7.5)])
    result = run(PROGRAM, library(), rig, controller="proportional", limits=LIMITS)
    found = result.fault_explanation
    assert result.fault.reason == "stuck" and found.reproduced
    assert [c.id for c in found.candidates] == ["barrel-1"] and not found.helped
    assert found.headline().endswith("; no single removal helps: without barrel-1 the robot "
                                     "still does not reach 2")


def test_no_obstacle_near_says_there_is_nothing_to_remove():
    rig = hall(walls=[_box(7.0, 0.5, 7.3, 7.5)])
    found = run(PROGRAM, library(), rig, controller="proportional", limits=LIMITS).fault_explanation
    assert found.candidates == () and found.removals == ()
    assert "no obstacle was near the robot or in view" in found.headline()


def test_a_collision_fault_names_what_was_hit():
    result = run(PROGRAM, library(), hall(BARREL), controller="proportional",
                 limits=Limits(collision_budget=0))
    found = result.fault_explanation
    assert result.fault.reason == "collisions"
    assert [r.removed for r in found.helped] == ["barrel-1"]
    assert found.headline().startswith("over the collision budget at t = ")


def test_out_of_time_reruns_the_whole_stage():
    result = run(PROGRAM, library(duration=3.0), hall(BARREL), controller="proportional")
    found = result.fault_explanation
    assert result.fault.reason == "time_limit" and found.rewind == 0.0
    assert found.baseline.fault == "time_limit" and [r.removed for r in found.helped] == ["barrel-1"]


def test_a_fault_that_does_not_reproduce_blames_nothing(blocked):
    # The first controller stands still (stuck); every controller built after it drives.
    made = []

    def first_idles(transition, target, library):
        made.append(transition)
        controller = ProportionalController(target)
        if len(made) == 1:
            controller.command = lambda observation: (0.0, 0.0)
        return controller

    result = run(PROGRAM, library(), blocked.without_obstacle("barrel-1"), controller=first_idles,
                 limits=LIMITS)
    found = result.fault_explanation
    assert result.fault.reason == "stuck" and not found.reproduced and found.removals == ()
    assert "the fault did not reproduce, so no obstacle is blamed" in found.headline()
    assert found.controller == "first_idles"


def test_ctrl_c_and_unknown_goals_are_not_explained(blocked):
    result = run(parse("execute(9)\n"), library(), blocked, controller="proportional",
                 unchecked=True)
    assert result.fault.reason == "no_controller" and result.fault_explanation is None


def test_rewind_rules_per_reason(stuck_run):
    from inspectlang.faults import case_from_events

    case = case_from_events(stuck_run.events, stuck_run.times, stuck_run.path,
                            {"reason": "stuck", "time": 20.0, "from": "origin", "to": "2"},
                            program=PROGRAM, library=library(), rig=hall())
    assert rewind_time(case) == pytest.approx(20.0 - 3.0 - 3.0)  # Limits read from the trace
    assert rewind_time(dataclasses.replace(case, reason="collisions")) == pytest.approx(17.0)
    assert rewind_time(dataclasses.replace(case, reason="time_limit")) == 0.0
    assert rewind_time(dataclasses.replace(case, reason="collisions", time=1.0)) == 0.0


# ----- the command line -----------------------------------------------------------------------


@pytest.fixture
def files(blocked, tmp_path):
    library().save(tmp_path / "lib")
    (tmp_path / "rig.toml").write_text(blocked.to_toml())
    (tmp_path / "hall.insp").write_text("execute(2)\n")
    return tmp_path


def test_run_prints_the_finding_and_explain_fault_prints_it_again(files, capsys):
    trace = files / "run.jsonl"
    code = main(["run", str(files / "hall.insp"), "--library", str(files / "lib"),
                 "--rig", str(files / "rig.toml"), "--controller", "proportional",
                 "--trace", str(trace), "--quiet"])
    printed = capsys.readouterr()
    assert code == 1 and "fault:" in printed.err
    assert "; without barrel-1 the robot reaches 2 at t = " in printed.out
    assert "    without crate-1: " in printed.out  # every re-run is listed
    finding = printed.out[printed.out.index("stuck at t = "):]
    assert main(["explain", str(trace), "--fault", "-o", str(files / "why")]) == 0
    assert capsys.readouterr().out == finding
    assert json.loads((files / "why" / "fault.json").read_text())["helped"] == ["barrel-1"]


def test_explain_fault_works_it_out_when_the_run_did_not(files, capsys):
    trace = files / "quiet.jsonl"
    main(["run", str(files / "hall.insp"), "--library", str(files / "lib"), "--rig",
          str(files / "rig.toml"), "--controller", "proportional", "--trace", str(trace),
          "--quiet", "--no-explain-fault"])
    assert "without barrel-1" not in capsys.readouterr().out
    assert main(["explain", str(trace), "--fault"]) == 1
    assert "--library LIB" in capsys.readouterr().err
    assert main(["explain", str(trace), "--fault", "--library", str(files / "lib"),
                 "--rig", str(files / "rig.toml")]) == 0
    assert "without barrel-1 the robot reaches 2" in capsys.readouterr().out


def test_explain_fault_errors_name_the_trace(files, capsys):
    missing = files / "missing.jsonl"
    assert main(["explain", str(missing), "--fault"]) == 1
    assert str(missing) in capsys.readouterr().err
    damaged = files / "damaged.jsonl"
    damaged.write_text(json.dumps({"event": "fault", "reason": "stuck", "time": 1.0, "from": "a",
                                   "to": "b", "explanation": {"version": 1}}) + "\n")
    assert main(["explain", str(damaged), "--fault"]) == 1
    err = capsys.readouterr().err
    assert str(damaged) in err and "malformed" in err and "Traceback" not in err
    clean = files / "clean.jsonl"
    clean.write_text(json.dumps({"event": "finished", "completed": True}) + "\n")
    assert main(["explain", str(clean), "--fault"]) == 1
    assert "ended without a fault" in capsys.readouterr().err
    assert main(["explain", str(clean), "--fault", "--at", "1"]) == 2


def test_recorded_explanation_of_a_bad_trace_is_an_explain_error(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json\n")
    with pytest.raises(ExplainError) as info:
        recorded_explanation(bad)
    assert info.value.file == str(bad) and info.value.line == 1
