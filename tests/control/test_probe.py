"""The heading probe: where the model predicts standing still, `mpc-raw` (the models alone) asks
the same model what it would do had the robot faced elsewhere, and follows the best answer."""

import math

import numpy as np
import pytest

from inspectlang.control.controllers import (MODELS_ALONE_SAMPLES, PROBE_TURNS, HeadingProbe,
                                             MPPIController, Observation, Target)
from inspectlang.control.ego import EgoView, predict_world, predict_world_facing
from inspectlang.control.models import ModelSpec
from inspectlang.control.mppi import MPPIConfig, reference_path
from inspectlang.sim.physics import Simulator
from inspectlang.sim.rig import Obstacle, Rig

START = (2.5, 5.4, math.pi / 2)  # facing north up the west hall of the default rig
GOAL = (2.5, 17.5)


class LookAhead:
    """A stand-in robot-centred model that reads its crop: 0.8 m/s straight ahead while the band
    1.6 m ahead and 0.6 m either side is clear and the goal is not behind; else standing still."""

    def __init__(self):
        self.spec = ModelSpec(transition=("*", "*"), crop_size=40, frame="robot", shared=True,
                              crop_resolution=0.2)
        self.asked = 0

    def predict(self, crops, states):
        self.asked += len(crops)
        crops = np.asarray(crops, np.float32).reshape(len(crops), 40, 40)
        clear = crops[:, 12:20, 17:24].max(axis=(1, 2)) < 0.5  # row 0 is ahead, the robot at 20
        goes = clear & (np.asarray(states)[:, 2] > 0.0)  # the goal's bearing, ahead component
        ahead = goes[:, None] * 0.08 * np.asarray(self.spec.horizons, float)
        return np.stack([ahead, np.zeros_like(ahead)], -1)

    def predict_one(self, crop, state):
        return self.predict(crop[None], state[None])[0]


def _scene(*obstacles):
    rig = Rig.load("default")
    for obstacle in obstacles:
        rig = rig.with_obstacle(obstacle)
    return Simulator(rig, seed=0, start=START).scene


def _observe(scene, pose=START, time=0.0):
    return Observation(time, pose, (0.0, 0.0, 0.0), None, scene)


def test_facing_the_robots_own_heading_is_the_ordinary_prediction():
    scene, model = _scene(), LookAhead()
    pose = (2.5, 9.0, 1.2)
    facing = predict_world_facing(model, scene, pose, (0.0, 0.0, 0.0), GOAL, [pose[2]])
    assert np.allclose(facing[0], predict_world(model, scene, pose, (0.0, 0.0, 0.0), GOAL))


def test_each_probed_heading_reads_its_own_turned_crop_and_goal():
    scene, model = _scene(), LookAhead()
    headings = START[2] + np.radians([0.0, 180.0])
    paths = predict_world_facing(model, scene, START, (0.0, 0.0, 0.0), GOAL, headings)
    # North: the open hall and the goal ahead, so it drives 4 m north. South: the goal is behind.
    assert np.allclose(paths[0, -1], (2.5, 9.4), atol=1e-6)
    assert np.allclose(paths[1, -1], START[:2])
    assert model.asked == 2
    crops = EgoView.of(model.spec).crops(scene, [(*START[:2], h) for h in headings])
    assert not np.array_equal(crops[0], crops[1])


def test_the_probe_follows_the_heading_whose_path_ends_nearest_the_goal():
    # A crate 1.5 m north-east: the hall north is blocked, north-west (30 degrees left) is open.
    scene = _scene(Obstacle.make("c", "crate", 3.2, 7.2))
    probe = HeadingProbe()
    path, turn = probe.path(LookAhead(), _observe(scene), GOAL, moving=0.5)
    assert turn == pytest.approx(math.radians(30))
    assert path[-1, 1] > START[1] + 3.0 and path[-1, 0] < START[0]
    assert probe.heading == pytest.approx(START[2] + math.radians(30))


def test_nothing_to_follow_where_no_probed_heading_moves_toward_the_goal():
    # Boxed in by crates on every side but south, where the goal is behind.
    scene = _scene(*(Obstacle.make(f"c{i}", "crate", x, y) for i, (x, y) in
                     enumerate([(2.5, 6.6), (1.4, 5.9), (3.6, 5.9), (1.3, 4.9), (3.7, 4.9)])))
    probe = HeadingProbe()
    assert probe.path(LookAhead(), _observe(scene), GOAL, moving=0.5) is None
    assert probe.heading is None


class TurnsRound(LookAhead):
    """A stand-in that stands still facing the goal and, facing away, predicts going back toward
    it (a path behind its own heading: it would turn round to where it stood still)."""

    def predict(self, crops, states):
        self.asked += len(crops)
        behind = np.asarray(states)[:, 2] < 0.0
        back = -0.03 * behind[:, None] * np.asarray(self.spec.horizons, float)  # 1.5 m in 5 s
        return np.stack([back, np.zeros_like(back)], -1)


def test_a_probed_path_that_ends_behind_its_own_heading_is_no_way_out():
    probe = HeadingProbe()
    paths = predict_world_facing(TurnsRound(), _scene(), START, (0.0, 0.0, 0.0), GOAL,
                                 START[2] + probe.turns)
    nearer = np.linalg.norm(paths[:, -1] - GOAL, axis=1) < math.dist(START[:2], GOAL) - 0.5
    assert nearer.sum() == 5  # those facing 120-240 degrees round end nearer the goal, behind
    assert probe.path(TurnsRound(), _observe(_scene()), GOAL, moving=0.5) is None


def test_a_heading_nearly_as_good_as_the_best_is_kept_and_forgotten_after_a_while():
    # A crate 1.4 m ahead: 60 degrees left and 60 degrees right are open and end equally near
    # the goal, so the one followed is the one followed last, while it is remembered.
    scene, model = _scene(Obstacle.make("c", "crate", 2.5, 6.8)), LookAhead()
    for side in (1, -1):
        probe = HeadingProbe()
        probe.heading, probe.time = START[2] + side * math.radians(55), 0.0
        _, turn = probe.path(model, _observe(scene, time=1.0), GOAL, moving=0.5)
        assert turn == pytest.approx(side * math.radians(60))
    probe = HeadingProbe()
    probe.heading, probe.time = START[2] - math.radians(60), 0.0
    _, turn = probe.path(model, _observe(scene, time=10.0), GOAL, moving=0.5)
    assert turn == pytest.approx(math.radians(60))  # forgotten: a tie goes to the first probed


def test_the_probe_is_only_asked_where_the_model_predicts_standing_away_from_the_goal():
    model = LookAhead()
    controller = MPPIController(Target("2", *GOAL, 1.0), model, avoid=False, seed=0)
    assert controller.kind == "mpc-raw"
    controller.act(_observe(_scene()))
    assert model.asked == 1  # the open hall: the model's own path is followed
    blocked = _scene(Obstacle.make("c", "crate", 2.5, 6.8))
    controller.act(_observe(blocked))
    assert model.asked == 2 + len(PROBE_TURNS)


def test_a_probed_path_is_delayed_by_the_turn_so_the_plan_turns_in_place_first():
    scene = _scene(Obstacle.make("c", "crate", 3.2, 7.2))
    controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), avoid=False, seed=0)
    v, w = controller.act(_observe(scene))
    assert w > 0.5 and v < 0.3  # turning left, toward the open way, before driving
    plain = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), avoid=False, seed=0,
                           standstill="goal")
    plain.act(_observe(scene))
    assert plain.plan_xy[-1, 0] > controller.plan_xy[-1, 0] + 0.5  # mpc-goal: straight at the goal


def test_the_probed_heading_is_wanted_at_the_knots_of_the_turn_and_not_after():
    scene = _scene(Obstacle.make("c", "crate", 3.2, 7.2))
    controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), avoid=False, seed=0)

    def probed(observation):
        controller._predict(observation, GOAL)
        own = reference_path(START, controller.predicted, controller.model.spec.horizons,
                             controller.config.horizon, controller.config.dt)
        return controller._probed(observation, np.asarray(START), GOAL, own)

    delayed, heading = probed(_observe(scene))
    turn = math.radians(30)  # 0.52 s at 1 rad/s: knots 0.2 and 0.4 s, and the one after
    assert np.allclose(heading[:3], START[2] + turn)
    assert np.isnan(heading[3:]).all()
    # The delayed path hardly moves while the robot turns: the model's first point, 0.8 m
    # ahead after 1 s, is reached 1.52 s from now.
    assert np.linalg.norm(delayed[:2] - START[:2], axis=1).max() < 0.25
    _, none = probed(_observe(_scene()))
    assert none is None  # the model's own path moves: nothing probed, no heading wanted


def test_away_from_a_standstill_the_models_alone_are_wanted_facing_along_the_models_own_path():
    wanted = {}
    for kind, options in (("mpc-raw", {}), ("mpc-strict", {"standstill": "stand"}),
                          ("mpc-goal", {"standstill": "goal"}), ("mpc", {"avoid": True}),
                          ("dagger", {"standstill": "goal", "face_path": False})):
        options = {"avoid": False, **options}
        controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), seed=0, **options)
        step = controller.planner.step
        controller.planner.step = lambda *args, step=step, kind=kind: (
            wanted.__setitem__(kind, args[5]) or step(*args))
        controller.act(_observe(_scene()))
    # The model's path runs north up the open hall at 0.8 m/s: face north over its first second.
    for kind in ("mpc-raw", "mpc-strict", "mpc-goal"):
        assert wanted[kind][:5] == pytest.approx(np.full(5, START[2])), kind
        assert np.isnan(wanted[kind][5:]).all(), kind
    assert wanted["mpc"] is None  # its obstacle term keeps the plan clear: its cost as before
    # DAgger drives `mpc-goal` as every shipped prior was trained, so `train` makes the same models
    assert wanted["dagger"] is None


def test_where_no_probed_heading_gives_a_way_the_robot_stands_as_under_mpc_strict():
    boxed = _scene(*(Obstacle.make(f"c{i}", "crate", x, y) for i, (x, y) in
                     enumerate([(2.5, 6.6), (1.4, 5.9), (3.6, 5.9), (1.3, 4.9), (3.7, 4.9)])))
    plans = {}
    for kind, options in (("mpc-raw", {}), ("mpc-strict", {"standstill": "stand"}),
                          ("mpc-goal", {"standstill": "goal"})):
        controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), avoid=False, seed=0, **options)
        controller.act(_observe(boxed))
        assert controller.kind == kind
        plans[kind] = controller.plan_xy
    assert np.array_equal(plans["mpc-raw"], plans["mpc-strict"])
    # stands, but for a creep that the goal's pull buys in 5 s (the crates are 1.2 m ahead)
    assert np.abs(plans["mpc-raw"][-1] - START[:2]).max() < 0.4
    assert plans["mpc-goal"][-1, 1] > START[1] + 1.0  # the goal rule drives at the goal


def test_the_models_alone_plan_with_more_rollouts_than_mpc():
    samples = {}
    for kind, options in (("mpc-raw", {}), ("mpc-strict", {"standstill": "stand"}),
                          ("mpc-goal", {"standstill": "goal"}), ("mpc", {"avoid": True})):
        options = {"avoid": False, **options}
        controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), seed=0, **options)
        samples[kind] = controller.planner.config.samples
    alone = MODELS_ALONE_SAMPLES
    assert samples == {"mpc-raw": alone, "mpc-strict": alone, "mpc-goal": alone, "mpc": 80}
    chosen = MPPIConfig(predict_every=1, samples=40)  # a config given is taken as it is
    controller = MPPIController(Target("2", *GOAL, 1.0), LookAhead(), avoid=False, config=chosen)
    assert controller.planner.config.samples == 40


def test_a_world_frame_model_cannot_be_asked_so_mpc_raw_stands_where_it_predicts_standing():
    world = ModelSpec(transition=("1", "2"), channels=3)
    model = LookAhead()
    model.spec = world
    controller = MPPIController(Target("2", *GOAL, 1.0), model, avoid=False)
    assert controller.kind == "mpc-raw" and controller.probe is None
    assert controller.config.standstill == 0.0  # as mpc-strict: no goal rule either
    for kwargs in ({"model": None, "avoid": False}, {"model": LookAhead(), "avoid": True}):
        with pytest.raises(ValueError, match="models alone"):
            MPPIController(Target("2", *GOAL, 1.0), standstill="probe", **kwargs)


def test_the_probe_asks_the_same_whatever_threads_torch_has_so_a_run_repeats_on_any_machine():
    # `evaluate`'s workers run torch on one thread; `run` on a machine's every core. A batch of
    # headings split over threads sums in another order, and a probed run then went its own way.
    import torch

    from inspectlang.control.shared import load_prior

    model, scene = load_prior("shipped"), _scene(Obstacle.make("c", "crate", 2.5, 6.8))
    headings = START[2] + PROBE_TURNS
    threads = torch.get_num_threads()
    try:
        answers = []
        for n in (1, 2, 3):
            torch.set_num_threads(n)
            answers.append(predict_world_facing(model, scene, START, (0.0, 0.3, 0.0), GOAL,
                                                headings))
            assert torch.get_num_threads() == n  # and left as it was
    finally:
        torch.set_num_threads(threads)
    assert all(np.array_equal(answers[0], other) for other in answers[1:])
