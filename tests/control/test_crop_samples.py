"""Averaged crops (``ModelSpec.crop_samples``): what the shared model sees of an edge between
pixels, and that a model reads at run time the crop it was trained on."""

import json
import math
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.control.controllers import _occupied
from inspectlang.control.ego import _ego_input, ego_crops
from inspectlang.control.models import BehaviourModel, ModelSpec
from inspectlang.control.train import TrainConfig, train_library
from inspectlang.errors import ModelError, UsageError
from inspectlang.inference.build import build_library
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Obstacle, Rig
from inspectlang.sim.sensors import coverage_view, crop, occupancy_view, top_view


@pytest.mark.parametrize("name", ["default", "hard_clutter", "hard_weave"])
@pytest.mark.parametrize("resolution", [0.2, 0.1])
def test_the_geometry_raster_marks_what_the_colour_render_calls_solid(name, resolution):
    rig = Rig.load(name)
    assert (occupancy_view(rig, resolution).padded == _occupied(top_view(rig, resolution).padded)).all()


@settings(max_examples=40, deadline=None)
@given(row=st.integers(0, 819), col=st.integers(0, 819))
def test_each_coverage_pixel_is_the_solid_share_of_the_square_round_it(row, col):
    rig = Rig.load("hard_clutter")
    fine = np.pad(occupancy_view(rig, 0.04).padded, 2, mode="edge")
    share = coverage_view(rig, 0.2, 5).padded[row, col]
    assert share == round(fine[row:row + 5, col:col + 5].mean() * 255)


def test_an_averaged_crop_shows_a_barrel_move_by_less_than_a_pixel():
    rig = Rig.load("default")
    pose = [(2.5, 7.0, math.pi / 2)]
    crops = {}
    for dx in (0.0, 0.04, 0.08):
        moved = rig.with_obstacle(Obstacle.make("b", "barrel", 2.5 + dx, 9.0))
        crops[dx] = (ego_crops(moved, pose)[0, 0], ego_crops(moved, pose, samples=5)[0, 0])
    left = (slice(8, 18), slice(0, 20))  # ahead, the robot's left half (the barrel moves right)
    solid = [float(crops[dx][1][left].sum()) for dx in (0.0, 0.04, 0.08)]
    assert solid[0] > solid[1] > solid[2]  # less and less of it on the left, step by step
    # Where the averaged crop is wholly free or wholly solid, it says what the plain one says.
    plain, averaged = crops[0.0]
    pure = (averaged == 0) | (averaged == 255)
    assert pure.mean() > 0.8 and (plain[pure] == averaged[pure]).mean() > 0.98


def test_one_sample_is_the_plain_crop():
    """With one sample a pixel is the solid pixels of the colour-rendered heading-up crop."""
    rig = Rig.load("hard_clutter")
    for pose in [(6.0, 17.4, 0.3), (3.0, 3.0, -2.0), (17.2, 2.6, 2.4)]:
        plain = _occupied(crop(rig, pose, size=40, aligned=True, draw_robot=False, resolution=0.2))
        assert (ego_crops(rig, [pose], samples=1)[0, 0] == plain.astype(np.uint8) * 255).all()


def test_model_files_without_the_field_read_plain_crops_and_even_counts_are_refused():
    spec = ModelSpec(transition=("*", "*"), crop_size=40, frame="robot", shared=True,
                     state_features=("speed", "omega", "goal_ahead", "goal_left", "goal_distance"),
                     state_mean=(0.0,) * 5, state_std=(1.0,) * 5)
    data = spec.to_json()
    del data["crop_samples"]
    assert ModelSpec.from_json(data, "old.json").crop_samples == 1
    with pytest.raises(ModelError, match="crop_samples must be an odd integer"):
        ModelSpec.from_json({**data, "crop_samples": 4}, "m.json")
    with pytest.raises(UsageError, match="crop_samples must be an odd number"):
        TrainConfig(crop_samples=4)


SMALL = dict(epochs=2, generated=1, scatter=2, dagger_rounds=1, dagger_episodes=2, dagger_epochs=1,
             every=8, seed=0, prior=None)


def test_a_prior_continued_on_averaged_crops_reads_them_at_run_time(tmp_path):
    demos = [record_demo("default", "1 2 1", seed=0).save(tmp_path / "d0.npz")]
    build_library(demos, tmp_path / "lib", progress=False)
    plain = tmp_path / "plain"
    shutil.copytree(tmp_path / "lib", plain)
    train_library(plain, TrainConfig(**SMALL, crop_samples=1), progress=False)
    assert BehaviourModel.load(plain / "models" / "shared.pt").spec.crop_samples == 1
    tuned = tmp_path / "tuned"
    shutil.copytree(tmp_path / "lib", tuned)
    train_library(tuned, TrainConfig(**{**SMALL, "prior": str(plain / "models" / "shared.pt"),
                                        "crop_samples": 5}), progress=False)
    meta = json.loads((tuned / "models" / "shared.json").read_text())
    assert meta["spec"]["crop_samples"] == 5 and meta["training"]["config"]["crop_samples"] == 5
    model = BehaviourModel.load(tuned / "models" / "shared.pt")
    rig, pose = Rig.load("hard_clutter"), (6.0, 17.4, 0.3)
    seen, _ = _ego_input(model, rig, pose, (0.5, 0.0, 0.0), (10.0, 17.5))
    assert np.array_equal(seen * 255, ego_crops(rig, [pose], samples=5)[0].astype(np.float32))
    # Left unsaid, a continued model keeps its prior's crops.
    again = tmp_path / "again"
    shutil.copytree(tmp_path / "lib", again)
    train_library(again, TrainConfig(**{**SMALL, "prior": str(tuned / "models" / "shared.pt")}),
                  progress=False)
    assert BehaviourModel.load(again / "models" / "shared.pt").spec.crop_samples == 5
