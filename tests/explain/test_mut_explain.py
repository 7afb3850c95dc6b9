"""Explanations: what the mutation run of the explain package found untested (issue 22).

Fast: untrained models (seeded random weights) stand in wherever only the plumbing matters,
so nothing here trains. The explanation explains the prediction the controller acts on (a
robot-centred model's too, with its heat read north up), the heat's changes are metres of
that prediction, an object's heat is read on its own footprint, explanation.json lists every
object, and the errors say exactly what to do.
"""

import json
import math

import numpy as np
import pytest

from inspectlang.control.controllers import Observation, predict_points
from inspectlang.control.models import EGO_FEATURES, HORIZONS, SHARED, BehaviourModel, ModelSpec
from inspectlang.errors import ExplainError
from inspectlang.explain import (DISPLAY_SIZE, Add, CropFrame, Move, apply_edits, detect_objects,
                                 explain, occlusion_heat, predict)
from inspectlang.library import Library
from inspectlang.sim.sensors import crop
from tests.explain import scene

GOAL = (10.0, 10.0)


def _world_model(target_scale=2.5, seed=2):
    return BehaviourModel.new(ModelSpec(("1", "2"), channels=3, target_scale=target_scale), seed=seed)


def _robot_model(seed=1):
    spec = ModelSpec(transition=SHARED, crop_size=40, channels=1, horizons=HORIZONS,
                     state_features=EGO_FEATURES, state_mean=(0.0,) * 5, state_std=(1.0,) * 5,
                     target_scale=1.5, crop_resolution=0.2, frame="robot", shared=True)
    return BehaviourModel.new(spec, seed=seed)


def _fails(call, message, hint):
    """``call()`` raises an ExplainError with exactly ``message`` and ``hint``."""
    with pytest.raises(ExplainError) as caught:
        call()
    assert (caught.value.message, caught.value.hint) == (message, hint)


@pytest.mark.parametrize("make", [_world_model, _robot_model], ids=["world", "robot"])
def test_the_explanation_explains_the_prediction_the_controller_follows(make):
    """``predict`` and ``explain(...).predicted`` are the positions the controller steers by
    (``controllers.predict_points``) at the same moment, for a world-frame and a robot-centred
    model alike; another velocity gives another prediction."""
    model = make()
    rig = scene.rig()
    pose, velocity = (2.0, 3.0, 0.4), (0.5, 0.2, 0.1)
    observation = Observation(0.0, pose, velocity, crop(rig, pose, size=100), rig)
    followed = predict_points(model, observation, GOAL)
    assert np.allclose(predict(model, rig, pose, velocity, goal=GOAL), followed, atol=1e-4)
    assert not np.allclose(predict(model, rig, pose, (0.0, 0.0, -0.3), goal=GOAL), followed, atol=1e-3)
    result = explain(model, rig, pose, velocity, goal=GOAL)
    assert np.allclose(result.predicted, followed, atol=1e-4)


def test_a_robot_centred_models_heat_is_read_north_up_round_the_robot():
    """Occluded in its own 8 m heading-up crop, its heat is shown on the 10 m north-up crop: heat
    in [0, 1] reaching 1, none outside the turned 8 m square, objects read on it."""
    rig = scene.rig()
    pose = (2.0, 3.0, 0.4)
    result = explain(_robot_model(), rig, pose, (0.5, 0.2, 0.1), goal=GOAL)
    heat = result.heat.heat
    assert heat.shape == (DISPLAY_SIZE, DISPLAY_SIZE) and result.frame.size == DISPLAY_SIZE
    assert heat.min() >= 0.0 and heat.max() == pytest.approx(1.0)
    X, Y = result.frame.centres()
    dx, dy = X - pose[0], Y - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    outside = (np.abs(c * dx + s * dy) > 4.2) | (np.abs(-s * dx + c * dy) > 4.2)
    assert outside.any() and not heat[outside].any()
    by_id = {o.id: o for o in result.objects}
    assert {"barrier-1", "barrel-1"} <= set(by_id)
    for o in result.objects:  # each object's heat is the heat on the north-up footprint
        assert 0.0 <= o.heat <= 1.0


def test_explaining_a_goal_conditioned_model_without_its_goal_says_what_to_pass():
    _fails(lambda: explain(_robot_model(), scene.rig(), scene.POSE, scene.VELOCITY),
           "this behaviour model is conditioned on the goal, so explaining it needs the goal the "
           "robot was driving to",
           "pass goal=(x, y), or explain a moment of a recording whose transition the library knows")


def test_explain_given_a_library_or_anything_else_says_how_to_get_a_model():
    _fails(lambda: explain(Library(goals={}, controllers={}), scene.rig(), scene.POSE, scene.VELOCITY),
           "explain() takes a behaviour model, not a Library",
           "load the model of one transition first: from inspectlang.explain import load_model; "
           "explain(load_model(library, ('1', '2')), rig, pose, velocity)")
    _fails(lambda: explain("models/1-2.pt", scene.rig(), scene.POSE, scene.VELOCITY),
           "explain() takes a behaviour model, not str",
           "load one with load_model(library, (A, B)) from inspectlang.explain or "
           "BehaviourModel.load(PATH)")


def test_the_heat_maps_changes_are_metres_of_the_predicted_positions():
    """For a model whose outputs are scaled (``target_scale`` 2.5), each placement's change is the
    Euclidean distance, over all horizons, between the predictions with and without the patch."""
    model = _world_model(target_scale=2.5)
    rig = scene.rig()
    image = crop(rig, scene.POSE, size=100)
    from inspectlang.control.features import state_features

    state = state_features(np.array([scene.POSE]), np.array([scene.VELOCITY]))[0]
    (pr, pc), base = (10, 10), model.predict(image[None], state[None])[0]
    for incremental in (True, False):
        heat = occlusion_heat(model, image, state, patch=(pr, pc), stride=(30, 30), incremental=incremental)
        for i, r in enumerate(heat.rows):
            for j, c in enumerate(heat.cols):
                occluded = image.copy()
                occluded[r:r + pr, c:c + pc] = 0.0
                want = np.linalg.norm(model.predict(occluded[None], state[None])[0] - base)
                assert heat.change[i, j] == pytest.approx(want, rel=1e-3, abs=1e-5)
        assert heat.peak == pytest.approx(heat.change.max()) and heat.peak > 1e-3


@pytest.mark.parametrize("patch, stride", [((0, 5), None), ((5, 0), (2, 2)), (None, (0, 3)), (None, (3, 0))])
def test_a_patch_or_stride_under_one_pixel_is_a_clear_error(patch, stride):
    model = _world_model()
    image = crop(scene.rig(), scene.POSE, size=100)
    with pytest.raises(ExplainError, match="does not fit a 100x100 crop") as caught:
        occlusion_heat(model, image, np.zeros(7, np.float32), patch=patch, stride=stride)
    assert caught.value.hint == "use a patch no larger than the crop and a stride of at least 1"


def test_an_objects_heat_is_read_on_its_own_footprint():
    """Heat on one spot: the object whose footprint holds it is at 1, the others at 0, whether the
    spot lies 1 m west or east of the barrel (a circle) or on the barrier (a box)."""
    rig = scene.rig()
    frame = CropFrame.of(rig, scene.POSE, 100, 0.1)
    X, Y = frame.centres()

    def heat_at(x, y):
        heat = np.zeros((100, 100), np.float32)
        heat[np.unravel_index(np.argmin(np.hypot(X - x, Y - y)), heat.shape)] = 1.0
        return {o.id: o.heat for o in detect_objects(rig, scene.POSE, heat, frame, set(), areas=False)}

    assert heat_at(6.0, 6.0) == {"barrel-1": 1.0, "barrier-1": 0.0}
    assert heat_at(5.0, 6.0) == {"barrel-1": 0.0, "barrier-1": 0.0}
    assert heat_at(7.0, 6.0) == {"barrel-1": 0.0, "barrier-1": 0.0}
    assert heat_at(6.0, 5.5) == {"barrel-1": 0.0, "barrier-1": 0.0}
    assert heat_at(4.5, 3.0) == {"barrel-1": 0.0, "barrier-1": 1.0}


def test_explanation_json_lists_every_object_in_the_crop():
    result = explain(_world_model(), scene.rig(), scene.POSE, scene.VELOCITY)
    data = json.loads(json.dumps(result.to_json()))
    assert [o["id"] for o in data["objects"]] == [o.id for o in result.objects]
    assert {"barrier-1", "barrel-1"} <= {o["id"] for o in data["objects"]}
    assert [o["id"] for o in data["explained"]] == [o.id for o in result.explained]


def test_edits_on_the_decks_edges_are_on_the_deck():
    rig = scene.rig()  # 12 m x 12 m
    for x, y in ((12.0, 12.0), (0.0, 0.0), (12.0, 0.0), (0.0, 12.0)):
        edited = apply_edits(rig, [Add("crate", x, y), Move("barrel-1", x, y)])
        assert {o.id for o in edited.obstacles} >= {"barrel-1", "added-crate-1"}
    for x, y in ((12.01, 6.0), (6.0, 12.01), (-0.01, 6.0), (6.0, -0.01)):
        with pytest.raises(ExplainError, match="off the 12 m x 12 m deck"):
            apply_edits(rig, [Move("barrel-1", x, y)])


def test_adding_an_unknown_class_names_it_with_its_article():
    from inspectlang.sim.rig import OBSTACLE_CLASSES

    for cls, text in (("tree", "a 'tree'"), ("ostrich", "an 'ostrich'"), ("Urn", "an 'Urn'")):
        _fails(lambda: apply_edits(scene.rig(), [Add(cls, 3.0, 3.0)]),
               f"cannot add {text}: no such object class", f"classes: {', '.join(OBSTACLE_CLASSES)}")
