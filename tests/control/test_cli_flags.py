"""Out-of-range numbers on `train`, `run` and `evaluate control` are usage errors (exit 2) before any work."""

import pytest

from inspectlang.cli import main


@pytest.mark.parametrize("flags, says", [
    (["--seed", "-3"], "--seed must be 0 or more, not -3"),
    (["--learning-rate", "-1"], "--learning-rate must be a positive number, not -1"),
    (["--learning-rate", "0"], "--learning-rate must be a positive number"),
    (["--learning-rate", "nan"], "--learning-rate must be a positive number"),
    (["--obstacle-weight", "0"], "--obstacle-weight must be a positive number, not 0"),
    (["--obstacle-reach", "inf"], "--obstacle-reach must be a positive number"),
    (["--wall-cutout", "1.5"], "--wall-cutout is a probability from 0 to 1, not 1.5"),
    (["--epochs", "-2"], "--epochs must be at least 1, not -2"),
    (["--batch-size", "0"], "--batch-size must be at least 1"),
    (["--patience", "-1"], "--patience must be at least 1"),
    (["--width", "0"], "--width must be at least 1"),
    (["--cutout-count", "0"], "--cutout-count must be at least 1, not 0"),
    (["--erase-passed", "2"], "--erase-passed is a probability from 0 to 1, not 2"),
    (["--counterfactuals", "-0.1"], "--counterfactuals is a probability from 0 to 1, not -0.1"),
    (["--position-noise", "-1"], "--position-noise must be 0 or a positive number, not -1"),
    (["--max-pairs", "0"], "--max-pairs must be at least 1, not 0"),
    (["--keep-prior", "1.5"], "--keep-prior is a share of the weights from 0 to 1, not 1.5"),
])
def test_train_rejects_out_of_range_flags_before_touching_the_library(tmp_path, capsys, flags, says):
    assert main(["train", str(tmp_path / "nowhere"), *flags]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


@pytest.mark.parametrize("flags, says", [
    (["--limit-factor", "0"], "--limit-factor must be a positive number, not 0"),
    (["--limit-factor", "-2"], "--limit-factor must be a positive number, not -2"),
    (["--collision-budget", "-1"], "--collision-budget must be 0 or more, not -1"),
    (["--seed", "-1"], "--seed must be 0 or more"),
    (["--noise", "1.5"], "--noise must be in [0, 1)"),
    (["--plot", "x.jpg"], "--plot x.jpg: the picture is written as PNG, so the name must end in .png"),
    (["--gif", "x.png"], "--gif x.png: the picture is written as GIF, so the name must end in .gif"),
])
def test_run_rejects_limits_that_make_no_sense_before_starting(tmp_path, capsys, flags, says):
    program = tmp_path / "p.insp"
    program.write_text("execute(1)\n")
    assert main(["run", str(program), "--library", str(tmp_path / "nowhere"), "--rig", "default",
                 *flags]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def _evaluate(tmp_path, *flags, program="execute(1)\n"):
    from inspectlang.library import ControllerSpec, Goal, Library
    from inspectlang.sim.rig import Rig

    rig = Rig.load("default")
    goals = {n: Goal(n, a.x, a.y, radius=a.radius) for n, a in rig.areas.items()}
    Library(goals=goals, controllers={("origin", "1"): ControllerSpec("origin", "1")}).save(tmp_path / "lib")
    path = tmp_path / "p.insp"
    path.write_text(program)
    return main(["evaluate", "control", "--library", str(tmp_path / "lib"), "--programs", str(path),
                 "--rigs", "default", "--seeds", "1", "--no-progress", *flags])


def test_evaluate_control_rejects_zero_workers(tmp_path, capsys):
    assert _evaluate(tmp_path, "--workers", "0", "--out", str(tmp_path / "out")) == 2
    assert "--workers must be at least 1, not 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_evaluate_control_rejects_an_out_that_is_a_file_before_any_run(tmp_path, capsys):
    taken = tmp_path / "ok.insp"
    taken.write_text("execute(1)\n")
    assert _evaluate(tmp_path, "--out", str(taken)) == 2
    err = capsys.readouterr().err
    assert f"--out {taken}: {taken} exists and is not a folder" in err and "Traceback" not in err
    assert taken.read_text() == "execute(1)\n"


def test_evaluate_control_names_the_check_command_for_a_rejected_program(tmp_path, capsys):
    out = tmp_path / "out"
    assert _evaluate(tmp_path, "--out", str(out), program="execute(3)\n") == 1
    err = capsys.readouterr().err
    assert "p.insp:1" in err and "the checker rejects this program" in err
    assert "inspectlang check" in err and "--unchecked" not in err
    assert not out.exists()  # nothing written, no run started
