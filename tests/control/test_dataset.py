"""Training pairs: future offsets clamped at the segment's end, honest augmentation, labels read safely."""

import json
import math

import numpy as np
import pytest
import torch
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from inspectlang.artefacts.segments import load_segments, write_segments
from inspectlang.control.dataset import (
    Pairs, arrival_segments, augment, future_offsets, obstacle_gap, segment_arrays, split_validation,
    transitions_in,
)
from inspectlang.control.features import state_features
from inspectlang.errors import ModelError


@given(arrays(np.float64, st.tuples(st.integers(2, 80), st.just(2)),
              elements=st.floats(-50, 50)), st.data())
def test_offsets_are_displacements_clamped_at_segment_end(xy, data):
    start = data.draw(st.integers(0, len(xy) - 2))
    end = data.draw(st.integers(start + 1, len(xy)))
    offsets = future_offsets(xy, start, end, (1, 10, 50))
    assert offsets.shape == (end - start, 3, 2)
    for row, i in enumerate(range(start, end)):
        for col, h in enumerate((1, 10, 50)):
            expected = xy[min(i + h, end - 1)] - xy[i]
            assert np.allclose(offsets[row, col], expected, atol=1e-4)


def test_last_step_of_a_segment_predicts_staying_put():
    xy = np.column_stack([np.arange(30.0), np.zeros(30)])
    offsets = future_offsets(xy, 5, 20)
    assert np.allclose(offsets[-1], 0.0)
    assert np.allclose(offsets[0, 0], [10.0, 0.0])  # 10 steps ahead
    assert np.allclose(offsets[0, -1], [14.0, 0.0])  # 50 steps ahead, clamped to step 19


def test_state_features_encode_heading_as_cos_sin():
    pose = np.array([[1.0, 2.0, np.pi / 2]])
    velocity = np.array([[0.1, 0.2, 0.3]])
    assert np.allclose(state_features(pose, velocity), [[1, 2, 0, 1, 0.1, 0.2, 0.3]], atol=1e-6)


def test_segment_outside_the_demo_is_an_error():
    with pytest.raises(ModelError, match="outside a demonstration of 10 steps"):
        segment_arrays(np.zeros((10, 3)), np.zeros((10, 3)), 5, 12)


def test_augmentation_is_seeded_sensor_noise_only():
    rng = np.random.default_rng(0)
    crops = torch.from_numpy(rng.random((4, 1, 20, 20), dtype=np.float32))
    states = rng.random((4, 7), dtype=np.float32)
    a = augment(crops, states, np.random.default_rng(7))
    b = augment(crops, states, np.random.default_rng(7))
    assert torch.equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not torch.equal(a[0], crops)
    assert np.array_equal(a[1][:, :4], states[:, :4])  # pose untouched
    assert 0 < np.abs(a[1][:, 4:] - states[:, 4:]).max() < 0.2
    assert a[0].min() >= 0 and a[0].max() <= 1


def test_position_noise_moves_only_the_position_reading():
    rng = np.random.default_rng(0)
    crops = torch.from_numpy(rng.random((500, 1, 8, 8), dtype=np.float32))
    states = rng.random((500, 7), dtype=np.float32)
    plain = augment(crops, states, np.random.default_rng(3))
    noisy = augment(crops, states, np.random.default_rng(3), position_noise=0.5)
    assert np.array_equal(noisy[1][:, 2:4], states[:, 2:4])  # heading untouched
    assert np.std(noisy[1][:, :2] - states[:, :2]) == pytest.approx(0.5, rel=0.1)
    assert np.array_equal(plain[1][:, :2], states[:, :2])  # off by default
    assert torch.equal(noisy[0], plain[0])  # the crop is still the view from the true pose


def _pairs(demo_of_each):
    n = len(demo_of_each)
    return Pairs(("1", "2"), np.zeros((n, 1, 4, 4), np.float32), np.zeros((n, 7), np.float32),
                 np.zeros((n, 5, 2), np.float32), np.asarray(demo_of_each),
                 tuple(f"d{i}" for i in range(max(demo_of_each) + 1)), (1.0,))


def test_validation_holds_out_a_whole_demonstration():
    train, val = split_validation(_pairs([0, 0, 1, 1, 2, 2, 2]))
    assert set(val.demo) == {2} and len(val) == 3
    assert 2 not in set(train.demo)


def test_many_demonstrations_hold_out_the_last_share_of_them():
    from inspectlang.control.dataset import VALIDATION_SHARE

    for count, held in [(2, 1), (6, 1), (7, 2), (10, 2), (30, 5)]:
        train, val = split_validation(_pairs([d for d in range(count) for _ in range(3)]))
        assert sorted(set(val.demo)) == list(range(count - held, count)), count
        assert not set(train.demo) & set(val.demo)
        assert held == max(1, math.ceil(count * VALIDATION_SHARE - 1e-9))


def test_single_demonstration_holds_out_its_tail():
    train, val = split_validation(_pairs([0] * 10))
    assert len(train) == 8 and len(val) == 2


def _write(tmp_path, data):
    (tmp_path / "segments.json").write_text(json.dumps(data))
    return tmp_path


def test_segments_are_read_in_order(tmp_path):
    root = _write(tmp_path, {"version": 1, "demos": [
        {"file": "demos/a.npz", "segments": [{"from": "origin", "to": "1", "start": 0, "end": 40},
                                             {"from": "1", "to": "2", "start": 40, "end": 90}]},
        {"file": "demos/b.npz", "segments": [{"from": "1", "to": "2", "start": 3, "end": 50}]}]})
    segments = load_segments(root)
    assert [(s.demo, s.from_, s.to, s.start, s.end) for s in segments] == [
        ("demos/a.npz", "origin", "1", 0, 40), ("demos/a.npz", "1", "2", 40, 90),
        ("demos/b.npz", "1", "2", 3, 50)]
    assert transitions_in(segments) == [("origin", "1"), ("1", "2")]


@pytest.mark.parametrize("data, message", [
    ({"version": 2, "demos": []}, "not a version-1 segment file"),
    ({"version": 1, "demos": [{"file": "../../etc/x.npz", "segments": []}]}, "leaves the library"),
    ({"version": 1, "demos": [{"file": "a.npz", "segments": [{"from": "1"}]}]}, "malformed"),
    ({"version": 1, "demos": [{"file": "a.npz", "segments": [
        {"from": "1", "to": "2", "start": 9, "end": 9}]}]}, "empty or negative"),
])
def test_bad_segment_files_are_rejected(tmp_path, data, message):
    with pytest.raises(ModelError, match=message):
        load_segments(_write(tmp_path, data))


def test_missing_segments_file_says_how_to_make_one(tmp_path):
    with pytest.raises(ModelError) as info:
        load_segments(tmp_path)
    assert "library build" in info.value.hint


class _G:
    def __init__(self, name, x, y, radius=1.0):
        self.name, self.x, self.y, self.radius = name, x, y, radius


def test_arrival_segments_label_each_stretch_between_goals(tmp_path):
    # origin at (0, 0) -> goal a at (5, 0) -> goal b at (5, 5) -> back to a
    leg1 = np.column_stack([np.linspace(0, 5, 11), np.zeros(11)])
    leg2 = np.column_stack([np.full(10, 5.0), np.linspace(0.5, 5, 10)])
    leg3 = leg2[::-1]
    xy = np.concatenate([leg1, leg2, leg3])
    goals = [_G("a", 5, 0), _G("b", 5, 5)]
    segments = arrival_segments(xy, goals)
    assert [(a, b) for a, b, *_ in segments] == [("origin", "a"), ("a", "b"), ("b", "a")]
    assert segments[0][2] == 0 and np.hypot(*(xy[segments[0][3] - 1] - [5, 0])) <= 1.0
    assert all(s[3] == t[2] for s, t in zip(segments, segments[1:]))
    write_segments(tmp_path, {"demos/x.npz": segments})
    assert [(s.from_, s.to, s.start, s.end) for s in load_segments(tmp_path)] == segments


def test_obstacle_gap_is_the_closest_pass_to_a_true_outline():
    from inspectlang.control.dataset import obstacle_gap
    from inspectlang.sim.rig import Obstacle

    xy = np.column_stack([np.arange(60) * 0.1, np.zeros(60)])  # east along y = 0, 0.1 m a step
    targets = future_offsets(xy, 0, 60)
    barrel = Obstacle.make("barrel-1", "barrel", 4.0, 1.0)  # radius 0.35: 0.65 m off the path
    barrier = Obstacle.make("barrier-1", "barrier", 4.0, -2.0, np.pi / 2)  # 3 m long, north-south
    gap = obstacle_gap(xy, targets, [barrel])
    assert gap[0] == gap[30] == pytest.approx(0.65, abs=1e-6)  # from x = 0, 5 s reach x = 5
    assert gap[59] == pytest.approx(np.hypot(1.9, 1.0) - 0.35, abs=1e-6)  # past it: stays put
    # The enclosing circle (radius 1.5) would say 0.5 m; the box's near end is 0.5 m off the path.
    assert obstacle_gap(xy, targets, [barrier])[30] == pytest.approx(0.5, abs=1e-6)
    assert np.isinf(obstacle_gap(xy, targets, [])).all()


def test_wall_cutout_paints_floor_over_walls_only():
    from inspectlang.control.dataset import wall_cutout

    crops = torch.zeros((200, 3, 20, 20))
    crops[:, :, :, :10] = 0.5  # wall on the west half
    crops[:, 0, 5:8, 12:15], crops[:, 1, 5:8, 12:15] = 0.9, 0.2  # a barrel on the floor
    out = wall_cutout(crops, np.random.default_rng(0), 1.0, patch=4)
    assert torch.equal(crops[:, :, :, :10].amax(), torch.tensor(0.5))  # the input is untouched
    changed = (out != crops).any(dim=1)  # (N, H, W)
    assert not changed[:, 5:8, 12:15].any()  # the barrel is never painted over
    assert changed[:, :, :10].reshape(200, -1).any(dim=1).all()  # every crop got its notch in the wall
    assert (changed.reshape(200, -1).sum(dim=1) <= 16).all()  # one 4 x 4 notch each
    assert set(out.permute(0, 2, 3, 1)[changed].unique().tolist()) == {0.0}  # painted floor-black
    assert torch.equal(wall_cutout(crops, np.random.default_rng(0), 0.0), crops)
    again = wall_cutout(crops, np.random.default_rng(0), 1.0, patch=4)
    assert torch.equal(out, again)  # seeded


def test_wall_cutout_count_and_crops_without_plain_wall():
    from inspectlang.control.dataset import wall_cutout

    crops = torch.zeros((50, 3, 30, 30))
    crops[:, :, :, :15] = 0.5
    out = wall_cutout(crops, np.random.default_rng(1), 1.0, patch=3, count=3)
    notched = (out != crops).any(dim=1).reshape(50, -1).sum(dim=1)
    assert (notched > 9).all() and (notched <= 27).all()  # several notches, at most three
    floor_only = torch.zeros((5, 3, 30, 30))
    assert torch.equal(wall_cutout(floor_only, np.random.default_rng(0), 1.0, count=2), floor_only)
    coloured = torch.zeros((5, 3, 30, 30))
    coloured[:, 2] = 0.8  # no pixel is wall or floor
    assert torch.equal(wall_cutout(coloured, np.random.default_rng(0), 1.0), coloured)


def _deck(*obstacles):
    from inspectlang.sim.rig import Area, Rig

    walls = (((0, 0), (12, 0), (12, 0.5), (0, 0.5)), ((0, 11.5), (12, 11.5), (12, 12), (0, 12)))
    return Rig("passed-test", 12.0, 12.0, walls, {"1": Area("1", 3.0, 9.0, 1.0)}, {},
               tuple(obstacles), (6.0, 6.0, 0.0))


def test_passed_obstacles_are_wholly_behind_and_away_from_the_way_ahead():
    from inspectlang.control.dataset import passed_obstacles
    from inspectlang.sim.rig import Obstacle

    behind = Obstacle.make("barrel-1", "barrel", 4.0, 6.0)  # 2 m behind a robot facing east
    beside = Obstacle.make("barrel-2", "barrel", 6.2, 7.5)  # level with it, off the path
    ahead = Obstacle.make("barrel-3", "barrel", 8.0, 6.0)
    close_behind = Obstacle.make("barrel-4", "barrel", 5.3, 6.0)  # its front 0.35 m behind
    pose = np.array([[6.0, 6.0, 0.0], [6.0, 6.0, np.pi]])  # facing east, then west
    east = np.tile(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [5.0, 0.0]]), (1, 1))
    targets = np.stack([east, -east])
    found = passed_obstacles(pose, targets, [behind, beside, ahead, close_behind])
    assert found[0] == [0]  # only the one wholly behind, with the way ahead far from it
    assert found[1] == [2]  # turned round, the other one is behind and the path leaves it
    returning = np.stack([-east * 0.5, -east])  # the path heads back west, past the barrel
    assert passed_obstacles(pose, returning, [behind])[0] == []


def test_erasing_passed_obstacles_paints_only_their_pixels():
    from inspectlang.control.dataset import (_channels_first, erase_passed, passed_obstacle_pixels,
                                             passed_obstacles)
    from inspectlang.sim.rig import Obstacle
    from inspectlang.sim.sensors import crop

    behind = Obstacle.make("barrel-1", "barrel", 4.0, 6.0)
    on_area = Obstacle.make("crate-1", "crate", 3.0, 9.0)  # passed too, but over area 1: kept
    ahead = Obstacle.make("barrel-3", "barrel", 8.0, 6.0)
    deck = _deck(behind, on_area, ahead)
    pose = np.array([[6.0, 6.0, 0.0], [6.0, 6.0, 0.0]])
    targets = np.tile(np.array([[0.0, -0.5], [0.0, -1.0], [0.0, -1.5], [0.0, -2.0], [0.0, -2.5]]), (2, 1, 1))
    crops = np.stack([_channels_first(crop(deck, p)) for p in pose])
    masks = passed_obstacle_pixels(deck, pose, targets, crops, 100)
    barrel_pixels = (np.abs(crops[0] - np.array([0.9, 0.2, 0.1])[:, None, None]) < 0.05).all(axis=0)
    left_half = np.zeros((100, 100), bool)
    left_half[:, :50] = True
    assert passed_obstacles(pose, targets, deck.obstacles)[0] == [0, 1]
    assert masks[0].any() and np.array_equal(masks[0], barrel_pixels & left_half)
    out = erase_passed(torch.from_numpy(crops), masks, np.random.default_rng(0), 1.0)
    assert (out[0][:, masks[0]] == 0).all() and torch.equal(out[0][:, ~masks[0]], torch.from_numpy(crops[0][:, ~masks[0]]))
    assert torch.equal(erase_passed(torch.from_numpy(crops), masks, np.random.default_rng(0), 0.0),
                       torch.from_numpy(crops))


@pytest.fixture(scope="module")
def barrel_in_the_hall():
    """A recording by the scripted operator on the default deck with a barrel in its way up the
    west hall and a crate by the hall's wall, out of its way."""
    from inspectlang.sim.operator import record_demo
    from inspectlang.sim.rig import Obstacle, Rig

    rig = Rig.load("default").with_obstacle(Obstacle.make("barrel-1", "barrel", 2.3, 10.0))
    return record_demo(rig.with_obstacle(Obstacle.make("crate-1", "crate", 1.0, 14.0)), "1 2", seed=3)


def test_counterfactual_pairs_move_the_target_only_where_the_operator_would(barrel_in_the_hall):
    import dataclasses

    from inspectlang.control.dataset import _channels_first, counterfactual_pairs
    from inspectlang.sim.sensors import crop

    demo = barrel_in_the_hall
    _, targets = segment_arrays(demo.pose, demo.velocity, 40, 200)
    cf = counterfactual_pairs(demo, 40, 200, targets, 0.4, np.random.default_rng(0), passed=True)
    removed = np.array(cf.removed)
    assert {"barrel-1", "crate-1"} <= set(cf.removed) and len(cf.steps) == len(cf.crops) == len(cf.gaps)
    moved = np.linalg.norm(cf.targets - targets[cf.steps - 40], axis=-1).max(axis=1)
    assert (moved[removed == "barrel-1"] > 0.3).any()  # without the barrel it drives straight on
    assert (moved == 0).sum() >= len(moved) // 3  # most removals change nothing: kept exactly
    # Each crop is the scene without the removed obstacle, seen from the recorded pose.
    k = int(np.flatnonzero(removed == "barrel-1")[0])
    without = dataclasses.replace(demo.rig, obstacles=tuple(o for o in demo.rig.obstacles
                                                            if o.id != "barrel-1"))
    assert np.array_equal(cf.crops[k], _channels_first(crop(without, demo.pose[cf.steps[k]])))
    assert np.array_equal(cf.states, state_features(demo.pose[cf.steps], demo.velocity[cf.steps]))
    assert cf.passed.shape == (len(cf.steps), 100, 100)
    # Weighted like the recorded step it comes from.
    assert np.array_equal(cf.gaps, obstacle_gap(demo.pose[cf.steps, :2], targets[cf.steps - 40],
                                                demo.rig.obstacles))
    again = counterfactual_pairs(demo, 40, 200, targets, 0.4, np.random.default_rng(0))
    assert np.array_equal(again.targets, cf.targets) and again.removed == cf.removed
    assert len(counterfactual_pairs(demo, 40, 200, targets, 0.0, np.random.default_rng(0)).steps) == 0


def test_build_pairs_adds_counterfactuals_for_scripted_recordings_only(barrel_in_the_hall, tmp_path):
    import dataclasses

    from inspectlang.control.dataset import build_pairs

    by_hand = dataclasses.replace(barrel_in_the_hall, operator="teleop")
    barrel_in_the_hall.save(tmp_path / "scripted.npz")
    by_hand.save(tmp_path / "teleop.npz")
    write_segments(tmp_path, {"scripted.npz": [("1", "2", 40, 120)], "teleop.npz": [("1", "2", 40, 120)]})
    segments = load_segments(tmp_path)
    plain = build_pairs(tmp_path, segments, ("1", "2"))
    more = build_pairs(tmp_path, segments, ("1", "2"), counterfactuals=0.5, seed=1)
    assert len(plain) == 160 and len(more) > len(plain)
    # The scripted recording gains pairs; the one by hand cannot say what the operator would do.
    assert (more.demo == 0).sum() > 80 and (more.demo == 1).sum() == 80
    assert more.gap.shape == (len(more),) and more.crops.shape[0] == more.targets.shape[0] == len(more)
