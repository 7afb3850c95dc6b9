"""The control evaluation's figures: per split and controller, faults counted, deviation measured."""

import numpy as np

from inspectlang.evaluate.control import ControlEvaluation, RunRecord, markdown, path_deviation


def _record(split, controller, completed, collisions=0, time=100.0, fault=None, rig="r"):
    return RunRecord(rig=rig, split=split, program="p.insp", controller=controller, seed=0,
                     completed=completed, fault=fault, time=time, collisions=collisions,
                     deviation=0.5, arrivals=3, expected=3)


RECORDS = (
    _record("heldout", "mpc", True, time=180.0),
    _record("heldout", "mpc", True, time=200.0),
    _record("heldout", "proportional", False, collisions=2, time=20.0, fault="stuck"),
    _record("heldout", "proportional", True, time=150.0),
    _record("train", "mpc", False, collisions=1, fault="time_limit"),
)


def test_summary_rows_per_split_and_controller_training_first():
    rows = ControlEvaluation(RECORDS).summary()
    assert [(r["split"], r["controller"]) for r in rows] == [
        ("train", "mpc"), ("heldout", "mpc"), ("heldout", "proportional")]
    mpc, baseline = rows[1], rows[2]
    assert mpc["completion"] == 1.0 and mpc["time"] == 190.0 and mpc["collision_free"] == 1.0
    assert baseline["completion"] == 0.5 and baseline["collisions"] == 1.0
    assert baseline["time"] == 150.0  # time counts completed runs only
    assert baseline["faults"] == "stuck 1"


def test_markdown_table_lists_every_row_and_the_per_rig_breakdown():
    text = markdown(ControlEvaluation(RECORDS))
    assert "| heldout | mpc | 2 | 100 % | 0.00 | 100 % | 190.0 | 0.50 | - |" in text
    assert "| train | mpc | 1 | 0 % | 1.00 | 0 % | - | 0.50 | time_limit 1 |" in text
    assert "Per rig:" in text and "| heldout | r | proportional |" in text


def test_path_deviation_is_mean_distance_to_the_nearest_demonstrated_point():
    demonstrated = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert path_deviation(np.array([[0.0, 1.0], [10.0, 3.0]]), demonstrated) == 2.0
    assert np.isnan(path_deviation(np.zeros((2, 2)), np.zeros((0, 2))))


def test_the_operator_row_drives_the_dry_runs_goals_on_the_same_layout(tmp_path):
    """``--controllers operator``: the scripted operator drives the goals the program's dry run
    reaches, without inspection stops, and its time is the one the controllers are held to."""
    from inspectlang.evaluate.control import evaluate

    library = tmp_path / "lib"
    library.mkdir()
    (library / "library.toml").write_text(
        'start = "origin"\nrig = "default"\n\n[goals.1]\nx = 2.5\ny = 2.6\nkind = "visiting"\n\n'
        '[goals.2]\nx = 2.5\ny = 17.5\nkind = "visiting"\n\n[[controllers]]\nfrom = "origin"\n'
        'to = "1"\n\n[[controllers]]\nfrom = "1"\nto = "2"\nduration = 19.2\n\n[[controllers]]\n'
        'from = "2"\nto = "1"\nduration = 19.2\n')
    program = tmp_path / "p.insp"
    program.write_text("execute(1)\nrepeat 2 {\n    execute(2)\n    execute(1)\n}\n")
    result = evaluate(library, ["default"], [program], 1, ("operator", "proportional"), workers=1,
                      progress=False, jitter=False)
    operator = next(r for r in result.records if r.controller == "operator")
    assert operator.completed and operator.collisions == 0
    assert operator.arrivals == operator.expected == 5
    # Exactly the scripted operator's own drive of those goals from the rig's start, no stops.
    from inspectlang.sim.operator import OperatorStyle, record_demo

    drive = record_demo("default", ["1", "2", "1", "2", "1"], seed=0,
                        style=OperatorStyle(pause=(0.0, 0.0)))
    assert operator.time == round(float(drive.t[-1]), 2)
    assert np.hypot(*np.diff(drive.pose[:, :2], axis=0).T).sum() > 55  # it drove the 4 legs
    assert [row["controller"] for row in result.summary()] == ["proportional", "operator"]
