"""SIS core: weight normalisation, N_eff bounds, unbiased resampling, a known controller."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inspectlang.errors import InferenceError
from inspectlang.inference.sis import (GoalPrior, SISConfig, effective_size, run_sis,
                                       systematic_resample)

from .synthetic import drive, single_controller

weights = st.lists(st.floats(0.0, 1e3, allow_nan=False), min_size=1, max_size=60).filter(
    lambda w: sum(w) > 1e-6)


@given(weights, st.floats(0.0, 0.999999))
def test_resampling_copies_each_particle_floor_or_ceil_of_its_share(w, u):
    w = np.asarray(w)
    idx = systematic_resample(w, u)
    n = len(w)
    counts = np.bincount(idx, minlength=n)
    share = n * w / w.sum()
    assert counts.sum() == n
    assert np.all(counts >= np.floor(share - 1e-6)) and np.all(counts <= np.ceil(share + 1e-6))
    assert np.all(counts[w == 0] == 0)


@given(weights)
@settings(max_examples=30)
def test_resampling_is_unbiased_over_the_offset(w):
    w = np.asarray(w)
    n = len(w)
    offsets = (np.arange(400) + 0.5) / 400  # the offset's distribution, integrated exactly
    mean = np.mean([np.bincount(systematic_resample(w, u), minlength=n) for u in offsets], axis=0)
    np.testing.assert_allclose(mean, n * w / w.sum(), atol=n / 400 + 1e-9)


@given(weights)
def test_effective_size_lies_between_one_and_n(w):
    assert 1.0 - 1e-9 <= effective_size(w) <= len(w) + 1e-9


def test_neff_per_step_lies_in_one_to_n_and_weights_stay_normalised():
    xy, vel, _ = drive([(3, 3), (3, 12)], seed=1)
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
    result = run_sis(xy, vel, prior, SISConfig(n_particles=300), rng)
    assert result.neff.shape == (len(xy),)
    assert np.all(result.neff >= 1.0) and np.all(result.neff <= 300)
    # the posterior mean is a convex combination (normalised weights) of candidate goals
    assert np.all(result.mean_goal >= -1.0) and np.all(result.mean_goal <= 21.0)


def test_known_proportional_controller_gives_its_goal():
    xy, vel = single_controller(goal=(8.0, 5.0), kp=0.4)
    rng = np.random.default_rng(2)
    prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
    result = run_sis(xy, vel, prior, SISConfig(n_particles=2000), rng)
    late = result.mean_goal[-50:].mean(0)
    assert np.hypot(*(late - (8.0, 5.0))) < 0.5
    # The gain shows only while the robot still moves fast (near the goal any gain explains
    # u ~ 0), and a step alone cannot tell a near goal with a high gain from a far one with
    # a low gain: persistence identifies it, to within a factor of two at this noise.
    assert 0.2 < float(np.mean(result.mean_kp[2:30])) < 0.8


def test_same_seed_same_result_and_another_seed_differs():
    xy, vel = single_controller(steps=60)

    def once(seed):
        rng = np.random.default_rng(seed)
        prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
        return run_sis(xy, vel, prior, SISConfig(n_particles=200), rng)

    a, b, c = once(5), once(5), once(6)
    np.testing.assert_array_equal(a.neff, b.neff)
    np.testing.assert_array_equal(a.map_goal, b.map_goal)
    assert not np.array_equal(a.neff, c.neff)


@pytest.mark.parametrize("xy, vel, message", [
    (np.zeros((1, 2)), np.zeros((1, 2)), "at least 2 steps"),
    (np.zeros((5, 3)), np.zeros((5, 3)), "shape"),
    (np.array([[0, 0], [np.nan, 1], [1, 1]]), np.zeros((3, 2)), r"NaN.*first at step 1"),
])
def test_bad_traces_are_rejected_clearly(xy, vel, message):
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (1, 1), 5, rng)
    with pytest.raises(InferenceError, match=message):
        run_sis(xy, vel, prior, SISConfig(n_particles=10), rng)


@pytest.mark.parametrize("field, value", [("n_particles", 1), ("r", 0.0), ("p_keep", 1.0),
                                          ("kp_min", 0.0)])
def test_bad_constants_are_rejected(field, value):
    xy, vel = single_controller(steps=5)
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (1, 1), 5, rng)
    with pytest.raises(InferenceError, match=field):
        run_sis(xy, vel, prior, SISConfig(**{field: value}), rng)
