"""An interrupted `demo record` (issue 18, item 13): complete or absent. The requested
name never holds part of a route, and library build refuses a partial recording unless
asked."""

import pytest

from inspectlang.cli import main
from inspectlang.errors import DemoError
from inspectlang.inference.build import load_demos
from inspectlang.sim import operator as operator_module
from inspectlang.sim.demo import Demonstration, partial_path


@pytest.fixture
def ctrl_c_after_50_steps(monkeypatch):
    real_step = operator_module.Simulator.step
    calls = {"n": 0}

    def step(self, action):
        calls["n"] += 1
        if calls["n"] > 50:
            raise KeyboardInterrupt
        real_step(self, action)

    monkeypatch.setattr(operator_module.Simulator, "step", step)


def test_an_interrupted_recording_is_saved_under_a_partial_name(
        tmp_path, capsys, ctrl_c_after_50_steps):
    out = tmp_path / "d1.npz"
    code = main(["demo", "record", "--rig", "default", "--route", "1 2 3", "-o", str(out),
                 "--no-progress"])
    assert code == 130
    assert not out.exists()
    saved = tmp_path / "d1.partial.npz"
    assert Demonstration.load(saved).interrupted
    err = capsys.readouterr().err
    assert "interrupted, not written" in err and str(saved) in err


def test_an_earlier_whole_recording_under_the_name_is_kept(tmp_path, ctrl_c_after_50_steps):
    out = tmp_path / "d1.npz"
    out.write_bytes(b"the earlier recording")
    main(["demo", "record", "--rig", "default", "--route", "1 2", "-o", str(out), "--no-progress"])
    assert out.read_bytes() == b"the earlier recording"


def test_library_build_refuses_a_partial_recording_unless_asked(tmp_path, capsys,
                                                                ctrl_c_after_50_steps):
    main(["demo", "record", "--rig", "default", "--route", "1 2", "-o", str(tmp_path / "d.npz"),
          "--no-progress"])
    partial = tmp_path / "d.partial.npz"
    capsys.readouterr()
    code = main(["library", "build", str(tmp_path), "-o", str(tmp_path / "lib"), "--quiet"])
    assert code == 1 and not (tmp_path / "lib" / "library.toml").exists()
    err = capsys.readouterr().err
    assert err.startswith(f"{partial}: error: an interrupted recording")
    assert "--allow-partial" in err
    assert len(load_demos([partial], allow_partial=True)) == 1


def test_load_demos_refuses_a_partial_recording(tmp_path, ctrl_c_after_50_steps):
    demo = operator_module.record_demo("default", "1 2", interruptible=True)
    path = demo.save(tmp_path / "p.npz")
    with pytest.raises(DemoError, match="interrupted recording"):
        load_demos([path])


def test_partial_path_keeps_the_folder_and_suffix(tmp_path):
    assert partial_path(tmp_path / "a" / "d1.npz") == tmp_path / "a" / "d1.partial.npz"
