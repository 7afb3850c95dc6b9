"""A shared model with several hypotheses: its outputs, its loss, its widening from one path, the
choice the controller makes between its paths, and its files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.artefacts.sidecar import behaviour_path
from inspectlang.control.controllers import HypothesisChoice
from inspectlang.control.ego import EgoPairs
from inspectlang.control.models import HORIZONS, BehaviourModel, ModelSpec
from inspectlang.control.shared import SPREAD, fit, new_model, path_loss, with_hypotheses
from inspectlang.errors import ModelError


def _fork_pairs(n: int = 96) -> EgoPairs:
    """One crop and state, twice over: half the labels go round the box ahead on the left, half
    on the right (the ambiguity a single regression averages into a path straight at it)."""
    crops = np.zeros((n, 1, 40, 40), np.uint8)
    crops[:, 0, 6:12, 18:23] = 255
    states = np.tile(np.array([[0.8, 0.0, 1.0, 0.0, 0.5]], np.float32), (n, 1))
    side = np.where(np.arange(n) % 2, 1.0, -1.0)
    ahead = np.array(HORIZONS, np.float32) / 10 * 0.8
    targets = np.stack([np.broadcast_to(ahead, (n, len(HORIZONS))),
                        side[:, None] * np.minimum(ahead, 1.0)[None, :]], axis=-1).astype(np.float32)
    return EgoPairs(crops, states, targets, np.zeros(n, np.int8), np.zeros(n, np.int32))


def test_three_hypotheses_learn_both_ways_round_where_one_path_learns_the_mean():
    pairs = _fork_pairs()
    x, s = pairs.crops[:1].astype(np.float32) / 255, pairs.states[:1]
    one = new_model(pairs, width=1, seed=0)
    fit(one, pairs, 40, 32, 3e-3, np.random.default_rng(1), False, "test")
    three = new_model(pairs, width=1, seed=0, hypotheses=3)
    fit(three, pairs, 40, 32, 3e-3, np.random.default_rng(1), False, "test")

    assert abs(one.predict(x, s)[0, -1, 1]) < 0.3  # the mean: straight at the box
    paths, probabilities = three.predict_hypotheses(x, s)
    ends = paths[0, :, -1, 1]  # where each hypothesis is, left of the robot, after 5 s
    assert ends.max() > 0.7 and ends.min() < -0.7  # one goes round left, one round right
    # The two that won are about equally probable, and the path followed is one of them.
    winners = np.argsort(probabilities[0])[-2:]
    assert sorted(np.sign(ends[winners])) == [-1, 1]
    assert probabilities[0, winners].sum() > 0.8
    assert abs(three.predict(x, s)[0, -1, 1]) > 0.7


def test_one_hypothesis_is_the_squared_error():
    pairs = _fork_pairs(8)
    model = new_model(pairs, width=1, seed=0)
    raw = torch.randn(8, model.spec.outputs)
    targets = torch.randn(8, model.spec.outputs_per_path)
    assert torch.allclose(path_loss(model, raw, targets, None, 0.0), ((raw - targets) ** 2).mean())


def test_the_winner_takes_the_gradient():
    pairs = _fork_pairs(4)
    model = new_model(pairs, width=1, seed=0, hypotheses=2)
    per_path = model.spec.outputs_per_path
    targets = torch.zeros(1, per_path)
    raw = torch.cat([torch.full((1, per_path), 0.5), torch.full((1, per_path), -0.6),
                     torch.zeros(1, 2)], dim=1).requires_grad_(True)
    path_loss(model, raw, targets, None, 0.0).backward()
    near, far = raw.grad[0, :per_path].abs().sum(), raw.grad[0, per_path:2 * per_path].abs().sum()
    assert near > 5 * far > 0  # the far one only pays its small share
    assert raw.grad[0, -2] < 0 < raw.grad[0, -1]  # and the logits learn that the near one won


def test_widening_keeps_the_one_path_in_the_middle_and_bends_the_others_apart():
    pairs = _fork_pairs(16)
    one = new_model(pairs, width=1, seed=3)
    fit(one, pairs, 2, 16, 1e-3, np.random.default_rng(0), False, "test")
    three = with_hypotheses(one, 3)
    assert three.spec.hypotheses == 3 and one.spec.hypotheses == 1
    x, s = pairs.crops[:2].astype(np.float32) / 255, pairs.states[:2]
    paths, probabilities = three.predict_hypotheses(x, s)
    base = one.predict(x, s)
    assert np.allclose(paths[:, 1], base, atol=1e-5)
    assert np.allclose(paths[:, 2, -1, 1] - base[:, -1, 1], SPREAD, atol=1e-4)
    assert np.allclose(paths[:, 0, -1, 1] - base[:, -1, 1], -SPREAD, atol=1e-4)
    assert np.allclose(probabilities, 1 / 3)
    assert with_hypotheses(three, 3) is three
    with pytest.raises(ModelError, match="predicts 3 hypotheses"):
        with_hypotheses(three, 2)


def test_numpy_and_torch_predictions_agree_for_every_hypothesis():
    pairs = _fork_pairs(8)
    model = new_model(pairs, width=1, seed=5, hypotheses=3)
    with torch.no_grad():
        model.net.head.weight.normal_(0, 0.1)  # distinct logits, so the choice matters
    x, s = pairs.crops[3].astype(np.float32) / 255, pairs.states[3]
    paths, probabilities = model.predict_one_hypotheses(x, s)
    batch_paths, batch_probabilities = model.predict_hypotheses(x[None], s[None])
    assert np.allclose(paths, batch_paths[0], atol=1e-5)
    assert np.allclose(probabilities, batch_probabilities[0], atol=1e-6)
    assert np.allclose(model.predict_one(x, s), paths[np.argmax(probabilities)], atol=1e-5)


def _paths(*lefts):
    along = np.linspace(0.5, 2.5, 5)
    return np.stack([np.column_stack([along, np.full(5, left)]) for left in lefts])


@given(st.floats(0.0, 0.19))
@settings(max_examples=30, deadline=None)
def test_the_path_followed_stays_while_it_is_nearly_as_probable(gap):
    choice = HypothesisChoice(hysteresis=0.2)
    left_first = choice.choose(_paths(1.0, -1.0), np.array([0.6, 0.4]))
    assert left_first[0, 1] == 1.0
    # The right-hand path is now ahead by less than the hysteresis: keep going left.
    kept = choice.choose(_paths(-1.0, 0.9), np.array([0.5 + gap / 2, 0.5 - gap / 2]))
    assert kept[0, 1] == 0.9


def test_the_path_followed_changes_when_another_is_clearly_more_probable():
    choice = HypothesisChoice(hysteresis=0.2)
    choice.choose(_paths(1.0, -1.0), np.array([0.6, 0.4]))
    switched = choice.choose(_paths(1.0, -1.0), np.array([0.35, 0.65]))
    assert switched[0, 1] == -1.0 and choice.probability == pytest.approx(0.65)


def test_a_multi_hypothesis_model_saves_and_loads(tmp_path):
    pairs = _fork_pairs(8)
    model = new_model(pairs, width=1, seed=1, hypotheses=3)
    path = model.save(tmp_path / "shared.pt")
    loaded = BehaviourModel.load(path)
    assert loaded.spec.hypotheses == 3
    x, s = pairs.crops[:2].astype(np.float32) / 255, pairs.states[:2]
    assert np.allclose(loaded.predict(x, s), model.predict(x, s))


def test_a_model_file_without_the_field_has_one_hypothesis(tmp_path):
    pairs = _fork_pairs(8)
    path = new_model(pairs, width=1, seed=1).save(tmp_path / "shared.pt")
    sidecar = behaviour_path(path)
    meta = json.loads(sidecar.read_text())
    del meta["spec"]["hypotheses"]
    sidecar.write_text(json.dumps(meta))
    assert BehaviourModel.load(path).spec.hypotheses == 1


@pytest.mark.parametrize("spec, problem", [
    (dict(transition=("*", "*"), frame="robot", hypotheses=0), "hypotheses must be an integer in 1..8"),
    (dict(transition=("*", "*"), frame="robot", hypotheses=9), "hypotheses must be an integer in 1..8"),
    (dict(transition=("a", "b"), hypotheses=2), "several hypotheses need a robot-centred network"),
])
def test_an_impossible_hypothesis_count_is_refused(spec, problem):
    full = dict(state_features=("speed",), state_mean=(0.0,), state_std=(1.0,)) if spec.get("frame") else {}
    with pytest.raises(ModelError, match=problem):
        ModelSpec(**{**spec, **full}).validate("m.json")
