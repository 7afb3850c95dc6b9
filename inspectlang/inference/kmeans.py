"""K-means as scikit-learn's ``KMeans`` runs it (k-means++ seeding, Lloyd), without its overhead.

An inference fits K-means 16 times per goal kind (the elbow needs every k), 4 restarts each,
on a few dozen to a few hundred goals. At that size ``KMeans.fit`` spends almost all of its
time on input validation and array-API dispatch (0.4 s of a 1.6 s inference). This module
runs the same steps on already-valid arrays:

* k-means++ seeding written out from scikit-learn's ``_kmeans_plusplus`` (the same
  ``RandomState`` draws, the same numpy expressions for the squared distances, so the same
  BLAS calls);
* scikit-learn's own compiled Lloyd iteration, inertia and restart comparison
  (``lloyd_iter_chunked_dense``, ``_inertia_dense``, ``_is_same_clustering``) with one
  thread, as ``KMeans.fit`` runs them under ``threadpool_limits(1)``.

So a fit is bit-identical to ``KMeans(n_clusters=k, n_init=n_init, random_state=seed).fit``
(``tests/inference/test_kmeans.py`` checks it against the installed scikit-learn). Where those
compiled helpers cannot be imported (a scikit-learn that moved them), ``KMeans`` itself runs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

try:  # private to scikit-learn: stable since 0.23, but guarded
    from sklearn.cluster._k_means_common import _inertia_dense, _is_same_clustering
    from sklearn.cluster._k_means_lloyd import lloyd_iter_chunked_dense
except ImportError:  # pragma: no cover - depends on the installed scikit-learn
    lloyd_iter_chunked_dense = None

MAX_ITER = 300  # KMeans defaults
TOL = 1e-4


@functools.cache
def _controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def single_threaded():
    """``threadpool_limits(1)`` without scanning the loaded libraries again each time (10 ms
    a call); the libraries K-means uses are loaded by the time of the first call."""
    return _controller().limit(limits=1)


@dataclass(frozen=True)
class KMeansFit:
    """The fitted clustering: labels (n,) int32, centres (k, d), inertia."""

    labels: np.ndarray
    centres: np.ndarray
    inertia: float


def kmeans(points: np.ndarray, k: int, n_init: int, seed: int) -> KMeansFit:
    """The best of ``n_init`` k-means++ seeded Lloyd runs, as ``KMeans.fit`` picks it.

    Call it under ``single_threaded()`` (as ``segment._kmeans_fits`` does), like KMeans.
    """
    if len(points) < k:  # as KMeans.fit refuses it
        raise ValueError(f"n_samples={len(points)} should be >= n_clusters={k}.")
    if lloyd_iter_chunked_dense is None:  # pragma: no cover
        return _sklearn(points, k, n_init, seed)
    x = np.array(points, dtype=np.float64, order="C")  # KMeans works on a copy
    tol = np.mean(np.var(x, axis=0)) * TOL  # from the data before centring, as KMeans
    mean = x.mean(axis=0)
    x -= mean  # centred for more accurate distances, as KMeans does
    norms = np.einsum("ij,ij->i", x, x)
    weight = np.ones(len(x))
    state = np.random.RandomState(seed)
    best = None
    for _ in range(n_init):
        labels, inertia, centres = _lloyd(x, weight, _plusplus(x, k, norms, weight, state), tol)
        # a better inertia with the same clustering is rounding, not a better fit (KMeans)
        if best is None or (inertia < best[1] and not _is_same_clustering(labels, best[0], k)):
            best = (labels, inertia, centres)
    return KMeansFit(best[0], best[2] + mean, best[1])


def _plusplus(x, k, norms, weight, state) -> np.ndarray:
    """k-means++ seeds (k, d): scikit-learn's ``_kmeans_plusplus`` for dense float64 input."""
    centres = np.empty((k, x.shape[1]), dtype=x.dtype)
    trials = 2 + int(np.log(k))
    first = state.choice(len(x), p=weight / weight.sum())
    centres[0] = x[first]
    closest = _squared_distances(centres[0, np.newaxis], norms[first:first + 1], x, norms)
    potential = closest @ weight
    for c in range(1, k):
        draws = state.uniform(size=trials) * potential
        # the weights are all 1.0, so weight * closest would be closest itself
        ids = np.searchsorted(np.cumsum(closest), draws)
        np.minimum(ids, closest.size - 1, out=ids)
        to_candidates = _squared_distances(x[ids], norms[ids], x, norms)
        np.minimum(closest, to_candidates, out=to_candidates)
        potentials = to_candidates @ weight.reshape(-1, 1)
        pick = np.argmin(potentials)
        potential = potentials[pick]
        closest = to_candidates[pick]
        centres[c] = x[ids[pick]]
    return centres


def _squared_distances(a, a_norms, b, b_norms) -> np.ndarray:
    """|a_i - b_j|^2 the way scikit-learn's ``_euclidean_distances`` computes it. The rows of
    ``a`` are rows of ``b``: their squared norms (the same einsum per row) are looked up."""
    out = -2 * (a @ b.T)
    out += a_norms[:, None]
    out += b_norms.reshape(1, -1)
    np.maximum(out, np.asarray(0, dtype=out.dtype), out=out)
    return out


def _lloyd(x, weight, centres, tol):
    """One Lloyd run from ``centres``: scikit-learn's ``_kmeans_single_lloyd``, one thread."""
    k = len(centres)
    spare = np.zeros_like(centres)
    labels = np.full(len(x), -1, dtype=np.int32)
    previous = labels.copy()
    in_cluster = np.zeros(k, dtype=x.dtype)
    shift = np.zeros(k, dtype=x.dtype)
    strict = False
    for _ in range(MAX_ITER):
        lloyd_iter_chunked_dense(x, weight, centres, spare, in_cluster, labels, shift, 1)
        centres, spare = spare, centres
        if np.array_equal(labels, previous):
            strict = True
            break
        if (shift ** 2).sum() <= tol:
            break
        previous[:] = labels
    if not strict:  # labels that match the final centres
        lloyd_iter_chunked_dense(x, weight, centres, centres, in_cluster, labels, shift, 1,
                                 update_centers=False)
    return labels, _inertia_dense(x, weight, centres, labels, 1), centres


def _sklearn(points, k, n_init, seed) -> KMeansFit:
    from sklearn.cluster import KMeans

    fit = KMeans(n_clusters=k, n_init=n_init, random_state=seed).fit(points)
    return KMeansFit(fit.labels_, fit.cluster_centers_, fit.inertia_)
