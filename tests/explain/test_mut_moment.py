"""Reading moments of recordings and picking the tour's moments, without a trained model: the
helpers the mutation run of the explain package found tested only end to end (issue 22).

Which controller runs at a moment of a trace or of a demonstration (past the last arrival
too), the hint for a trace of a rig that is not shipped, and the tour's candidate moments
(a learned controller running with an obstacle ahead, thinned evenly) and its fallback.
"""

import numpy as np
import pytest

from inspectlang.errors import ExplainError
from inspectlang.explain import load_moment
from inspectlang.interpreter import RunResult, write_trace
from inspectlang.library import ControllerSpec, Goal, Library
from inspectlang.sim.demo import Demonstration
from tests.explain import scene

STEPS = 30
EVENTS = ({"event": "program_started", "time": 0.0, "rig": "explain-test"},
          {"event": "controller_started", "time": 0.0, "from": "origin", "to": "1"},
          {"event": "controller_ended", "time": 0.3, "from": "origin", "to": "1"},
          {"event": "controller_started", "time": 0.3, "from": "1", "to": "2"},
          {"event": "controller_ended", "time": 2.0, "from": "1", "to": "2"},
          {"event": "finished", "time": 2.9, "completed": True})


def _drive_east():
    """Straight east along y = 3 at 0.6 m/s from x = 1.4, toward the scene's barrier (x = 4.5)."""
    t = np.arange(STEPS) * 0.1
    pose = np.column_stack([1.4 + 0.6 * t, np.full(STEPS, 3.0), np.zeros(STEPS)])
    return t, pose, np.tile([0.6, 0.0, 0.0], (STEPS, 1))


def _trace(folder, events=EVENTS, name="run.jsonl"):
    t, pose, _ = _drive_east()
    write_trace(RunResult(True, None, 2.9, 0, pose, list(events), times=t), folder / name)
    return folder / name


def _library(*pairs, model=("1", "2")):
    goals = {"1": Goal("1", 2.0, 3.0, radius=0.35), "2": Goal("2", 10.0, 10.0), "3": Goal("3", 10.0, 2.0)}
    return Library(goals=goals, controllers={p: ControllerSpec(*p, "models/m.pt" if p == model else None)
                                             for p in pairs})


def test_a_trace_moment_names_the_controller_running_then(tmp_path):
    trace = _trace(tmp_path)
    rig = scene.rig()
    at = {time: load_moment(trace, time, rig=rig).transition for time in (0.1, 0.3, 1.0, 1.9, 2.5)}
    assert at == {0.1: ("origin", "1"), 0.3: ("1", "2"), 1.0: ("1", "2"), 1.9: ("1", "2"), 2.5: None}


def test_a_trace_of_a_rig_that_is_not_shipped_asks_for_its_file(tmp_path):
    events = ({**EVENTS[0], "rig": "no-such-rig"},) + EVENTS[1:]
    with pytest.raises(ExplainError) as caught:
        load_moment(_trace(tmp_path, events), 1.0)
    assert caught.value.message == "the trace was recorded on rig 'no-such-rig', which is not a shipped rig"
    assert caught.value.hint == "pass --rig with that rig's TOML file"


def _demo(tmp_path):
    t, pose, velocity = _drive_east()
    Demonstration(t, pose, velocity, np.zeros(STEPS, int), scene.rig(), seed=0).save(tmp_path / "demo.npz")
    return tmp_path / "demo.npz"


def test_past_the_last_arrival_a_demonstration_drives_the_one_controller_leaving_that_goal(tmp_path):
    """The drive reaches goal 1 (x = 1.65 m, step 5) and goes on: before, origin -> 1; after, the
    only controller that leaves 1, and no guess when two do."""
    demo = _demo(tmp_path)
    one_way = _library(("origin", "1"), ("1", "2"))
    assert load_moment(demo, 0.2, one_way).transition == ("origin", "1")
    assert load_moment(demo, 2.0, one_way).transition == ("1", "2")
    two_ways = _library(("origin", "1"), ("1", "2"), ("1", "3"))
    assert load_moment(demo, 0.2, two_ways).transition == ("origin", "1")
    assert load_moment(demo, 2.0, two_ways).transition is None
    assert load_moment(demo, 2.0).transition is None  # no library, no labels


def test_the_tours_candidate_moments_are_learned_driving_with_an_obstacle_ahead(tmp_path):
    """Every 5th step while the learned controller 1 -> 2 runs (0.3 s to 2.0 s) with the barrier
    ahead, thinned evenly to ``candidates``; the fallback is the middle of that stage."""
    from inspectlang.sim.sensors import obstacles_ahead
    from inspectlang.tour import _tour_moments

    trace = _trace(tmp_path)
    rig = scene.rig()
    _, pose, _ = _drive_east()
    assert all(obstacles_ahead(rig, p) for p in pose[::5])  # the barrier is ahead all along
    library = _library(("origin", "1"), ("1", "2"))
    times, fallback = _tour_moments(trace, library, rig, candidates=30)
    assert times == pytest.approx([0.5, 1.0, 1.5])
    assert fallback == pytest.approx((0.3 + 2.0) / 2)
    thinned, _ = _tour_moments(trace, library, rig, candidates=2)
    assert thinned == pytest.approx([0.5, 1.5])  # the first and the last, evenly
    # Without an obstacle ahead there are no candidates, only the fallback.
    assert _tour_moments(trace, library, scene.rig(barrier=None, barrel=None), 30) == ([], pytest.approx(1.15))
    # Without a learned controller there is nothing to explain.
    assert _tour_moments(trace, _library(("origin", "1"), ("1", "2"), model=None), rig, 30) == ([], None)


def test_the_tour_explains_the_candidate_where_removing_a_salient_obstacle_ahead_moves_most(tmp_path):
    """Of the candidate moments, the tour explains the one where taking a salient obstacle in the
    robot's way out of the scene moves the prediction most, in metres: the objects rule's heat is
    relative, 1 for the top object of every frame (an untrained model: only the choice matters)."""
    from inspectlang.control.models import BehaviourModel, ModelSpec
    from inspectlang.explain import explain_moment
    from inspectlang.sim.sensors import obstacles_ahead
    from inspectlang.tour import _most_telling

    BehaviourModel.new(ModelSpec(("1", "2"), channels=3), seed=4).save(tmp_path / "lib" / "models" / "m.pt")
    _library(("origin", "1"), ("1", "2")).save(tmp_path / "lib")
    library = Library.load(tmp_path / "lib")
    trace, rig = _trace(tmp_path), scene.rig()
    times = [0.5, 1.0, 1.5, 2.5]  # the last one after the learned stage: no controller to explain
    scores = {}
    for at in times[:3]:
        moment, explanation, _ = explain_moment(trace, at, library, transition=("1", "2"), rig=rig)
        ahead = set(obstacles_ahead(rig, moment.pose))
        scores[at] = max((o.change for o in explanation.explained if o.id in ahead), default=-1.0)
    moment, explanation = _most_telling(trace, times[:3], library, rig)
    assert len(set(scores.values())) == 3  # the choice is not decided by a tie
    assert moment.time == pytest.approx(max(scores, key=scores.get))
    assert explanation.transition == ("1", "2")
    with pytest.raises(ExplainError, match="no controller is known to be running at 2.5 s"):
        _most_telling(trace, times, library, rig)
