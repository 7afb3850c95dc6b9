"""Behaviour model files: the paper's network shape, round trips, and every bad file refused."""

import hashlib
import json
import os

import numpy as np
import pytest
import torch

from inspectlang.artefacts.sidecar import behaviour_path as metadata_path
from inspectlang.control.models import BehaviourModel, BehaviourNet, ModelSpec
from inspectlang.errors import ModelError

SPEC = ModelSpec(transition=("1", "2"))


@pytest.fixture
def saved(tmp_path):
    model = BehaviourModel.new(SPEC, seed=3)
    model.training = {"epochs": 1}
    return model, model.save(tmp_path / "1-2.pt")


def _rewrite_weights(path, payload):
    """Replace the weights and re-sign the metadata, so only the payload itself is wrong."""
    torch.save(payload, path)
    meta = json.loads(metadata_path(path).read_text())
    meta["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    metadata_path(path).write_text(json.dumps(meta))


def test_network_has_the_papers_shape():
    net = BehaviourNet(SPEC)
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [c.kernel_size for c in convs] == [(7, 7), (5, 5), (3, 3)]
    assert [c.out_channels for c in convs] == [3, 3, 3]
    assert [m.p for m in net.modules() if isinstance(m, torch.nn.Dropout)] == [0.5] * 3
    assert net.head.out_features == 10
    out = net(torch.zeros(2, 1, 100, 100), torch.zeros(2, len(SPEC.state_features)))
    assert out.shape == (2, 10)


def test_width_flag_widens_the_filters():
    net = BehaviourNet(ModelSpec(transition=("1", "2"), width=2))
    assert [m.out_channels for m in net.modules() if isinstance(m, torch.nn.Conv2d)] == [6, 6, 6]


def test_initialisation_is_seeded():
    a = BehaviourModel.new(SPEC, seed=5).net.state_dict()
    b = BehaviourModel.new(SPEC, seed=5).net.state_dict()
    c = BehaviourModel.new(SPEC, seed=6).net.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_round_trip_predicts_the_same(saved):
    model, path = saved
    loaded = BehaviourModel.load(path, ("1", "2"))
    crops = np.random.default_rng(0).random((3, 100, 100), dtype=np.float32)
    states = np.random.default_rng(1).random((3, 7), dtype=np.float32)
    assert np.array_equal(loaded.predict(crops, states), model.predict(crops, states))
    assert loaded.predict(crops, states).shape == (3, 5, 2)
    assert loaded.training == {"epochs": 1}
    meta = json.loads(metadata_path(path).read_text())
    assert meta["spec"]["horizons"] == [10, 20, 30, 40, 50]


class _Payload:
    def __reduce__(self):
        return (os.system, ("echo pwned > /dev/null",))


def test_pickled_object_payload_is_refused(saved):
    _, path = saved
    _rewrite_weights(path, {"weight": _Payload()})
    with pytest.raises(ModelError, match="refused to load") as caught:
        BehaviourModel.load(path)
    # torch's advice to retry with weights_only=False (which would run the payload) never reaches
    # the user
    told = f"{caught.value.message} {caught.value.hint}"
    assert "weights_only" not in told and "will likely succeed" not in told


def test_corrupted_weights_fail_the_checksum(saved):
    _, path = saved
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelError, match="checksum"):
        BehaviourModel.load(path)


def test_truncated_but_resigned_file_is_unreadable(saved):
    _, path = saved
    path.write_bytes(path.read_bytes()[:100])
    meta = json.loads(metadata_path(path).read_text())
    meta["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    metadata_path(path).write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="not a readable tensor file"):
        BehaviourModel.load(path)


def test_weights_of_another_shape_are_a_mismatch(saved):
    _, path = saved
    wide = BehaviourModel.new(ModelSpec(transition=("1", "2"), width=2))
    _rewrite_weights(path, wide.net.state_dict())
    with pytest.raises(ModelError, match="do not fit the network"):
        BehaviourModel.load(path)


def test_model_for_another_transition_is_refused(saved):
    _, path = saved
    with pytest.raises(ModelError, match="transition 1->2, not 2->3"):
        BehaviourModel.load(path, ("2", "3"))


@pytest.mark.parametrize("text, message", [
    (None, "metadata 1-2.json is missing"),
    ("{not json", "not valid JSON"),
    ('{"format": "something else"}', "not an inspectlang behaviour model"),
    ('{"format": "inspectlang-behaviour-model", "version": 99}', "version 99"),
])
def test_bad_metadata_is_a_clear_error(saved, text, message):
    _, path = saved
    if text is None:
        metadata_path(path).unlink()
    else:
        metadata_path(path).write_text(text)
    with pytest.raises(ModelError, match=message) as info:
        BehaviourModel.load(path)
    assert str(path) in str(info.value)


def test_inconsistent_spec_is_reported(saved):
    _, path = saved
    meta = json.loads(metadata_path(path).read_text())
    meta["spec"]["state_std"] = [0.0] * 7
    metadata_path(path).write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="state_std must be positive"):
        BehaviourModel.load(path)


def test_crop_of_the_wrong_size_is_a_model_error():
    model = BehaviourModel.new(SPEC)
    with pytest.raises(ModelError, match="expects"):
        model.predict(np.zeros((1, 64, 64)), np.zeros((1, 7)))


def test_the_control_loops_single_prediction_is_the_batched_one_and_follows_training():
    """``predict_one`` (numpy, what the control loop calls) is the same network as ``predict``
    (torch), also after the weights change in training."""
    from inspectlang.control.ego import CROP_RESOLUTION, CROP_SIZE
    from inspectlang.control.models import EGO_FEATURES, HORIZONS, SHARED, BehaviourModel, ModelSpec

    spec = ModelSpec(transition=SHARED, crop_size=CROP_SIZE, channels=1, horizons=HORIZONS,
                     state_features=EGO_FEATURES, state_mean=(0.1,) * 5, state_std=(0.5,) * 5,
                     target_scale=2.0, crop_resolution=CROP_RESOLUTION, frame="robot", shared=True)
    model = BehaviourModel.new(spec, seed=4)
    rng = np.random.default_rng(0)
    crops = (rng.random((6, 1, CROP_SIZE, CROP_SIZE)) < 0.2).astype(np.float32)
    states = rng.normal(size=(6, 5)).astype(np.float32)
    for crop, state in zip(crops, states):
        assert np.allclose(model.predict_one(crop, state), model.predict(crop[None], state[None])[0],
                           atol=1e-5)
    before = model.predict_one(crops[0], states[0])
    optimiser = torch.optim.SGD(model.net.parameters(), lr=0.5)
    loss = model.net(torch.from_numpy(crops), model.encode_states(states)).pow(2).mean()
    loss.backward()
    optimiser.step()
    after = model.predict_one(crops[0], states[0])
    assert not np.allclose(before, after)
    assert np.allclose(after, model.predict(crops[:1], states[:1])[0], atol=1e-5)

    import copy

    twin = copy.deepcopy(model)  # its own tensors: the views must follow them, not the original's
    with torch.no_grad():
        for parameter in twin.net.parameters():
            parameter.mul_(0.5)
    assert np.allclose(twin.predict_one(crops[1], states[1]), twin.predict(crops[1:2], states[1:2])[0],
                       atol=1e-5)


def test_the_shared_models_crop_and_state_row_are_the_sensor_crop_and_the_batched_features():
    """What the control loop feeds the shared model each step is what training fed it: the
    solid pixels of the sensor's heading-up crop, and the batched state features."""
    from inspectlang.control.controllers import _occupied
    from inspectlang.control.ego import ego_crops, ego_feature_row, ego_features
    from inspectlang.sim.rig import Obstacle, Rig
    from inspectlang.sim.sensors import crop

    rig = Rig.load("default").with_obstacle(Obstacle.make("b", "barrel", 6.0, 9.0))
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(0.5, 19.5, 30), rng.uniform(0.5, 19.5, 30),
                             rng.uniform(-7, 7, 30)])
    got = ego_crops(rig, poses, 40, 0.2)
    for pose, image in zip(poses, got):
        want = _occupied(crop(rig, pose, size=40, aligned=True, draw_robot=False, resolution=0.2))
        assert np.array_equal(image[0], want.astype(np.uint8) * 255)
    velocity, goal = rng.uniform(-1, 1, (30, 3)), rng.uniform(0, 20, (30, 2))
    batched = ego_features(poses, velocity, goal)
    rows = np.stack([ego_feature_row(p, v, g) for p, v, g in zip(poses, velocity, goal)])
    assert np.allclose(rows, batched, atol=1e-6)
