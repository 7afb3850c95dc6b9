"""`evaluate explain`: the simulator's truth about obstacles ahead against the explanations."""

import json
import math
import shutil

import pytest

from inspectlang.artefacts.segments import write_segments
from inspectlang.cli import main
from inspectlang.errors import ExplainError
from inspectlang.evaluate.explain import evaluate, markdown
from inspectlang.sim.sensors import obstacles_ahead
from inspectlang.tour import explain_tour_frame
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Obstacle
from tests.explain import scene


@pytest.fixture(scope="module")
def labelled_library(files, tmp_path_factory):
    """The test library with the demonstration inside it and labelled 1->2 throughout."""
    lib = tmp_path_factory.mktemp("eval") / "lib"
    shutil.copytree(files / "lib", lib)
    (lib / "demos").mkdir()
    shutil.copy(files / "demo.npz", lib / "demos" / "east.npz")
    write_segments(lib, {"demos/east.npz": [("1", "2", 0, 30)]})
    return lib


@pytest.fixture(scope="module")
def scripted_library(files, tmp_path_factory):
    """The test library with a recording by the scripted operator itself on the scene (a shorter
    barrier, so that it can get past), its first 4 s labelled 1->2."""
    rig = scene.rig(Obstacle.make("barrier-1", "barrier", 4.5, 3.2, math.pi / 2, (1.2, 0.3)))
    lib = tmp_path_factory.mktemp("oracle") / "lib"
    shutil.copytree(files / "lib", lib)
    record_demo(rig, "1", seed=0).save(lib / "demos" / "operator.npz")
    write_segments(lib, {"demos/operator.npz": [("1", "2", 0, 40)]})
    return lib


def test_oracle_asks_the_operator_what_it_would_have_done(scripted_library, labelled_library):
    result = evaluate(scripted_library, step=5, oracle=True, progress=False)
    ahead = result.ahead_frames
    assert ahead and all(r.operator_flagged == ("barrier-1",) for r in ahead)
    # The barrel behind the wall is in the crop, but the operator's path never comes near it.
    assert all(r.operator_heat["barrel-1"] == 0.0 for r in result.records)
    assert all(max(r.operator_heat.values()) == 1.0 for r in ahead)  # normalised per frame
    assert result.operator_detection_rate == 1.0
    assert result.operator_agreement == result.detection_rate  # the operator always detects here
    assert "Ground truth" in markdown(result) and "flags an obstacle ahead on 100.0% of" in markdown(result)
    # A demonstration the operator did not record gets no answer, and the table says so.
    plain = evaluate(labelled_library, step=10, oracle=True, progress=False)
    assert plain.records and all(r.operator_flagged is None for r in plain.records)
    assert plain.operator_detection_rate is None
    assert "cannot say what it would have done" in markdown(plain)
    assert "Ground truth" not in markdown(evaluate(scripted_library, step=20, progress=False))


def test_obstacles_ahead_is_the_corridor_the_robot_faces():
    rig = scene.rig()
    assert obstacles_ahead(rig, scene.POSE) == ("barrier-1",)
    assert obstacles_ahead(rig, (2.0, 3.0, math.pi)) == ()  # facing away
    assert obstacles_ahead(rig, (0.9, 3.0, 0.0)) == ()  # 3.6 m away: beyond 3 m
    # Facing the barrel across the wall: in the corridor, but behind the wall.
    toward_barrel = (7.5, 3.5, math.atan2(6.0 - 3.5, 6.0 - 7.5))
    assert obstacles_ahead(rig, toward_barrel, reach=4.0) == ()
    assert obstacles_ahead(rig, toward_barrel, reach=4.0, visible_only=False) == ("barrel-1",)


def test_evaluation_flags_the_barrier_and_nothing_unseen(labelled_library, tmp_path):
    result = evaluate(labelled_library, step=5, frames_file=tmp_path / "frames.jsonl", progress=False)
    assert [r.index for r in result.records] == [0, 5, 10, 15, 20, 25]
    assert all(r.ahead == ("barrier-1",) for r in result.records)
    assert result.detection_rate >= 0.8
    assert result.unseen_rate == 0.0
    assert all(r.ahead_heat >= 0.8 for r in result.records if r.detected)
    assert result.detection_at(0.0) == 1.0 and result.detection_at(0.8) == result.detection_rate
    # The barrier is the only visible obstacle, so it always ranks first.
    assert all(r.ahead_first for r in result.records) and result.ranked_first_rate == 1.0
    lines = (tmp_path / "frames.jsonl").read_text().splitlines()
    assert len(lines) == 6 and json.loads(lines[0])["transition"] == ["1", "2"]
    table = markdown(result)
    assert "| 1->2 | 6 | 6 |" in table and "must be 0" in table
    assert "hottest obstacle the camera sees on 100.0% of those frames" in table


def test_evaluate_explain_command(labelled_library, tmp_path, capsys):
    out = tmp_path / "eval"
    code = main(["evaluate", "explain", "--library", str(labelled_library), "--step", "10",
                 "--no-progress", "--out", str(out)])
    assert code == 0
    assert (out / "explain.md").read_text() == capsys.readouterr().out
    assert len((out / "frames.jsonl").read_text().splitlines()) == 3
    code = main(["evaluate", "explain", "--library", str(labelled_library), "--step", "10",
                 "--ahead-only", "--no-progress", "--out", str(out)])
    assert code == 0 and "only frames with an obstacle ahead" in capsys.readouterr().out
    code = main(["evaluate", "explain", "--library", str(labelled_library), "--step", "10",
                 "--oracle", "--no-progress", "--out", str(out)])
    assert code == 0 and "the operator cannot say" in capsys.readouterr().out
    code = main(["evaluate", "explain", "--library", str(labelled_library), "--step", "0"])
    assert code == 2 and "--step" in capsys.readouterr().err


def test_tour_frame_summary(files, labelled_library, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(files / "run.jsonl", run / "trace_mpc.jsonl")
    shutil.copy(files / "run.npz", run / "trace_mpc.npz")
    summary = explain_tour_frame(labelled_library, run, scene.rig(), tmp_path / "explain")
    assert [o["id"] for o in summary["salient"]] == ["barrier-1"]
    assert summary["time"] is not None and "barrier-1" in summary["text"]
    for name, _ in summary["figures"]:
        assert (tmp_path / "explain" / name).is_file()
    assert summary["counterfactual"]["max_divergence_m"] > 1.0


def test_an_output_path_that_is_a_file_fails_before_any_work(labelled_library, tmp_path, capsys):
    blocker = tmp_path / "ok.insp"
    blocker.write_text("execute(1)\n")
    assert main(["evaluate", "explain", "--library", str(labelled_library), "--out", str(blocker),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{blocker}: error: --out must be a folder") and "Traceback" not in err


def test_a_library_without_models_is_an_error_not_zero_frames(labelled_library, tmp_path, capsys):
    bare = tmp_path / "bare"
    shutil.copytree(labelled_library, bare)
    shutil.rmtree(bare / "models")
    toml = bare / "library.toml"
    toml.write_text("\n".join(l for l in toml.read_text().splitlines() if not l.startswith("model")))
    assert main(["evaluate", "explain", "--library", str(bare), "--out", str(tmp_path / "ev"),
                 "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "the library has no behaviour models" in err and "inspectlang train" in err
    assert not (tmp_path / "ev" / "explain.md").exists()


def test_worker_processes_explain_the_same_frames_and_a_rerun_resumes(labelled_library, tmp_path):
    from dataclasses import replace

    frames = tmp_path / "frames.jsonl"
    here = evaluate(labelled_library, step=10, frames_file=frames, progress=False, resume=True)
    there = evaluate(labelled_library, step=10, progress=False, workers=2, chunk=3)  # one task
    untimed = lambda result: [replace(r, seconds=0.0) for r in result.records]  # noqa: E731
    assert len(here.records) == 3 and untimed(here) == untimed(there)
    frames.write_text(frames.read_text().splitlines()[0] + "\n")  # as if stopped after one frame
    again = evaluate(labelled_library, step=10, frames_file=frames, progress=False, resume=True)
    assert again.records[0] == here.records[0]  # kept, timing and all
    assert untimed(again) == untimed(here) and len(frames.read_text().splitlines()) == 3


def test_the_saliency_rule_reaches_every_frame_and_is_part_of_the_settings(labelled_library, tmp_path,
                                                                          capsys):
    """A rule named on the command line explains the frames by that rule, here and in workers,
    and records explained by the other rule are not reused."""
    from dataclasses import replace

    untimed = lambda result: [replace(r, seconds=0.0) for r in result.records]  # noqa: E731
    frames = tmp_path / "frames.jsonl"
    objects = evaluate(labelled_library, step=10, frames_file=frames, progress=False, resume=True)
    pixels = evaluate(labelled_library, step=10, frames_file=frames, progress=False, resume=True,
                      saliency="pixels")
    settings = json.loads(frames.with_name("frames.settings.json").read_text())
    assert settings["saliency"] == "pixels" and pixels.saliency == "pixels"
    assert all(r.ahead_change > 1.0 for r in objects.records)  # metres, as removal measures it
    assert all(r.ahead_change is None for r in pixels.records)
    there = evaluate(labelled_library, step=10, progress=False, workers=2, chunk=3, saliency="pixels")
    assert untimed(there) == untimed(pixels)
    code = main(["evaluate", "explain", "--library", str(labelled_library), "--step", "10",
                 "--saliency", "pixels", "--no-progress", "--out", str(tmp_path / "eval")])
    assert code == 0 and "saliency rule: pixels" in capsys.readouterr().out
    with pytest.raises(ExplainError, match="no saliency rule"):
        evaluate(labelled_library, step=10, progress=False, saliency="heat")
