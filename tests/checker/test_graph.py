"""Move classes for the transition-graph picture, and the picture itself."""

from inspectlang.checker import classify_moves
from inspectlang.language.parser import parse
from inspectlang.library import Library
from inspectlang.plots.graph import plot_transition_graph

TEXT = """execute(1)
repeat 3 {
    execute(2)
    if timer() > 100 {
        execute(4)
        break
    }
    execute(1)
}
execute(3)
"""


def test_dry_run_moves_are_main_others_conditional_unseen_ones_violations():
    library = Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "1"), ("2", "4"), ("1", "3")])
    assert classify_moves(parse(TEXT), library) == {
        ("origin", "1"): "main", ("1", "2"): "main", ("2", "1"): "main", ("1", "3"): "main",
        ("2", "4"): "conditional", ("4", "3"): "violation",
    }


def test_long_dry_runs_fall_back_to_moves_outside_every_if():
    library = Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "1"), ("2", "4"), ("1", "3")])
    classes = classify_moves(parse(TEXT), library, limit=3)
    assert classes[("2", "4")] == "conditional" and classes[("1", "3")] == "main"


def test_the_picture_is_a_png_with_and_without_a_program(tmp_path):
    library = Library.from_transitions([("origin", "1"), ("1", "2"), ("2", "1")])
    for moves, name in ((None, "plain.png"), (classify_moves(parse(TEXT), library), "overlay.png")):
        path = plot_transition_graph(library, tmp_path / name, moves)
        assert path.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["overlay.png", "plain.png"]


def test_a_library_naming_a_rig_is_drawn_on_its_deck(tmp_path, capsys):
    from inspectlang.plots.graph import _load_rig, _positions

    plain = Library.from_transitions([("origin", "1"), ("1", "2")])
    on_deck = Library.from_dict({**plain.to_dict(), "rig": "default"})
    rig = _load_rig(on_deck)
    assert rig is not None and rig.name == "default"
    assert _positions(on_deck, rig)["origin"] == rig.start[:2]
    assert plot_transition_graph(on_deck, tmp_path / "deck.png").stat().st_size > 0
    missing = Library.from_dict({**plain.to_dict(), "rig": "no_such_rig"})
    assert _load_rig(missing) is None
    assert "did not load" in capsys.readouterr().err
