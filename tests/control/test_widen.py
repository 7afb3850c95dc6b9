"""Widening the shared model (``control.shared.with_width``): a wider network that starts out
computing what the narrower one did, so that a continued prior keeps what it learnt."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.control.models import BehaviourModel
from inspectlang.control.shared import load_prior, with_hypotheses, with_width
from inspectlang.errors import ModelError


def _outputs(model, seed=0):
    generator = torch.Generator().manual_seed(seed)
    crops = (torch.rand(32, 1, 40, 40, generator=generator) > 0.8).float()
    states = torch.randn(32, len(model.spec.state_features), generator=generator)
    with torch.no_grad():
        return model.net(crops, states)


@settings(max_examples=6, deadline=None)
@given(width=st.integers(2, 4), hypotheses=st.sampled_from([1, 3]))
def test_a_widened_model_computes_the_same_function_without_the_noise(width, hypotheses):
    prior = with_hypotheses(load_prior("shipped"), hypotheses)
    wider = with_width(prior, width, noise=0.0)
    assert wider.spec.width == width and wider.spec.hypotheses == hypotheses
    assert sum(p.numel() for p in wider.net.parameters()) > sum(p.numel() for p in prior.net.parameters())
    assert torch.allclose(_outputs(wider), _outputs(prior), atol=1e-5)


def test_with_the_noise_it_stays_close_and_its_copies_differ():
    prior = load_prior("shipped")
    wider = with_width(prior, 2, seed=3)
    before, after = _outputs(prior), _outputs(wider)
    assert (after - before).abs().max() < 0.05 * before.abs().max()
    first = wider.net.features[0].weight
    copies = len(first) // 2
    assert not torch.equal(first[:copies], first[copies:])  # training can set them apart
    assert torch.equal(first[:copies], prior.net.features[0].weight)  # the originals kept
    assert torch.equal(with_width(prior, 2, seed=3).net.features[0].weight, first)  # seeded


def test_a_model_as_wide_already_is_returned_as_it_is():
    prior = load_prior("shipped")
    assert with_width(prior, 1) is prior
    wider = with_width(prior, 2)
    assert with_width(wider, 1) is wider and with_width(wider, 2) is wider


def test_a_widened_model_saves_loads_and_predicts_alike(tmp_path):
    wider = with_width(load_prior("shipped"), 2)
    path = tmp_path / "wide.pt"
    wider.save(path)
    loaded = BehaviourModel.load(path, ("1", "2"))
    assert loaded.spec.width == 2
    crops = np.zeros((3, 1, 40, 40), np.float32)
    crops[:, :, 10:14, 18:22] = 1.0
    states = np.tile(np.array([[0.5, 0.0, 1.0, 0.0, 0.5]], np.float32), (3, 1))
    assert np.allclose(loaded.predict(crops, states), wider.predict(crops, states), atol=1e-5)


def test_the_paper_models_are_not_widened():
    from dataclasses import replace

    prior = load_prior("shipped")
    world = BehaviourModel(replace(prior.spec, frame="world"), prior.net, {})
    with pytest.raises(ModelError, match="only the robot-centred shared model can be widened"):
        with_width(world, 2)


def test_models_continues_a_prior_widened(tmp_path, capsys):
    import json

    from inspectlang.cli import main

    assert main(["models", "--shared", "--start-from", "shipped", "--width", "2", "--layouts", "1",
                 "--scatter", "2", "--dagger-rounds", "0", "--epochs", "1", "-q",
                 "-o", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "shared-prior.json").read_text())
    assert meta["spec"]["width"] == 2
    assert meta["training"]["command"].endswith("--width 2 --start-from shipped")
    assert len(meta["training"]["parents"]) == 1 and meta["training"]["parents"][0] in meta["training"]["lineage"]
    assert BehaviourModel.load(tmp_path / "shared-prior.pt", ("1", "2")).spec.width == 2
