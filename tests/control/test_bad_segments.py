"""Bad segments.json (issue 18, items 8 and 11): a ModelError naming the file.

Both fixes belong in inspectlang/control/dataset.py, which another engineer owns; the
exact change is in the issue 18 report. Until it lands these tests are strict xfails:
when they start passing, remove the marks.
"""

import json

import pytest

from inspectlang.artefacts.segments import FILENAME as SEGMENTS_FILE, load_segments, write_segments
from inspectlang.control.dataset import build_pairs
from inspectlang.errors import ModelError
from inspectlang.sim.operator import record_demo

def test_segments_nested_100000_deep_are_a_model_error(tmp_path):
    (tmp_path / SEGMENTS_FILE).write_text('{"version": 1, "demos": ' + "[" * 100_000
                                          + "]" * 100_000 + "}")
    with pytest.raises(ModelError) as caught:
        load_segments(tmp_path)
    assert caught.value.file == str(tmp_path / SEGMENTS_FILE)
    assert "nested too deeply" in caught.value.message


def test_a_segment_ending_past_its_demonstration_names_the_file(tmp_path):
    demo = record_demo("default", "1", seed=1)
    demo.save(tmp_path / "demos" / "d.npz")
    write_segments(tmp_path, {"demos/d.npz": [("origin", "1", 0, len(demo) + 50)]})
    with pytest.raises(ModelError) as caught:
        build_pairs(tmp_path, load_segments(tmp_path), ("origin", "1"))
    assert caught.value.file == str(tmp_path / SEGMENTS_FILE)
    assert "demos/d.npz" in caught.value.message and str(len(demo)) in caught.value.message
