"""One behaviour model trained on the obstacle scene, shared by every explanation test."""

import pytest
import torch

from tests.explain import scene


@pytest.fixture(scope="session")
def model():
    torch.set_num_threads(1)
    trained = scene.train_model(scene.training_pairs())
    # The scene must really depend on the barrier, or every check below would pass vacuously.
    assert trained.training["final_loss"] < 0.05, trained.training
    return trained
