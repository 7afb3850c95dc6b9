"""The files of a library folder, each through its one owner module (issue 21, docs/files.md)."""

import json
from types import SimpleNamespace

import pytest

from inspectlang.artefacts import goals, segments, sidecar
from inspectlang.artefacts.segments import Segment
from inspectlang.errors import InferenceError, ModelError


def test_segments_round_trip_from_segments_or_tuples(tmp_path):
    labelled = [("demos/a.npz", [Segment("origin", "1", 0, 40), ("1", "2", 40, 90)]),
                ("demos/b.npz", [])]
    path = segments.write_segments(tmp_path, labelled)
    assert path == tmp_path / segments.FILENAME
    assert json.loads(path.read_text())["version"] == segments.VERSION
    assert path.read_text().endswith("\n")
    assert segments.load_segments(tmp_path) == [Segment("origin", "1", 0, 40, "demos/a.npz"),
                                                Segment("1", "2", 40, 90, "demos/a.npz")]


def test_a_mapping_and_pairs_write_the_same_file(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    segments.write_segments(tmp_path / "a", {"d.npz": [("1", "2", 0, 5)]})
    segments.write_segments(tmp_path / "b", [("d.npz", [("1", "2", 0, 5)])])
    assert (tmp_path / "a" / segments.FILENAME).read_bytes() == \
        (tmp_path / "b" / segments.FILENAME).read_bytes()


def _result():
    goal = SimpleNamespace(name="1", x=2.123456, y=3.0, kind="visiting", spread=0.1, support=4,
                           saliency=0.9)
    demo = SimpleNamespace(name="d1", sequence=("1",), symbols=("1",), peaks=[5], peak_labels=("1",),
                           neff=[99.123], segments=(Segment("origin", "1", 0, 5),))
    return SimpleNamespace(goals={"1": goal}, demos=(demo,), rig="default",
                           config=SimpleNamespace(baseline=False))


def test_goals_document_and_its_reader(tmp_path):
    path = goals.write_goals(tmp_path / goals.FILENAME, _result())
    text = path.read_text()
    assert text.endswith("\n") and text.count("\n") == 1  # one line, as `infer -o` always wrote
    data = goals.load_goals(path)
    assert data["version"] == 1 and data["method"] == "ours" and data["sequence"] == ["1"]
    assert data["goals"]["1"]["x"] == 2.1235
    assert data["demos"][0]["segments"] == [{"from": "origin", "to": "1", "start": 0, "end": 5}]


def test_goals_reader_refuses_other_files(tmp_path):
    (tmp_path / "x.json").write_text('{"version": 2}')
    with pytest.raises(InferenceError, match="version-1 goals file"):
        goals.load_goals(tmp_path / "x.json")
    with pytest.raises(InferenceError, match="not found"):
        goals.load_goals(tmp_path / "none.json")


def test_behaviour_sidecar_round_trip_and_fingerprint(tmp_path):
    weights = tmp_path / "models" / "1-2.pt"
    weights.parent.mkdir()
    side = sidecar.write_behaviour(weights, sha256="ab", spec={"transition": ["1", "2"]},
                                   training={"fingerprint": "f00"})
    assert side == tmp_path / "models" / "1-2.json"
    meta = sidecar.read_behaviour(weights)
    assert meta["format"] == sidecar.BEHAVIOUR_FORMAT and meta["weights"] == "1-2.pt"
    assert sidecar.training_fingerprint(weights) == "f00"
    side.write_text("[]")
    assert sidecar.training_fingerprint(weights) is None
    with pytest.raises(ModelError, match="not an inspectlang behaviour model"):
        sidecar.read_behaviour(weights)


def test_attribution_sidecar_is_the_file_name_plus_json(tmp_path):
    net = tmp_path / "attribution.pt"
    assert sidecar.attribution_path(net) == tmp_path / "attribution.pt.json"
    with pytest.raises(ModelError, match="missing beside the network"):
        sidecar.read_attribution(net, dict)
    sidecar.write_attribution(net, {"size": 8}, {"epochs": 3})
    meta, spec = sidecar.read_attribution(net, lambda raw: raw["size"])
    assert spec == 8 and meta["epochs"] == 3 and meta["format"] == sidecar.ATTRIBUTION_FORMAT
