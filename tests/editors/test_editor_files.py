"""The editor files that ship in the repository: the TextMate grammar, the VS Code extension
and the pre-commit hooks."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from inspectlang.cli import main
from inspectlang.language.semantic import KEYWORDS

REPO = Path(__file__).resolve().parents[2]
GRAMMAR = REPO / "editors" / "insp.tmLanguage.json"
VSCODE = REPO / "editors" / "vscode"


def _patterns(node):
    """Every (scope name, regex) pair in the grammar."""
    if isinstance(node, dict):
        for key in ("match", "begin", "end"):
            if key in node:
                yield node.get("name", ""), node[key]
        for value in node.values():
            yield from _patterns(value)
    elif isinstance(node, list):
        for value in node:
            yield from _patterns(value)


def test_the_grammar_is_valid_and_the_extension_holds_the_same_copy():
    grammar = json.loads(GRAMMAR.read_text(encoding="utf-8"))
    assert grammar["scopeName"] == "source.insp"
    for _, regex in _patterns(grammar):
        re.compile(regex)  # TextMate's Oniguruma reads these too: they use no Python-only syntax
    assert (VSCODE / "syntaxes" / "insp.tmLanguage.json").read_bytes() == GRAMMAR.read_bytes()


def test_every_keyword_of_the_language_is_coloured():
    text = GRAMMAR.read_text(encoding="utf-8")
    missing = [k for k in KEYWORDS if not re.search(rf"\b{k}\b", text)]
    assert missing == []


def test_the_extension_manifest_points_at_files_that_exist():
    manifest = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    assert (VSCODE / manifest["main"]).is_file()
    (language,) = manifest["contributes"]["languages"]
    assert language["extensions"] == [".insp"] and (VSCODE / language["configuration"]).is_file()
    (grammar,) = manifest["contributes"]["grammars"]
    assert grammar["scopeName"] == "source.insp" and (VSCODE / grammar["path"]).is_file()
    settings = manifest["contributes"]["configuration"]["properties"]
    assert settings["inspectlang.server.args"]["default"] == ["lsp"]
    json.loads((VSCODE / "language-configuration.json").read_text(encoding="utf-8"))


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node")
def test_the_extension_script_is_valid_javascript():
    subprocess.run(["node", "--check", str(VSCODE / "extension.js")], check=True)


def test_each_pre_commit_hook_runs_as_written(tmp_path, capsys):
    yaml = pytest.importorskip("yaml")
    hooks = {h["id"]: h for h in yaml.safe_load((REPO / ".pre-commit-hooks.yaml").read_text())}
    assert set(hooks) == {"inspectlang-fmt", "inspectlang-fmt-write", "inspectlang-check"}
    (tmp_path / "library.toml").write_text(
        '[goals.1]\nx = 1.0\ny = 1.0\n\n[[controllers]]\nfrom = "origin"\nto = "1"\n')
    program = tmp_path / "route.insp"
    for hook in hooks.values():
        assert re.search(hook["files"], program.name)
        argv = shlex.split(hook["entry"])
        assert argv[0] == "inspectlang"
        program.write_text("execute( 1 )\n")
        code = main(argv[1:] + [str(program)])
        assert code == (1 if hook["id"] == "inspectlang-fmt" else 0), hook["id"]
    capsys.readouterr()
