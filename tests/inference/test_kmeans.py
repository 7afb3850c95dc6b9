"""inference.kmeans is scikit-learn's KMeans, bit for bit, on the installed scikit-learn."""

import numpy as np
import pytest
from sklearn.cluster import KMeans
from threadpoolctl import threadpool_limits

from inspectlang.inference.kmeans import kmeans


def goal_like(seed: int, n: int) -> np.ndarray:
    """Goals bunched round a few places, as at N_eff peaks; some exact repeats."""
    rng = np.random.default_rng(seed)
    places = rng.uniform(0, 20, (int(rng.integers(1, 10)), 2))
    points = places[rng.integers(0, len(places), n)] + rng.normal(0, rng.uniform(0.05, 1.5), (n, 2))
    points[: n // 5] = points[0]
    return points


# 300 goals: more than scikit-learn's chunk of 256 samples, so two chunks are reduced
@pytest.mark.parametrize("seed, n", [(0, 3), (1, 12), (2, 45), (3, 90), (4, 300)])
def test_every_k_matches_scikit_learn_to_the_bit(seed, n):
    points = goal_like(seed, n)
    distinct = len(np.unique(points, axis=0))  # as segment._choose, never more k than places
    with threadpool_limits(1):
        for k in range(1, min(16, distinct) + 1):
            ref = KMeans(n_clusters=k, n_init=4, random_state=seed % 3).fit(points)
            ours = kmeans(points, k, n_init=4, seed=seed % 3)
            assert ours.labels.dtype == ref.labels_.dtype
            np.testing.assert_array_equal(ours.labels, ref.labels_)
            np.testing.assert_array_equal(ours.centres, ref.cluster_centers_)
            assert ours.inertia == ref.inertia_


def test_the_points_are_left_as_they_were():
    points = goal_like(5, 40)
    before = points.copy()
    kmeans(points, 4, n_init=4, seed=0)
    np.testing.assert_array_equal(points, before)


def test_more_clusters_than_points_is_refused_as_by_scikit_learn():
    with pytest.raises(ValueError, match="should be >= n_clusters"):
        kmeans(goal_like(6, 3), 4, n_init=4, seed=0)
