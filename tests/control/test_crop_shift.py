"""A crop shifted ahead (``ModelSpec.crop_shift``): what the shared model sees, a prior moved onto
it reading what it still sees as before, and every reader of the crop (training's clearance
term, counterfactual pairs, explanations) placing its pixels where they are."""

import json
import math
import shutil

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.control.clearance import sample, signed_fields
from inspectlang.control.ego import EgoView, _ego_input, ego_crops
from inspectlang.control.models import BehaviourModel, ModelSpec
from inspectlang.control.shared import _obstacles_in_crop, load_prior, with_crop_shift
from inspectlang.control.train import TrainConfig, train_library
from inspectlang.errors import ModelError, UsageError
from inspectlang.inference.build import build_library
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Obstacle, Rig

CELL = 1.6  # m: one cell of the shared network's features (8 px of 0.2 m)


@settings(max_examples=30, deadline=None)
@given(x=st.floats(3.0, 17.0), y=st.floats(3.0, 17.0), theta=st.floats(-math.pi, math.pi),
       cells=st.integers(1, 2))
def test_a_shifted_crop_is_the_plain_crop_moved_down_by_as_many_pixels(x, y, theta, cells):
    """Ground ``shift`` m further ahead comes into the top rows; the rest is the plain crop."""
    rig = Rig.load("hard_clutter")
    pixels = 8 * cells
    plain = ego_crops(rig, [(x, y, theta)])[0, 0]
    shifted = ego_crops(rig, [(x, y, theta)], shift=CELL * cells)[0, 0]
    assert (shifted[pixels:] == plain[:-pixels]).all()


def test_the_view_reports_how_far_it_sees_either_way():
    assert EgoView().reach == (4.0, 4.0)
    assert EgoView(shift=1.6).reach == pytest.approx((5.6, 2.4))


def test_a_barrel_5_m_ahead_is_in_the_shifted_crop_and_not_the_plain_one():
    rig = Rig.load("default").with_obstacle(Obstacle.make("far", "barrel", 2.5, 12.0))
    pose = (2.5, 7.0, math.pi / 2)  # facing north, the barrel 5 m ahead
    assert "far" not in _obstacles_in_crop(rig, pose)
    assert "far" in _obstacles_in_crop(rig, pose, EgoView(shift=1.6))
    behind = rig.with_obstacle(Obstacle.make("back", "barrel", 2.5, 3.6))  # 3.4 m behind
    assert "back" in _obstacles_in_crop(behind, pose)
    assert "back" not in _obstacles_in_crop(behind, pose, EgoView(shift=1.6))


def test_the_clearance_term_reads_the_shifted_crop_where_its_pixels_are():
    crops = np.zeros((1, 1, 40, 40), np.uint8)
    crops[0, 0, 5, 20] = 255  # one solid pixel: (20 - 5) * 0.2 = 3 m ahead of the crop's centre
    fields = torch.from_numpy(signed_fields(crops, 0.2))
    for shift in (0.0, 1.6):
        point = torch.tensor([[[3.0 + shift, 0.0]]])  # that pixel, in the robot's frame
        value, inside = sample(fields, point, 0.2, shift)
        assert inside.all() and float(value) < 0  # inside what is solid
        away, _ = sample(fields, point - torch.tensor([1.0, 0.0]), 0.2, shift)
        assert float(away) == pytest.approx(1.0, abs=0.05)


def test_a_prior_moved_onto_a_shifted_crop_computes_the_same_features_where_it_sees_the_same():
    prior = with_crop_shift(load_prior("shipped"), 0.0)  # a centred crop, whatever ships
    moved = with_crop_shift(prior, CELL)
    assert moved.spec.crop_shift == pytest.approx(CELL) and prior.spec.crop_shift == 0
    rig, rng = Rig.load("hard_clutter"), np.random.default_rng(3)
    for _ in range(20):
        pose = (rng.uniform(3, 17), rng.uniform(3, 17), rng.uniform(-math.pi, math.pi))
        with torch.no_grad():
            old = prior.net.features(torch.from_numpy(EgoView.of(prior.spec).crops(rig, [pose])).float() / 255)
            new = moved.net.features(torch.from_numpy(EgoView.of(moved.spec).crops(rig, [pose])).float() / 255)
        old, new = old.reshape(-1, 5, 5), new.reshape(-1, 5, 5)
        # Rows 2-3 of the moved crop's features are rows 1-2 of the plain one's (away from the
        # zero padding at the borders, exactly).
        assert torch.equal(new[:, 2:4, 1:4], old[:, 1:3, 1:4])
    columns = moved.net.join[0].weight[:, :400].reshape(-1, 16, 5, 5)
    before = prior.net.join[0].weight[:, :400].reshape(-1, 16, 5, 5)
    assert torch.equal(columns[:, :, 1:], before[:, :, :4]) and not columns[:, :, 0].any()
    assert with_crop_shift(prior, 0.0) is prior


def test_a_shift_that_is_not_whole_cells_is_refused_with_the_cell_size():
    with pytest.raises(UsageError, match=r"whole cells") as err:
        with_crop_shift(load_prior("shipped"), 1.0)
    assert "1.6" in err.value.hint


def test_model_files_without_the_field_read_a_centred_crop_and_bad_shifts_are_refused():
    spec = ModelSpec(transition=("*", "*"), crop_size=40, frame="robot", shared=True, crop_resolution=0.2,
                     state_features=("speed", "omega", "goal_ahead", "goal_left", "goal_distance"),
                     state_mean=(0.0,) * 5, state_std=(1.0,) * 5)
    data = spec.to_json()
    del data["crop_shift"]
    assert ModelSpec.from_json(data, "old.json").crop_shift == 0.0
    for bad in (-0.5, 4.0, float("nan")):
        with pytest.raises(ModelError, match="crop_shift must be"):
            ModelSpec.from_json({**data, "crop_shift": bad}, "m.json")
    with pytest.raises(UsageError, match="crop_shift must be"):
        TrainConfig(crop_shift=5.0)


SMALL = dict(epochs=1, generated=1, scatter=2, dagger_rounds=1, dagger_episodes=2, dagger_epochs=1,
             every=8, seed=0)


def test_a_prior_continued_on_a_shifted_crop_reads_it_at_run_time_and_explains_what_it_sees(tmp_path):
    from inspectlang.explain import explain

    demos = [record_demo("default", "1 2 1", seed=0).save(tmp_path / "d0.npz")]
    build_library(demos, tmp_path / "lib", progress=False)
    tuned = tmp_path / "tuned"
    shutil.copytree(tmp_path / "lib", tuned)
    train_library(tuned, TrainConfig(**SMALL, crop_shift=CELL), progress=False)
    meta = json.loads((tuned / "models" / "shared.json").read_text())
    assert meta["spec"]["crop_shift"] == CELL and meta["training"]["config"]["crop_shift"] == CELL
    model = BehaviourModel.load(tuned / "models" / "shared.pt")
    rig = Rig.load("default").with_obstacle(Obstacle.make("far", "barrel", 2.5, 12.2))
    pose = (2.5, 7.0, math.pi / 2)
    seen, _ = _ego_input(model, rig, pose, (0.5, 0.0, 0.0), (2.5, 17.0))
    assert np.array_equal(seen * 255, ego_crops(rig, [pose], shift=CELL)[0].astype(np.float32))
    # 5.2 m ahead: outside a centred crop, inside this one, so the explanation weighs it.
    names = {o.id for o in explain(model, rig, pose, (0.0, 0.5, 0.0), goal=(2.5, 17.0)).objects}
    assert "far" in names
    # Left unsaid, a model continued from it keeps its crop.
    again = tmp_path / "again"
    shutil.copytree(tmp_path / "lib", again)
    train_library(again, TrainConfig(**{**SMALL, "prior": str(tuned / "models" / "shared.pt")}),
                  progress=False)
    assert BehaviourModel.load(again / "models" / "shared.pt").spec.crop_shift == pytest.approx(CELL)


def test_models_refuses_a_shift_of_part_of_a_cell_before_it_generates_anything(tmp_path, capsys):
    from inspectlang.cli import main

    out = tmp_path / "prior"
    assert main(["models", "--shared", "--start-from", "shipped", "--crop-shift", "1", "--layouts", "1",
                 "-q", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "whole cells" in err and "--crop-shift 1.6" in err and "Traceback" not in err
    assert not out.exists()


def test_models_continues_a_prior_on_a_shifted_crop(tmp_path):
    from inspectlang.cli import main

    assert main(["models", "--shared", "--start-from", "shipped", "--crop-shift", "1.6", "--layouts", "1",
                 "--scatter", "2", "--dagger-rounds", "0", "--epochs", "1", "-q",
                 "-o", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "shared-prior.json").read_text())
    assert meta["spec"]["crop_shift"] == CELL
    assert meta["training"]["command"].endswith("--crop-shift 1.6 --start-from shipped")


def test_average_moves_every_model_onto_the_crop_shift_asked_for_first(tmp_path, capsys):
    from inspectlang.cli import main

    shipped = load_prior("shipped")
    moved = with_crop_shift(shipped, CELL if shipped.spec.crop_shift == 0 else 0.0)
    moved.save(tmp_path / "moved.pt")
    out = tmp_path / "avg"
    assert main(["models", "--shared", "--average", str(tmp_path / "moved.pt"), "shipped", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "differ in shape, inputs or scaling" in err and "add --crop-shift M" in err and not out.exists()
    shift = moved.spec.crop_shift
    assert main(["models", "--shared", "--average", str(tmp_path / "moved.pt"), "shipped",
                 "--crop-shift", f"{shift:g}", "-o", str(out)]) == 0
    averaged = BehaviourModel.load(out / "shared-prior.pt")
    assert averaged.spec.crop_shift == pytest.approx(shift)
    for name, value in averaged.net.state_dict().items():  # the average of a model and itself
        torch.testing.assert_close(value, moved.net.state_dict()[name])
    meta = json.loads((out / "shared-prior.json").read_text())
    assert meta["training"]["command"].endswith(f"--crop-shift {shift:g}")
