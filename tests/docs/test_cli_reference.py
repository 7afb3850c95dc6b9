"""docs/cli.md is generated from the argparse definitions and must be current."""

from pathlib import Path

from inspectlang.cli import _reference

ROOT = Path(__file__).resolve().parents[2]


def test_cli_reference_is_current():
    expected = _reference.render()
    actual = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert actual == expected, "docs/cli.md is stale: run `make docs` and commit it"


def test_every_command_is_documented():
    text = _reference.render()
    for command in ("fmt", "expand", "size", "show", "induce", "check", "graph", "rigs",
                    "demo record", "demo batch", "render", "teleop", "infer", "attribution train",
                    "library build", "models", "train", "run", "explain", "evaluate inference",
                    "evaluate control", "evaluate explain", "tour"):
        assert f"## `inspectlang {command}`" in text
