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
