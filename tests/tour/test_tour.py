"""`inspectlang tour --quick`: every stage runs, the report has every section, the cache works."""

import base64
import json
import re
import shutil
from html.parser import HTMLParser

import numpy as np
import pytest

from inspectlang.cli import main
from inspectlang.cli.tour import STAGE_NAMES as CLI_STAGE_NAMES
from inspectlang.tour import STAGE_NAMES, TourConfig, tour

SECTIONS = ("1. Demonstrations", "2. Goal inference", "3. The induced program",
            "4. Checking programs", "5. Behaviour models", "6. Listing 2 on the held-out deck",
            "7. Explaining one decision")


@pytest.fixture(scope="module")
def quick_tour(tmp_path_factory):
    out = tmp_path_factory.mktemp("tour")
    lines = []
    summary = tour(out, TourConfig.quick(), echo=lines.append)
    # the report as the first run wrote it (a later test reruns the tour into the same folder)
    return out, summary, lines, (out / "report.html").read_text(encoding="utf-8")


def test_quick_tour_runs_every_stage_and_reports_measured_tables(quick_tour):
    out, summary, lines, _ = quick_tour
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
    # the model written keeps the default share of the prior, and the report and the line say so
    from inspectlang.control.train import TrainConfig

    kept = summary["stages"]["train"]["shared"]["kept_prior"]
    assert kept == TrainConfig.keep_prior > 0
    meta = json.loads((out / "train" / "library" / "models" / "shared.json").read_text())
    assert meta["training"]["kept_prior"] == kept
    assert f"{kept:.0%} of the weights written are the prior's" in html
    assert any(f"{kept:.0%} of its weights kept" in line for line in lines)


def test_second_quick_tour_reruns_nothing(quick_tour):
    out, first, _, _ = quick_tour
    lines = []
    again = tour(out, TourConfig.quick(), echo=lines.append)
    assert all(again["cached"].values())
    assert again["stages"] == json.loads(json.dumps(first["stages"], default=str))
    # the times shown are the ones measured when the stages ran, marked cached (a stage may
    # take under the 0.01 s they are rounded to on a fast machine: induction does)
    assert again["seconds"] == first["seconds"]
    assert all(s is not None and s >= 0 for s in again["seconds"].values())
    assert sum(again["seconds"].values()) > 0
    assert again["machine"] == first["machine"] and again["measured_on"] == {}
    assert all(f"(cached, measured {first['seconds'][name]:.1f} s)" in line
               for name, line in zip(STAGE_NAMES, lines))
    rows = _Page.read((out / "report.html").read_text(encoding="utf-8")).tables[-1][1:]
    assert [row[:3] for row in rows] == [
        [name, "cached (time measured when it ran)", str(first["seconds"][name])]
        for name in STAGE_NAMES]


def test_changed_demonstration_reruns_the_stages_after_it(quick_tour, tmp_path):
    out, _, _, _ = quick_tour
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


class _Page(HTMLParser):
    """Headings, tables (rows of cell texts), images and text of a report."""

    def __init__(self):
        super().__init__()
        self.headings, self.tables, self.images, self.text = [], [], [], []
        self.open_tags, self._cell = [], None

    @classmethod
    def read(cls, page: str) -> "_Page":
        parser = cls()
        parser.feed(page)
        parser.close()
        return parser

    def handle_starttag(self, tag, attrs):
        if tag in ("meta", "img"):
            if tag == "img":
                self.images.append(dict(attrs))
            return
        self.open_tags.append(tag)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th", "h2", "h3"):
            self._cell = []

    def handle_endtag(self, tag):
        assert self.open_tags and self.open_tags[-1] == tag, f"</{tag}> closes {self.open_tags[-1:]}"
        self.open_tags.pop()
        if tag in ("td", "th"):
            self.tables[-1][-1].append("".join(self._cell).strip())
        elif tag in ("h2", "h3"):
            self.headings.append((tag, "".join(self._cell).strip()))
        if tag in ("td", "th", "h2", "h3"):
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def test_report_html_structure_cells_and_embedded_images(quick_tour):
    out, summary, _, page = quick_tour
    report = _Page.read(page)
    assert report.open_tags == []  # every element closed, in order
    sections = [text for tag, text in report.headings if tag == "h2"]
    assert [s.split(" ")[0] for s in sections] == ["1.", "2.", "3.", "4.", "5.", "6.", "7.", "Stages"]
    assert all(any(s.startswith(want) for s in sections) for want in SECTIONS)
    assert ("h3", "Listing 2 (timer_patrol.insp): accepted") in report.headings
    broken = summary["stages"]["check"]["broken"]
    assert ("h3", f"A deliberately broken variant (broken.insp): rejected "
                  f"({broken['errors']} error{'s' if broken['errors'] != 1 else ''})") in report.headings
    # every table cell holds a value people read: no Python None, no "(s)" plurals
    cells = [cell for table in report.tables for row in table for cell in row]
    assert cells and "None" not in cells and not any("(s)" in c for c in cells)
    text = "".join(report.text)
    assert not re.search(r"\bNone\b", text) and "(s)" not in text
    assert "synthesised program" not in text and "Listing 2" in text
    # every picture is embedded PNG data, and every figure the stages wrote is shown
    pngs = sorted(p.relative_to(out) for p in out.rglob("*.png"))
    assert len(report.images) == len(pngs) >= 6
    for image in report.images:
        assert image["alt"] and image["src"].startswith("data:image/png;base64,")
        assert base64.b64decode(image["src"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    # the broken variant: no stale "Expands to" line, and every diagnostic keeps its line:col
    assert "Expands to" not in broken["program"]
    assert broken["diagnostics"] and all(re.match(r"broken\.insp:\d+:\d+: error: ", d)
                                         for d in broken["diagnostics"])
    for diagnostic in broken["diagnostics"]:
        line = int(diagnostic.split(":")[1])
        assert diagnostic.splitlines()[1].strip() == broken["program"].splitlines()[line - 1].strip()
    # where the timings come from
    assert summary["machine"] in text and "CPU" in summary["machine"]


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


def test_the_full_tour_trains_as_train_does_with_its_default_flags():
    # The tour's library is the default path's (issue 15, goal 3): the sizes `inspectlang train
    # LIB` takes when given no flags are the ones the full tour trains with.
    from inspectlang.cli import build_parser
    from inspectlang.control.sizes import SHARED_EPOCHS

    args = build_parser().parse_args(["train", "lib"])
    config = TourConfig()
    assert args.model == "shared" and args.epochs is None and config.epochs == SHARED_EPOCHS
    for name in ("generated", "dagger_rounds", "dagger_episodes", "dagger_epochs"):
        assert getattr(config, name) == getattr(args, name), name
    assert args.prior == config.prior == "shipped"
