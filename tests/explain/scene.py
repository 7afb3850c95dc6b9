"""A small deck where one obstacle decides the robot's future, and a model trained on it in seconds.

The robot stands in the south-west room of a 12 m x 12 m deck facing east. When
a barrier stands 1.5-3 m ahead, the demonstrations turn north; when it does not,
they drive straight on. A barrel stands north of a thin wall, in the camera's
field of view but hidden behind that wall, and never changes what happens.
"""

from __future__ import annotations

import math

import numpy as np

from inspectlang.control.dataset import Pairs
from inspectlang.control.features import state_features
from inspectlang.control.models import HORIZONS
from inspectlang.sim.rig import Area, Obstacle, Rig
from inspectlang.sim.sensors import crop

POSE = (2.0, 3.0, 0.0)
VELOCITY = (0.6, 0.0, 0.0)
BARRIER = Obstacle.make("barrier-1", "barrier", 4.5, 3.0, math.pi / 2)
BARREL = Obstacle.make("barrel-1", "barrel", 6.0, 6.0)
SPEED = 0.8  # m/s of the demonstrated motion


def _box(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def rig(barrier: Obstacle | None = BARRIER, barrel: Obstacle | None = BARREL) -> Rig:
    walls = (_box(0, 0, 12, 0.5), _box(0, 11.5, 12, 12), _box(0, 0.5, 0.5, 11.5),
             _box(11.5, 0.5, 12, 11.5), _box(0.5, 5.0, 9.0, 5.2))
    obstacles = tuple(o for o in (barrier, barrel) if o is not None)
    return Rig("explain-test", 12.0, 12.0, walls, {"1": Area("1", 10.0, 10.0, 1.0)}, {},
               obstacles, POSE)


def future(pose, blocked: bool) -> np.ndarray:
    """Displacements at each horizon: straight ahead, or turning north when blocked."""
    seconds = np.asarray(HORIZONS) * 0.1
    theta = pose[2]
    if blocked:
        return np.stack([0.15 * seconds, 0.7 * seconds], 1).astype(np.float32)
    return (SPEED * seconds[:, None] * np.array([math.cos(theta), math.sin(theta)])).astype(np.float32)


def training_pairs(n: int = 240, seed: int = 0) -> Pairs:
    """Random poses near POSE, a barrier ahead in half of them."""
    rng = np.random.default_rng(seed)
    crops, states, targets = [], [], []
    for _ in range(n):
        pose = (rng.uniform(1.4, 2.6), rng.uniform(2.4, 3.6), rng.uniform(-0.05, 0.05))
        blocked = bool(rng.random() < 0.5)
        barrier = (BARRIER.moved(pose[0] + rng.uniform(2.2, 2.8), pose[1] + rng.uniform(-0.3, 0.3))
                   if blocked else None)
        image = crop(rig(barrier), pose)
        crops.append(np.moveaxis(image, -1, 0))
        velocity = (0.6 * math.cos(pose[2]), 0.6 * math.sin(pose[2]), 0.0)
        states.append(state_features(np.array([pose]), np.array([velocity]))[0])
        targets.append(future(pose, blocked))
    return Pairs(("1", "2"), np.stack(crops), np.stack(states), np.stack(targets),
                 np.zeros(n, int), ("synthetic",), (5.0,))


def train_model(pairs: Pairs, steps: int = 120, learning_rate: float = 3e-3, seed: int = 0):
    """Adam on the paper's behaviour CNN (docs/control.md) for ``steps`` batches of 32 (a few seconds).

    Dropout stays off (eval mode) so that so few steps suffice; the network is the
    product's, unchanged.
    """
    import torch

    from inspectlang.control.models import STATE_FEATURES, BehaviourModel, ModelSpec

    std = pairs.states.std(0)
    # Every state column, heading included: the scene's future depends on where the robot faces.
    spec = ModelSpec(pairs.transition, channels=3, state_features=STATE_FEATURES,
                     state_mean=tuple(float(v) for v in pairs.states.mean(0)),
                     state_std=tuple(float(v) if v > 1e-3 else 1.0 for v in std), target_scale=2.0)
    model = BehaviourModel.new(spec, seed=seed)
    crops, states = model.encode_crops(pairs.crops), model.encode_states(pairs.states)
    targets = torch.from_numpy(pairs.targets.reshape(len(pairs), -1) / spec.target_scale)
    optimiser = torch.optim.Adam(model.net.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    model.net.eval()
    for _ in range(steps):
        batch = torch.from_numpy(rng.choice(len(pairs), 32, replace=False))
        loss = torch.nn.functional.mse_loss(model.net(crops[batch], states[batch]), targets[batch])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    model.training = {"steps": steps, "final_loss": float(loss.detach())}
    return model
