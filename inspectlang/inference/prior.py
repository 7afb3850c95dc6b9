"""The attribution prior (paper, Algorithm 2): candidate goals from the path ahead, L_a, L_b.

For every block of ``stride`` steps starting at step t the prior is a pool of candidates:

1. draw candidates from the path ahead ``x(t) .. x(t+M)`` (a path point plus Gaussian
   spread, so a goal may sit a little off the driven line), or, when ``path_ahead`` is off,
   uniformly over the deck (the Burke 2019 prior, which knows nothing of the path);
2. reweight and resample by saliency ``L_a`` (the attribution network's input-gradient map at
   time t, read at the candidate's cell, plus a floor so unseen cells stay possible);
3. reweight and resample by ``L_b = 1 / min_{q >= t} |x(q) - candidate|`` (distance floored
   at ``min_distance``): goals near the path still to be driven, away from walls and
   obstacles the robot steered round.

Resampling at both stages is systematic; the SIS kernel then draws from the pool uniformly.
The baseline switches off stages 1 (deck-wide candidates) and 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from inspectlang.errors import InferenceError
from inspectlang.inference.sis import GoalPrior


@dataclass(frozen=True)
class PriorConfig:
    """Constants of Algorithm 2. Burke 2019's prior: ``path_ahead`` and ``use_path_distance`` off
    (``InferenceConfig.as_baseline``)."""

    pool_size: int = 2048  # candidates per pool
    stride: int = 10  # steps served by one pool (1 s at 10 Hz)
    horizon: int = 150  # M: steps of path ahead that candidates come from (15 s)
    spread: float = 0.5  # m, standard deviation of a candidate around its path point
    saliency_floor: float = 0.05  # added to the [0, 1] saliency so L_a is never 0
    min_distance: float = 0.1  # m, floor of the L_b distance (a candidate on the path)
    path_ahead: bool = True  # stage 1 from the path ahead (else uniform over the deck)
    use_saliency: bool = True  # stage 2 (L_a)
    use_path_distance: bool = True  # stage 3 (L_b)
    distance_cell: float = 0.25  # m, grid of the remaining-path distance field


@dataclass(frozen=True)
class DeckGrid:
    """A raster over the deck: cell (row, col) covers x in [col, col+1) * res, y likewise."""

    width: float
    height: float
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the grid: the deck at ``resolution`` m per cell, north up."""
        return (max(1, int(np.ceil(self.height / self.resolution))),
                max(1, int(np.ceil(self.width / self.resolution))))

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of points, clipped onto the grid."""
        rows, cols = self.shape
        r = np.clip((xy[..., 1] / self.resolution).astype(np.int64), 0, rows - 1)
        c = np.clip((xy[..., 0] / self.resolution).astype(np.int64), 0, cols - 1)
        return r, c

    def centres(self) -> np.ndarray:
        """(rows, cols, 2) world positions of the cell centres."""
        rows, cols = self.shape
        ys = (np.arange(rows) + 0.5) * self.resolution
        xs = (np.arange(cols) + 0.5) * self.resolution
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)


@dataclass(frozen=True)
class Saliency:
    """Saliency maps over the deck, one per prior block: ``maps[b]`` on ``grid``, in [0, 1]."""

    maps: np.ndarray  # (B, rows, cols) float32
    grid: DeckGrid

    def at(self, block: np.ndarray | int, xy: np.ndarray) -> np.ndarray:
        """Saliency of points ``xy`` (..., 2) in block(s) ``block``."""
        r, c = self.grid.cells(xy)
        b = np.minimum(np.asarray(block), len(self.maps) - 1)
        return self.maps[b, r, c]


def remaining_path_distance(xy: np.ndarray, starts: np.ndarray, grid: DeckGrid) -> np.ndarray:
    """For each start index s, the distance from every grid cell to the path ``xy[s:]``.

    Computed backwards in one pass (the remaining path only grows as s decreases), so the
    cost is one grid-wide minimum per path point rather than per (start, point) pair.
    """
    order = np.argsort(starts)[::-1]
    rows, cols = grid.shape
    out = np.empty((len(starts), rows, cols), np.float32)
    _distance_fields(np.ascontiguousarray(xy, np.float64), np.asarray(starts, np.int64)[order],
                     order.astype(np.int64), grid.resolution, out)
    return out


@njit(cache=True, fastmath=True)
def _distance_fields(xy, starts_desc, slots, resolution, out):
    rows, cols = out.shape[1], out.shape[2]
    field = np.full((rows, cols), np.inf)
    cursor = xy.shape[0]
    for b in range(starts_desc.shape[0]):
        s = starts_desc[b]
        for q in range(s, cursor):
            px, py = xy[q, 0], xy[q, 1]
            for r in range(rows):
                dy = (r + 0.5) * resolution - py
                dy2 = dy * dy
                for c in range(cols):
                    dx = (c + 0.5) * resolution - px
                    d2 = dx * dx + dy2
                    if d2 < field[r, c]:
                        field[r, c] = d2
        cursor = min(cursor, s)
        for r in range(rows):
            for c in range(cols):
                out[slots[b], r, c] = math.sqrt(field[r, c])


_CHUNK_BLOCKS = 64  # blocks prepared together: vectorised work, a few MB of draws at most


def build_prior(xy: np.ndarray, deck: tuple[float, float], config: PriorConfig,
                rng: np.random.Generator, saliency: Saliency | None = None) -> GoalPrior:
    """Candidate pools for every block of a trace ``xy`` (T, 2) on a deck (width, height).

    The random numbers are drawn block by block in the order a per-block loop draws them
    (candidates, then one offset per resampling stage), so the pools do not depend on
    ``_CHUNK_BLOCKS``; the arithmetic then runs over a chunk of blocks at once, element by
    element as the per-block loop did it, so the pools are the same to the bit.
    """
    xy = np.asarray(xy, dtype=np.float64)
    steps = len(xy)
    if steps < 2:
        raise InferenceError(f"a trace needs at least 2 steps, got {steps}")
    starts = np.arange(0, steps, config.stride)
    pools = np.empty((len(starts), config.pool_size, 2), np.float32)
    distance = distance_grid = None
    if config.use_path_distance:
        distance_grid = DeckGrid(*deck, config.distance_cell)
        distance = remaining_path_distance(xy, starts, distance_grid)
    with_saliency = config.use_saliency and saliency is not None
    stages = int(with_saliency) + int(distance is not None)
    for lo in range(0, len(starts), _CHUNK_BLOCKS):
        blocks = np.arange(lo, min(lo + _CHUNK_BLOCKS, len(starts)))
        cand, offsets = _candidates(xy, starts[blocks], deck, config, rng, stages)
        if with_saliency:
            seen = _at_cells(saliency.maps, saliency.grid, blocks, cand)  # Saliency.at
            cand = _resample(cand, seen + config.saliency_floor, offsets[:, 0])
        if distance is not None:
            near = np.maximum(_at_cells(distance, distance_grid, blocks, cand), config.min_distance)
            cand = _resample(cand, 1.0 / near, offsets[:, -1])
        pools[blocks] = cand
    return GoalPrior(pools, stride=config.stride)


def _candidates(xy, starts, deck, config: PriorConfig, rng, stages: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(blocks, n, 2) stage-1 candidates of the blocks starting at ``starts``, and each
    block's resampling offsets (blocks, stages), drawn in per-block order."""
    n = config.pool_size
    deck = np.asarray(deck, dtype=np.float64)
    offsets = np.empty((len(starts), stages))
    if not config.path_ahead:
        uniform = np.empty((len(starts), n, 2))
        for i in range(len(starts)):
            uniform[i] = rng.random((n, 2))
            offsets[i] = [rng.random() for _ in range(stages)]
        return uniform * deck, offsets
    picks = np.empty((len(starts), n), np.int64)
    noise = np.empty((len(starts), n, 2))
    for i, t in enumerate(starts):
        ahead = min(len(xy), t + config.horizon + 1) - t  # path points x(t) .. x(t + M)
        picks[i] = t + rng.integers(0, ahead, n)
        noise[i] = rng.standard_normal((n, 2))
        offsets[i] = [rng.random() for _ in range(stages)]
    return _around_path(xy, picks, noise, config.spread, deck), offsets


@njit(cache=True)
def _around_path(xy, picks, noise, spread, deck):
    """``np.clip(xy[picks] + spread * noise, 0, deck)`` in one pass, the same operations."""
    out = np.empty(noise.shape)
    for b in range(picks.shape[0]):
        for i in range(picks.shape[1]):
            for d in range(2):
                out[b, i, d] = min(max(xy[picks[b, i], d] + spread * noise[b, i, d], 0.0), deck[d])
    return out


def _at_cells(values, grid: DeckGrid, blocks, cand) -> np.ndarray:
    """``values[block, row, col]`` (blocks past the last read the last) at the cells of
    candidates (blocks, n, 2): ``Saliency.at`` and ``DeckGrid.cells`` in one pass."""
    values = np.asarray(values)
    rows, cols = grid.shape
    last = np.minimum(blocks, len(values) - 1)
    return _gather_cells(values, last, cand, float(grid.resolution), rows, cols)


@njit(cache=True)
def _gather_cells(values, blocks, cand, resolution, rows, cols):
    out = np.empty(cand.shape[:2], values.dtype)
    for b in range(cand.shape[0]):
        for i in range(cand.shape[1]):
            # int() truncates like DeckGrid.cells' astype(int64); then the same clipping
            r = min(max(int(cand[b, i, 1] / resolution), 0), rows - 1)
            c = min(max(int(cand[b, i, 0] / resolution), 0), cols - 1)
            out[b, i] = values[blocks[b], r, c]
    return out


def _resample(cand: np.ndarray, likelihood: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Each block's candidates (blocks, n, 2) resampled systematically by its likelihood
    (blocks, n), with its own offset: ``sis.systematic_resample`` row by row."""
    weights = np.asarray(likelihood, dtype=np.float64)
    totals = weights.sum(axis=1)  # per row: numpy's pairwise sum, as of each row alone
    if not (np.all(np.isfinite(totals)) and np.all(totals > 0) and weights.min() >= 0):
        raise InferenceError("resampling weights must be a non-empty vector of finite values >= 0")
    return _systematic_rows(cand, weights, totals, offsets)


@njit(cache=True)
def _systematic_rows(cand, weights, totals, offsets):
    """``sis._systematic_indices`` on ``weights[b] / totals[b]`` for every row b, the same
    arithmetic in the same order, gathering the picked candidates as it goes."""
    blocks, n = weights.shape
    out = np.empty_like(cand)
    for b in range(blocks):
        j = 0
        cumulative = weights[b, 0] / totals[b]
        for i in range(n):
            target = (offsets[b] + i) / n
            while target >= cumulative and j < n - 1:
                j += 1
                cumulative += weights[b, j] / totals[b]
            out[b, i, 0] = cand[b, j, 0]
            out[b, i, 1] = cand[b, j, 1]
    return out
