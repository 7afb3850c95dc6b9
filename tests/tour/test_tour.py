"""`inspectlang tour --quick`: every stage runs, the report has every section, the cache works."""

import json
import shutil

import numpy as np
import pytest

from inspectlang.cli import main
from inspectlang.cli.tour import STAGE_NAMES as CLI_STAGE_NAMES
from inspectlang.tour import STAGE_NAMES, TourConfig, tour

SECTIONS = ("1. Demonstrations", "2. Goal inference", "3. The induced program",
            "4. Checking programs", "5. Behaviour models", "6. The synthesised program",
            "7. Explaining one decision")


@pytest.fixture(scope="module")
def quick_tour(tmp_path_factory):
    out = tmp_path_factory.mktemp("tour")
    lines = []
    summary = tour(out, TourConfig.quick(), echo=lines.append)
    return out, summary, lines


def test_quick_tour_runs_every_stage_and_reports_measured_tables(quick_tour):
    out, summary, lines = quick_tour
    assert set(summary["stages"]) == set(STAGE_NAMES)
    assert not any(summary["cached"].values())
    html = (out / "report.html").read_text(encoding="utf-8")
    for section in SECTIONS:
        assert section in html
    assert html.count("<table>") >= 5 and html.count("data:image/png;base64,") >= 4
    stored = json.loads((out / "summary.json").read_text())
    assert stored["stages"]["induce"]["size"] == summary["stages"]["induce"]["size"]
    # the measured numbers are in the report, not canned
    run = summary["stages"]["run"]
    for controller in ("mpc", "proportional"):
        assert f"<td>{run[controller]['seconds']}</td>" in html
    assert summary["stages"]["check"]["synthesised"]["errors"] == 0
    assert summary["stages"]["check"]["broken"]["errors"] >= 1
    assert len(lines) == len(STAGE_NAMES) + 1


def test_second_quick_tour_reruns_nothing(quick_tour):
    out, first, _ = quick_tour
    again = tour(out, TourConfig.quick(), echo=lambda line: None)
    assert all(again["cached"].values())
    assert again["stages"] == json.loads(json.dumps(first["stages"], default=str))


def test_changed_demonstration_reruns_the_stages_after_it(quick_tour, tmp_path):
    out, _, _ = quick_tour
    copy = tmp_path / "tour"
    shutil.copytree(out, copy)
    demo = copy / "demos" / "demo2_west_barrels.npz"
    with np.load(demo) as data:
        arrays = dict(data)
    arrays["pose"] = arrays["pose"].copy()
    arrays["pose"][-1, 2] += 1e-3  # a tiny edit: the demonstration is no longer the same file
    np.savez(demo, **arrays)
    again = tour(copy, TourConfig.quick(), until="check", echo=lambda line: None)
    assert again["cached"] == {"demos": True, "infer": False, "induce": False, "check": False}


def test_cli_stage_names_match_the_pipeline():
    assert CLI_STAGE_NAMES == STAGE_NAMES


def test_unknown_stage_is_a_usage_error():
    with pytest.raises(SystemExit) as exc:
        main(["tour", "--until", "nope"])
    assert exc.value.code == 2


@pytest.mark.parametrize("bad", ["file", "/proc/inspectlang-tour"])
def test_unusable_output_folder_is_a_usage_error(bad, tmp_path, capsys):
    target = tmp_path / "taken.txt" if bad == "file" else bad
    if bad == "file":
        target.write_text("x")
    assert main(["tour", "--quick", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert str(target) in err and "hint:" in err and "Traceback" not in err
