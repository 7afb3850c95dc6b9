"""`inspectlang explain` end to end, and reading moments from demonstrations and traces."""

import json
import shutil

import pytest

from inspectlang.cli import main
from inspectlang.errors import ExplainError
from inspectlang.explain import explain_moment, load_moment
from inspectlang.library import Library
from tests.explain import scene


def test_explain_writes_pictures_and_json(files, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["explain", str(files / "demo.npz"), "--at", "1.0", "--library", str(files / "lib"),
                 "--remove", "barrier-1", "--add", "crate@9,2", "-o", str(out)])
    assert code == 0
    assert {p.name for p in out.iterdir()} == {"explanation.png", "counterfactual.png",
                                               "explanation.json"}
    assert (out / "explanation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((out / "explanation.json").read_text())
    assert data["kind"] == "demonstration" and data["explanation"]["transition"] == ["1", "2"]
    assert [o["id"] for o in data["explanation"]["explained"]] == ["barrier-1"]
    edits = [e["description"] for e in data["counterfactual"]["edits"]]
    assert edits == ["remove barrier-1", "add crate at (9, 2)"]
    assert data["counterfactual"]["divergence_m"][-1]["metres"] > 2.0
    printed = capsys.readouterr().out
    assert "barrier-1 (barrier)" in printed and "counterfactual" in printed


def test_transition_defaults_to_the_segment_at_that_time(files):
    moment = load_moment(files / "demo.npz", 1.0, Library.load(files / "lib"))
    assert moment.transition == ("1", "2") and moment.index == 10
    assert moment.pose == pytest.approx(scene.POSE) and moment.velocity == pytest.approx(scene.VELOCITY)


def test_trace_moment_reads_the_running_controller(files):
    moment = load_moment(files / "run.jsonl", 1.0, rig=files / "rig.toml")
    assert moment.kind == "trace" and moment.transition == ("1", "2")
    assert moment.pose == pytest.approx(scene.POSE)
    assert moment.velocity == pytest.approx(scene.VELOCITY, abs=1e-9)  # from the poses
    early = load_moment(files / "run.npz", 0.1, rig=files / "rig.toml")
    assert early.transition == ("origin", "1")
    _, explanation, _ = explain_moment(files / "run.jsonl", 1.0, Library.load(files / "lib"),
                                       rig=files / "rig.toml")
    assert [o.id for o in explanation.explained] == ["barrier-1"]


def test_trace_of_an_unknown_rig_asks_for_one(files):
    with pytest.raises(ExplainError, match="rig 'explain-test', which is not a shipped rig") as caught:
        load_moment(files / "run.jsonl", 1.0)
    assert "--rig" in caught.value.hint


@pytest.mark.parametrize("argv, message", [
    (["--remove", "crate-9"], "no object 'crate-9'"),
    (["--move", "barrel-1@4"], "--move takes ID@X,Y"),
    (["--at", "99"], "outside the recording"),
    (["--transition", "1_2"], "--transition takes A-B"),
    (["--transition", "origin-1"], "no behaviour model for origin -> 1"),
])
def test_bad_requests_are_clear_errors(files, tmp_path, capsys, argv, message):
    base = ["explain", str(files / "demo.npz"), "--at", "1.0", "--library", str(files / "lib"),
            "-o", str(tmp_path / "out")]
    code = main(base + argv)
    err = capsys.readouterr().err
    assert code in (1, 2) and message in err and "Traceback" not in err
    assert not (tmp_path / "out" / "explanation.json").exists()


def test_no_model_error_names_what_has_one(files):
    with pytest.raises(ExplainError) as caught:
        explain_moment(files / "demo.npz", 0.0, Library.load(files / "lib"), transition=("origin", "1"))
    assert "1-2" in caught.value.hint


@pytest.mark.parametrize("under_file", [False, True])
def test_an_output_path_that_is_a_file_is_a_usage_error(files, tmp_path, capsys, under_file):
    blocker = tmp_path / "ok.insp"
    blocker.write_text("execute(1)\n")
    out = blocker / "sub" if under_file else blocker
    code = main(["explain", str(files / "demo.npz"), "--at", "1.0", "--library", str(files / "lib"),
                 "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"{out}: error: -o/--out must be a folder")
    assert "Traceback" not in err and blocker.read_text() == "execute(1)\n"


@pytest.mark.parametrize("argv, message", [
    (["--add", "barrel@abc"], "--add takes CLASS@X,Y[,THETA], not 'barrel@abc'"),
    (["--remove", "a b"], "--remove takes an object id"),
    (["--transition", "xx"], "--transition takes A-B"),
])
def test_malformed_edit_flags_are_usage_errors(files, tmp_path, capsys, argv, message):
    code = main(["explain", str(files / "demo.npz"), "--at", "1.0", "--library", str(files / "lib"),
                 "-o", str(tmp_path / "out")] + argv)
    assert code == 2 and message in capsys.readouterr().err


def test_an_unknown_class_reads_with_the_right_article(files, tmp_path, capsys):
    code = main(["explain", str(files / "demo.npz"), "--at", "1.0", "--library", str(files / "lib"),
                 "-o", str(tmp_path / "out"), "--add", "elephant@1,2"])
    assert code == 1 and "cannot add an 'elephant': no such object class" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_corrupted_trace_arrays_are_a_clear_error(files, tmp_path, damage):
    shutil.copy(files / "run.jsonl", tmp_path / "t.jsonl")
    whole = (files / "run.npz").read_bytes()
    (tmp_path / "t.npz").write_bytes(whole[:len(whole) // 2] if damage == "truncated" else b"")
    with pytest.raises(ExplainError) as caught:
        load_moment(tmp_path / "t.jsonl", 1.0, rig=files / "rig.toml")
    assert str(caught.value).startswith(f"{tmp_path / 't.npz'}: error: trace arrays are corrupted")
    assert "--trace" in caught.value.hint
