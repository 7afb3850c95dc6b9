"""docs/tutorial.md reproduces itself: its commands, run again, print what the page shows.

`make docs` runs the whole tutorial and writes the outputs into it
(``python -m inspectlang.cli._tutorial``). This test runs the same steps, in order, in a
scratch folder, at small sizes, so a page that drifts from the code fails:

* **exactly** — every cheap command (rigs, recordings, inference, induction, the library,
  fmt, expand, size, check, graph, the proportional runs, the Python snippets) must print
  what the page shows, trimmed the way the page trims it;
* **by shape, at a small size** — ``train`` runs with one epoch on a few pairs; its lines must
  be the page's with every number masked;
* **by structure only** — the MPC runs (about a minute each), the training with simulator
  data (minutes) and the steps that read their results (``explain`` of the MPC run's trace and
  the Python that reads its answer) are not run; each line the page shows for them must have
  the form the command prints.
"""

import re
from pathlib import Path

import pytest

from inspectlang.cli import _tutorial

ROOT = Path(__file__).resolve().parents[2]
TUTORIAL = ROOT / "docs" / "tutorial.md"

SMALL_TRAIN = " --epochs 1 --max-pairs 40"


def _not_run(command: str) -> bool:
    """Steps too slow for the test (or that read what those steps wrote)."""
    mpc_run = (command.startswith("inspectlang run ") and "heldout_clutter" in command
               and "--controller proportional" not in command)
    simulator_data = command.startswith("inspectlang train") and "--generated 0" not in command
    reads_them = command.startswith(("inspectlang explain", "ls -C why")) or "why/" in command
    return mpc_run or simulator_data or reads_them


class Plan:
    """What the test runs in place of each command: None to leave it out (and an ``echo $?``
    right after a command left out), a small size for ``train``."""

    def __init__(self):
        self.left_out = False

    def __call__(self, command: str) -> str | None:
        if _not_run(command) or (self.left_out and command == "echo $?"):
            self.left_out = True
            return None
        self.left_out = False
        if command.startswith("inspectlang train"):
            return command + SMALL_TRAIN
        return command


# The forms of the lines the steps that are not run print (as the commands write them).
NUMBER = r"-?\d+(?:\.\d+)?"
GOAL = r"[\w]+"
STRUCTURE = {
    "run": [
        rf"\[ *{NUMBER} s\] {GOAL} -> {GOAL} \(line \d+\) \[[\w-]+\]",
        rf"(completed|stopped \([\w ]+\)): \d+ goals? reached in {NUMBER} s simulated, "
        rf"\d+ collisions?",
        r"\S+\.insp:\d+:\d+: fault: .+",
        r"  hint: .+",
        r"(stuck|over the collision budget|out of time) at t = .+",
        r" {2,}\S.*",  # the fault explanation's indented lines
    ],
    "train": [
        rf"shared model: \d+ pairs: \d+ demonstrations, \d+ generated, \d+ dagger \(.+\), "
        rf".*{NUMBER} s -> models/shared\.pt, serving \d+ transitions?",
    ],
    "explain": [
        rf"t = {NUMBER} s, controller {GOAL} -> {GOAL}, robot at \({NUMBER}, {NUMBER}\)",
        r"no salient object in view",
        r"salient and in view:",
        rf"  \S+ \(\w+\): heat {NUMBER}( \(the prediction moves {NUMBER} m without it\))?, "
        rf"{NUMBER} m, \d+ deg (left|right)",
        r"salient but not seen by the camera \(left out\): .+",
        rf"predicted in {NUMBER} s: \({NUMBER}, {NUMBER}\)",
        rf"counterfactual \(.+\): (\d+s {NUMBER} m(, )?)+",
        r"  \(the edits lie outside the robot's view, so the model cannot see them\)",
    ],
    "ls -C why": [r"counterfactual\.png +explanation\.json +explanation\.png"],
    "echo $?": [r"\d+"],
    "why/": [rf"\S+ \w+ heat {NUMBER} seen (True|False)", rf"max divergence \(m\): {NUMBER}"],
}


def _forms(command: str) -> list[str]:
    for name in ("run", "train", "explain"):
        if command.startswith(f"inspectlang {name} "):
            return STRUCTURE[name]
    return next(STRUCTURE[key] for key in ("ls -C why", "echo $?", "why/") if key in command)


def _shape(line: str) -> str:
    return re.sub(NUMBER, "#", line)


def _remembered(infer):
    """``inference.build.infer`` remembering its answers: the tutorial infers the goals of the
    same three demonstrations four times (infer, infer -o, induce, Python), and inference is
    deterministic, so the test works it out once (every command still runs its own code)."""
    import hashlib

    answers = {}

    def remembered(demos, **kwargs):
        poses = tuple(hashlib.sha256(getattr(d, "pose").tobytes()).hexdigest() for d in demos)
        asked = {"attribution": None, "baseline": False, "rig": None, "names": None, **kwargs}
        asked.pop("progress", None)
        asked["config"] = asked.get("config") or _default_config()
        key = (poses, repr(sorted(asked.items())))
        if key not in answers:
            answers[key] = infer(demos, **kwargs)
        return answers[key]

    return remembered


def _default_config():
    from inspectlang.inference.build import InferenceConfig

    return InferenceConfig()


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    import inspectlang
    from inspectlang.inference import build

    steps = _tutorial.parse(TUTORIAL.read_text(encoding="utf-8"))
    with pytest.MonkeyPatch.context() as patch:
        remembered = _remembered(build.infer)
        patch.setattr(build, "infer", remembered)
        patch.setattr(inspectlang, "infer", remembered, raising=False)  # the API's name too
        return _tutorial.execute(steps, tmp_path_factory.mktemp("tutorial"), plan=Plan())


def _what(outcome) -> str:
    if outcome.command is None:
        return f"the output of the Python block before line {outcome.step.line}"
    return f"`{outcome.command.text.splitlines()[0]}` (line {outcome.step.line})"


def _diff(outcome, shown, printed) -> str:
    import difflib

    return (f"{_what(outcome)} prints something else than docs/tutorial.md shows; run `make docs` "
            "and read the page again:\n" + "\n".join(difflib.unified_diff(
                shown, printed, "shown", "printed", lineterm="")))


def test_cheap_commands_print_exactly_what_the_tutorial_shows(outcomes):
    checked = 0
    for outcome in outcomes:
        command = outcome.command.text if outcome.command else ""
        if outcome.printed is None or command.startswith("inspectlang train"):
            continue
        assert outcome.kept == outcome.shown, _diff(outcome, outcome.shown, outcome.kept)
        checked += 1
    assert checked >= 30


def test_small_training_prints_the_lines_the_tutorial_shows(outcomes):
    trained = [o for o in outcomes if o.command and o.command.text.startswith("inspectlang train")
               and o.printed is not None]
    assert len(trained) >= 2
    for outcome in trained:
        shown, printed = [_shape(x) for x in outcome.shown], [_shape(x) for x in outcome.kept]
        assert printed == shown, _diff(outcome, shown, printed)


def test_steps_not_run_show_lines_of_the_form_their_commands_print(outcomes):
    skipped = [o for o in outcomes if o.printed is None]
    assert len(skipped) >= 5
    for outcome in skipped:
        command = outcome.command.text if outcome.command else _source_before(outcome)
        assert outcome.shown, f"{_what(outcome)} shows no output"
        forms = _forms(command)
        for line in outcome.shown:
            assert line == _tutorial.GAP or any(re.fullmatch(f, line) for f in forms), \
                f"{_what(outcome)} shows a line no such command prints: {line!r}"


def _source_before(outcome) -> str:
    steps = _tutorial.parse(TUTORIAL.read_text(encoding="utf-8"))
    index = next(i for i, s in enumerate(steps) if s.start == outcome.step.start)
    return "\n".join(steps[index - 1].body)


def test_every_picture_the_tutorial_shows_is_made_by_it():
    text = TUTORIAL.read_text(encoding="utf-8")
    steps = _tutorial.parse(text)
    copied = {s.args[1] for s in steps if s.kind == "copy"}
    shown = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))
    assert shown and shown == copied
    assert all((TUTORIAL.parent / name).is_file() for name in shown)


def test_rendering_the_outputs_shown_gives_the_page_back():
    text = TUTORIAL.read_text(encoding="utf-8")
    steps = _tutorial.parse(text)
    same = [_tutorial.Outcome(s, c, c.shown, None) for s in steps if s.kind == "run"
            for c in s.commands]
    assert _tutorial.render(text, same) == text


@pytest.mark.parametrize("spec, kept", [
    (None, list("abcdef")),
    ("1-2,-1", ["a", "b", "...", "f"]),
    ("-2", ["...", "e", "f"]),
    ("2", ["...", "b", "..."]),
    ("/^c/+1,-1", ["...", "c", "d", "...", "f"]),
    ("1-", list("abcdef")),
    ("/nothing/", []),
])
def test_keep_spec(spec, kept):
    assert _tutorial.keep(list("abcdef"), spec) == (kept or ["..."])


def test_clean_drops_progress_bars_and_colour():
    printed = "\x1b[1mbold\x1b[0m\nbar  10%\rbar 100%\r        \rdone\n\r   \nlast\n\n"
    assert _tutorial.clean(printed) == ["bold", "done", "last"]


def test_markers_need_their_blocks():
    with pytest.raises(ValueError, match="right before its fenced block"):
        _tutorial.parse("<!-- tutorial: run -->\ntext\n```\n$ ls\n```\n")
    with pytest.raises(ValueError, match="unknown tutorial step"):
        _tutorial.parse("<!-- tutorial: nope -->\n```\n```\n")
    steps = _tutorial.parse("<!-- tutorial: run keep2=-1 -->\n```\n$ a\nx\n$ python -c \"\n"
                            "print(1)\"\n1\n2\n```\n")
    assert [(c.text, c.shown, c.keep) for c in steps[0].commands] == [
        ("a", ["x"], None), ('python -c "\nprint(1)"', ["1", "2"], "-1")]
