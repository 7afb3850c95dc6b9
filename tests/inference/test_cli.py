"""The infer / library build / attribution train commands: files, exit codes, messages."""

import json

import numpy as np
import pytest

from inspectlang.cli import main


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory, demos):
    return demos("default", 1).save(tmp_path_factory.mktemp("cli") / "patrol.npz")


def test_infer_writes_goals_json_and_a_figure(demo_file, tmp_path, capsys):
    out, png = tmp_path / "goals.json", tmp_path / "goals.png"
    assert main(["infer", str(demo_file), "--particles", "600", "--quiet", "-o", str(out),
                 "--plot", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert doc["sequence"] == ["1", "2", "3", "2", "1"] and doc["method"] == "ours"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_infer_baseline_prints_a_summary(demo_file, capsys):
    assert main(["infer", str(demo_file), "--particles", "400", "--quiet", "--baseline"]) == 0
    assert "patrol:" in capsys.readouterr().out


def test_library_build_command(demo_file, tmp_path):
    assert main(["library", "build", str(demo_file), "--particles", "600", "--quiet",
                 "-o", str(tmp_path / "lib")]) == 0
    assert (tmp_path / "lib" / "library.toml").is_file()
    assert (tmp_path / "lib" / "demos" / "patrol.npz").is_file()


def test_a_broken_demonstration_file_exits_1_with_a_message(tmp_path, demo_file, capsys):
    with np.load(demo_file, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["pose"] = arrays["pose"].copy()
    arrays["pose"][5, 0] = np.nan
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    assert main(["infer", str(bad), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "bad.npz" in err and "non-finite" in err and "Traceback" not in err


def test_a_missing_network_exits_1(demo_file, tmp_path, capsys):
    assert main(["infer", str(demo_file), "--quiet", "--attribution", str(tmp_path / "none.pt")]) == 1
    assert "attribution network file not found" in capsys.readouterr().err


def test_bad_particle_count_is_a_usage_error(demo_file, capsys):
    assert main(["infer", str(demo_file), "--particles", "1"]) == 2


@pytest.mark.parametrize("command", [["infer"], ["library", "build", "-o", "lib"]])
def test_a_negative_seed_is_a_usage_error(demo_file, tmp_path, capsys, command):
    argv = command[:1] + command[1:2] + [str(demo_file)] + command[2:]
    argv = [a if a != "lib" else str(tmp_path / "lib") for a in argv]
    assert main(argv + ["--seed", "-1", "--particles", "50", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--seed must be a non-negative integer, not -1" in err and "Traceback" not in err
    assert not (tmp_path / "lib").exists()


def test_plot_must_be_named_png(demo_file, tmp_path, capsys):
    assert main(["infer", str(demo_file), "--particles", "50", "--quiet",
                 "--plot", str(tmp_path / "x.gif")]) == 2
    assert "must end in .png, not" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("target", ["file", "under-file"])
def test_library_build_into_a_file_is_a_usage_error(demo_file, tmp_path, capsys, target):
    blocker = tmp_path / "ok.insp"
    blocker.write_text("execute(1)\n")
    out = blocker if target == "file" else blocker / "lib"
    assert main(["library", "build", str(demo_file), "--particles", "50", "--quiet", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    blamed = "it is a file" if target == "file" else f"{blocker} is a file"
    assert err.startswith(f"{out}: error: -o/--output must be a folder, but {blamed}")
    assert "Traceback" not in err and blocker.read_text() == "execute(1)\n"


def test_library_build_over_a_library_needs_force(demo_file, tmp_path, capsys):
    lib = tmp_path / "lib"
    build = ["library", "build", str(demo_file), "--particles", "50", "--quiet", "-o", str(lib)]
    assert main(build) == 0
    (lib / "models").mkdir()
    (lib / "models" / "1-2.pt").write_bytes(b"trained")
    (lib / "demos" / "stale.npz").write_bytes(b"old")
    before = (lib / "library.toml").read_text()
    assert main(build) == 2
    err = capsys.readouterr().err
    assert "already holds a library" in err and "--force" in err
    assert (lib / "library.toml").read_text() == before and (lib / "models" / "1-2.pt").is_file()
    assert main(build + ["--force"]) == 0
    assert not (lib / "models").exists()
    assert sorted(p.name for p in (lib / "demos").iterdir()) == ["patrol.npz"]
    assert (lib / "library.toml").is_file() and (lib / "segments.json").is_file()


def test_induce_from_a_demonstration_prints_its_program(demo_file, capsys):
    assert main(["induce", str(demo_file)]) == 0
    out = capsys.readouterr().out
    assert "1 2 3 2 1" in out and "palindrome(1, 2, 3)" in out
