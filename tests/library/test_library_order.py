"""library.toml is written in one stable order: goals and controllers sorted naturally."""

from inspectlang.library import ControllerSpec, Goal, Library


def _library(goal_order, pair_order) -> Library:
    goals = {name: Goal(name, float(i), 1.0) for i, name in enumerate(goal_order)}
    controllers = {pair: ControllerSpec(*pair) for pair in pair_order}
    return Library(goals=goals, controllers=controllers)


def test_the_same_library_writes_the_same_file_whatever_its_order():
    pairs = [("g10", "g2"), ("origin", "g2"), ("g2", "g10")]
    a = _library(["g10", "g2", "1"], pairs)
    b = _library(["1", "g2", "g10"], list(reversed(pairs)))
    b = Library(goals={n: a.goals[n] for n in b.goals}, controllers=b.controllers)
    assert a.to_toml() == b.to_toml()
    text = a.to_toml()
    assert text.index("[goals.1]") < text.index("[goals.g2]") < text.index("[goals.g10]")
    froms = [line.split('"')[1] for line in text.splitlines() if line.startswith("from = ")]
    assert froms == ["g2", "g10", "origin"]
