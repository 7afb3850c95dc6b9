"""The sampler's constants away from the paper's values, each checked for what it controls.

One known proportional controller (goal (8, 5), gain 0.4), the same seed for every
run, so each comparison differs only in the constant under test.
"""

import numpy as np
import pytest

from inspectlang.inference.sis import GoalPrior, SISConfig, run_sis

from .synthetic import single_controller

GOAL = (8.0, 5.0)


@pytest.fixture(scope="module")
def trace():
    return single_controller(goal=GOAL, kp=0.4)


def sample(trace, **constants):
    xy, vel = trace
    rng = np.random.default_rng(2)
    prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
    return run_sis(xy, vel, prior, SISConfig(n_particles=500, **constants), rng)


@pytest.fixture(scope="module")
def paper(trace):
    return sample(trace)


def late_goal_spread(result) -> float:
    """How much the posterior-mean goal wanders over the last 5 s (m)."""
    return float(result.mean_goal[-50:].std(0).mean())


def test_the_paper_constants_find_the_goal(paper):
    late = paper.mean_goal[-50:].mean(0)
    assert np.hypot(*(late - GOAL)) < 0.3


def test_a_larger_velocity_noise_flattens_the_weights_and_loosens_the_goal(trace, paper):
    loose = sample(trace, r=1.0)
    assert loose.neff.mean() > 1.5 * paper.neff.mean()
    late = loose.mean_goal[-50:].mean(0)
    assert np.hypot(*(late - GOAL)) > 3 * np.hypot(*(paper.mean_goal[-50:].mean(0) - GOAL))


def test_goal_jitter_is_how_far_a_kept_goal_wanders(trace, paper):
    assert late_goal_spread(sample(trace, q_x=1.0)) > 2 * late_goal_spread(paper)
    assert late_goal_spread(sample(trace, q_x=0.0)) < 0.5 * late_goal_spread(paper)


def test_p_keep_is_how_long_a_controller_is_kept(trace, paper):
    never = sample(trace, p_keep=0.0)  # every particle draws a fresh goal every step
    assert never.neff.mean() < 0.2 * paper.neff.mean()
    assert late_goal_spread(never) > 3 * late_goal_spread(paper)
    assert sample(trace, p_keep=0.95).neff.mean() > 1.5 * paper.neff.mean()


@pytest.mark.parametrize("kp_min, kp_max", [(0.6, 1.5), (0.05, 0.2)])
def test_gains_stay_within_their_bounds(trace, paper, kp_min, kp_max):
    # with the paper's bounds (0.05, 2.0) the estimate leaves this range...
    assert paper.mean_kp.min() < kp_min or paper.mean_kp.max() > kp_max
    # ...and with these bounds it never does
    result = sample(trace, kp_min=kp_min, kp_max=kp_max)
    assert kp_min <= result.mean_kp.min() and result.mean_kp.max() <= kp_max


def test_gain_jitter_is_how_far_a_kept_gain_wanders(trace, paper):
    assert np.ptp(sample(trace, q_kp=0.5).mean_kp) > 1.5 * np.ptp(paper.mean_kp)
    assert np.ptp(sample(trace, q_kp=0.0).mean_kp) < np.ptp(paper.mean_kp)


def test_the_estimate_at_a_step_uses_only_the_trace_so_far(trace):
    # Two traces that agree for 3 s and then head for different goals: a forward filter
    # run with the same seed gives the same estimates for the shared steps.
    xy, vel = trace
    other_xy, other_vel = single_controller(goal=(2.0, 15.0), kp=0.4)
    shared = 30
    xy2 = np.concatenate([xy[:shared], other_xy[shared:]])
    vel2 = np.concatenate([vel[:shared], other_vel[shared:]])
    a, b = sample(trace), sample((xy2, vel2))
    np.testing.assert_array_equal(a.neff[:shared], b.neff[:shared])
    np.testing.assert_array_equal(a.mean_goal[:shared], b.mean_goal[:shared])
    assert not np.array_equal(a.mean_goal[shared + 10:], b.mean_goal[shared + 10:])


def test_a_broken_trace_names_what_is_broken_and_what_to_do():
    from inspectlang.errors import InferenceError

    xy, vel = single_controller(steps=10)
    vel = vel.copy()
    vel[4] = np.nan
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
    with pytest.raises(InferenceError) as info:
        run_sis(xy, vel, prior, SISConfig(n_particles=10), rng)
    assert info.value.message == "velocities hold NaN or infinite values at 1 steps (first at step 4)"
    assert info.value.hint == "re-record the demonstration or cut the broken steps out"


@pytest.mark.parametrize("pools, stride, message", [
    (np.zeros((1, 0, 2)), 1, "prior pools must have shape (B, P, 2), got (1, 0, 2)"),
    (np.zeros((2, 5)), 1, "prior pools must have shape (B, P, 2), got (2, 5)"),
    (np.full((1, 3, 2), np.inf), 1, "prior pools contain NaN or infinite candidates"),
    (np.zeros((1, 3, 2)), 0, "prior stride must be >= 1, got 0"),
])
def test_a_bad_prior_is_refused_clearly(pools, stride, message):
    from inspectlang.errors import InferenceError

    with pytest.raises(InferenceError) as info:
        GoalPrior(pools, stride)
    assert info.value.message == message
    assert GoalPrior(np.zeros((1, 1, 2)), 1).pools.dtype == np.float32  # one candidate is enough


def test_two_particles_are_enough(trace):
    xy, vel = trace
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (20, 20), len(xy), rng)
    result = run_sis(xy, vel, prior, SISConfig(n_particles=2), rng)
    assert np.all((result.neff >= 1.0 - 1e-9) & (result.neff <= 2.0 + 1e-9))


def test_every_output_covers_every_step(trace, paper):
    steps = len(trace[0])
    assert paper.neff.shape == paper.mean_kp.shape == paper.log_evidence.shape == (steps,)
    assert paper.map_goal.shape == paper.mean_goal.shape == (steps, 2)
    assert np.all(np.isfinite(paper.log_evidence)) and np.all(np.isfinite(paper.map_goal))
    # the heaviest particle ends near the goal too, if less steadily than the mean
    assert np.hypot(*(np.median(paper.map_goal[-50:], axis=0) - GOAL)) < 0.5
    # a trace the controller explains well is more likely than one it does not
    xy, vel = trace
    assert paper.log_evidence[-50:].mean() > sample((xy, -vel)).log_evidence[-50:].mean()


def test_a_uniform_prior_draws_a_fresh_pool_every_ten_steps():
    rng = np.random.default_rng(0)
    prior = GoalPrior.uniform((0, 0), (20, 10), 95, rng)
    assert prior.stride == 10 and prior.pools.shape[0] == 10 and prior.pools.shape[2] == 2
    assert prior.pools[..., 0].min() >= 0 and prior.pools[..., 0].max() <= 20
    assert prior.pools[..., 1].min() >= 0 and prior.pools[..., 1].max() <= 10
    assert not np.array_equal(prior.pools[0], prior.pools[1])
