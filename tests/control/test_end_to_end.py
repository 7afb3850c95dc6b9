"""Small end-to-end: demos on `default` -> library build -> tiny models -> a 3-goal program runs."""

import json

import numpy as np
import pytest

from inspectlang.cli import main
from inspectlang.control.train import TrainConfig, train_library
from inspectlang.inference.build import build_library
from inspectlang.interpreter import run
from inspectlang.language.parser import parse
from inspectlang.library import Library
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Rig

PROGRAM = "execute(1)\nexecute(2)\nexecute(3)\n"
TINY = TrainConfig(epochs=4, max_pairs=300, learning_rate=3e-3, seed=0, model="transition")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    demos = []
    for seed in range(3):
        demo = record_demo("default", "1 2 3", seed=seed)
        demos.append(demo.save(root / f"demo{seed}.npz"))
    library_dir = root / "lib"
    build_library(demos, library_dir, progress=False)
    report = train_library(library_dir, TINY, progress=False)
    return library_dir, report


def test_training_writes_a_model_per_transition_and_points_the_library_at_it(trained):
    library_dir, report = trained
    trained_now = {r.transition: r for r in report.transitions if r.skipped is None}
    assert {("1", "2"), ("2", "3")} <= set(trained_now)
    library = Library.load(library_dir)
    for transition in trained_now:
        path = library.model_path(*transition)
        assert path.is_file() and path.with_suffix(".json").is_file()
        meta = json.loads(path.with_suffix(".json").read_text())
        assert meta["training"]["epochs"] <= TINY.epochs and meta["spec"]["horizons"] == [10, 20, 30, 40, 50]
        item = trained_now[transition]
        assert item.pairs == meta["training"]["pairs"] <= TINY.max_pairs
        assert item.available is None or item.available > item.pairs


def test_train_output_says_how_many_pairs_were_used_of_how_many():
    from inspectlang.cli.control import report_line
    from inspectlang.control.train import TransitionReport

    thinned = TransitionReport(("1", "2"), "models/1-2.pt", 100, 1, 0.5, 2.0, available=367)
    assert report_line(thinned).startswith("1->2: 100 of 367 pairs, 1 epochs")
    whole = TransitionReport(("1", "2"), "models/1-2.pt", 80, 1, 0.5, 2.0)
    assert report_line(whole).startswith("1->2: 80 pairs, 1 epochs")


def test_training_again_skips_what_is_up_to_date(trained):
    library_dir, _ = trained
    again = train_library(library_dir, TINY, progress=False)
    assert all(r.skipped for r in again.transitions)
    assert Library.load(library_dir).controllers[("1", "2")].model == "models/1-2.pt"


def test_three_goal_program_completes_in_order_with_the_models(trained):
    library_dir, _ = trained
    result = run(parse(PROGRAM, filename="three.insp"), library_dir, "default", controller="mpc")
    assert result.completed, result.fault
    assert result.arrivals == ("1", "2", "3") and result.collisions == 0
    kinds = {(e["from"], e["to"]): e["kind"] for e in result.events if e["event"] == "controller_started"}
    assert kinds[("1", "2")] == "mpc" and kinds[("2", "3")] == "mpc"
    steps = np.isfinite(result.predicted[:, -1, 0])
    assert steps.mean() > 0.5  # the models predicted at (nearly) every step


@pytest.mark.parametrize("kind", ["mpc-raw", "mpc-strict", "mpc-goal", "mpc-probe"])
def test_the_models_alone_drive_each_leg_with_its_model(trained, kind):
    library_dir, _ = trained
    result = run(parse("execute(1)\nexecute(2)\n", filename="two.insp"), library_dir, "default",
                 controller=kind)
    started = [e for e in result.events if e["event"] == "controller_started"]
    leg = next(e for e in started if (e["from"], e["to"]) == ("1", "2"))
    # mpc-probe is another name for mpc-raw, and the trace says mpc-raw.
    expected = "mpc-raw" if kind == "mpc-probe" else kind
    assert leg["kind"] == expected and leg["model"] == "models/1-2.pt"


def test_cli_run_writes_trace_and_picture(trained, tmp_path, capsys):
    library_dir, _ = trained
    program = tmp_path / "three.insp"
    program.write_text(PROGRAM)
    trace, picture = tmp_path / "run.jsonl", tmp_path / "run.png"
    code = main(["run", str(program), "--library", str(library_dir), "--rig", "default",
                 "--trace", str(trace), "--plot", str(picture), "--quiet"])
    assert code == 0
    assert "completed: 3 goals reached" in capsys.readouterr().out
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events[0]["event"] == "program_started" and events[-1]["completed"]
    assert trace.with_suffix(".npz").is_file() and picture.stat().st_size > 10_000


def test_cli_run_refuses_a_program_the_checker_rejects(trained, tmp_path, capsys):
    library_dir, _ = trained
    program = tmp_path / "bad.insp"
    program.write_text("execute(1)\nexecute(3)\n")  # 1 -> 3 was never demonstrated
    code = main(["run", str(program), "--library", str(library_dir), "--rig", "default"])
    err = capsys.readouterr().err
    assert code == 1 and "bad.insp:2" in err and "--unchecked" in err


def test_one_evaluation_run_measures_the_program(trained, tmp_path):
    from inspectlang.evaluate.control import Job, run_job

    library_dir, _ = trained
    program = tmp_path / "three.insp"
    program.write_text(PROGRAM)
    record = run_job(Job(str(library_dir), "default", str(program), "mpc", 1, 0.1, jitter=True))
    assert record.completed and record.arrivals == record.expected == 3
    assert record.split == "default" and 0 <= record.deviation < 1.0


def test_cli_train_reports_each_transition_and_rejects_bad_flags(trained, capsys):
    library_dir, _ = trained
    assert main(["train", str(library_dir), "--model", "transition", "--transition", "1-2", "--epochs", "4",
                 "--max-pairs", "300", "--learning-rate", "0.003", "--no-progress"]) == 0
    assert "1->2: up to date (models/1-2.pt)" in capsys.readouterr().out
    assert main(["train", str(library_dir), "--epochs", "0"]) == 2
    assert "--epochs must be at least 1" in capsys.readouterr().err
    assert main(["train", str(library_dir), "--transition", "12"]) == 2
    assert "not of the form A-B" in capsys.readouterr().err
