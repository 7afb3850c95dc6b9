"""The sim CLI (rigs, demo record/batch, render, teleop), the deck plots, and teleop sessions."""

import importlib.util
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from inspectlang.cli import main
from inspectlang.sim.demo import Demonstration
from inspectlang.sim.physics import Action
from inspectlang.sim.rig import list_rigs
from inspectlang.sim.teleop import Session, action_for_keys

PNG = b"\x89PNG\r\n\x1a\n"


def test_rigs_lists_every_shipped_rig(capsys):
    assert main(["rigs"]) == 0
    out = capsys.readouterr().out
    for name in list_rigs():
        assert name in out
    assert main(["rigs", "--split", "heldout"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(list_rigs("heldout")) and all("heldout" in line for line in lines)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("demo") / "d.npz"
    assert main(["demo", "record", "--rig", "default", "--route", "1 4", "--seed", "2",
                 "-o", str(path), "--no-progress"]) == 0
    return path


def test_demo_record_writes_a_valid_demonstration(recorded):
    demo = Demonstration.load(recorded)
    assert demo.seed == 2 and demo.truth.route == ("1", "4") and demo.rig.name == "default"


def test_render_rig_demo_and_gif(recorded, tmp_path, capsys):
    assert main(["render", "north_crates", "-o", str(tmp_path / "rig.png")]) == 0
    assert (tmp_path / "rig.png").read_bytes().startswith(PNG)
    assert main(["render", str(recorded), "-o", str(tmp_path / "demo.png"),
                 "--gif", str(tmp_path / "demo.gif"), "--speed", "40", "--no-progress"]) == 0
    assert (tmp_path / "demo.png").read_bytes().startswith(PNG)
    from PIL import Image

    with Image.open(tmp_path / "demo.gif") as gif:
        assert gif.n_frames >= 3
    assert main(["render", "default", "--gif", str(tmp_path / "x.gif")]) == 2
    assert "animates a demonstration" in capsys.readouterr().err
    assert main(["render", "default"]) == 2


def test_batch_records_resumes_and_runs_in_processes(tmp_path, capsys):
    out = tmp_path / "batch"
    args = ["demo", "batch", "--rigs", "default,north_crates", "--route", "1 4", "--count", "2",
            "--seed", "5", "-o", str(out), "--no-progress"]
    assert main(args + ["--jobs", "2"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["default-s5.npz", "default-s6.npz", "north_crates-s5.npz", "north_crates-s6.npz"]
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    (out / "default-s6.npz").write_bytes(b"truncated")
    assert main(args + ["--jobs", "1"]) == 0
    assert Demonstration.load(out / "default-s6.npz").seed == 6
    assert (out / "default-s5.npz").stat().st_mtime_ns == stamps["default-s5.npz"]
    assert Demonstration.load(out / "north_crates-s6.npz").rig.name == "north_crates"


def test_errors_are_messages_not_tracebacks(tmp_path, capsys):
    assert main(["demo", "record", "--rig", "nope", "-o", str(tmp_path / "x.npz")]) == 1
    err = capsys.readouterr().err
    assert "no shipped rig named 'nope'" in err and "Traceback" not in err
    assert main(["demo", "record", "--route", "1 9", "-o", str(tmp_path / "x.npz"),
                 "--no-progress"]) == 1
    assert "no area or waypoint named '9'" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"junk")
    assert main(["render", str(bad), "-o", str(tmp_path / "x.png")]) == 1
    assert "truncated or corrupted" in capsys.readouterr().err


def test_nonsense_flag_values_are_usage_errors(capsys):
    for args in (["demo", "record", "--seed", "-5"], ["demo", "record", "--time-limit", "0"],
                 ["demo", "batch", "--rigs", "default", "--count", "0"],
                 ["demo", "batch", "--rigs", "default", "--jobs", "0"],
                 ["render", "default", "--speed", "-1"]):
        with pytest.raises(SystemExit) as info:
            main(args + ["-o", "x.npz"])
        assert info.value.code == 2
        assert "expected a" in capsys.readouterr().err


def test_a_failed_batch_recording_names_its_file(tmp_path, capsys):
    out = tmp_path / "batch"
    assert main(["demo", "batch", "--rigs", "default", "--route", "1 2", "--time-limit", "1",
                 "--jobs", "1", "-o", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{out / 'default-s0.npz'}: error: the operator did not finish")
    assert "--time-limit" in err and not (out / "default-s0.npz").exists()


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT")
def test_ctrl_c_twice_stops_a_parallel_batch_promptly(tmp_path):
    """A terminal's Ctrl-C reaches every process of the group; pressing it twice once left
    the pool half shut down and the command hung for ever."""
    out = tmp_path / "batch"
    command = [sys.executable, "-m", "inspectlang", "demo", "batch", "--rigs", "default",
               "--route", "1 2 3 4 1", "--count", "6", "--jobs", "2", "-o", str(out),
               "--no-progress"]
    proc = subprocess.Popen(command, start_new_session=True, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not any(out.glob("*.npz")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("demo batch hung after Ctrl-C")
    assert proc.returncode in (130, -signal.SIGINT) and "Traceback" not in err
    assert [p.name for p in out.iterdir() if not p.name.endswith(".npz") or p.name[0] == "."] == []
    for path in out.iterdir():
        Demonstration.load(path)


def test_outputs_must_carry_their_format(recorded, tmp_path, capsys):
    assert main(["demo", "record", "--route", "1", "-o", str(tmp_path / "d.txt")]) == 2
    assert f"{tmp_path / 'd.txt'}: error: the output must be a .npz file" in capsys.readouterr().err
    assert main(["render", str(recorded), "--gif", str(tmp_path / "a.png")]) == 2
    assert "must be a .gif file" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_bad_files_get_a_reason_and_a_hint(tmp_path, capsys):
    import pickle

    pickled = tmp_path / "p.npz"
    pickled.write_bytes(pickle.dumps({"t": [0.0]}))
    other = tmp_path / "o.npz"
    np.savez(other, a=np.arange(3))
    binary_rig = tmp_path / "r.toml"
    binary_rig.write_bytes(b"\x93\xff\x00")
    cases = [(str(pickled), "not a .npz archive"), (str(other), "without inspectlang's metadata"),
             (str(tmp_path), "a folder, not a rig file"), (str(binary_rig), "not UTF-8 text")]
    for source, reason in cases:
        assert main(["render", source, "-o", str(tmp_path / "x.png")]) == 1
        err = capsys.readouterr().err
        assert f"{source}: error:" in err and reason in err and "hint:" in err
        assert "allow_pickle" not in err and "codec" not in err
    assert main(["render", str(tmp_path / "dir.npz"), "-o", str(tmp_path / "x.png")]) == 1
    assert "demonstration file not found" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_teleop_without_a_display_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["teleop", "-o", str(tmp_path / "t.npz")]) == 1
    assert "needs a display" in capsys.readouterr().err


@pytest.mark.skipif(importlib.util.find_spec("pygame") is not None, reason="pygame is installed")
def test_teleop_without_pygame_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DISPLAY", ":0")
    assert main(["teleop", "-o", str(tmp_path / "t.npz")]) == 1
    assert "inspectlang[viewer]" in capsys.readouterr().err


def test_keys_map_to_actions():
    assert action_for_keys(True, False, True, False) == Action.FORWARD
    assert action_for_keys(False, True, False, False) == Action.BACKWARD
    assert action_for_keys(False, False, True, False) == Action.LEFT
    assert action_for_keys(False, False, False, True) == Action.RIGHT
    assert action_for_keys(True, True, False, False) == Action.IDLE


def test_teleop_session_records_a_keyboard_demonstration(default_rig, tmp_path):
    session = Session(default_rig, seed=1)
    for _ in range(160):  # north from area 1 into area 2
        session.step(Action.FORWARD)
    demo = session.demonstration()
    assert demo.operator == "keyboard" and len(demo) == 161
    assert demo.truth.route == ("1", "2") and demo.truth.arrivals[0] == ("1", 0.0)
    back = Demonstration.load(demo.save(tmp_path / "k.npz"))
    assert np.array_equal(back.pose, demo.pose)


def test_draw_deck_and_path(default_rig):
    import matplotlib.pyplot as plt

    from inspectlang.plots.deck import draw_deck, draw_path
    from inspectlang.sim.rig import Rig

    rig = Rig.load("mixed")
    fig, ax = plt.subplots()
    draw_deck(ax, rig)
    assert len(ax.patches) == 1 + len(rig.walls) + len(rig.areas) + len(rig.obstacles)
    t = np.linspace(0, 10, 50)
    xy = np.stack([2.5 + 0 * t, 2.5 + t], 1)
    lines = draw_path(ax, xy, t)
    assert np.allclose(lines.get_array(), t[:-1]) and len(lines.get_segments()) == 49
    assert draw_path(ax, xy[:1]) is None
    assert math.isclose(ax.get_xlim()[1], rig.width)
    plt.close(fig)
