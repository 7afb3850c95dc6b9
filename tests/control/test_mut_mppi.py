"""The receding-horizon planner: what the mutation run of control/mppi.py found untested (issue 22).

The distance field reads the right pixel wherever the robot stands and in either crop frame,
points off the crop read as clear, a field computed elsewhere (``DistanceField.of``) reads
like one built from the occupied pixels, the planner's fused collision term is
``collision_cost`` on fields of any size, and short horizons plan.
"""

import math

import numpy as np
import pytest

from inspectlang.control.mppi import (MAX_SPEED, MAX_TURN, MIN_SPEED, MPPI, CostWeights,
                                      DistanceField, MPPIConfig, collision_cost,
                                      footprint_distance, rollout)

RES = 0.1


def _pixel_centres(field: DistanceField, rows, cols) -> np.ndarray:
    """World (x, y) of the centres of pixels (rows, cols) of ``field``'s crop (sim.sensors.crop)."""
    half = field.size // 2
    x, y, theta = field.pose
    if field.aligned:
        ahead, left = (half - rows) * RES, (half - cols) * RES
        return np.stack([x + math.cos(theta) * ahead - math.sin(theta) * left,
                         y + math.sin(theta) * ahead + math.cos(theta) * left], -1)
    return np.stack([(math.floor(x / RES) + cols - half + 0.5) * RES,
                     (math.floor(y / RES) - (rows - half) + 0.5) * RES], -1)


def _pixel_of(field: DistanceField, points: np.ndarray):
    """(rows, cols) of the crop pixels holding world ``points`` (N, 2), as the crop cuts them."""
    half = field.size // 2
    x, y, theta = field.pose
    if field.aligned:
        dx, dy = points[:, 0] - x, points[:, 1] - y
        c, s = math.cos(theta), math.sin(theta)
        return (np.rint(half - (c * dx + s * dy) / RES).astype(int),
                np.rint(half - (-s * dx + c * dy) / RES).astype(int))
    return (math.floor(y / RES) + half - np.floor(points[:, 1] / RES).astype(int),
            np.floor(points[:, 0] / RES).astype(int) - math.floor(x / RES) + half)


@pytest.mark.parametrize("aligned", [False, True])
@pytest.mark.parametrize("pose", [(3.0, 7.0, 0.4), (12.35, 2.15, -2.2)])
def test_the_field_at_a_world_point_is_its_pixels_distance_to_the_nearest_occupied_one(aligned, pose):
    """Wherever the robot stands (x and y apart, so neither stands for the other), in either crop
    frame: the field at a world point on the crop is the distance from that point's pixel to the
    nearest occupied pixel, centre to centre."""
    rng = np.random.default_rng(7)
    occupied = rng.random((41, 41)) < 0.02
    field = DistanceField(occupied, pose, RES, aligned=aligned, window=None)
    occ = _pixel_centres(field, *np.nonzero(occupied))
    points = np.asarray(pose[:2]) + rng.uniform(-1.9, 1.9, (300, 2))
    rows, cols = _pixel_of(field, points)
    on = (rows >= 0) & (rows < field.size) & (cols >= 0) & (cols < field.size)
    assert on.sum() > 200
    centres = _pixel_centres(field, rows[on], cols[on])
    want = np.linalg.norm(centres[:, None] - occ[None], axis=-1).min(1)
    assert np.allclose(field.at(points[on]), want, atol=1e-4)


@pytest.mark.parametrize("aligned", [False, True])
def test_points_off_the_crop_on_every_side_read_as_clear(aligned):
    pose = (6.0, 4.0, 0.3)
    occupied = np.ones((40, 40), bool)  # everything on the crop is solid
    field = DistanceField(occupied, pose, RES, aligned=aligned, window=None)
    far = np.array([[pose[0] + dx, pose[1] + dy] for dx in (-5.0, 0.0, 5.0) for dy in (-5.0, 0.0, 5.0)
                    if (dx, dy) != (0.0, 0.0)])
    off = field.at(far)
    assert off.shape == (8,)
    assert (off >= CostWeights().safe).all()  # unknown reads as clear, not as a wall
    assert field.at(np.array([pose[:2]]))[0] == 0.0  # while the crop itself is solid
    # An outline entirely off the crop is clear too.
    assert footprint_distance(field, np.array([[pose[0] + 5.0, pose[1] + 5.0, 0.0]]))[0] >= 0.25


@pytest.mark.parametrize("aligned", [False, True])
def test_a_field_computed_elsewhere_reads_like_one_built_from_the_occupied_pixels(aligned):
    """``DistanceField.of`` (the planner's slice of the scene's field) and the field built from the
    same occupied pixels read the same everywhere, on the crop and off it."""
    rng = np.random.default_rng(3)
    pose = (8.0, 3.0, -0.9)
    occupied = rng.random((50, 50)) < 0.03
    built = DistanceField(occupied, pose, RES, aligned=aligned, window=None)
    given = DistanceField.of(built.field, pose, RES, aligned=aligned)
    points = np.asarray(pose[:2]) + rng.uniform(-6.0, 6.0, (400, 2))  # many off the 5 m crop
    assert np.array_equal(built.at(points), given.at(points))
    poses = np.column_stack([points, rng.uniform(-math.pi, math.pi, len(points))])
    assert np.array_equal(footprint_distance(built, poses), footprint_distance(given, poses))


def test_without_a_field_the_collision_cost_is_one_zero_per_rollout():
    poses = rollout(np.array([1.0, 1.0, 0.0, 0.5, 0.0]), np.full((7, 10, 2), 0.5))
    field = DistanceField(np.ones((20, 20), bool), (1.0, 1.0, 0.0), RES, window=None)
    for cost in (collision_cost(None, poses, CostWeights()),
                 collision_cost(field, poses, CostWeights(collision=0.0))):
        assert cost.shape == (7,) and not cost.any()
    assert (collision_cost(field, poses, CostWeights()) > 0).all()  # the field itself is solid


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("size", [61, 45])
def test_the_planners_collision_term_is_collision_cost_on_fields_of_odd_size_too(seed, size):
    """The fused cost kernel reads the field where ``collision_cost`` does, on a crop with an odd
    number of pixels as on an even one, in either frame."""
    rng = np.random.default_rng(seed)
    for aligned in (False, True):
        occupied = rng.random((size, size)) < 0.01
        pose = (6.0, 6.0, float(rng.uniform(-math.pi, math.pi)))
        field = DistanceField(occupied, pose, RES, aligned=aligned, window=None)
        config = MPPIConfig(weights=CostWeights(tracking=0.0, progress=0.0, smoothness=0.0, effort=0.0))
        planner = MPPI(config, seed=seed)
        state = np.array([*pose, 0.5, 0.0])
        controls = planner._sample(state, (9.0, 7.0))
        poses = rollout(state, controls, config.dt)
        goal_far = (1e6, 1e6)
        got = planner._cost(state, poses, controls, None, goal_far, 1.0, field)
        base = planner._cost(state, poses, controls, None, goal_far, 1.0, None)
        want = collision_cost(field, poses[:, ::config.check_every], config.weights)
        assert want.max() > 0  # some rollouts come near something
        assert np.allclose(got - base, want, rtol=1e-9, atol=1e-7)


@pytest.mark.parametrize("horizon", [2, 4, 5])
def test_a_horizon_no_longer_than_the_noise_smoothing_still_plans(horizon):
    config = MPPIConfig(horizon=horizon, samples=64)  # smoothing 5
    planner = MPPI(config, seed=0)
    state = np.array([2.0, 2.0, 0.0, 0.3, 0.0])
    for _ in range(3):
        v, w = planner.step(state, None, (8.0, 2.0), 0.5, None)
        assert MIN_SPEED <= v <= MAX_SPEED and abs(w) <= MAX_TURN
    assert planner.rollouts.shape == (64, horizon, 3) and np.isfinite(planner.rollouts).all()
    assert v > 0.3  # the goal lies straight ahead
