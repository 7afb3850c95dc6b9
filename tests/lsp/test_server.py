"""`inspectlang lsp` end to end: a real JSON-RPC client talks to the server over stdio."""

from __future__ import annotations

import pytest

pytest.importorskip("pygls")

from tests.lsp.client import LspClient  # noqa: E402

LIBRARY = """\
start = "origin"

[goals.1]
x = 2.0
y = 2.0

[goals.2]
x = 18.0
y = 2.0
kind = "transit"

[goals.dock]
x = 10.0
y = 1.0

[[controllers]]
from = "origin"
to = "1"

[[controllers]]
from = "1"
to = "2"
duration = 5.0

[[controllers]]
from = "2"
to = "1"
"""

PROGRAM = """\
const ROUNDS = 2
execute(1)
repeat ROUNDS {
    go()
}
def go {
    execute(2)
    execute(1)
}
"""


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("workspace")
    (root / "project" / "routes").mkdir(parents=True)
    (root / "project" / "library.toml").write_text(LIBRARY, encoding="utf-8")
    (root / "loose").mkdir()
    return root


@pytest.fixture(scope="module")
def client(workspace):
    client = LspClient(cwd=workspace)
    result = client.initialize(workspace)
    assert result["serverInfo"]["name"] == "inspectlang"
    capabilities = result["capabilities"]
    for feature in ("documentFormattingProvider", "hoverProvider", "definitionProvider",
                    "completionProvider"):
        assert capabilities.get(feature), feature
    yield client
    assert client.close() == 0


def _position(text: str, needle: str, offset: int = 0) -> dict:
    index = text.index(needle) + offset
    line = text.count("\n", 0, index)
    return {"line": line, "character": index - (text.rfind("\n", 0, index) + 1)}


def test_broken_file_gets_ranged_diagnostics_then_checker_findings_and_formats(client, workspace):
    path = workspace / "project" / "routes" / "patrol.insp"
    uri = client.open(path, "execute(1)\nrepeat 2 {\n    execute(2\n}\n")
    (syntax,) = client.diagnostics(uri, version=1)
    assert syntax["severity"] == 1 and syntax["source"] == "inspectlang"
    assert "missing ')'" in syntax["message"] and "hint:" in syntax["message"]
    assert syntax["range"]["start"] == {"line": 2, "character": 13}

    # fixed syntax, but 1 -> dock was never demonstrated: the checker (nearest library.toml) says so
    text = "execute(1)\nrepeat  2 {\n  execute(2)\n  execute(1)\n}\nexecute(dock)\n"
    client.change(uri, text, version=2)
    (finding,) = client.diagnostics(uri, version=2)
    assert "no controller from 1 to dock" in finding["message"]
    assert finding["range"] == {"start": {"line": 5, "character": 0},
                                "end": {"line": 5, "character": 13}}

    edits = client.request("textDocument/formatting", {
        "textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": True}})
    (edit,) = edits
    assert edit["newText"] == ("execute(1)\nrepeat 2 {\n    execute(2)\n    execute(1)\n}\n"
                               "execute(dock)\n")
    assert edit["range"]["start"] == {"line": 0, "character": 0}


def test_unparsable_buffer_formats_to_no_edits(client, workspace):
    uri = client.open(workspace / "project" / "broken.insp", "repeat {\n")
    assert client.diagnostics(uri)
    assert client.request("textDocument/formatting", {
        "textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": True}}) == []


def test_hover_shows_the_dry_run_and_where_the_robot_may_be(client, workspace):
    uri = client.open(workspace / "project" / "hover.insp", PROGRAM)
    assert client.diagnostics(uri) == []
    hover = client.request("textDocument/hover", {
        "textDocument": {"uri": uri}, "position": _position(PROGRAM, "repeat")})
    text = hover["contents"]["value"]
    assert "repeat ROUNDS { … }" in text
    assert "`2 1 2 1`" in text
    assert "may be at: 1" in text

    inside = client.request("textDocument/hover", {
        "textDocument": {"uri": uri}, "position": _position(PROGRAM, "execute(2)", 8)})
    text = inside["contents"]["value"]
    assert "goal **2**: transit, at (18, 2)" in text
    assert "runs 2 times" in text and "may be at: 1" in text


def test_go_to_definition_of_a_procedure_and_a_const(client, workspace):
    uri = client.open(workspace / "project" / "defs.insp", PROGRAM)
    client.diagnostics(uri)
    to_def = client.request("textDocument/definition", {
        "textDocument": {"uri": uri}, "position": _position(PROGRAM, "go()", 1)})
    assert to_def["uri"] == uri
    assert to_def["range"] == {"start": {"line": 5, "character": 4},
                               "end": {"line": 5, "character": 6}}
    to_const = client.request("textDocument/definition", {
        "textDocument": {"uri": uri}, "position": _position(PROGRAM, "ROUNDS {", 2)})
    assert to_const["range"]["start"] == {"line": 0, "character": 6}


def test_completion_offers_the_library_goals_in_natural_order(client, workspace):
    text = "execute(1)\nexecute(\n"
    uri = client.open(workspace / "project" / "complete.insp", text)
    client.diagnostics(uri)
    result = client.request("textDocument/completion", {
        "textDocument": {"uri": uri}, "position": {"line": 1, "character": 8}})
    labels = [item["label"] for item in result["items"]]
    assert labels == ["1", "2", "dock", "origin"]
    assert "reached from 1" in result["items"][1]["detail"]


def test_without_a_library_only_the_language_rules_are_checked(client, workspace):
    uri = client.open(workspace / "loose" / "free.insp", "execute(1)\nexecute(9)\nbreak\n")
    (only,) = client.diagnostics(uri)
    assert "break" in only["message"]


def test_a_broken_library_is_reported_once_at_the_top(client, workspace):
    folder = workspace / "bad"
    folder.mkdir()
    (folder / "library.toml").write_text("start = [\n", encoding="utf-8")
    uri = client.open(folder / "p.insp", "execute(1)\n")
    (warning,) = client.diagnostics(uri)
    assert warning["severity"] == 2
    assert "library cannot be used" in warning["message"] and "library.toml" in warning["message"]


def test_the_library_setting_wins_over_the_nearest_file(workspace):
    other = workspace / "other-library"
    other.mkdir()
    (other / "library.toml").write_text(
        '[goals.9]\nx = 1.0\ny = 1.0\n\n[[controllers]]\nfrom = "origin"\nto = "9"\n',
        encoding="utf-8")
    client = LspClient(cwd=workspace)
    try:
        client.initialize(workspace, {"library": "other-library"})
        uri = client.open(workspace / "project" / "set.insp", "execute(9)\n")
        assert client.diagnostics(uri) == []  # 9 exists only in the library the setting names
        client.notify("workspace/didChangeConfiguration", {"settings": {"inspectlang": {}}})
        (finding,) = client.diagnostics(uri)
        assert "unknown goal 9" in finding["message"]
    finally:
        assert client.close() == 0
