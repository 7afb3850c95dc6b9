"""Inference on scripted demonstrations: sequences, goal positions, library, bad input."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from inspectlang.errors import InferenceError
from inspectlang.inference.build import build_library, infer, sequences_from_demos
from inspectlang.library import Library

from .conftest import ROUTE, SEQUENCE, SMALL


@pytest.mark.parametrize("rig", ["default", "west_barrels"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sequence_equals_the_route_and_visiting_goals_lie_in_their_areas(demos, shipped_net, rig, seed):
    demo = demos(rig, seed)
    result = infer([demo], attribution=shipped_net, config=SMALL, progress=False)
    assert list(result.demos[0].sequence) == list(SEQUENCE)
    for name in set(ROUTE):
        goal, area = result.goals[name], demo.rig.areas[name]
        assert goal.kind == "visiting"
        assert np.hypot(goal.x - area.x, goal.y - area.y) <= area.radius


def test_two_layouts_share_names_and_the_json_is_complete(demos, shipped_net):
    a, b = demos("default", 0), demos("west_barrels", 1)
    result = infer([a, b], attribution=shipped_net, config=SMALL, progress=False, names=["a", "b"])
    doc = result.to_json()
    assert [d["sequence"] for d in doc["demos"]] == [list(SEQUENCE)] * 2
    assert doc["sequence"] == [list(SEQUENCE)] * 2
    assert {"x", "y", "kind", "spread", "support"} <= set(doc["goals"]["2"])
    assert len(doc["demos"][0]["neff"]) == len(a.t)
    json.dumps(doc)  # plain data


def test_library_build_writes_goals_transitions_demos_and_segments(demos, shipped_net, tmp_path):
    a, b = demos("default", 0), demos("west_barrels", 1)
    files = []
    for i, d in enumerate((a, b)):
        files.append(d.save(tmp_path / f"demo{i}.npz"))
    library = build_library(files, tmp_path / "lib", attribution=shipped_net, config=SMALL, progress=False)
    assert isinstance(library, Library) and library.start == "origin"
    assert {("origin", "1"), ("1", "2"), ("2", "3"), ("3", "2"), ("2", "1")} <= set(library.transitions)
    assert library.controllers[("origin", "1")].duration is None  # started inside area 1: no drive
    assert all(c.duration > 5 for k, c in library.controllers.items() if k[0] != "origin")
    assert {g for g in ROUTE} <= set(library.goals)
    assert Library.load(tmp_path / "lib") == library
    segments = json.loads((tmp_path / "lib" / "segments.json").read_text())
    assert segments["version"] == 1
    first = segments["demos"][0]
    assert first["file"] == "demos/demo0.npz" and (tmp_path / "lib" / first["file"]).is_file()
    assert (tmp_path / "lib" / "demos" / "demo0.npz").read_bytes() == files[0].read_bytes()
    pairs = [(s["from"], s["to"]) for s in first["segments"]]
    assert pairs == [("1", "2"), ("2", "3"), ("3", "2"), ("2", "1")]
    steps = [(s["start"], s["end"]) for s in first["segments"]]
    assert steps[0][0] == 0 and all(x[1] == y[0] for x, y in zip(steps, steps[1:]))
    assert steps[-1][1] <= len(a.t)


def test_sequences_from_demo_files(demos, shipped_net, tmp_path):
    path = demos("default", 2).save(tmp_path / "d.npz")
    assert sequences_from_demos([path], attribution=shipped_net, config=SMALL, progress=False) == [list(SEQUENCE)]


def fake(demo, **changes):
    fields = dict(t=demo.t, pose=demo.pose, velocity=demo.velocity, rig=demo.rig)
    fields.update(changes)
    return SimpleNamespace(**fields)


def test_too_short_a_demonstration_is_rejected(demos):
    demo = demos("default", 0)
    short = fake(demo, t=demo.t[:20], pose=demo.pose[:20], velocity=demo.velocity[:20])
    with pytest.raises(InferenceError, match="too short: 20 steps"):
        infer([short], attribution=False, progress=False)


def test_nan_poses_are_rejected_with_the_step(demos):
    demo = demos("default", 0)
    pose = demo.pose.copy()
    pose[77, 1] = np.nan
    with pytest.raises(InferenceError, match="NaN.*first at step 77"):
        infer([fake(demo, pose=pose)], attribution=False, progress=False)


def test_a_rig_mismatch_is_rejected(demos):
    from inspectlang.inference.corpus import moved_areas
    from inspectlang.sim.rig import Rig

    demo = demos("default", 0)
    other = moved_areas(Rig.load("default"), np.random.default_rng(1))
    with pytest.raises(InferenceError, match="recorded on rig 'default'"):
        infer([demo], rig=other, attribution=False, progress=False)
    with pytest.raises(InferenceError, match="one clustering needs one deck"):
        infer([demo, fake(demo, rig=other)], attribution=False, progress=False)
    bigger = SimpleNamespace(**{**vars(fake(demo)), "pose": demo.pose + [30.0, 0.0, 0.0]})
    with pytest.raises(InferenceError, match="lies outside rig 'default'"):
        infer([bigger], attribution=False, progress=False)
