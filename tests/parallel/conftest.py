"""A tiny library written by hand (no inference, no models): proportional runs take a second."""

import pytest

LIBRARY = """start = "origin"
rig = "default"

[goals.1]
x = 2.512
y = 2.637
kind = "visiting"

[goals.2]
x = 2.488
y = 17.486
kind = "visiting"

[[controllers]]
from = "origin"
to = "1"

[[controllers]]
from = "1"
to = "2"
duration = 19.2
"""


@pytest.fixture
def tiny(tmp_path):
    """(library folder, program file) for a two-goal evaluation with the proportional controller."""
    library = tmp_path / "lib"
    library.mkdir()
    (library / "library.toml").write_text(LIBRARY)
    program = tmp_path / "p.insp"
    program.write_text("execute(1)\nexecute(2)\n")
    return library, program


@pytest.fixture(scope="session")
def labelled(tmp_path_factory):
    """A library folder of one scripted demonstration on `default` (1 -> 2 -> 3), its segments
    labelled from the simulator's arrivals, and no models yet: per-transition training data."""
    from inspectlang.artefacts.segments import write_segments
    from inspectlang.library import ControllerSpec, Goal, Library
    from inspectlang.sim.operator import record_demo

    root = tmp_path_factory.mktemp("labelled") / "lib"
    demo = record_demo("default", "1 2 3", seed=0)
    demo.save(root / "demos" / "d0.npz")
    step = {goal: int(round(t / 0.1)) for goal, t in demo.truth.arrivals}
    write_segments(root, {"demos/d0.npz": [("1", "2", step["1"], step["1"] + 40),  # 4 s each:
                                           ("2", "3", step["2"], step["2"] + 40)]})  # enough
    goals = {n: Goal(n, a.x, a.y) for n, a in demo.rig.areas.items() if n in ("1", "2", "3")}
    controllers = {p: ControllerSpec(*p) for p in (("origin", "1"), ("1", "2"), ("2", "3"))}
    Library(goals, controllers, rig="default").save(root)
    return root


# `train` flags for a per-transition training of a second or so
TINY_TRAINING = ["--model", "transition", "--epochs", "2", "--max-pairs", "32", "--batch-size", "16",
                 "--no-progress"]


def model_digests(library) -> dict[str, str]:
    """sha256 of each model file of a library trained on ``labelled``."""
    import hashlib

    return {name: hashlib.sha256((library / "models" / name).read_bytes()).hexdigest()
            for name in ("1-2.pt", "2-3.pt")}
