"""The inference evaluation: metrics against ground truth, table, both methods in one run."""

import numpy as np

from inspectlang.evaluate.inference import (edit_distance, evaluate, expected_sequence,
                                            inside_solid, markdown, summary)
from inspectlang.sim.rig import Rig


def test_edit_distance():
    assert edit_distance("1234", "1234") == 0
    assert edit_distance(["1", "2", "3"], ["1", "3"]) == 1
    assert edit_distance([], ["1", "2"]) == 2
    assert edit_distance("4231", "1234") == 2


def test_expected_sequence_opens_with_the_start_area(demos):
    demo = demos("default", 0)  # starts inside area 1
    assert expected_sequence(demo) == ("1", "2", "3", "2", "1")


def test_inside_solid_sees_walls_and_obstacles():
    rig = Rig.load("west_barrels")
    barrel = rig.obstacles[0]
    points = np.array([[10.0, 10.0], [0.2, 5.0], [barrel.x, barrel.y], [2.5, 2.5]])
    assert inside_solid(rig, points).tolist() == [True, True, True, False]


def test_one_run_scores_ours_and_the_baseline(shipped_net):
    scores = evaluate(["default"], 1, attribution=shipped_net, n_particles=400, route_length=2,
                      progress=False)
    assert [s.method for s in scores] == ["ours", "baseline", "baseline-areas"]
    assert scores[0].route == scores[1].route == scores[2].route
    assert set(scores[2].sequence) <= {"1", "2", "3", "4"}
    rows = summary(scores)
    assert [r["method"] for r in rows] == ["ours", "baseline", "baseline-areas"]
    table = markdown(scores)
    assert table.startswith("| method |") and "| default | baseline |" in table


def test_an_output_path_that_is_a_file_fails_before_any_work(tmp_path, capsys):
    from inspectlang.cli import main

    blocker = tmp_path / "ok.insp"
    blocker.write_text("execute(1)\n")
    assert main(["evaluate", "inference", "--out", str(blocker), "--seeds", "1", "--particles", "10",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{blocker}: error: --out must be a folder") and "Traceback" not in err
    assert blocker.read_text() == "execute(1)\n"


def test_hesitation_clear_reaches_the_scripted_operator_only():
    from inspectlang.evaluate.inference import RouteSettings, record_job
    from inspectlang.sim.operator import OperatorStyle, record_demo

    rig = Rig.load("default")
    routes = RouteSettings(route=("1", "2", "3"), hesitation_clear=1.5)
    demo = record_job(rig, 1, "scripted", routes)
    assert np.array_equal(demo.pose, record_demo(rig, "1 2 3", seed=1,
                                                  style=OperatorStyle(hesitation_clear=1.5)).pose)
    assert not np.array_equal(demo.pose, record_job(rig, 1, "scripted", RouteSettings(route=("1", "2", "3"))).pose)
    human = record_job(rig, 2, "human", routes)  # keeps its own rule for short stops
    assert np.array_equal(human.pose, record_job(rig, 2, "human", RouteSettings(route=("1", "2", "3"))).pose)


def test_a_negative_hesitation_clear_is_a_usage_error(capsys):
    from inspectlang.cli import main

    assert main(["evaluate", "inference", "--hesitation-clear", "-1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--hesitation-clear must be 0 or more metres, not -1" in err and "Traceback" not in err
