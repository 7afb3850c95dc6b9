"""inspectlang.gym.RigEnv: the Gymnasium API (check_env), seeding, rewards, registration."""

from __future__ import annotations

import gc
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from inspectlang.errors import SimulationError  # noqa: E402
from inspectlang.gym import ENV_ID, RigEnv  # noqa: E402

DOCS = Path(__file__).resolve().parents[2] / "docs" / "rigs.md"


@pytest.mark.parametrize("observation, actions", [
    ("state", "discrete"), ("crop", "discrete"), ("both", "continuous")])
def test_check_env_passes_without_warnings(observation, actions):
    env = gymnasium.make(ENV_ID, observation=observation, actions=actions,
                         render_mode="rgb_array").unwrapped
    gc.collect()  # an earlier test's unclosed file must not warn in here
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught if w.category is not ResourceWarning] == []
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (200, 200, 3)


def _episode(seed: int, steps: int = 25):
    env = RigEnv("default", observation="state")
    observations = [env.reset(seed=seed)[0]]
    env.action_space.seed(seed)
    rewards = []
    for _ in range(steps):
        observation, reward, *_ = env.step(env.action_space.sample())
        observations.append(observation)
        rewards.append(reward)
    return np.array(observations), rewards


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    first, rewards = _episode(7)
    again, rewards_again = _episode(7)
    assert np.array_equal(first, again) and rewards == rewards_again
    other, _ = _episode(8)
    assert not np.array_equal(first, other)


def test_reaching_a_goal_is_rewarded_and_the_last_one_ends_the_episode():
    env = RigEnv("default", route=["1"], progress_reward=0.0, time_penalty=0.0)
    _, info = env.reset(seed=0)
    assert info["next_goal"] == "1"  # the robot starts inside area 1
    _, reward, terminated, truncated, info = env.step(0)
    assert reward == pytest.approx(10.0) and terminated and not truncated
    assert info == {"next_goal": None, "reached": 1, "collisions": 0, "time": 0.1}


def test_a_collision_is_penalised():
    env = RigEnv("default", route="2", progress_reward=0.0, time_penalty=0.0,
                 actuation_noise=0.0)
    env.reset(seed=0)
    backward = 2  # the robot faces north; the south wall is 2 m behind it
    rewards = [env.step(backward)[1] for _ in range(60)]
    assert min(rewards) == pytest.approx(-1.0)
    assert env.collisions >= 1 and sum(rewards) == pytest.approx(-env.collisions)


def test_an_episode_is_truncated_after_max_steps():
    env = RigEnv("default", max_steps=3)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_bad_arguments_say_what_is_wrong():
    with pytest.raises(SimulationError, match="has no area or waypoint named 'nowhere'"):
        RigEnv("default", route=["2", "nowhere"])
    with pytest.raises(SimulationError, match="observation must be one of crop, state, both"):
        RigEnv("default", observation="pixels")


def test_the_random_agent_example_in_the_docs_runs():
    code = re.search(r"## A Gymnasium environment.*?```python\n(.*?)```", DOCS.read_text(),
                     re.S).group(1)
    assert len(code.strip().splitlines()) <= 14
    exec(compile(code, str(DOCS), "exec"), {})
