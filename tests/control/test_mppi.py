"""The receding-horizon controller on small synthetic crops: footprint cost, a plan round a box,
determinism under a seed."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from inspectlang.control.mppi import (MPPI, OUTLINE, CostWeights, DistanceField, MPPIConfig,
                                      collision_cost, footprint_distance, path_heading,
                                      reference_path, rollout)

RES = 0.1


def _field(boxes, pose=(5.0, 5.0, 0.0), size=100, aligned=False):
    """A north-up (or heading-up) crop centred on ``pose`` with the given world boxes occupied."""
    occupied = np.zeros((size, size), bool)
    half = size // 2
    for (x0, y0, x1, y1) in boxes:
        for r in range(size):
            for c in range(size):
                if aligned:
                    ahead, left = (half - r) * RES, (half - c) * RES
                    th = pose[2]
                    x = pose[0] + math.cos(th) * ahead - math.sin(th) * left
                    y = pose[1] + math.sin(th) * ahead + math.cos(th) * left
                else:
                    x = (math.floor(pose[0] / RES) + c - half + 0.5) * RES
                    y = (math.floor(pose[1] / RES) - (r - half) + 0.5) * RES
                if x0 <= x <= x1 and y0 <= y <= y1:
                    occupied[r, c] = True
    return DistanceField(occupied, pose, RES, aligned=aligned, window=None)


def test_the_footprint_is_the_real_rectangle_not_a_disc():
    # A box just off the robot's front-left corner (0.5, 0.335): 0.6 m from the centre, so
    # outside a 0.55 m disc but touching the 1.0 x 0.67 m rectangle.
    pose = (5.0, 5.0, 0.0)
    corner = np.array([5.0 + 0.5, 5.0 + 0.335])
    field = _field([(corner[0] + 0.02, corner[1] + 0.02, corner[0] + 0.6, corner[1] + 0.6)], pose)
    gap = footprint_distance(field, np.array([[pose]]))[0, 0]
    assert gap < 0.12
    assert np.hypot(*(corner + 0.02 - pose[:2])) > 0.55  # a disc would call this clear
    # Turned by 90 degrees the same box is far from the outline: the footprint turns with the robot.
    turned = footprint_distance(field, np.array([[(5.0, 5.0, math.pi / 2)]]))[0, 0]
    assert turned > gap + 0.05


def test_collision_cost_grows_as_the_outline_nears_a_wall_and_is_zero_in_the_open():
    field = _field([(5.0, 0.0, 10.0, 10.0)])  # a wall east of x = 5 m
    weights = CostWeights()
    poses = np.array([[[x, 5.0, math.pi / 2]] for x in (3.0, 4.5, 4.6, 4.7)])
    cost = collision_cost(field, poses, weights)
    assert cost[0] == 0.0
    assert np.all(np.diff(cost) > 0)
    assert cost[-1] >= weights.contact  # the outline reaches into the wall: a touch


@pytest.mark.parametrize("aligned", [False, True])
def test_distance_field_reads_the_same_world_point_in_either_crop_frame(aligned):
    pose = (5.0, 5.0, 0.7)
    field = _field([(6.0, 4.0, 7.0, 6.0)], pose, aligned=aligned)
    inside, outside = np.array([6.5, 5.0]), np.array([5.0, 3.0])
    assert field.at(inside) < 0.1
    assert abs(field.at(outside) - math.dist(outside, (6.0, 4.0))) < 0.2


def test_rollout_respects_the_acceleration_limits():
    controls = np.tile([[1.0, 0.0]], (1, 10, 1))
    poses = rollout(np.array([0.0, 0.0, 0.0, 0.0, 0.0]), controls, dt=0.1)
    # 2 m/s^2 from rest: 0.2, 0.4, ... m/s, so 0.02 + 0.04 + ... after ten steps, then full speed.
    assert poses[0, 4, 0] == pytest.approx(0.1 * (0.2 + 0.4 + 0.6 + 0.8 + 1.0))
    assert np.allclose(poses[0, :, 1], 0.0)


def _drive(mppi, start, goal, field_boxes, reference=None, steps=80):
    """Integrate the planner's commands with its own model: where the plan takes the robot."""
    state = np.array(start, float)
    path = [state[:2].copy()]
    for _ in range(steps):
        field = _field(field_boxes, tuple(state[:3]))
        v, w = mppi.step(state, reference, goal, 0.5, field)
        state = np.concatenate([rollout(state, np.array([[[v, w]]]), dt=0.1)[0, -1], [v, w]])
        path.append(state[:2].copy())
        if math.dist(state[:2], goal) < 0.5:
            break
    return np.array(path)


def test_the_plan_goes_round_a_box_the_straight_line_hits():
    box = (6.4, 4.4, 7.6, 5.6)  # squarely across the straight line from (4, 5) to (10, 5)
    mppi = MPPI(MPPIConfig(samples=128), seed=0)
    path = _drive(mppi, (4.0, 5.0, 0.0, 0.0, 0.0), (10.0, 5.0), [box], steps=120)
    assert math.dist(path[-1], (10.0, 5.0)) < 0.6  # it got there ...
    field = _field([box], (7.0, 5.0, 0.0))
    poses = np.column_stack([path, np.zeros(len(path))])
    heading = np.arctan2(np.diff(path[:, 1]), np.diff(path[:, 0]))
    poses[1:, 2] = heading
    assert footprint_distance(field, poses[None])[0].min() > 0.05  # ... without touching the box
    assert np.abs(path[:, 1] - 5.0).max() > 0.9  # by going round it


def test_without_the_collision_term_it_tracks_the_reference_straight_through():
    mppi = MPPI(MPPIConfig(samples=64, weights=CostWeights(collision=0.0, contact=0.0)), seed=0)
    predicted = np.array([[4.0 + k, 5.0] for k in range(1, 6)])
    reference = reference_path((3.0, 5.0), predicted, (10, 20, 30, 40, 50), 25)
    v, w = mppi.step(np.array([3.0, 5.0, 0.0, 1.0, 0.0]), reference, (10.0, 5.0), 0.5, None)
    assert v > 0.8 and abs(w) < 0.3


def test_the_same_seed_gives_the_same_commands():
    field = _field([(6.4, 4.4, 7.6, 5.6)], (4.0, 5.0, 0.0))
    runs = []
    for _ in range(2):
        mppi = MPPI(MPPIConfig(samples=64), seed=3)
        runs.append([mppi.step(np.array([4.0, 5.0, 0.0, 0.5, 0.0]), None, (10.0, 5.0), 0.5, field)
                     for _ in range(5)])
    assert runs[0] == runs[1]
    other = MPPI(MPPIConfig(samples=64), seed=4)
    assert [other.step(np.array([4.0, 5.0, 0.0, 0.5, 0.0]), None, (10.0, 5.0), 0.5, field)
            for _ in range(5)] != runs[0]


def test_outline_points_are_close_enough_that_the_safe_margin_covers_the_rectangle():
    # Every point of the rectangle's edge lies within `safe` of an outline point, so outline
    # points all `safe` clear of the occupied pixels keep the whole edge clear.
    from scipy.spatial.distance import cdist

    from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH

    s = np.linspace(-0.5, 0.5, 201)
    edge = np.concatenate([np.column_stack([s * ROBOT_LENGTH, np.full_like(s, side * ROBOT_WIDTH / 2)])
                           for side in (-1, 1)] +
                          [np.column_stack([np.full_like(s, side * ROBOT_LENGTH / 2), s * ROBOT_WIDTH])
                           for side in (-1, 1)])
    assert cdist(edge, OUTLINE).min(axis=1).max() <= CostWeights().safe + 1e-9


def _north_model(step: float = 0.5):
    """A real world-frame model whose output ignores its input: ``step`` .. 5 ``step`` m north,
    always."""
    import torch

    from inspectlang.control.models import BehaviourModel, ModelSpec

    model = BehaviourModel.new(ModelSpec(transition=("1", "2"), channels=3))
    with torch.no_grad():
        model.net.head.weight.zero_()
        model.net.head.bias.copy_(torch.tensor(np.ravel([(0.0, step * k) for k in range(1, 6)]),
                                               dtype=torch.float32))
    return model


@pytest.mark.parametrize("recover", [True, False])
def test_a_robot_held_in_front_of_a_crate_recovers_by_driving_round_it_to_the_goal(recover):
    """The model creeps north into a crate and the collision term forbids it: a local minimum.
    After 3 s without moving, progress to the goal replaces tracking and a detour wins."""
    from inspectlang.control.controllers import MPPIController, Target
    from inspectlang.control.shared import _drive
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Obstacle, Rig

    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    sim = Simulator(rig, seed=0, start=(2.5, 6.6, math.pi / 2))
    config = MPPIConfig() if recover else MPPIConfig(recover_after=math.inf)
    controller = MPPIController(Target("2", 2.5, 17.5, 1.0), _north_model(0.14), seed=0,
                                config=config)
    _, _, outcome = _drive(sim, controller, limit=60.0)
    assert outcome == ("arrived" if recover else "stuck")
    assert sim.collisions == 0


@pytest.mark.parametrize("avoid", [True, False])
def test_mpc_goes_round_a_crate_the_model_ignores_and_mpc_raw_does_not(avoid):
    from inspectlang.control.controllers import MPPIController, Target
    from inspectlang.control.shared import _drive
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Obstacle, Rig

    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    sim = Simulator(rig, seed=0, start=(2.5, 4.0, math.pi / 2))
    controller = MPPIController(Target("2", 2.5, 17.5, 1.0), _north_model(), avoid=avoid, seed=0)
    _, _, outcome = _drive(sim, controller, limit=40.0)
    assert controller.kind == ("mpc" if avoid else "mpc-raw")
    assert outcome == ("arrived" if avoid else "collided")


@pytest.mark.parametrize("rule", ["goal", "stand", "probe"])
def test_where_the_model_predicts_standing_mpc_goal_drives_at_the_goal_and_the_others_stand(rule):
    """A model that predicts a standstill in front of a crate: mpc-goal's standstill rule drives
    at the goal, into the crate; mpc-strict follows the model and stands (stuck, untouched), and
    so does mpc-raw with a world-frame model, which its probe cannot ask."""
    from inspectlang.control.controllers import MPPIController, Target
    from inspectlang.control.shared import _drive
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Obstacle, Rig

    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    sim = Simulator(rig, seed=0, start=(2.5, 6.6, math.pi / 2))
    controller = MPPIController(Target("2", 2.5, 17.5, 1.0), _north_model(0.0), avoid=False,
                                seed=0, standstill=rule)
    _, _, outcome = _drive(sim, controller, limit=30.0)
    assert controller.kind == {"goal": "mpc-goal", "stand": "mpc-strict", "probe": "mpc-raw"}[rule]
    assert controller.config.recover_after == math.inf  # none has recovery
    assert outcome == ("collided" if rule == "goal" else "stuck")
    assert (sim.collisions == 0) == (rule != "goal")


def test_a_standstill_rule_is_only_for_the_models_alone_and_only_goal_keeps_the_planners_rule():
    from inspectlang.control.controllers import MPPIController, Target

    target = Target("2", 2.5, 17.5, 1.0)
    for avoid, model in ((True, _north_model()), (False, None)):
        for rule in ("stand", "probe", "goal"):
            with pytest.raises(ValueError, match="models alone"):
                MPPIController(target, model, avoid=avoid, standstill=rule)
    with pytest.raises(ValueError, match="unknown standstill rule 'drift'"):
        MPPIController(target, _north_model(), avoid=False, standstill="drift")
    given = MPPIConfig(samples=32, standstill=0.7)
    for rule in ("stand", "probe", None):  # None: the models alone's default, the probe
        dropped = MPPIController(target, _north_model(), avoid=False, config=given, standstill=rule)
        assert dropped.config.standstill == 0.0 and dropped.config.samples == 32
    kept = MPPIController(target, _north_model(), avoid=False, config=given, standstill="goal")
    assert kept.config is given and kept.kind == "mpc-goal"


def test_predicting_every_other_step_reuses_the_last_prediction_with_shorter_horizons():
    from inspectlang.control.controllers import MPPIController, Observation, Target

    model = _north_model()
    calls = []
    predict = model.predict
    model.predict = lambda *a: calls.append(1) or predict(*a)
    controller = MPPIController(Target("2", 2.5, 17.5, 1.0), model, avoid=False, seed=0,
                                config=MPPIConfig(predict_every=2))
    crop = np.zeros((100, 100, 3), np.uint8)

    def observe(k):
        return Observation(0.1 * k, (2.5, 4.0 + 0.05 * k, math.pi / 2), (0.0, 0.5, 0.0), crop)

    ages = []
    for k in range(4):
        controller.act(observe(k))
        ages.append(controller._age)
    assert len(calls) == 2 and ages == [0, 1, 0, 1]
    first = controller.predicted
    # Between predictions the same world points stand for one step less each.
    assert np.array_equal(controller._predict(observe(4), (2.5, 17.5)), np.array(model.spec.horizons))
    assert np.array_equal(controller._predict(observe(5), (2.5, 17.5)),
                          np.array(model.spec.horizons) - 1)
    assert controller.predicted is not first and len(calls) == 3


def test_a_predicted_standstill_away_from_the_goal_turns_the_robot_toward_it():
    # Facing north with the goal 10 m south, the model predicts staying put (it averages turning
    # left and turning right): the planner does not stand there, it turns round and drives.
    mppi = MPPI(MPPIConfig(samples=64), seed=0)
    still = reference_path((5.0, 5.0), np.tile([5.0, 5.05], (5, 1)), (10, 20, 30, 40, 50), 25)
    state = np.array([5.0, 5.0, math.pi / 2, 0.0, 0.0])
    v, w = mppi.step(state, still, (5.0, -5.0), 0.5, None)
    assert abs(w) > 0.5 and v < 0.3  # turning in place first
    assert mppi.plan[-1, 1] < 4.0  # and the plan then heads south


# --- the fused kernels compute what the documented terms say ----------------------------------


@settings(max_examples=150, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 24), st.integers(1, 24))))
def test_distance_field_is_the_exact_euclidean_distance_to_the_nearest_occupied_pixel(occupied):
    from scipy import ndimage

    if not occupied.any():
        occupied[0, 0] = True
    field = DistanceField(occupied, (5.0, 5.0, 0.0), RES, window=None)
    expected = ndimage.distance_transform_edt(~occupied) * RES
    assert np.allclose(field.field, expected, atol=1e-5)


def _cost_by_the_docs(state, poses, controls, reference, goal, radius, field, config, heading=None):
    """MPPI's cost written term by term from CostWeights' documentation, in plain numpy."""
    w = config.weights
    near = math.dist(state[:2], goal) <= config.capture * radius
    if reference is not None and math.dist(reference[-1], state[:2]) < config.standstill:
        reference = None
    tracking = reference is not None and not near
    cost = np.zeros(len(poses))
    if tracking and heading is not None:
        off = np.angle(np.exp(1j * (poses[..., 2] - heading[None])))  # wrapped to [-pi, pi]
        cost += w.heading * np.nansum(off ** 2, axis=1) / poses.shape[1]
    if tracking and w.lag is None:
        cost += w.tracking * ((poses[..., :2] - reference[None]) ** 2).sum(-1).mean(1)
    elif tracking:
        cost += w.tracking * _contouring_by_the_docs(poses[..., :2], state[:2], reference, w.lag)
    left = np.linalg.norm(poses[..., :2] - np.asarray(goal), axis=-1)
    remaining = np.where((left <= radius).any(1), 0.0, left[:, -1])
    cost += (w.progress if tracking else 1.0) * remaining
    if not tracking:
        cost += 0.1 * left.mean(1)
    if field is not None:
        cost += collision_cost(field, poses[:, ::config.check_every], w)
    previous = np.concatenate([np.tile([state[3], state[4]], (len(controls), 1, 1)), controls], 1)
    cost += w.smoothness * (np.diff(previous, axis=1) ** 2).sum(-1).mean(1)
    cost += w.effort * (controls[..., 1] ** 2).mean(1)
    return cost


def _contouring_by_the_docs(points, start, reference, lag):
    """Mean over knots of the squared distance to the nearest point of the polyline from the
    robot through the reference, among the segments within 6 of knot t's own (t: from the
    point before its reference point to it), plus lag x the squared arc length between that
    point and the knot's own reference point."""
    path = np.vstack([start, reference])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    a, d = path[:-1], np.diff(path, axis=0)  # segments a + u d, u in [0, 1]
    u = np.clip(((points[..., None, :] - a) * d).sum(-1) / (d ** 2).sum(-1), 0, 1)
    nearest = a + u[..., None] * d
    d2 = ((points[..., None, :] - nearest) ** 2).sum(-1)
    knot, segment = np.indices((len(reference), len(a)))
    d2 = np.where(abs(segment - knot) <= 6, d2, np.inf)
    k = d2.argmin(-1)
    along = arc[k] + np.take_along_axis(u, k[..., None], -1)[..., 0] * np.linalg.norm(d, axis=1)[k]
    behind = along - arc[1:]
    return (d2.min(-1) + lag * behind ** 2).mean(1)


@pytest.mark.parametrize("with_reference, with_field, near", [
    (True, True, False), (True, False, False), (False, True, False), (True, True, True)])
def test_the_planners_cost_is_the_sum_of_its_documented_terms(with_reference, with_field, near):
    config = MPPIConfig()
    planner = MPPI(config, seed=3)
    state = np.array([5.0, 5.0, 0.3, 0.4, 0.1])
    goal = (6.0, 5.5) if near else (12.0, 8.0)
    controls = planner._sample(state, goal)
    poses = rollout(state, controls, config.dt)
    reference = reference_path(state[:2], np.array([[5.8, 5.2], [6.5, 5.6], [7.2, 6.0],
                                                     [8.0, 6.3], [8.8, 6.6]]),
                               (10, 20, 30, 40, 50), config.horizon, config.dt)
    field = _field([(6.0, 3.0, 6.4, 5.4)]) if with_field else None
    got = planner._cost(state, poses, controls, reference if with_reference else None, goal, 1.0, field)
    want = _cost_by_the_docs(state, poses, controls, reference if with_reference else None, goal,
                             1.0, field, config)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9)
    if with_field:
        assert want.max() > 50  # some rollouts do hit the box: the collision term is exercised


@pytest.mark.parametrize("near", [False, True])
def test_a_wanted_heading_adds_the_documented_term_only_at_its_knots_and_only_while_tracking(near):
    config = MPPIConfig(standstill=0.0)  # as under the probe, which wants headings
    planner = MPPI(config, seed=4)
    state = np.array([5.0, 5.0, 0.3, 0.0, 0.0])
    goal = (5.5, 5.3) if near else (12.0, 8.0)
    controls = planner._sample(state, goal)
    poses = rollout(state, controls, config.dt)
    reference = np.tile(state[:2], (config.horizon, 1))  # waits while the robot turns
    heading = np.full(config.horizon, np.nan)
    heading[:12] = 0.3 + 2.8  # turn about 160 degrees first
    got = planner._cost(state, poses, controls, reference, goal, 1.0, None, heading)
    want = _cost_by_the_docs(state, poses, controls, reference, goal, 1.0, None, config, heading)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9)
    plain = planner._cost(state, poses, controls, reference, goal, 1.0, None)
    assert np.array_equal(got, plain) == near  # near the goal the goal rules, not the heading
    none_wanted = planner._cost(state, poses, controls, reference, goal, 1.0, None,
                                np.full(config.horizon, np.nan))
    assert np.allclose(none_wanted, plain, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="one value per knot"):
        planner._cost(state, poses, controls, reference, goal, 1.0, None, heading[:5])


@settings(max_examples=40, deadline=None)
@given(st.floats(-10.0, 10.0), st.integers(1, 25), st.integers(0, 2 ** 16))
def test_the_heading_term_is_the_wrapped_error_and_the_same_a_turn_apart(wanted, knots, seed):
    config = MPPIConfig(standstill=0.0)
    planner = MPPI(config, seed=seed)
    state = np.array([5.0, 5.0, 0.3, 0.2, -0.4])
    controls = planner._sample(state, (12.0, 8.0))
    poses = rollout(state, controls, config.dt)
    reference = reference_path(state[:2], np.array([[5.8, 5.2], [6.5, 5.6], [7.2, 6.0],
                                                     [8.0, 6.3], [8.8, 6.6]]),
                               (10, 20, 30, 40, 50), config.horizon, config.dt)
    heading = np.where(np.arange(config.horizon) < knots, wanted, np.nan)
    plain = planner._cost(state, poses, controls, reference, (12.0, 8.0), 1.0, None)
    got = planner._cost(state, poses, controls, reference, (12.0, 8.0), 1.0, None, heading)
    turned = planner._cost(state, poses, controls, reference, (12.0, 8.0), 1.0, None,
                           heading + 2 * math.pi)
    off = np.angle(np.exp(1j * (poses[:, :knots, 2] - wanted)))
    assert np.allclose(got - plain, config.weights.heading * (off ** 2).sum(1) / config.horizon,
                       rtol=1e-9, atol=1e-9)
    assert np.allclose(turned, got, rtol=1e-9, atol=1e-9)


def test_a_reference_that_waits_with_a_heading_wanted_turns_the_robot_in_place_to_it():
    config = MPPIConfig(standstill=0.0, recover_after=math.inf)
    state = np.array([5.0, 5.0, 0.0, 0.0, 0.0])
    reference = np.tile(state[:2], (config.horizon, 1))
    heading = np.where(np.arange(config.horizon) < 16, math.radians(150), np.nan)
    turns = {}
    for wanted in (None, heading):
        planner = MPPI(config, seed=0)
        x = state.copy()
        for _ in range(20):  # 2 s
            v, w = planner.step(x, reference, (20.0, 5.0), 1.0, None, wanted)
            x = np.concatenate([rollout(x, np.array([[[v, w]]]), 0.1)[0, 0], [v, w]])
        turns[wanted is None] = (x[2], math.dist(x[:2], state[:2]))
    assert turns[True][0] == pytest.approx(0.0, abs=0.3)  # waits, facing as it was
    assert turns[False][0] > math.radians(90)  # turning left toward 150 degrees
    assert turns[False][1] < 0.3  # in place


def test_a_paths_heading_is_the_way_each_step_goes_and_none_where_it_stands():
    # East at 1 m/s for 0.4 s, then north at 0.5 m/s, then standing, then west at 0.1 m/s.
    reference = np.array([[5.2, 5.0], [5.4, 5.0], [5.4, 5.1], [5.4, 5.2], [5.4, 5.2], [5.38, 5.2]])
    heading = path_heading((5.0, 5.0, 2.0), reference, dt=0.2, moving=0.2)
    assert heading[:4] == pytest.approx([0.0, 0.0, math.pi / 2, math.pi / 2])
    assert np.isnan(heading[4:]).all()  # still, then too slow to say which way it faces
    assert path_heading((5.0, 5.0), reference, dt=0.2, moving=0.05)[5] == pytest.approx(math.pi)
    soon = path_heading((5.0, 5.0), reference, dt=0.2, moving=0.2, within=0.6)
    assert soon[:3] == pytest.approx(heading[:3]) and np.isnan(soon[3:]).all()  # the first 0.6 s


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (6, 2), elements=st.floats(-3.0, 3.0)), st.floats(-math.pi, math.pi),
       st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_a_paths_heading_turns_and_moves_with_the_path(steps, angle, dx, dy):
    """Turning the path about the robot turns every heading by as much; moving it changes none."""
    start = np.array([1.0, 2.0])
    reference = start + np.cumsum(steps, axis=0)
    c, s = math.cos(angle), math.sin(angle)
    turned = start + (reference - start) @ np.array([[c, s], [-s, c]])
    plain = path_heading(start, reference, 0.2, 0.2)
    moved = path_heading(start + (dx, dy), reference + (dx, dy), 0.2, 0.2)
    rotated = path_heading(start, turned, 0.2, 0.2)
    length = np.hypot(steps[:, 0], steps[:, 1])
    clear = np.abs(length - 0.04) > 1e-6  # steps on the 0.2 m/s threshold itself go either way
    for headings in (plain, moved, rotated):
        assert np.array_equal(np.isnan(headings)[clear], (length <= 0.04)[clear])
    fast = (length > 0.04) & clear
    assert np.allclose(np.angle(np.exp(1j * (moved[fast] - plain[fast]))), 0.0, atol=1e-6)
    assert np.allclose(np.angle(np.exp(1j * (rotated[fast] - plain[fast] - angle))), 0.0, atol=1e-6)


@pytest.mark.parametrize("lag", [0.0, 0.3, 1.0])
def test_the_contouring_cost_is_the_documented_distance_to_the_path_and_the_lag(lag):
    config = MPPIConfig(weights=CostWeights(lag=lag))
    planner = MPPI(config, seed=5)
    state = np.array([5.0, 5.0, 0.3, 0.4, 0.1])
    goal = (14.0, 9.0)
    controls = planner._sample(state, goal)
    poses = rollout(state, controls, config.dt)
    reference = reference_path(state[:2], np.array([[5.6, 5.2], [6.3, 5.5], [7.0, 6.1],
                                                     [7.8, 6.7], [8.6, 7.2]]),
                               (10, 20, 30, 40, 50), config.horizon, config.dt)
    got = planner._cost(state, poses, controls, reference, goal, 1.0, None)
    want = _cost_by_the_docs(state, poses, controls, reference, goal, 1.0, None, config)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9)


def test_sampled_controls_keep_the_limits_and_the_fixed_candidates():
    from inspectlang.control.mppi import MAX_SPEED, MAX_TURN, MIN_SPEED

    planner = MPPI(MPPIConfig(noise=(3.0, 3.0)), seed=1)
    planner.mean[:] = (0.8, 0.2)
    controls = planner._sample(np.array([0.0, 0.0, 0.0, 0.0, 0.0]), (5.0, 5.0))
    assert controls[..., 0].min() >= MIN_SPEED and controls[..., 0].max() <= MAX_SPEED
    assert np.abs(controls[..., 1]).max() <= MAX_TURN
    assert np.allclose(controls[0], (0.8, 0.2)) and np.allclose(controls[1], 0.0)
    assert np.allclose(controls[2], (0.0, MAX_TURN)) and np.allclose(controls[3], (0.0, -MAX_TURN))
    assert np.allclose(controls[4], (MAX_SPEED, 0.0))
    noisy = controls[6:]
    # Smoothed noise: neighbouring knots are strongly correlated, far ones are not.
    d1 = np.diff(noisy[..., 1], axis=1).std()
    assert d1 < noisy[..., 1].std()


def test_the_turn_then_go_candidates_face_the_goal_turned_then_drive():
    """The fixed candidates 5.. are, row by row, the plain turn-then-go written out here."""
    from inspectlang.control.mppi import (BACKED_DETOURS, DETOURS, MAX_SPEED, MAX_TURN, MIN_SPEED,
                                          _fixed_candidates)

    def turn_then_go(state, goal, offset=0.0, speed=MAX_SPEED, back=0.0, knots=25, dt=0.2):
        bearing = math.atan2(goal[1] - state[1], goal[0] - state[0]) + offset
        error = math.remainder(bearing - state[2], math.tau)
        t = np.arange(knots) * dt
        reversing, turning = t < back, (t >= back) & (t < back + abs(error) / MAX_TURN)
        controls = np.zeros((knots, 2))
        controls[reversing, 0] = MIN_SPEED
        controls[turning, 1] = math.copysign(MAX_TURN, error)
        controls[~reversing & ~turning, 0] = speed
        return controls

    rng = np.random.default_rng(0)
    for _ in range(200):
        state = np.array([*rng.uniform(0, 20, 2), rng.uniform(-7, 7), 0.3, 0.1])
        goal = rng.uniform(0, 20, 2)
        fixed = _fixed_candidates(state, goal, np.zeros((25, 2)), 25, 0.2)
        want = ([turn_then_go(state, goal)] + [turn_then_go(state, goal, a, 0.6) for a in DETOURS]
                + [turn_then_go(state, goal, a, 0.6, back=1.0) for a in BACKED_DETOURS])
        assert np.allclose(fixed[5:], want)


def test_the_occupied_window_is_the_crops_occupied_pixels():
    """The planner slices the scene's occupancy instead of rendering a crop: the same pixels as
    the crop without the robot painted in (paint would hide what lies under the robot)."""
    from inspectlang.control.controllers import _occupied, occupied_window
    from inspectlang.sim.rig import Obstacle, Rig
    from inspectlang.sim.sensors import crop

    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    rng = np.random.default_rng(2)
    for x, y, theta in zip(rng.uniform(0.5, 19.5, 20), rng.uniform(0.5, 19.5, 20),
                           rng.uniform(-math.pi, math.pi, 20)):
        window = occupied_window(rig, (x, y, theta), 80)
        assert np.array_equal(window, _occupied(crop(rig, (x, y, theta), size=80, draw_robot=False)))
    assert occupied_window(rig, (2.5, 8.0, 0.0), 80).any()  # the crate is in it


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.floats(0.0, 0.3))
def test_skipping_outlines_far_from_everything_leaves_the_collision_cost_exact(seed, aligned, density):
    """The cost kernel reads a pose's outline only when its centre pixel is near something; the
    collision term it returns is still the one the full outline gives (``collision_cost``)."""
    rng = np.random.default_rng(seed)
    occupied = rng.random((60, 60)) < density * 0.05  # sparse: most poses are far from everything
    occupied[:, :2] = rng.random() < 0.5  # sometimes a wall along one side
    pose = (6.0, 6.0, float(rng.uniform(-math.pi, math.pi)))
    field = DistanceField(occupied, pose, RES, aligned=aligned, window=None)
    config = MPPIConfig(weights=CostWeights(tracking=0.0, progress=0.0, smoothness=0.0, effort=0.0))
    planner = MPPI(config, seed=seed % 1000)
    state = np.array([*pose, 0.5, 0.0])
    controls = planner._sample(state, (9.0, 7.0))
    poses = rollout(state, controls, config.dt)
    goal_far = (1e6, 1e6)  # the goal term is constant then; subtract it below
    got = planner._cost(state, poses, controls, None, goal_far, 1.0, field)
    base = planner._cost(state, poses, controls, None, goal_far, 1.0, None)
    want = collision_cost(field, poses[:, ::config.check_every], config.weights)
    assert np.allclose(got - base, want, rtol=1e-9, atol=1e-7)


def test_the_planners_field_is_the_windows_own_wherever_the_cost_reads_it():
    """The planner's distance field is a slice of the scene's, computed once per view. Under the
    distances the cost reads (``safe``, ``contact_distance``) it equals the transform of the
    window's own occupied pixels, except within a pixel of the window's edge, where the scene's
    field also sees what lies just outside."""
    from inspectlang.control.controllers import field_window, occupied_window
    from inspectlang.sim.rig import Obstacle, Rig

    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    cap = CostWeights().safe + 0.05
    rng = np.random.default_rng(5)
    inner = (slice(2, -2), slice(2, -2))
    for x, y, theta in zip(rng.uniform(0.5, 19.5, 25), rng.uniform(0.5, 19.5, 25),
                           rng.uniform(-math.pi, math.pi, 25)):
        own = DistanceField(occupied_window(rig, (x, y, theta), 80), (x, y, theta), RES).field
        sliced = field_window(rig, (x, y, theta), 80)
        assert np.array_equal(np.minimum(own, cap)[inner], np.minimum(sliced, cap)[inner])
        assert (sliced <= own + 1e-6).all()  # the scene's field sees at least what the window does
