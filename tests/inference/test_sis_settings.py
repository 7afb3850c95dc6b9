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
