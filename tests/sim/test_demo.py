"""Demonstration files: round trip, atomic save, and every validation error."""

import io
import json

import numpy as np
import pytest

from inspectlang.errors import DemoError
from inspectlang.sim.demo import FORMAT, VERSION, Demonstration, Truth
from inspectlang.sim.operator import record_demo


@pytest.fixture(scope="module")
def demo(default_rig):
    return record_demo(default_rig, "1 4", seed=5)


def test_round_trip_keeps_everything(demo, tmp_path):
    path = demo.save(tmp_path / "d.npz")
    back = Demonstration.load(path)
    for name in ("t", "pose", "velocity", "action"):
        assert np.array_equal(getattr(back, name), getattr(demo, name))
        assert getattr(back, name).dtype == getattr(demo, name).dtype
    assert back.rig == demo.rig and back.truth == demo.truth
    assert (back.seed, back.operator) == (5, "scripted")
    assert back.options["route"] == "1 4"
    assert back.truth.route == ("1", "4") and [g for g, _ in back.truth.arrivals] == ["1", "4"]


def test_arrays_are_ten_hertz_and_read_only(demo):
    assert np.allclose(np.diff(demo.t), 0.1) and demo.t[0] == 0.0
    assert demo.pose.shape == demo.velocity.shape == (len(demo), 3)
    assert demo.action.dtype == np.int8
    with pytest.raises(ValueError):
        demo.pose[0, 0] = 1.0


def test_save_is_atomic_and_overwrites(demo, tmp_path):
    path = tmp_path / "sub" / "d.npz"
    demo.save(path)
    demo.save(path)
    assert [p.name for p in path.parent.iterdir()] == ["d.npz"]


def _write(path, arrays, meta):
    buffer = io.BytesIO()
    np.savez(buffer, **arrays, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8))
    path.write_bytes(buffer.getvalue())
    return path


def _parts(demo):
    arrays = {"t": demo.t, "pose": demo.pose, "velocity": demo.velocity, "action": demo.action}
    return {k: np.array(v) for k, v in arrays.items()}, demo.metadata()


def _edit(name):
    def change(arrays, meta):
        if name == "missing array":
            del arrays["velocity"]
        elif name == "wrong shape":
            arrays["pose"] = arrays["pose"][:, :2]
        elif name == "wrong length":
            arrays["action"] = arrays["action"][:-1]
        elif name == "wrong dtype":
            arrays["action"] = arrays["action"].astype(np.float64)
        elif name == "time goes back":
            arrays["t"][5] = arrays["t"][3]
        elif name == "not finite":
            arrays["pose"][7, 1] = np.nan
        elif name == "newer version":
            meta["version"] = VERSION + 1
        elif name == "wrong format":
            meta["format"] = "something-else"
        elif name == "bad embedded rig":
            meta["rig"] = meta["rig"].replace("width = 20.0", "width = -1.0")
        elif name == "unknown action":
            arrays["action"][2] = 9
        elif name == "no rig":
            del meta["rig"]
    return change


CASES = {
    "missing array": "missing array 'velocity'",
    "wrong shape": "'pose' has shape",
    "wrong length": "'action' has shape",
    "wrong dtype": "'action' has dtype float64",
    "time goes back": "not strictly increasing at step 5",
    "not finite": "non-finite value at step 7",
    "newer version": "newer",
    "wrong format": "wrong format tag",
    "bad embedded rig": "embedded rig is invalid",
    "unknown action": "unknown action codes [9]",
    "no rig": "lacks the embedded rig",
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_validation_error(demo, tmp_path, case):
    arrays, meta = _parts(demo)
    _edit(case)(arrays, meta)
    path = _write(tmp_path / "bad.npz", arrays, meta)
    with pytest.raises(DemoError) as info:
        Demonstration.load(path)
    assert CASES[case] in str(info.value) and str(info.value).startswith(str(path))
    assert info.value.hint, "every rejected demonstration says what to do"


def test_truncated_and_corrupted_files(demo, tmp_path):
    good = demo.save(tmp_path / "good.npz").read_bytes()
    for name, data in {"truncated": good[: len(good) // 2], "garbage": b"not a zip at all" * 10,
                       "empty": b"", "flipped": good[:200] + bytes(b ^ 0xFF for b in good[200:400])
                       + good[400:]}.items():
        path = tmp_path / f"{name}.npz"
        path.write_bytes(data)
        with pytest.raises(DemoError, match="truncated or corrupted|metadata|missing array"):
            Demonstration.load(path)


def test_missing_file_and_missing_metadata(demo, tmp_path):
    with pytest.raises(DemoError, match="not found"):
        Demonstration.load(tmp_path / "nope.npz")
    arrays, _ = _parts(demo)
    np.savez(tmp_path / "plain.npz", **arrays)
    with pytest.raises(DemoError, match="without inspectlang's metadata"):
        Demonstration.load(tmp_path / "plain.npz")


def test_constructing_a_bad_demonstration_fails(demo):
    with pytest.raises(DemoError, match="shape"):
        Demonstration(demo.t, demo.pose[:-1], demo.velocity, demo.action, demo.rig)
    assert Truth().collisions == 0
