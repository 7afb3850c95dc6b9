"""Hostile demonstration files (issue 18, items 5-7): a DemoError naming the file, never a
traceback, and nothing allocated for what a header merely claims."""

import io
import json
import zipfile

import numpy as np
import pytest

from inspectlang.cli import main
from inspectlang.errors import DemoError
from inspectlang.sim.demo import Demonstration
from inspectlang.sim.operator import record_demo


@pytest.fixture(scope="module")
def demo(default_rig):
    return record_demo(default_rig, "1", seed=3)


def _archive(members: dict[str, bytes], compression=zipfile.ZIP_STORED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array))
    return buffer.getvalue()


def _members(demo, meta=None, **replace) -> dict[str, bytes]:
    meta = demo.metadata() if meta is None else meta
    arrays = {"t": demo.t, "pose": demo.pose, "velocity": demo.velocity, "action": demo.action}
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    members["meta.npy"] = _npy(np.frombuffer(json.dumps(meta).encode(), np.uint8)) \
        if isinstance(meta, dict) else _npy(np.frombuffer(meta.encode(), np.uint8))
    members.update(replace)
    return members


def _load(tmp_path, data: bytes):
    path = tmp_path / "bad.npz"
    path.write_bytes(data)
    with pytest.raises(DemoError) as caught:
        Demonstration.load(path)
    assert caught.value.file == str(path) and caught.value.hint
    return caught.value


def _nested_meta(demo, depth=100_000) -> str:
    text = json.dumps(demo.metadata())
    return text[:-1] + ', "deep": ' + "[" * depth + "]" * depth + "}"


def test_metadata_nested_100000_deep_is_a_demo_error(demo, tmp_path):
    err = _load(tmp_path, _archive(_members(demo, _nested_meta(demo))))
    assert "nested too deeply" in err.message


@pytest.mark.parametrize("options", [[1], "text", 3])
def test_options_that_are_not_a_table_are_a_demo_error(demo, tmp_path, options):
    meta = demo.metadata()
    meta["options"] = options
    err = _load(tmp_path, _archive(_members(demo, meta)))
    assert "malformed metadata: 'options' must be a table" in err.message


def _lying_header(shape, data: bytes) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": "<f8", "fortran_order": False,
                                                  "shape": shape})
    return buffer.getvalue() + data


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_a_header_claiming_a_terabyte_is_refused_before_allocating(demo, tmp_path, compression):
    pose = _lying_header((10**12, 3), demo.pose.tobytes())
    err = _load(tmp_path, _archive(_members(demo, **{"pose.npy": pose}), compression))
    assert "array 'pose' claims shape (1000000000000, 3)" in err.message


def test_a_member_claiming_more_than_deflate_can_hold_is_refused(demo, tmp_path):
    data = bytearray(_archive(_members(demo), zipfile.ZIP_DEFLATED))
    # a zip bomb's lie: the central directory says pose.npy unpacks to 4 GB
    entry = next(at for at in range(len(data)) if data[at:at + 4] == b"PK\x01\x02"
                 and data[at + 46:at + 54] == b"pose.npy")
    data[entry + 24:entry + 28] = (2**32 - 2).to_bytes(4, "little")
    err = _load(tmp_path, bytes(data))
    assert "array 'pose' claims 4,294,967,294 bytes" in err.message


@pytest.mark.parametrize("command", [["infer"], ["render", "-o", "OUT.png"]])
def test_the_commands_report_the_file_instead_of_a_traceback(demo, tmp_path, capsys, command):
    path = tmp_path / "deep.npz"
    path.write_bytes(_archive(_members(demo, _nested_meta(demo))))
    argv = [command[0], str(path)] + [a.replace("OUT", str(tmp_path / "o")) for a in command[1:]]
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert err.startswith(f"{path}: error: corrupted metadata: nested too deeply")
