"""Controllers: what the mutation run of control/controllers.py found untested (issue 22).

The steering loop's damping and slowing down, arrival on the radius itself, the clearance
check's window and segment, the veto's choice of side, what each controller needs from an
observation (and says when it is missing), robot-centred predictions, and the receding-horizon
controller's state, recovery and fields.
"""

import math
import re

import numpy as np
import pytest

from inspectlang.control.controllers import (
    DEFLECTIONS, OCCUPIED_CLASSES, Avoidance, Clearance, MPCController, MPPIController, Observation,
    ProportionalController, Steering, Target, _blue_band, _occupied, field_window, occupied_window,
    predict_points,
)
from inspectlang.control.models import EGO_FEATURES, HORIZONS, SHARED, BehaviourModel, ModelSpec
from inspectlang.control.mppi import MPPI, DistanceField, MPPIConfig
from inspectlang.sim.rig import Obstacle, Rig
from inspectlang.sim.sensors import CLASS_COLOURS, crop
from tests.control.test_controllers import _constant_model  # a world-frame model, fixed output

GOAL = Target("2", 10.0, 0.0, radius=1.0)
WALL = CLASS_COLOURS["wall"]


def _robot_model(seed=0):
    """An untrained robot-centred shared model (random weights: its output depends on the goal)."""
    spec = ModelSpec(transition=SHARED, crop_size=40, channels=1, horizons=HORIZONS,
                     state_features=EGO_FEATURES, state_mean=(0.0,) * 5, state_std=(1.0,) * 5,
                     crop_resolution=0.2, frame="robot", shared=True)
    return BehaviourModel.new(spec, seed=seed)


def _crop_with(boxes, size=101, res=0.1):
    """A north-up crop centred on the robot with wall colour in ``boxes`` of (x0, y0, x1, y1)
    metres relative to the robot (x east, y north)."""
    image = np.zeros((size, size, 3), np.float32)
    half = size // 2
    dx = (np.arange(size) - half) * res
    for x0, y0, x1, y1 in boxes:
        cols = (dx >= x0) & (dx <= x1)
        rows = (-dx >= y0) & (-dx <= y1)  # row r lies (r - half) * res south of the robot
        image[np.ix_(rows, cols)] = WALL
    return image


# --- the steering loop ----------------------------------------------------------------------------


def test_the_steering_damps_its_turn_as_the_heading_error_closes():
    """A PD loop: the second step's turn rate is kp * error + kd * (change of error) / 0.1 s."""
    steering = Steering()
    point = (10.0, 10.0 * math.tan(0.3))
    _, first = steering.command((0.0, 0.0, 0.0), point)
    assert first == pytest.approx(2.0 * 0.3)
    _, second = steering.command((0.0, 0.0, 0.1), point)  # the error fell from 0.3 to 0.2
    assert second == pytest.approx(2.0 * 0.2 + 0.3 * (0.2 - 0.3) / 0.1)


def test_the_robot_slows_down_near_its_aim_and_never_exceeds_its_top_speed():
    speeds = [Steering().command((0.0, 0.0, 0.0), (d, 0.0))[0] for d in (0.1, 0.25, 0.5, 3.0)]
    assert speeds == pytest.approx([0.2, 0.5, 1.0, 1.0])


def test_a_robot_exactly_on_the_goal_radius_has_arrived():
    controller = ProportionalController(GOAL)
    assert controller.act(Observation(0.0, (9.0, 0.0, 0.0), (0.0, 0.0, 0.0))) == (0.0, 0.0)
    assert controller.done
    outside = ProportionalController(GOAL)
    assert outside.act(Observation(0.0, (8.99, 0.0, 0.0), (0.0, 0.0, 0.0)))[0] > 0
    assert not outside.done


# --- what is occupied, and the clearance check ------------------------------------------------------


def test_one_band_of_the_blue_channel_holds_every_occupied_class_and_no_free_one():
    lo, hi = _blue_band()
    assert lo is not None
    for name, colour in CLASS_COLOURS.items():
        assert (lo < colour[2] < hi) == (name in OCCUPIED_CLASSES), name


def test_the_palette_comparison_classifies_a_rendered_crop_like_the_blue_band(monkeypatch):
    """Without a usable band (a palette where a free colour falls in it) every pixel is compared
    with the occupied classes' colours: the same pixels come out."""
    import inspectlang.control.controllers as controllers

    rig = (Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 3.0, 3.0))
           .with_obstacle(Obstacle.make("b", "barrel", 4.5, 2.0)))
    image = crop(rig, (3.5, 2.5, 0.4), size=100)  # walls, both obstacles, the robot painted in
    band = _occupied(image)
    monkeypatch.setattr(controllers, "_BLUE_BAND", (None, None))
    palette = _occupied(image)
    assert band.any() and not band.all()
    assert np.array_equal(palette, band)


def test_the_clearance_window_is_centred_on_the_robot():
    """The occupied points it keeps are the same on every side: a mirrored crop gives the
    mirrored points."""
    rng = np.random.default_rng(0)
    image = np.zeros((101, 101, 3), np.float32)
    image[rng.random((101, 101)) < 0.1] = WALL
    pose = (5.0, 5.0, 0.0)
    points = Clearance(image, pose).points

    def key(p):
        return sorted(map(tuple, np.round(p, 6)))

    east_west = Clearance(image[:, ::-1], pose).points
    assert key(east_west) == key(np.column_stack([2 * pose[0] - points[:, 0], points[:, 1]]))
    north_south = Clearance(image[::-1], pose).points
    assert key(north_south) == key(np.column_stack([points[:, 0], 2 * pose[1] - points[:, 1]]))


def test_an_obstacle_beyond_the_end_of_the_way_does_not_block_it():
    clearance = Clearance(_crop_with([(2.0, -0.05, 2.05, 0.05)]), (0.0, 0.0, 0.0))  # 2 m east
    assert clearance.clear((0, 0), (1.3, 0))  # stops 0.7 m short of it: more than 0.55 m
    assert not clearance.clear((0, 0), (1.6, 0))  # 0.4 m short
    assert not clearance.clear((0, 0), (2.5, 0))  # through it


# --- the veto's choice of side --------------------------------------------------------------------


BOX_AHEAD = (1.2, -0.6, 1.8, 0.6)  # 1.2-1.8 m east, symmetric about the robot's line


def _angle(pose, point):
    return math.atan2(point[1] - pose[1], point[0] - pose[0])


def test_a_clear_way_is_not_a_deflection():
    avoidance = Avoidance()
    clearance = Clearance(_crop_with([]), (0.0, 0.0, 0.0))
    assert avoidance.aim((0.0, 0.0, 0.0), (5.0, 0.0), clearance, (5.0, 3.0), 1.2) == (5.0, 0.0)
    assert not avoidance.deflected


@pytest.mark.parametrize("bend", [1.0, -1.0])
def test_the_least_clear_deflection_is_taken_toward_the_side_the_path_bends_to(bend):
    pose = (0.0, 0.0, 0.0)
    clearance = Clearance(_crop_with([BOX_AHEAD]), pose)
    clear = [d for d in (0.0, *DEFLECTIONS)
             if clearance.clear(pose, (2.5 * math.cos(d), 2.5 * math.sin(d)))]
    least = clear[0]
    assert 0 < least < DEFLECTIONS[-1]  # straight ahead is blocked, some deflection is not
    avoidance = Avoidance()
    aim = avoidance.aim(pose, (5.0, 0.0), clearance, (3.0, 2.0 * bend), 1.2)
    assert avoidance.deflected
    assert _angle(pose, aim) == pytest.approx(bend * least)
    assert math.hypot(*aim) == pytest.approx(5.0)  # as far out as the aim was


def test_when_the_side_the_path_bends_to_is_walled_off_it_swings_the_other_way():
    pose = (0.0, 0.0, 0.0)
    clearance = Clearance(_crop_with([BOX_AHEAD, (-0.5, 0.9, 3.0, 1.5)]), pose)  # and a wall left
    assert not any(clearance.clear(pose, (2.5 * math.cos(d), 2.5 * math.sin(d))) for d in DEFLECTIONS)
    avoidance = Avoidance()
    aim = avoidance.aim(pose, (5.0, 0.0), clearance, (3.0, 2.0), 1.2)  # the path bends left
    assert avoidance.deflected and aim[1] < -0.5  # it goes right instead
    assert clearance.clear(pose, aim)


# --- what each controller needs, and says when it is missing --------------------------------------


def test_each_controller_says_what_its_observations_lack():
    bare = Observation(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    cases = [
        (lambda: MPCController(GOAL, _constant_model([(1.0, 0.0)] * 5)).act(bare),
         "MPCController needs observations with a crop"),
        (lambda: ProportionalController(GOAL, avoid=True).act(bare),
         "ProportionalController(avoid=True) needs observations with a crop"),
        (lambda: MPPIController(GOAL).act(bare),
         "MPPIController(avoid=True) needs observations with the scene or a crop"),
        (lambda: predict_points(_constant_model([(1.0, 0.0)] * 5), bare, (10.0, 0.0)),
         "the model needs observations with a crop"),
        (lambda: predict_points(_robot_model(), bare, (10.0, 0.0)),
         "a robot-centred model needs observations with the scene"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
            call()


def test_the_planning_controller_asks_for_a_crop_only_for_a_world_frame_model():
    assert MPPIController(GOAL).kind == "proportional-mppi"
    assert not MPPIController(GOAL).needs_crop
    assert MPPIController(GOAL, _constant_model([(1.0, 0.0)] * 5)).needs_crop
    robot = MPPIController(GOAL, _robot_model())
    assert not robot.needs_crop and robot.needs_scene and robot.kind == "mpc"


def test_a_robot_centred_models_predictions_are_for_the_goal_it_is_given():
    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 2.5, 8.0))
    from inspectlang.control.ego import predict_world

    model = _robot_model(seed=1)
    pose, velocity = (2.5, 6.0, 1.3), (0.1, 0.4, 0.05)  # in the west corridor, facing the crate
    observation = Observation(0.0, pose, velocity, None, rig)
    east, north = predict_points(model, observation, (15.0, 5.0)), predict_points(model, observation, (4.0, 18.0))
    assert east.shape == (len(HORIZONS), 2)
    assert not np.allclose(east, north)
    assert np.allclose(east, predict_world(model, rig, np.array(pose), np.array(velocity), (15.0, 5.0)))


# --- the receding-horizon controller --------------------------------------------------------------


@pytest.mark.parametrize("theta", [0.0, 0.7, math.pi / 2, 2.5, -2.0])
def test_the_planner_starts_from_the_robots_speed_along_its_heading(theta):
    """The world-frame velocity becomes the forward speed the planner's dynamics start from: a
    robot driving along its heading at 0.8 m/s plans as from 0.8 m/s, one slid sideways as from
    standing."""
    goal = Target("g", 15.0, 5.0, 1.0)
    along = (0.8 * math.cos(theta), 0.8 * math.sin(theta), 0.2)
    sideways = (-0.5 * math.sin(theta), 0.5 * math.cos(theta), 0.2)
    for velocity, speed in ((along, 0.8), (sideways, 0.0)):
        controller = MPPIController(goal, avoid=False, seed=3)
        got = controller.act(Observation(0.0, (5.0, 5.0, theta), velocity))
        want = MPPI(MPPIConfig(), seed=3).step((5.0, 5.0, theta, speed, 0.2), None, (15.0, 5.0), 1.0, None)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_recovery_starts_only_after_the_robot_has_stood_for_recover_after_seconds():
    """A model that says 'north' and a goal to the east: the plan tracks the model until the robot
    has stood still 3 s (starting at t = 10 s), then drives at the goal."""
    ends = _standing_plan_ends(MPPIConfig(predict_every=1))
    tracking = [ends[k] for k in range(100, 129)]
    recovering = [ends[k] for k in range(131, 135)]
    assert all(end[1] > 6.9 and end[0] < 6.5 for end in tracking)  # north, along the model
    assert all(end[0] > 8.0 and end[1] < 6.5 for end in recovering)  # east, to the goal


def test_the_models_alone_never_recover_they_keep_following_the_model():
    """`mpc-raw` (no collision term, default settings) has no recovery: standing still 3.5 s,
    its plan still goes where the model says, not at the goal the model was steering round."""
    ends = _standing_plan_ends(None)
    assert all(end[1] > 6.9 and end[0] < 6.5 for end in ends.values())


def _standing_plan_ends(config):
    """Where the plan ends, step by step, for a robot held still 3.5 s (from t = 10 s) whose
    model says 'north' with the goal to the east (``avoid=False``)."""
    controller = MPPIController(Target("g", 15.0, 5.0, 1.0), _constant_model([(0.0, 0.5 * k) for k in range(1, 6)]),
                                avoid=False, seed=0, config=config)
    image = np.zeros((100, 100, 3), np.float32)
    ends = {}
    for k in range(100, 135):
        controller.act(Observation(k / 10, (5.0, 5.0, math.pi / 2), (0.0, 0.0, 0.0), image))
        ends[k] = controller.plan_xy[-1].copy()
    return ends


def test_a_crop_alone_gives_the_planner_the_same_obstacles_as_the_scene():
    """An observation that carries only the crop (no scene) plans round the same obstacles as one
    that carries the scene: the same commands."""
    # The default deck's south corridor (y 0.5 to 4.5 m), a crate in it 1.8 m ahead.
    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 7.8, 2.5))
    pose, velocity = (6.0, 2.5, 0.0), (0.3, 0.0, 0.0)
    image = crop(rig, pose, size=100)
    goal = Target("g", 16.0, 2.5, 1.0)
    with_scene, crop_only, blind = (MPPIController(goal, seed=1), MPPIController(goal, seed=1),
                                    MPPIController(goal, avoid=False, seed=1))
    a = [with_scene.act(Observation(0.1 * k, pose, velocity, image, rig)) for k in range(4)]
    b = [crop_only.act(Observation(0.1 * k, pose, velocity, image, None)) for k in range(4)]
    c = [blind.act(Observation(0.1 * k, pose, velocity, image, None)) for k in range(4)]
    assert a == b
    assert a != c  # the crate matters to the plan


def test_windows_are_given_as_far_as_the_deck_padding_reaches_and_no_farther():
    """Beyond the deck the windows read as wall, up to 12 m out (the padding) on every side;
    one pixel farther is an error that names the pose."""
    from inspectlang.errors import SimulationError

    rig = Rig.load("default")
    size, res = 80, 0.1
    rows, cols = round(rig.height / res), round(rig.width / res)
    # The centres of pixel rows -120 and rows + 120 and of columns -120 and cols + 120: the
    # window's rows run from the pose's minus 40 to its plus 39, and the padding is 160 px.
    north, south = rig.height + 11.95, rig.height - (rows + 120.5) * res
    west, east = -11.95, (cols + 120.5) * res
    for pose in ((5.0, north, 0.0), (5.0, south, 0.0), (west, 5.0, 0.0), (east, 5.0, 0.0)):
        window = occupied_window(rig, pose, size)
        assert window.shape == (size, size) and window.all()
        assert field_window(rig, pose, size).shape == (size, size)
    for pose in ((5.0, north + res, 0.0), (5.0, south - res, 0.0), (west - res, 5.0, 0.0),
                 (east + res, 5.0, 0.0)):
        with pytest.raises(SimulationError, match="too far outside the deck"):
            occupied_window(rig, pose, size)


@pytest.mark.parametrize("res", [0.1, 0.2])
def test_the_field_window_is_in_metres_at_the_resolution_asked_for(res):
    # In the default deck's south corridor, a crate 1.5 m ahead: a 6 m window either way (60 or
    # 30 pixels), so the corridor's walls lie inside it.
    rig = Rig.load("default").with_obstacle(Obstacle.make("c", "crate", 7.5, 2.5))
    pose, size = (6.0, 2.5, 0.0), round(6.0 / res)
    window = occupied_window(rig, pose, size, resolution=res)
    assert window.any() and not window.all()
    sliced = field_window(rig, pose, size, resolution=res)
    own = DistanceField(window, pose, res, window=None).field
    inner = (slice(2, -2), slice(2, -2))
    cap = 1.0
    assert ((own > 0) & (own < cap)).any() and (own >= cap).any()
    assert np.allclose(np.minimum(sliced, cap)[inner], np.minimum(own, cap)[inner], atol=1e-6)
