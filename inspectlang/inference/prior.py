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
from inspectlang.inference.sis import GoalPrior, systematic_resample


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


def build_prior(xy: np.ndarray, deck: tuple[float, float], config: PriorConfig,
                rng: np.random.Generator, saliency: Saliency | None = None) -> GoalPrior:
    """Candidate pools for every block of a trace ``xy`` (T, 2) on a deck (width, height)."""
    xy = np.asarray(xy, dtype=np.float64)
    steps = len(xy)
    if steps < 2:
        raise InferenceError(f"a trace needs at least 2 steps, got {steps}")
    width, height = deck
    starts = np.arange(0, steps, config.stride)
    n = config.pool_size
    pools = np.empty((len(starts), n, 2), np.float32)
    distance = None
    if config.use_path_distance:
        distance_grid = DeckGrid(width, height, config.distance_cell)
        distance = remaining_path_distance(xy, starts, distance_grid)
    for b, t in enumerate(starts):
        cand = _candidates(xy, int(t), (width, height), config, rng)
        if config.use_saliency and saliency is not None:
            cand = _resample(cand, saliency.at(b, cand) + config.saliency_floor, rng)
        if distance is not None:
            r, c = distance_grid.cells(cand)
            cand = _resample(cand, 1.0 / np.maximum(distance[b, r, c], config.min_distance), rng)
        pools[b] = cand
    return GoalPrior(pools, stride=config.stride)


def _candidates(xy, t, deck, config: PriorConfig, rng) -> np.ndarray:
    n = config.pool_size
    if not config.path_ahead:
        return rng.random((n, 2)) * np.asarray(deck, dtype=np.float64)
    ahead = xy[t:min(len(xy), t + config.horizon + 1)]
    picks = ahead[rng.integers(0, len(ahead), n)]
    cand = picks + config.spread * rng.standard_normal((n, 2))
    return np.clip(cand, 0.0, np.asarray(deck, dtype=np.float64))


def _resample(cand: np.ndarray, likelihood: np.ndarray, rng) -> np.ndarray:
    return cand[systematic_resample(likelihood, float(rng.random()))]
