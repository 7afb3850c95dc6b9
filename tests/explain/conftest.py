"""One behaviour model trained on the obstacle scene, shared by every explanation test."""

import numpy as np
import pytest
import torch

from inspectlang.interpreter import RunResult, write_trace
from inspectlang.library import ControllerSpec, Goal, Library
from inspectlang.sim.demo import Demonstration
from tests.explain import scene


@pytest.fixture(scope="session")
def model():
    torch.set_num_threads(1)
    trained = scene.train_model(scene.training_pairs())
    # The scene must really depend on the barrier, or every check below would pass vacuously.
    assert trained.training["final_loss"] < 0.05, trained.training
    return trained


STEPS = 30


def _drive_east():
    """A straight drive east along y = 3 at 0.6 m/s, passing POSE at t = 1 s."""
    t = np.arange(STEPS) * 0.1
    pose = np.column_stack([1.4 + 0.6 * t, np.full(STEPS, 3.0), np.zeros(STEPS)])
    velocity = np.tile([0.6, 0.0, 0.0], (STEPS, 1))
    return t, pose, velocity


@pytest.fixture(scope="session")
def files(model, tmp_path_factory):
    """A library holding the trained model (1->2), a demonstration and a trace on the scene."""
    root = tmp_path_factory.mktemp("explain-cli")
    lib = root / "lib"
    model.save(lib / "models" / "1-2.pt")
    goals = {"1": Goal("1", 1.4, 3.0, radius=0.3), "2": Goal("2", 10.0, 10.0)}
    Library(goals=goals, controllers={("1", "2"): ControllerSpec("1", "2", "models/1-2.pt"),
                                      ("origin", "1"): ControllerSpec("origin", "1")}).save(lib)
    t, pose, velocity = _drive_east()
    demo = Demonstration(t, pose, velocity, np.zeros(STEPS, int), scene.rig(), seed=0)
    demo.save(root / "demo.npz")
    (root / "rig.toml").write_text(scene.rig().to_toml())
    events = ({"event": "program_started", "time": 0.0, "rig": "explain-test"},
              {"event": "controller_started", "time": 0.0, "from": "origin", "to": "1"},
              {"event": "controller_ended", "time": 0.3, "from": "origin", "to": "1"},
              {"event": "controller_started", "time": 0.3, "from": "1", "to": "2"},
              {"event": "finished", "time": 2.9, "completed": True})
    write_trace(RunResult(True, None, 2.9, 0, pose, events, times=t), root / "run.jsonl")
    return root
