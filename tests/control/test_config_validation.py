"""The configs refuse what the command line refuses (issue 21, item 4): validation lives in
TrainConfig (both of them) and Limits, and the CLI's checks delegate to them."""

import pytest

from inspectlang.control.train import TrainConfig
from inspectlang.errors import UsageError
from inspectlang.inference import attribution
from inspectlang.interpreter import Limits


@pytest.mark.parametrize("settings, says", [
    ({"epochs": 0}, "epochs must be at least 1, not 0"),
    ({"batch_size": 0}, "batch_size must be at least 1"),
    ({"seed": -1}, "seed must be 0 or more, not -1"),
    ({"dagger_rounds": -1}, "dagger_rounds must be 0 or more"),
    ({"learning_rate": 0.0}, "learning_rate must be a positive number"),
    ({"learning_rate": float("nan")}, "learning_rate must be a positive number"),
    ({"obstacle_weight": -1.0}, "obstacle_weight must be a positive number"),
    ({"position_noise": -0.5}, "position_noise must be 0 or a positive number"),
    ({"counterfactuals": 1.5}, "counterfactuals is a probability from 0 to 1"),
    ({"max_pairs": 0}, "max_pairs must be at least 1"),
    ({"keep_prior": -0.1}, "keep_prior is a share of the weights from 0 to 1"),
    ({"model": "paper"}, "model must be one of 'shared', 'transition'"),
    ({"layout_style": "dense"}, "layout_style must be one of 'spread', 'near', 'tight'"),
    ({"dagger_standstill": "drift"}, "dagger_standstill must be one of 'goal', 'probe', 'stand'"),
])
def test_train_config_refuses_what_train_refuses(settings, says):
    with pytest.raises(UsageError, match=says):
        TrainConfig(**settings)


def test_a_train_config_edited_with_replace_is_checked_too():
    import dataclasses

    with pytest.raises(UsageError, match="epochs"):
        dataclasses.replace(TrainConfig(), epochs=0)


@pytest.mark.parametrize("settings, says", [
    ({"epochs": 0}, "epochs must be at least 1"),
    ({"batch_size": 0}, "batch_size must be at least 1"),
    ({"every": 0}, "every must be at least 1"),
    ({"learning_rate": -1.0}, "learning_rate must be a positive number"),
])
def test_the_attribution_config_spells_its_settings_alike_and_checks_them(settings, says):
    with pytest.raises(UsageError, match=says):
        attribution.TrainConfig(**settings)
    assert attribution.TrainConfig(batch_size=32, learning_rate=1e-3).batch_size == 32


@pytest.mark.parametrize("settings, says", [
    ({"limit_factor": -2.0}, "limit_factor must be a positive number, not -2"),
    ({"limit_factor": 0.0}, "limit_factor must be a positive number"),
    ({"collision_budget": -1}, "collision_budget must be 0 or more"),
    ({"stuck_after": 0.0}, "stuck_after must be a positive number of seconds"),
    ({"stuck_distance": -1.0}, "stuck_distance must be a positive number of metres"),
    ({"default_time_limit": float("nan")}, "default_time_limit must be a positive number"),
])
def test_limits_refuse_what_run_refuses(settings, says):
    with pytest.raises(UsageError, match=says):
        Limits(**settings)
    assert Limits(collision_budget=0, stuck_after=3.0).collision_budget == 0
