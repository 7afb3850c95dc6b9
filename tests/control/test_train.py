"""Training on synthetic pairs: it learns, is deterministic under a seed, and resumes exactly."""

import numpy as np
import pytest
import torch

from inspectlang.control.dataset import Pairs, segment_arrays
from inspectlang.control.train import TrainConfig, fit


def _synthetic_pairs(size=32, steps=150):
    """Two demos driving along a sine; the crop brightness tells the direction, so both inputs matter."""
    rng = np.random.default_rng(0)
    t = np.arange(steps) * 0.1
    pose = np.column_stack([t * 0.8, np.sin(t * 0.5), np.zeros(steps)])
    velocity = np.gradient(pose, 0.1, axis=0)
    states, targets = zip(*(segment_arrays(pose, velocity, a, b) for a, b in [(0, 75), (75, 150)]))
    crops = rng.random((steps, 1, size, size), dtype=np.float32) * 0.1
    return Pairs(("a", "b"), crops, np.concatenate(states), np.concatenate(targets),
                 np.repeat([0, 1], 75), ("d0", "d1"), (7.5, 7.5))


CONFIG = TrainConfig(epochs=4, batch_size=32, patience=100, learning_rate=3e-3, seed=1)


def _weights(model):
    return {k: v.clone() for k, v in model.net.state_dict().items()}


def test_training_reduces_the_loss_and_reports_figures():
    model = fit(_synthetic_pairs(), CONFIG, progress=False)
    figures = model.training
    assert figures["epochs"] == 4 and figures["train_pairs"] == 75 and figures["val_pairs"] == 75
    assert figures["validation_demos"] == ["d1"]
    assert figures["train_loss"][-1] < figures["train_loss"][0]
    assert set(figures["val_error_m"]) == {"10", "20", "30", "40", "50"}


def test_training_is_deterministic_under_a_seed():
    a = _weights(fit(_synthetic_pairs(), CONFIG, progress=False))
    b = _weights(fit(_synthetic_pairs(), CONFIG, progress=False))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_early_stopping_keeps_the_best_epoch():
    model = fit(_synthetic_pairs(), TrainConfig(epochs=30, patience=1, learning_rate=0.3, seed=2),
                progress=False)
    figures = model.training
    assert figures["epochs"] < 30
    assert figures["val_loss"][figures["best_epoch"]] == min(figures["val_loss"])


def test_interrupted_training_resumes_to_the_same_weights(tmp_path):
    checkpoint = tmp_path / ".a-b.ckpt"
    straight = _weights(fit(_synthetic_pairs(), CONFIG, progress=False))
    fit(_synthetic_pairs(), TrainConfig(**{**CONFIG.to_json(), "epochs": 2}),
        checkpoint=checkpoint, fingerprint="same", progress=False)
    assert checkpoint.exists()
    resumed = fit(_synthetic_pairs(), CONFIG, checkpoint=checkpoint, fingerprint="same",
                  progress=False)
    assert resumed.training["epochs"] == 4
    weights = _weights(resumed)
    assert all(torch.equal(straight[k], weights[k]) for k in straight)


def test_a_checkpoint_of_other_data_is_ignored(tmp_path):
    checkpoint = tmp_path / ".a-b.ckpt"
    fit(_synthetic_pairs(), TrainConfig(**{**CONFIG.to_json(), "epochs": 2}),
        checkpoint=checkpoint, fingerprint="old", progress=False)
    model = fit(_synthetic_pairs(), CONFIG, checkpoint=checkpoint, fingerprint="new", progress=False)
    assert len(model.training["train_loss"]) == 4


def test_obstacle_weight_one_is_plain_mse_and_weights_shift_the_loss():
    from inspectlang.control.train import _weighted_mse

    rng = np.random.default_rng(3)
    predicted, targets = (torch.from_numpy(rng.normal(size=(16, 10)).astype(np.float32)) for _ in "ab")
    ones = torch.ones(16)
    assert float(_weighted_mse(predicted, targets, ones)) == pytest.approx(
        float(torch.nn.functional.mse_loss(predicted, targets)), rel=1e-6)
    per_pair = ((predicted - targets) ** 2).mean(dim=1)
    heavy = ones.clone()
    heavy[int(per_pair.argmax())] = 10.0
    assert float(_weighted_mse(predicted, targets, heavy)) > float(_weighted_mse(predicted, targets, ones))


def test_steps_near_obstacles_get_the_obstacle_weight():
    pairs = _synthetic_pairs()
    gap = np.full(len(pairs), np.inf, np.float32)
    gap[:20] = 0.5
    near = Pairs(*[getattr(pairs, f) for f in ("transition", "crops", "states", "targets", "demo",
                                                "demos", "durations")], gap)
    weighted = fit(near, TrainConfig(epochs=2, batch_size=32, seed=1, obstacle_weight=5.0), progress=False)
    plain = fit(near, TrainConfig(epochs=2, batch_size=32, seed=1), progress=False)
    assert weighted.training["obstacle_pairs"] == 20
    assert weighted.training["train_loss"] != plain.training["train_loss"]


def test_erasing_passed_obstacles_changes_training_only_where_masks_are_set():
    import dataclasses

    pairs = _synthetic_pairs()
    config = dataclasses.replace(CONFIG, erase_passed=1.0)
    plain = _weights(fit(pairs, CONFIG, progress=False))
    no_masks = _weights(fit(pairs, config, progress=False))  # no masks: nothing to erase
    assert all(torch.equal(plain[k], no_masks[k]) for k in plain)
    empty = dataclasses.replace(pairs, passed=np.packbits(np.zeros((150, 32, 32), bool), axis=-1))
    kept = _weights(fit(empty, config, progress=False))
    full = dataclasses.replace(pairs, passed=np.packbits(np.ones((150, 32, 32), bool), axis=-1))
    erased = _weights(fit(full, config, progress=False))
    assert any(not torch.equal(kept[k], erased[k]) for k in kept)
    assert all(torch.equal(erased[k], v) for k, v in _weights(fit(full, config, progress=False)).items())
