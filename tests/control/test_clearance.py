"""The clearance term of the shared model's loss: the signed field, the path it reads, its sign."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.ndimage import distance_transform_edt

from inspectlang.control.clearance import (FAR, INSIDE, MARGIN, clearance_penalty, path_points,
                                           sample, signed_fields)
from inspectlang.control.ego import EgoPairs
from inspectlang.control.models import HORIZONS

RES = 0.2


def _scipy_field(solid: np.ndarray) -> np.ndarray:
    """The reference: scipy's exact transform, outside the crop free for the distance outside
    and solid for the distance inside, as signed_fields defines it."""
    pad = 2 * solid.shape[0]
    outside = distance_transform_edt(~np.pad(solid, pad, constant_values=False))[pad:-pad, pad:-pad]
    inside = distance_transform_edt(np.pad(solid, pad, constant_values=True))[pad:-pad, pad:-pad]
    return np.clip((outside - inside) * RES, -INSIDE, FAR)


@given(arrays(np.bool_, (3, 12, 12), elements=st.booleans()))
@settings(max_examples=60, deadline=None)
def test_the_signed_field_is_the_exact_transform_within_its_reach(solid):
    crops = (solid[:, None] * np.uint8(255)).astype(np.uint8)
    fields = signed_fields(crops, RES, chunk=2)
    for k in range(len(solid)):
        assert np.abs(fields[k].astype(np.float64) - _scipy_field(solid[k])).max() < 2e-3


def test_the_field_is_positive_on_the_floor_and_negative_in_an_obstacle():
    crop = np.zeros((1, 1, 40, 40), np.uint8)
    crop[0, 0, 10:14, 18:22] = 255  # a box 1.4-2.0 m ahead, straddling the heading
    field = signed_fields(crop, RES)[0].astype(float)
    assert field[12, 20] < 0 and field[30, 20] > 0
    assert field[16, 20] == pytest.approx(3 * RES, abs=1e-3)  # three pixels behind its back row


def test_path_points_run_from_the_robot_through_every_horizon():
    offsets = torch.tensor([[[1.0, 0.0], [1.0, 2.0]]])
    points = path_points(offsets, between=2)
    expected = torch.tensor([[[0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0]]])
    assert torch.allclose(points, expected)


def test_sampling_reads_the_pixel_that_shows_a_point():
    field = torch.zeros(1, 40, 40)
    field[0, 10, 25] = 1.0  # the pixel (20 - 10) * 0.2 = 2.0 m ahead, (20 - 25) * 0.2 = 1.0 m right
    values, inside = sample(field, torch.tensor([[[2.0, -1.0], [2.0, -1.1], [9.0, 0.0]]]), RES)
    assert values[0, 0] == pytest.approx(1.0) and values[0, 1] == pytest.approx(0.5)
    assert inside.tolist() == [[True, True, False]]


def _box_ahead():
    crop = np.zeros((1, 1, 40, 40), np.uint8)
    crop[0, 0, 8:14, 12:16] = 255  # a box 1.4-2.4 m ahead, 1.0-1.6 m to the left
    return torch.from_numpy(signed_fields(crop, RES).astype(np.float32))


def test_a_path_that_keeps_the_labels_clearance_costs_nothing():
    straight = torch.tensor([[[0.5 * h, 0.0] for h in range(1, 6)]])
    assert float(clearance_penalty(straight, straight, _box_ahead(), RES)) == 0.0


def test_a_path_swerving_into_the_box_costs_and_its_gradient_steers_it_out():
    labels = torch.tensor([[[0.5 * h, 0.0] for h in range(1, 6)]])
    toward = labels.clone()
    toward[0, 2:, 1] = 0.7  # from 1.5 m on, 0.7 m to the left: beside the box
    toward.requires_grad_(True)
    cost = clearance_penalty(toward, labels, _box_ahead(), RES)
    assert float(cost.detach()) > 0.05
    cost.backward()
    assert float(toward.grad[0, 2:, 1].sum()) > 0  # descending it moves the points right, away


def test_a_label_that_passes_close_sets_the_standard_there_not_the_margin():
    field = _box_ahead()
    labels = torch.tensor([[[0.5 * h, 0.4] for h in range(1, 6)]])  # the operator passes close
    label_clearance, _ = sample(field, path_points(labels), RES)
    assert float(label_clearance.min()) < MARGIN
    assert float(clearance_penalty(labels, labels, field, RES)) == 0.0


def test_training_with_the_term_moves_predictions_off_an_obstacle():
    """A tiny model trained on labels that (wrongly) average through a box: with the clearance
    term its predicted path keeps further from the box than with the squared error alone."""
    from inspectlang.control.shared import fit, new_model

    n = 96
    crops = np.zeros((n, 1, 40, 40), np.uint8)
    crops[:, 0, 6:12, 18:23] = 255  # a box 1.8-2.8 m straight ahead
    states = np.tile(np.array([[0.8, 0.0, 1.0, 0.0, 0.5]], np.float32), (n, 1))
    side = np.where(np.arange(n) % 2, 1.0, -1.0)  # half pass it left, half right
    ahead = np.array(HORIZONS, np.float32) / 10 * 0.8
    targets = np.stack([np.broadcast_to(ahead, (n, len(HORIZONS))),
                        side[:, None] * np.minimum(ahead, 1.0)[None, :]], axis=-1).astype(np.float32)
    pairs = EgoPairs(crops, states, targets, np.zeros(n, np.int8), np.zeros(n, np.int32))

    def min_clearance(weight):
        model = new_model(pairs, width=1, seed=0)
        fit(model, pairs, 30, 32, 3e-3, np.random.default_rng(1), False, "test", clearance=weight)
        predicted = torch.from_numpy(model.predict(crops[:1].astype(np.float32) / 255, states[:1]))
        field = torch.from_numpy(signed_fields(crops[:1], RES).astype(np.float32))
        values, inside = sample(field, path_points(predicted.float()), RES)
        return float(values[inside].min())

    with_term, without = min_clearance(20.0), min_clearance(0.0)
    assert with_term > without + 0.1
