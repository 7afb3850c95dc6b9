"""The shared robot-centred model: its features, its data sources, and the default `train` path."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.control.ego import ego_crops, ego_features, to_robot, to_world
from inspectlang.control.models import BehaviourModel
from inspectlang.control.train import TrainConfig, train_library
from inspectlang.errors import UsageError
from inspectlang.inference.build import build_library
from inspectlang.library import Library
from inspectlang.sim.operator import record_demo
from inspectlang.sim.rig import Obstacle, Rig

SMALL = dict(epochs=2, generated=1, scatter=2, dagger_rounds=1, dagger_episodes=2, dagger_epochs=1,
             every=8, seed=0, prior=None)


@given(st.floats(-math.pi, math.pi), st.floats(-5, 5), st.floats(-5, 5))
@settings(max_examples=50, deadline=None)
def test_robot_frame_and_world_frame_are_inverse(theta, dx, dy):
    offsets = np.array([[[dx, dy]]])
    back = to_world(to_robot(offsets, np.array([theta]))[0], theta)
    assert np.allclose(back, offsets[0], atol=1e-5)


def test_goal_features_say_where_the_goal_is_from_the_robot():
    pose = np.array([[2.0, 2.0, math.pi / 2]])  # facing north
    ahead = ego_features(pose, [[0.0, 0.5, 0.0]], [[2.0, 7.0]])[0]
    assert ahead == pytest.approx([0.5, 0.0, 1.0, 0.0, 0.5], abs=1e-6)
    left = ego_features(pose, [[0.0, 0.0, 0.2]], [[-30.0, 2.0]])[0]
    assert left[2] == pytest.approx(0.0, abs=1e-6) and left[3] == pytest.approx(1.0)
    assert left[4] == 1.0 and left[1] == pytest.approx(0.2)  # distance capped at 10 m


def test_an_obstacle_ahead_looks_the_same_whichever_way_the_robot_faces():
    rig = Rig.load("default")
    north = rig.with_obstacle(Obstacle.make("b", "barrel", 2.5, 9.0))
    east = rig.with_obstacle(Obstacle.make("b", "barrel", 10.0, 2.5))
    a = ego_crops(north, [(2.5, 7.0, math.pi / 2)])[0, 0]
    b = ego_crops(east, [(8.0, 2.5, 0.0)])[0, 0]
    half = a.shape[0] // 2
    # The barrel, 2 m ahead, is in the same place in both crops (the walls differ), to within
    # a pixel of rounding.
    ahead = (slice(half - 14, half - 6), slice(half - 4, half + 4))
    centre = [np.argwhere(crop[ahead]).mean(axis=0) for crop in (a, b)]
    assert a[ahead].sum() > 0 and np.abs(centre[0] - centre[1]).max() <= 1.0
    assert centre[0] == pytest.approx([4, 4], abs=1.5)  # 10 px = 2 m ahead, straight on


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    root = tmp_path_factory.mktemp("shared")
    demos = [record_demo("default", "1 2 3 2 1", seed=s).save(root / f"d{s}.npz") for s in range(2)]
    build_library(demos, root / "lib", progress=False)
    return root / "lib"


def _copy(library, tmp_path, name):
    import shutil

    shutil.copytree(library, tmp_path / name)
    return tmp_path / name


def test_default_training_makes_one_shared_model_with_every_source_reported(library, tmp_path):
    lib = _copy(library, tmp_path, "all")
    report = train_library(lib, TrainConfig(**SMALL), progress=False)
    assert report.shared is not None
    counts = report.shared.pairs
    assert counts["demonstrations"] > 0 and counts["generated"] > 0 and counts["dagger"] > 0
    loaded = Library.load(lib)
    served = [t for t, spec in loaded.controllers.items() if spec.model == "models/shared.pt"]
    assert ("1", "2") in served and ("2", "3") in served
    meta = json.loads((lib / "models" / "shared.json").read_text())
    assert meta["training"]["simulator_data"] is True
    assert meta["training"]["pairs_by_source"] == counts
    assert len(meta["training"]["dagger_rounds"]) == 1
    model = BehaviourModel.load(lib / "models" / "shared.pt", ("3", "2"))  # serves any transition
    assert model.spec.shared and model.spec.frame == "robot"
    again = train_library(lib, TrainConfig(**SMALL), progress=False)
    assert again.shared is None and all(t.skipped == "up to date" for t in again.transitions)


def test_demonstrations_only_uses_no_simulator_data(library, tmp_path):
    lib = _copy(library, tmp_path, "demos")
    report = train_library(lib, TrainConfig(**{**SMALL, "generated": 0, "dagger_rounds": 0}),
                           progress=False)
    assert report.shared.pairs["generated"] == report.shared.pairs["dagger"] == 0
    meta = json.loads((lib / "models" / "shared.json").read_text())
    assert meta["training"]["simulator_data"] is False


def test_same_seed_same_weights(library, tmp_path):
    import torch

    weights = []
    for name in ("a", "b"):
        lib = _copy(library, tmp_path, name)
        train_library(lib, TrainConfig(**{**SMALL, "generated": 0, "dagger_rounds": 0}), progress=False)
        weights.append(torch.load(lib / "models" / "shared.pt", weights_only=True))
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])


def test_the_cli_says_which_pairs_came_from_the_simulator(library, tmp_path, capsys):
    from inspectlang.cli import main

    lib = _copy(library, tmp_path, "cli")
    args = ["train", str(lib), "--epochs", "1", "--generated", "1", "--scatter", "2",
            "--dagger-rounds", "1", "--dagger-episodes", "1", "--dagger-epochs", "1", "--prior", "none",
            "-q"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "shared model:" in out and "simulator data" in out and "models/shared.pt" in out
    assert main(["train", str(lib), "--generated", "-1"]) == 2
    assert "--generated must be 0 or more" in capsys.readouterr().err


def test_the_inspection_pause_at_the_start_of_a_stretch_is_not_learnt():
    from inspectlang.control.ego import stretch_pairs

    steps = 60
    pose = np.zeros((steps, 3))
    velocity = np.zeros((steps, 3))
    pose[20:, 0] = np.arange(steps - 20) * 0.1  # stands 2 s, then drives east at 1 m/s
    velocity[20:, 0] = 1.0
    pairs = stretch_pairs(Rig.load("default"), pose + [2.5, 10.0, 0.0], velocity, 0, steps,
                          (10.0, 10.0), "demonstrations", 0)
    assert len(pairs) == steps - 20  # the standing steps are left out
    assert pairs.targets[0, 0, 0] == pytest.approx(1.0)  # the first pair already drives


def test_a_model_fine_tuned_from_a_prior_names_it_after_every_dagger_round(library, tmp_path):
    """The model's JSON says which prior it started from, also once DAgger rounds have replaced
    its metadata (they once lost it: the model trained is the prior itself)."""
    first = _copy(library, tmp_path, "first")
    train_library(first, TrainConfig(**SMALL), progress=False)
    tuned = _copy(library, tmp_path, "tuned")
    config = TrainConfig(**{**SMALL, "dagger_rounds": 2, "prior": str(first / "models" / "shared.pt")})
    report = train_library(tuned, config, progress=False)
    meta = json.loads((tuned / "models" / "shared.json").read_text())["training"]
    assert meta["prior"] == str(first / "models" / "shared.pt") == report.shared.prior
    assert len(meta["dagger_rounds"]) == 2 and meta["simulator_data"] is True


def test_counterfactual_pairs_learn_the_expert_on_the_layout_without_one_obstacle():
    """Each counterfactual pair is a state with one obstacle of its crop taken out of the layout:
    the crop is rendered without it and the label is the expert's on that edited layout."""
    from inspectlang.control.models import HORIZONS
    from inspectlang.control.shared import counterfactual_pairs
    from inspectlang.sim.expert import expert_for

    rig = Rig.load("hard_clutter")
    goal = (rig.areas["2"].x, rig.areas["2"].y)
    poses = np.array([[5.0, 3.0, 0.0], [6.0, 3.0, 0.1], [7.0, 3.0, 0.2], [18.0, 18.0, 1.0]])
    velocities = np.tile([0.5, 0.0, 0.0], (4, 1))
    assert len(counterfactual_pairs(rig, goal, poses, velocities, 0.0, np.random.default_rng(0), 7)) == 0
    pairs = counterfactual_pairs(rig, goal, poses, velocities, 1.0, np.random.default_rng(0), 7)
    assert 1 <= len(pairs) <= len(poses) and set(pairs.group) == {7}
    original = ego_crops(rig, poses)
    for crop, state, target in zip(pairs.crops, pairs.states, pairs.targets):
        i = int(np.argmin(np.abs(ego_features(poses, velocities, goal) - state).sum(axis=1)))
        assert (crop <= original[i]).all() and (crop < original[i]).any()  # only an obstacle went
        edited = next(without for without in (rig.without_obstacle(o.id) for o in rig.obstacles)
                      if (ego_crops(without, poses[i:i + 1])[0] == crop).all())
        label = expert_for(edited, goal).future(poses[i], velocities[i], HORIZONS)
        np.testing.assert_allclose(to_world(target, poses[i, 2]) + poses[i, :2], label, atol=1e-4)


def test_the_largest_pick_removes_the_obstacle_that_moves_the_expert_most():
    from inspectlang.control.models import HORIZONS
    from inspectlang.control.shared import _obstacles_in_crop, counterfactual_pairs
    from inspectlang.sim.expert import expert_for

    rig = Rig.load("hard_clutter")
    goal = (rig.areas["2"].x, rig.areas["2"].y)
    poses = np.array([[5.0, 3.0, 0.0], [6.0, 3.0, 0.1], [7.0, 3.0, 0.2]])
    velocities = np.tile([0.5, 0.0, 0.0], (3, 1))
    pairs = counterfactual_pairs(rig, goal, poses, velocities, 1.0, np.random.default_rng(0), 7,
                                 pick="largest")
    assert len(pairs) == len(poses)  # every state here has obstacles in its crop
    base = expert_for(rig, goal)
    for i, target in enumerate(pairs.targets):
        now = base.future(poses[i], velocities[i], HORIZONS)
        moves = {o: float(np.linalg.norm(expert_for(rig.without_obstacle(o), goal).future(
            poses[i], velocities[i], HORIZONS) - now, axis=1).mean()) for o in _obstacles_in_crop(rig, poses[i])}
        assert len(moves) >= 2
        label = to_world(target, poses[i, 2]) + poses[i, :2]
        best = max(moves, key=moves.get)
        expected = expert_for(rig.without_obstacle(best), goal).future(poses[i], velocities[i], HORIZONS)
        np.testing.assert_allclose(label, expected, atol=1e-4)
    with pytest.raises(ValueError, match="pick must be one of"):
        counterfactual_pairs(rig, goal, poses, velocities, 1.0, np.random.default_rng(0), 7, pick="any")


def test_models_average_writes_the_weight_average_of_shared_models(tmp_path, capsys):
    import torch

    from inspectlang.cli import main
    from inspectlang.control.shared import load_prior

    a = load_prior("shipped")
    b = load_prior("shipped")
    with torch.no_grad():
        for p in b.net.parameters():
            p.add_(1.0)
    a.save(tmp_path / "a.pt")
    b.save(tmp_path / "b.pt")
    assert main(["models", "--shared", "--average", str(tmp_path / "a.pt"), str(tmp_path / "b.pt"),
                 "-o", str(tmp_path / "out")]) == 0
    mean = BehaviourModel.load(tmp_path / "out" / "shared-prior.pt")
    for name, value in mean.net.state_dict().items():
        if value.is_floating_point():
            expected = (a.net.state_dict()[name] + b.net.state_dict()[name]) / 2
            torch.testing.assert_close(value, expected)
    meta = json.loads((tmp_path / "out" / "shared-prior.json").read_text())
    assert [m["source"] for m in meta["training"]["averaged"]] == [str(tmp_path / "a.pt"), str(tmp_path / "b.pt")]
    assert meta["training"]["command"].endswith("inspectlang models --shared --average "
                                                f"{tmp_path / 'a.pt'} {tmp_path / 'b.pt'}")
    # Models scaled another way cannot be averaged: a clear error, nothing written.
    from dataclasses import replace

    b.spec = replace(b.spec, target_scale=2 * b.spec.target_scale)
    b.save(tmp_path / "other.pt")
    capsys.readouterr()
    assert main(["models", "--shared", "--average", str(tmp_path / "a.pt"), str(tmp_path / "other.pt"),
                 "-o", str(tmp_path / "bad")]) == 1
    err = capsys.readouterr().err
    assert "differ in shape, inputs or scaling" in err and "Traceback" not in err
    assert not (tmp_path / "bad").exists()
    assert main(["models", "--shared", "--average", str(tmp_path / "a.pt"), "-o", str(tmp_path / "bad")]) == 2
    assert "at least two models" in capsys.readouterr().err


def test_a_models_provenance_records_every_ancestor_once_by_id():
    import copy

    from inspectlang.control.shared import average_models, lineage, load_prior, own_record, record_id

    root = load_prior("shipped")
    root.training = {"command": "inspectlang models --shared --seed 0", "seconds": 1.0}
    child = copy.deepcopy(root)
    parents, ancestors = lineage([root])
    child.training = {"command": "inspectlang models --shared --seed 1 --start-from root",
                      "parents": parents, "lineage": ancestors}
    first = average_models([child, root], ["child", "root"])
    second = average_models([first, child], ["first", "child"])
    ids = {name: record_id(own_record(m.training, {})) for name, m in
           (("root", root), ("child", child), ("first", first))}
    assert second.training["parents"] == [ids["first"], ids["child"]]
    assert set(second.training["lineage"]) == set(ids.values())  # root once, though met thrice
    assert second.training["lineage"][ids["child"]]["parents"] == [ids["root"]]
    # Averaging with an ancestor again adds one record, where nesting doubled the file.
    third = average_models([second, first], ["second", "first"])
    assert len(json.dumps(third.training)) < len(json.dumps(second.training)) + 2_000


def test_the_nested_provenance_of_earlier_priors_reads_as_the_flat_one():
    from inspectlang.control.shared import own_record

    nested = {"averaged": [{"command": "a", "seconds": 1.0, "source": "x.pt"},
                           {"averaged": [{"command": "a", "seconds": 1.0, "source": "x.pt"},
                                         {"command": "a && b", "source": "y.pt"}],
                            "command": "(a) + (a && b) && average x y", "source": "z.pt"}],
              "command": "(a) + ((a) + (a && b) && average x y) && average x z"}
    ancestors = {}
    record = own_record(nested, ancestors)
    assert record["command"] == "average x z"
    assert [e["source"] for e in record["averaged"]] == ["x.pt", "z.pt"]
    assert len(ancestors) == 3  # x's record, met twice, once; y's; z's
    assert all(isinstance(e, dict) and set(e) == {"source", "record"} for r in (record, *ancestors.values())
               for e in r.get("averaged", []))
    assert ancestors[record["parents"][1]]["command"] == "average x y"


def test_generated_layouts_follow_the_layout_style_and_say_so():
    from inspectlang.control.shared import Goal, generated_pairs
    from inspectlang.sim.scatter import TIGHT

    rig = Rig.load("default")
    goals = {name: Goal(name, a.x, a.y, a.radius) for name, a in rig.areas.items()}
    route = "1 2 3 4 1".split()
    _, spread = generated_pairs([(rig, route)], lambda r: goals, 1, 4, 0, 8, False)
    pairs, tight = generated_pairs([(rig, route)], lambda r: goals, 1, 4, 0, 8, False, style="tight")
    assert len(pairs) > 0 and tight[0].transitions
    assert "-sp1.7-am0.4-" in tight[0].layout.name and "-sp" not in spread[0].layout.name
    placed = [o for o in tight[0].layout.obstacles if o.id not in {b.id for b in rig.obstacles}]
    assert all(math.hypot(o.x - p.x, o.y - p.y) >= TIGHT.spacing
               for i, o in enumerate(placed) for p in placed[:i])


def test_dagger_episodes_start_within_the_start_goal_facing_any_way():
    from inspectlang.control.shared import DAGGER_START_REACH, Goal, dagger_start

    start, rng = Goal("3", 17.5, 17.5, 1.2), np.random.default_rng(0)
    poses = np.array([dagger_start(start, rng) for _ in range(2000)])
    offsets = np.hypot(poses[:, 0] - start.x, poses[:, 1] - start.y)
    assert offsets.max() <= DAGGER_START_REACH * start.radius
    assert offsets.max() > 0.9 * DAGGER_START_REACH * start.radius
    assert np.ptp(poses[:, 2]) > 1.9 * math.pi  # facing any way
    assert np.array_equal(dagger_start(start, np.random.default_rng(0)), poses[0])  # seeded


class _Ahead:
    """Drives straight ahead at full speed, whatever is there."""

    done = False

    def act(self, observation):
        return 1.0, 0.0


def test_a_dagger_episode_may_drive_on_after_a_contact_so_its_stuck_states_are_labelled():
    from inspectlang.control.shared import _drive
    from inspectlang.sim.physics import Simulator

    rig = Rig.load("default")
    start = (rig.start[0], rig.start[1], math.pi)  # facing the west wall, 2 m away or less
    first = _drive(Simulator(rig, seed=0, start=start), _Ahead(), limit=20.0)
    later = _drive(Simulator(rig, seed=0, start=start), _Ahead(), limit=20.0, contacts=3)
    assert first[2] == "collided" and later[2] == "stuck"
    assert len(later[0]) > len(first[0]) + 50  # the seconds pressed against the wall
    assert np.array_equal(later[0][:len(first[0])], first[0])


def test_chained_dagger_episodes_drive_on_from_where_the_last_arrived():
    from inspectlang.control.shared import Goal, dagger_pairs, generated_pairs, load_prior

    rig = Rig.load("default")
    goals = {name: Goal(name, a.x, a.y, a.radius) for name, a in rig.areas.items()}
    _, tasks = generated_pairs([(rig, "1 2 3 4 1".split())], lambda r: goals, 1, 2, 0, 8, False)
    model = load_prior("shipped")
    pairs, outcomes = dagger_pairs(model, tasks, np.random.default_rng(0), 3, 8, False, chain=1.0)
    assert outcomes["arrived"] == 3
    # Each leg after the first starts where the one before ended, moving: its first state's
    # speed (an EGO feature) is well above standing.
    starts = [np.flatnonzero(pairs.group == g)[0] for g in np.unique(pairs.group)]
    speeds = pairs.states[starts, 0]
    assert speeds[0] < 0.05 and (speeds[1:] > 0.2).all()


@pytest.mark.parametrize("standstill, kind", [(None, "mpc-goal"), ("probe", "mpc-raw")])
def test_dagger_drives_the_goal_rule_unless_told_to_drive_as_mpc_raw(monkeypatch, standstill, kind):
    from inspectlang.control import controllers
    from inspectlang.control.shared import Goal, dagger_pairs, generated_pairs, load_prior

    kinds = []

    class Spy(controllers.MPPIController):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            kinds.append((self.kind, self.face_path, self.config.samples))

    monkeypatch.setattr(controllers, "MPPIController", Spy)
    rig = Rig.load("default")
    goals = {name: Goal(name, a.x, a.y, a.radius) for name, a in rig.areas.items()}
    _, tasks = generated_pairs([(rig, "1 2 3".split())], lambda r: goals, 1, 2, 0, 8, False)
    options = {} if standstill is None else {"standstill": standstill}
    dagger_pairs(load_prior("shipped"), tasks, np.random.default_rng(0), 2, 8, False, **options)
    # 80 rollouts and no heading along the path either way: as every shipped prior was trained
    assert kinds and set(kinds) == {(kind, False, 80)}


def test_the_start_reach_is_a_setting_and_a_reach_of_one_meets_the_edge():
    from inspectlang.control.shared import Goal, dagger_start

    start, rng = Goal("1", 2.5, 2.5, 1.0), np.random.default_rng(1)
    offsets = [math.hypot(x - 2.5, y - 2.5) for x, y, _ in (dagger_start(start, rng, 1.0) for _ in range(500))]
    assert max(offsets) <= 1.0 and max(offsets) > 0.95
    with pytest.raises(UsageError, match="dagger_start_reach is a probability"):
        TrainConfig(dagger_start_reach=1.5)


def test_blending_toward_the_prior_mixes_the_weights_and_changes_neither_model():
    from inspectlang.control.shared import blend_toward

    a = BehaviourModel.load(_shipped())
    b = BehaviourModel.load(_shipped())
    for value in b.net.state_dict().values():
        if value.is_floating_point():
            value.add_(1.0)
    start = {name: value.clone() for name, value in a.net.state_dict().items()}
    before = {name: value.clone() for name, value in b.net.state_dict().items()}
    for share in (0.0, 0.25, 1.0):
        mixed = blend_toward(b, start, share).net.state_dict()
        for name, value in mixed.items():
            want = share * start[name].double() + (1 - share) * before[name].double()
            np.testing.assert_allclose(value.double().numpy(), want.numpy(), atol=1e-6)
    assert all((b.net.state_dict()[n] == before[n]).all() for n in before)  # b untouched
    assert all((a.net.state_dict()[n] == start[n]).all() for n in start)


def _shipped():
    from inspectlang.control.shared import shipped_prior_path

    return shipped_prior_path()


def test_fine_tuning_writes_the_share_of_the_prior_asked_for(library, tmp_path):
    """keep_prior=0.5 writes the midpoint of the prior and the model that keep_prior=0 writes
    (the same training under the seed: the blend is of what is saved, not of what DAgger drives),
    says so in the JSON and the report, and leaves the prior's file as it was."""
    import hashlib

    first = _copy(library, tmp_path, "first")
    train_library(first, TrainConfig(**SMALL), progress=False)
    prior_file = first / "models" / "shared.pt"
    digest = hashlib.sha256(prior_file.read_bytes()).hexdigest()
    written, reports = {}, {}
    for share in (0.0, 0.5):
        lib = _copy(library, tmp_path, f"keep{share}")
        config = TrainConfig(**{**SMALL, "prior": str(prior_file), "keep_prior": share})
        reports[share] = train_library(lib, config, progress=False).shared
        written[share] = BehaviourModel.load(lib / "models" / "shared.pt")
    prior = BehaviourModel.load(prior_file).net.state_dict()
    tuned = written[0.0].net.state_dict()
    for name, value in written[0.5].net.state_dict().items():
        want = 0.5 * prior[name].double() + 0.5 * tuned[name].double()
        np.testing.assert_allclose(value.double().numpy(), want.numpy(), atol=1e-6)
    assert any(not np.allclose(prior[n], tuned[n]) for n in prior)  # fine-tuning did change it
    assert written[0.5].training["kept_prior"] == 0.5 == reports[0.5].kept_prior
    assert "kept_prior" not in written[0.0].training and reports[0.0].kept_prior == 0.0
    assert hashlib.sha256(prior_file.read_bytes()).hexdigest() == digest


def test_the_report_line_says_how_much_of_the_prior_was_kept():
    from inspectlang.cli.control import shared_report_line
    from inspectlang.control.shared import SharedReport

    pairs = {"demonstrations": 10, "generated": 5, "dagger": 2}
    kept = SharedReport("models/shared.pt", pairs, 1.0, None, [], "stdlib/models/shared-prior.pt", 0.75)
    line = shared_report_line(kept, 4)
    assert "started from stdlib/models/shared-prior.pt, 75% of the weights written the prior's" in line
    alone = SharedReport("models/shared.pt", pairs, 1.0, None, [], None, 0.0)
    assert "prior's" not in shared_report_line(alone, 4)
