"""Session fixtures: short scripted demonstrations and the shipped attribution network."""

import numpy as np
import pytest
import torch

from inspectlang.inference.build import InferenceConfig, shipped_network_path
from inspectlang.inference.sis import SISConfig

torch.set_num_threads(1)

ROUTE = ("2", "3", "2", "1")  # driven from the start pose inside area 1
SEQUENCE = ("1",) + ROUTE  # what inference finds: the start area, then the route
SMALL = InferenceConfig(sis=SISConfig(n_particles=600))


@pytest.fixture(scope="session")
def shipped_net():
    from inspectlang.inference import attribution

    return attribution.load(shipped_network_path())


@pytest.fixture(scope="session")
def demos():
    """(rig, seed) -> a demonstration of ROUTE, recorded once per session."""
    from inspectlang.sim.operator import record_demo

    cache = {}

    def get(rig: str, seed: int, route=ROUTE):
        key = (rig, seed, tuple(route))
        if key not in cache:
            cache[key] = record_demo(rig, list(route), seed=seed)
        return cache[key]
    return get


@pytest.fixture(scope="session")
def tiny_corpus():
    """Four short demonstrations on two training layouts for training tiny networks."""
    from inspectlang.sim.operator import record_demo

    return [record_demo(rig, route, seed=s) for s, (rig, route) in enumerate(
        [("default", "2 1"), ("west_barrels", "4 1"), ("default", "4 3"), ("west_barrels", "2 3")])]


def rng(seed=0):
    return np.random.default_rng(seed)
