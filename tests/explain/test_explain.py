"""Occlusion sensitivity, salient objects and counterfactual scenes on a scene where the barrier matters."""

import json
import math

import numpy as np
import pytest

from inspectlang.control.models import BehaviourModel, ModelSpec
from inspectlang.errors import ExplainError, InspectError
from inspectlang.explain import (Add, Move, Remove, apply_edits, counterfactual, explain,
                                 occlusion_heat, parse_edit, robot_mask, robot_patch)
from tests.explain import scene


@pytest.fixture(scope="module")
def explained(model):
    return explain(model, scene.rig(), scene.POSE, scene.VELOCITY, time=1.0)


def _ids(objects):
    return {o.id for o in objects}


# ----- salient objects ----------------------------------------------------------------------


def test_barrier_in_front_is_flagged(explained):
    assert _ids(explained.explained) == {"barrier-1"}
    barrier = explained.explained[0]
    assert barrier.cls == "barrier" and barrier.heat >= 0.8 and barrier.seen
    assert barrier.distance == pytest.approx(2.5, abs=1e-6)
    assert abs(barrier.bearing) < 1e-6  # dead ahead


def test_barrel_behind_the_wall_is_detected_but_not_flagged(explained):
    barrel = next(o for o in explained.objects if o.id == "barrel-1")
    assert not barrel.seen  # inside the camera's field of view, but the wall hides it
    assert abs(barrel.bearing) < math.radians(45) and barrel.distance < 8
    assert "barrel-1" not in _ids(explained.explained)
    assert "barrel-1" not in _ids(explained.salient) or "barrel-1" in _ids(explained.hidden)


def test_a_salient_object_out_of_sight_is_left_out(model):
    # Move the barrier behind the wall, into the camera's field of view: still in the crop,
    # possibly still hot, but never part of the explanation.
    hidden = apply_edits(scene.rig(), [Move("barrier-1", 4.5, 7.0, 0.0)])
    result = explain(model, hidden, scene.POSE, scene.VELOCITY)
    assert "barrier-1" in _ids(result.objects)
    assert "barrier-1" not in _ids(result.explained)
    assert all(o.seen for o in result.explained)


def test_threshold_is_configurable(model):
    everything = explain(model, scene.rig(), scene.POSE, scene.VELOCITY, threshold=0.0)
    assert _ids(everything.salient) == _ids(everything.objects)
    with pytest.raises(ExplainError, match="threshold"):
        explain(model, scene.rig(), scene.POSE, scene.VELOCITY, threshold=1.5)


# ----- the two saliency rules -----------------------------------------------------------------


def test_objects_rule_heat_is_the_removal_change_over_the_largest(model, explained):
    """Under the default rule an object's heat is how far taking it out of the scene moves the
    prediction (the counterfactual's divergence over all horizons), over the largest such move."""
    assert explained.saliency == "objects"
    rig = scene.rig()
    changes = {}
    for obj in explained.objects:
        if obj.cls == "area":
            continue
        edited = counterfactual(model, rig, scene.POSE, scene.VELOCITY, [Remove(obj.id)])
        changes[obj.id] = float(np.linalg.norm(edited.divergence))
        assert obj.change == pytest.approx(changes[obj.id], rel=1e-4, abs=1e-5)
    peak = max(o.change for o in explained.objects)
    for obj in explained.objects:
        assert obj.heat == pytest.approx(obj.change / peak, rel=1e-5)
    assert explained.objects[0].id == "barrier-1" and explained.objects[0].heat == 1.0
    assert changes["barrier-1"] > 5 * changes["barrel-1"]
    heats = [o.heat for o in explained.objects]
    assert heats == sorted(heats, reverse=True)


def test_pixels_rule_reads_the_heat_map(model, explained):
    by_pixels = explain(model, scene.rig(), scene.POSE, scene.VELOCITY, saliency="pixels")
    assert by_pixels.saliency == "pixels" and all(o.change is None for o in by_pixels.objects)
    frame, heat = by_pixels.frame, by_pixels.heat.heat
    from inspectlang.explain.objects import _footprints

    X, Y = frame.centres()
    for ident, _, _, _, mask in _footprints(scene.rig(), X, Y, True):
        if mask.any():
            found = next(o for o in by_pixels.objects if o.id == ident)
            assert found.heat == pytest.approx(heat[mask].max())
    # The heat map itself does not depend on the rule.
    np.testing.assert_array_equal(by_pixels.heat.heat, explained.heat.heat)
    assert _ids(by_pixels.explained) == {"barrier-1"}
    assert json.loads(json.dumps(by_pixels.to_json()))["saliency"] == "pixels"
    assert "change_m" not in by_pixels.to_json()["explained"][0]
    with pytest.raises(ExplainError, match="no saliency rule 'gradient'"):
        explain(model, scene.rig(), scene.POSE, scene.VELOCITY, saliency="gradient")


def test_a_model_blind_to_the_objects_has_none_salient_under_either_rule():
    blind = BehaviourModel.new(ModelSpec(("1", "2"), channels=3), seed=1)
    blind.net.features[0].weight.data.zero_()
    for rule in ("objects", "pixels"):
        result = explain(blind, scene.rig(), scene.POSE, scene.VELOCITY, saliency=rule)
        assert result.salient == () and all(o.heat == 0.0 for o in result.objects)
    assert all(o.change < 1e-4 for o in explain(blind, scene.rig(), scene.POSE, scene.VELOCITY).objects)


# ----- the heat map -------------------------------------------------------------------------


def test_heat_map_shape_range_and_patch_grid(explained):
    heat = explained.heat
    assert heat.heat.shape == (100, 100) and heat.heat.dtype == np.float32
    assert heat.heat.min() >= 0.0 and heat.heat.max() == pytest.approx(1.0)
    assert robot_patch(0.1) == ((10, 10), (5, 5))  # the robot's 1 m length, half of it
    assert heat.patch == (10, 10) and heat.stride == (5, 5)
    assert heat.change.shape == (19, 19) and heat.passes == 2  # the base, then one batch
    assert heat.peak > 0.5  # metres: hiding the barrier moves the prediction


def test_heat_map_is_deterministic(model, explained):
    again = explain(model, scene.rig(), scene.POSE, scene.VELOCITY, time=1.0)
    np.testing.assert_array_equal(again.heat.heat, explained.heat.heat)
    np.testing.assert_array_equal(again.predicted, explained.predicted)


def test_batches_and_the_shortcut_give_the_per_patch_result(model, explained):
    state = np.array([*scene.POSE[:2], 1, 0, *scene.VELOCITY], np.float32)
    keep = np.zeros((100, 100), bool)
    reference = occlusion_heat(model, explained.crop, state, keep=keep, batch_size=1, incremental=False,
                               skip_blank=False)
    assert reference.passes == 1 + 361
    for batch, incremental, skip in ((512, True, True), (50, True, False), (64, False, True), (1, False, True)):
        other = occlusion_heat(model, explained.crop, state, keep=keep, batch_size=batch,
                               incremental=incremental, skip_blank=skip)
        np.testing.assert_allclose(other.change, reference.change, atol=1e-4)
        np.testing.assert_allclose(other.heat, reference.heat, atol=1e-4)


def test_placements_over_bare_floor_are_skipped_and_score_zero(model, explained):
    state = np.array([*scene.POSE[:2], 1, 0, *scene.VELOCITY], np.float32)
    keep = robot_mask(explained.frame, scene.POSE)
    full = occlusion_heat(model, explained.crop, state, keep=keep, batch_size=1, skip_blank=False)
    fast = occlusion_heat(model, explained.crop, state, keep=keep, batch_size=1)
    blank = (np.abs(explained.crop).max(axis=-1) == 0) | keep
    bare = np.array([[blank[r:r + 10, c:c + 10].all() for c in full.cols] for r in full.rows])
    assert bare.any() and not bare.all()
    assert fast.passes == 1 + int((~bare).sum()) < full.passes
    assert (fast.change[bare] == 0).all()
    np.testing.assert_allclose(full.change[bare], 0.0, atol=1e-5)  # painting black on black
    np.testing.assert_allclose(fast.change, full.change, atol=1e-5)


def test_shortcut_is_exact_for_other_patches(model, explained):
    state = np.array([*scene.POSE[:2], 1, 0, *scene.VELOCITY], np.float32)
    for patch, stride in (((7, 10), (3, 5)), ((9, 9), (4, 4)), ((100, 100), (1, 1))):
        fast = occlusion_heat(model, explained.crop, state, patch=patch, stride=stride)
        plain = occlusion_heat(model, explained.crop, state, patch=patch, stride=stride,
                               incremental=False)
        np.testing.assert_allclose(fast.change, plain.change, atol=1e-4)


def test_a_model_blind_to_the_image_has_no_salient_object():
    blind = BehaviourModel.new(ModelSpec(("1", "2"), channels=3), seed=1)
    conv = blind.net.features[0]
    conv.weight.data.zero_()
    conv.bias.data.zero_()
    result = explain(blind, scene.rig(), scene.POSE, scene.VELOCITY)
    assert result.heat.peak < 1e-4 and not result.heat.heat.any()
    assert result.salient == ()


def test_bad_patch_is_a_clear_error(model, explained):
    with pytest.raises(ExplainError, match="does not fit"):
        occlusion_heat(model, explained.crop, np.zeros(7, np.float32), patch=(200, 10))


def test_json_holds_the_answer(explained):
    data = json.loads(json.dumps(explained.to_json()))
    assert [o["id"] for o in data["explained"]] == ["barrier-1"]
    assert set(data["explained"][0]) >= {"id", "class", "heat", "distance", "bearing", "change_m"}
    assert data["saliency"] == "objects"
    assert len(data["predicted"]) == 5 and data["predicted"][-1]["seconds"] == 5.0
    assert data["heat"]["placements"] == 361


# ----- counterfactuals ----------------------------------------------------------------------


def test_removing_the_barrier_changes_the_prediction(model):
    rig = scene.rig()
    result = counterfactual(model, rig, scene.POSE, scene.VELOCITY, [Remove("barrier-1")])
    assert result.divergence.shape == (5,)
    assert result.divergence[-1] > 2.0  # metres apart after 5 s
    # Blocked, the model turns north; with the way clear, it drives on east.
    assert result.original[-1][1] - scene.POSE[1] > 2.0
    assert result.edited[-1][0] - scene.POSE[0] > 2.5
    assert "barrier-1" in _ids(rig.obstacles) and "barrier-1" not in _ids(result.edited_rig.obstacles)
    assert result.changed_pixels > 0
    data = json.loads(json.dumps(result.to_json()))
    assert data["max_divergence_m"] == pytest.approx(float(result.divergence.max()), abs=1e-3)


def test_removing_the_hidden_barrel_changes_little(model):
    result = counterfactual(model, scene.rig(), scene.POSE, scene.VELOCITY, [Remove("barrel-1")])
    assert result.changed_pixels > 0 and result.divergence.max() < 0.5


def test_adding_and_moving_objects(model):
    open_way = scene.rig(barrier=None)
    added = counterfactual(model, open_way, scene.POSE, scene.VELOCITY,
                           [Add("barrier", 4.5, 3.0, math.pi / 2)])
    assert added.divergence[-1] > 2.0
    assert _ids(added.edited_rig.obstacles) == {"barrel-1", "added-barrier-1"}
    moved = counterfactual(model, scene.rig(), scene.POSE, scene.VELOCITY,
                           [Move("barrier-1", 10.0, 2.0)])
    assert moved.divergence[-1] > 2.0
    far = counterfactual(model, scene.rig(), scene.POSE, scene.VELOCITY, [Move("barrel-1", 10.5, 9.0)])
    assert far.divergence.max() < 0.5


@pytest.mark.parametrize("edit, message", [
    (Remove("crate-9"), "no object 'crate-9'"),
    (Move("crate-9", 3.0, 3.0), "no object 'crate-9'"),
    (Add("forklift", 3.0, 3.0), "no such object class"),
    (Add("barrel", 30.0, 3.0), "off the 12 m x 12 m deck"),
])
def test_editing_what_is_not_there_is_a_clear_error(model, edit, message):
    with pytest.raises(ExplainError, match=message) as caught:
        counterfactual(model, scene.rig(), scene.POSE, scene.VELOCITY, [edit])
    assert isinstance(caught.value, InspectError) and caught.value.hint
    if isinstance(edit, Remove):
        assert "barrier-1" in caught.value.hint and "barrel-1" in caught.value.hint


def test_edits_apply_in_order_and_a_removed_object_cannot_move(model):
    with pytest.raises(ExplainError, match="no object 'barrier-1'"):
        apply_edits(scene.rig(), [Remove("barrier-1"), Move("barrier-1", 3, 3)])
    with pytest.raises(ExplainError, match="at least one edit"):
        counterfactual(model, scene.rig(), scene.POSE, scene.VELOCITY, [])


def test_parse_edit_reads_the_cli_spelling():
    assert parse_edit("remove", "barrier-1") == Remove("barrier-1")
    assert parse_edit("add", "crate@4.5,10") == Add("crate", 4.5, 10.0, 0.0)
    assert parse_edit("add", "barrier@4, 3, 1.57") == Add("barrier", 4.0, 3.0, 1.57)
    assert parse_edit("move", "barrel-1@-0.5,2e0") == Move("barrel-1", -0.5, 2.0, None)
    for kind, text in (("add", "crate"), ("move", "barrel-1@4"), ("remove", "a b"), ("add", "x@1,2,3,4")):
        with pytest.raises(ExplainError, match=f"--{kind} takes"):
            parse_edit(kind, text)
