"""The attribution prior (Algorithm 2): each stage does its job and can be switched off."""

import numpy as np
import pytest

from inspectlang.inference.prior import DeckGrid, PriorConfig, Saliency, build_prior, remaining_path_distance

from .synthetic import drive

DECK = (20.0, 20.0)


@pytest.fixture(scope="module")
def path():
    xy, _, _ = drive([(3, 3), (3, 17), (17, 17)], start=(10, 3), seed=0)
    return xy


def test_remaining_path_distance_matches_brute_force(path):
    grid = DeckGrid(*DECK, 0.5)
    starts = np.array([0, 200, len(path) - 1])
    fields = remaining_path_distance(path, starts, grid)
    centres = grid.centres().reshape(-1, 2)
    for b, s in enumerate(starts):
        brute = np.sqrt(((centres[:, None] - path[s:][None]) ** 2).sum(-1)).min(1)
        np.testing.assert_allclose(fields[b].ravel(), brute, atol=1e-4)


def distance_to_rest(path, pools, stride):
    out = []
    for b, pool in enumerate(pools):
        rest = path[b * stride:]
        out.append(np.sqrt(((pool[:, None] - rest[None]) ** 2).sum(-1)).min(1).mean())
    return float(np.mean(out))


def test_path_likelihood_pulls_candidates_onto_the_remaining_path(path):
    on = build_prior(path, DECK, PriorConfig(pool_size=256, spread=1.5), np.random.default_rng(0))
    off = build_prior(path, DECK, PriorConfig(pool_size=256, spread=1.5, use_path_distance=False),
                      np.random.default_rng(0))
    assert distance_to_rest(path, on.pools[::10], 100) < 0.6 * distance_to_rest(path, off.pools[::10], 100)


def test_saliency_concentrates_candidates_on_salient_cells(path):
    grid = DeckGrid(*DECK, 0.5)
    maps = np.zeros((1, *grid.shape), np.float32)
    maps[0, 0:10, 0:10] = 1.0  # x and y 0..5 m: the corner the path turns in first
    sal = Saliency(maps, grid)
    config = PriorConfig(pool_size=512, use_path_distance=False)
    with_la = build_prior(path, DECK, config, np.random.default_rng(1), sal)
    without = build_prior(path, DECK, PriorConfig(pool_size=512, use_path_distance=False,
                                                  use_saliency=False), np.random.default_rng(1), sal)
    share = lambda prior: sal.at(0, prior.pools[0].astype(np.float64)).mean()  # noqa: E731
    assert share(with_la) > share(without) + 0.3


def test_baseline_candidates_cover_the_deck_not_the_path(path):
    ours = build_prior(path, DECK, PriorConfig(pool_size=512), np.random.default_rng(2))
    burke = build_prior(path, DECK, PriorConfig(pool_size=512, path_ahead=False, use_path_distance=False),
                        np.random.default_rng(2))
    spread = lambda prior: prior.pools[0].std(0).mean()  # noqa: E731
    assert spread(burke) > 4.0 > spread(ours)
