"""Sequential importance sampling over switching proportional controllers (paper, Algorithm 1).

Each particle is a controller ``u = K_p (x_d - x)`` over the planar position: a goal
``x_d`` (2-D, metres) and a scalar gain ``K_p`` (1/s). Per step a particle keeps its
controller with probability ``p`` (Gaussian jitter, variances ``Q_x`` and ``Q_kp``) or
draws a fresh goal from the attribution prior and a fresh gain from a log-uniform prior;
it is weighted by ``N(u; K_p (x_d - x), R)`` on the observed world-frame velocity, and
the set is resampled systematically. The effective particle size ``N_eff = 1 / sum w^2``
(normalised weights, before resampling) is recorded per step with the MAP particle.

The per-step work is one fused numba kernel over float32 particle arrays. Randomness
comes only from an explicit ``numpy.random.Generator``, drawn in blocks before the kernel
runs: uniforms for the keep/switch decision (its residual also picks the prior candidate,
which is exact: given ``r >= p``, ``(r - p) / (1 - p)`` is uniform and independent of the
decision), uniforms for fresh gains and for resampling, and ``uint16`` indices into a
table of 65,536 standard normals drawn from the same generator (jitter noise at a fraction
of the cost of drawing normals one by one; a table that size matches N(0, 1) to ~0.4 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from inspectlang.errors import InferenceError

NORMAL_TABLE_SIZE = 65536  # uint16 indices address it exactly
_BLOCK_STEPS = 64  # steps of pre-drawn noise per block: bounds memory at large N


@dataclass(frozen=True)
class SISConfig:
    """Constants of the sampler; the defaults are the paper's (variances, m^2 and 1/s^2)."""

    n_particles: int = 2000
    q_x: float = 0.01  # goal jitter variance per step
    q_kp: float = 0.01  # gain jitter variance per step
    r: float = 0.01  # velocity likelihood variance
    p_keep: float = 0.5  # probability a particle keeps its controller
    kp_min: float = 0.05  # log-uniform prior of fresh gains, and the floor jitter may not cross
    kp_max: float = 2.0

    def validate(self) -> None:
        """Raise InferenceError for settings SIS cannot run with (too few particles, negative noise)."""
        if self.n_particles < 2:
            raise InferenceError(f"n_particles must be at least 2, got {self.n_particles}")
        for name in ("q_x", "q_kp"):
            if getattr(self, name) < 0:
                raise InferenceError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.r <= 0:
            raise InferenceError(f"r (the velocity noise variance) must be > 0, got {self.r}")
        if not 0.0 <= self.p_keep < 1.0:
            raise InferenceError(f"p_keep must lie in [0, 1), got {self.p_keep}")
        if not 0 < self.kp_min < self.kp_max:
            raise InferenceError(f"need 0 < kp_min < kp_max, got {self.kp_min}, {self.kp_max}")


@dataclass(frozen=True)
class GoalPrior:
    """Candidate goals the sampler draws fresh goals from.

    ``pools[b]`` (P candidates, x and y) serves steps ``b * stride`` to ``(b + 1) * stride - 1``;
    the last pool serves any step past the end. Candidates are drawn uniformly from a pool, so
    a pool resampled by a likelihood (Algorithm 2) encodes that likelihood by repetition.
    """

    pools: np.ndarray  # (B, P, 2) float32
    stride: int

    def __post_init__(self):
        pools = np.ascontiguousarray(self.pools, dtype=np.float32)
        if pools.ndim != 3 or pools.shape[2] != 2 or pools.shape[0] < 1 or pools.shape[1] < 1:
            raise InferenceError(f"prior pools must have shape (B, P, 2), got {pools.shape}")
        if not np.all(np.isfinite(pools)):
            raise InferenceError("prior pools contain NaN or infinite candidates")
        if self.stride < 1:
            raise InferenceError(f"prior stride must be >= 1, got {self.stride}")
        object.__setattr__(self, "pools", pools)

    @classmethod
    def uniform(cls, low, high, steps: int, rng: np.random.Generator, *, size: int = 4096,
                stride: int = 10) -> "GoalPrior":
        """Goals uniform over the box ``low``..``high``, a fresh pool every ``stride`` steps."""
        low = np.asarray(low, dtype=np.float32)
        high = np.asarray(high, dtype=np.float32)
        blocks = max(1, -(-steps // stride))
        pools = low + (high - low) * rng.random((blocks, size, 2), dtype=np.float32)
        return cls(pools, stride=stride)


@dataclass(frozen=True)
class SISResult:
    """Per-step output of one SIS run (T steps)."""

    neff: np.ndarray  # (T,) effective particle size, in [1, N]
    map_goal: np.ndarray  # (T, 2) goal of the highest-weight particle
    map_kp: np.ndarray  # (T,) its gain
    mean_goal: np.ndarray  # (T, 2) posterior mean goal
    mean_kp: np.ndarray  # (T,) posterior mean gain
    log_evidence: np.ndarray  # (T,) log of the mean unnormalised likelihood (fit quality)
    n_particles: int


def check_trace(xy: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate positions and velocities (T, 2) and return contiguous float32 copies."""
    xy = np.asarray(xy, dtype=np.float64)
    vel = np.asarray(vel, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or vel.shape != xy.shape:
        raise InferenceError(
            f"positions and velocities must both have shape (T, 2), got {xy.shape} and {vel.shape}"
        )
    if len(xy) < 2:
        raise InferenceError(f"a trace needs at least 2 steps, got {len(xy)}")
    for name, arr in (("positions", xy), ("velocities", vel)):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        if bad.size:
            raise InferenceError(
                f"{name} hold NaN or infinite values at {bad.size} steps (first at step {bad[0]})",
                hint="re-record the demonstration or cut the broken steps out",
            )
    return np.ascontiguousarray(xy, np.float32), np.ascontiguousarray(vel, np.float32)


def run_sis(xy, vel, prior: GoalPrior, config: SISConfig, rng: np.random.Generator) -> SISResult:
    """Run the sampler over a trace of positions ``xy`` and velocities ``vel`` (both (T, 2))."""
    config.validate()
    xy, vel = check_trace(xy, vel)
    n, steps = config.n_particles, len(xy)
    jitter_table = rng.standard_normal((NORMAL_TABLE_SIZE, 3), dtype=np.float32)
    gain_table = np.exp(rng.uniform(math.log(config.kp_min), math.log(config.kp_max),
                                    NORMAL_TABLE_SIZE)).astype(np.float32)
    goal = np.zeros((n, 2), np.float32)
    gain = np.zeros(n, np.float32)
    out = _Outputs(steps)
    scratch = (np.empty((n, 2), np.float32), np.empty(n, np.float32), np.empty(n, np.float32))
    consts = np.array([config.p_keep, math.sqrt(config.q_x), math.sqrt(config.q_kp),
                       0.5 / config.r, config.kp_min], dtype=np.float64)
    block = max(1, min(_BLOCK_STEPS, 4_000_000 // n))
    for t0 in range(0, steps, block):
        rows = min(steps, t0 + block) - t0
        choice = rng.random((rows, n), dtype=np.float32)
        draw = rng.integers(0, NORMAL_TABLE_SIZE, (rows, n), dtype=np.uint16)
        resample = rng.random(rows, dtype=np.float32)
        _sis_block(t0, xy, vel, goal, gain, prior.pools, prior.stride, choice, draw, resample,
                   jitter_table, gain_table, consts, *scratch, *out.arrays())
    return out.result(n)


class _Outputs:
    """Per-step arrays the kernel fills."""

    def __init__(self, steps: int):
        self.neff = np.empty(steps, np.float64)
        self.map_goal = np.empty((steps, 2), np.float32)
        self.map_kp = np.empty(steps, np.float32)
        self.mean_goal = np.empty((steps, 2), np.float64)
        self.mean_kp = np.empty(steps, np.float64)
        self.log_evidence = np.empty(steps, np.float64)

    def arrays(self):
        return (self.neff, self.map_goal, self.map_kp, self.mean_goal, self.mean_kp,
                self.log_evidence)

    def result(self, n: int) -> SISResult:
        return SISResult(self.neff, self.map_goal, self.map_kp, self.mean_goal.astype(np.float32),
                         self.mean_kp.astype(np.float32), self.log_evidence, n)


@njit(cache=True, fastmath=True)
def _sis_block(t0, xy, vel, goal, gain, pools, stride, choice, draw, resample, jitter_table,
               gain_table, consts, new_goal, new_gain, weight, neff, map_goal, map_kp, mean_goal,
               mean_kp, log_evidence):
    """Advance the particle set over ``choice.shape[0]`` steps starting at step ``t0``."""
    p_keep = np.float32(consts[0])
    sd_x, sd_kp = np.float32(consts[1]), np.float32(consts[2])
    inv_2r, kp_floor = np.float32(consts[3]), np.float32(consts[4])
    n = goal.shape[0]
    n_pool = pools.shape[1]
    switch_scale = np.float32(n_pool / (1.0 - consts[0]))
    for row in range(choice.shape[0]):
        t = t0 + row
        pool = min(t // stride, pools.shape[0] - 1)
        x, y = xy[t, 0], xy[t, 1]
        ux, uy = vel[t, 0], vel[t, 1]
        keep_share = p_keep if t > 0 else np.float32(0.0)
        best = np.float32(-np.inf)
        best_i = 0
        for i in range(n):
            r = choice[row, i]
            j = draw[row, i]
            # Both proposals are computed and one is selected without a branch: the
            # keep/switch coin is a fair 50/50 by default, which defeats branch prediction.
            c = min(int(max(r - keep_share, np.float32(0.0)) * switch_scale), n_pool - 1)
            keep = np.float32(r < keep_share)
            fresh = np.float32(1.0) - keep
            gx = keep * (goal[i, 0] + sd_x * jitter_table[j, 0]) + fresh * pools[pool, c, 0]
            gy = keep * (goal[i, 1] + sd_x * jitter_table[j, 1]) + fresh * pools[pool, c, 1]
            k = (keep * max(gain[i] + sd_kp * jitter_table[j, 2], kp_floor)
                 + fresh * gain_table[j])
            ex = ux - k * (gx - x)
            ey = uy - k * (gy - y)
            lw = -(ex * ex + ey * ey) * inv_2r
            new_goal[i, 0] = gx
            new_goal[i, 1] = gy
            new_gain[i] = k
            weight[i] = lw
            if lw > best:
                best = lw
                best_i = i
        total = np.float32(0.0)
        squares = np.float32(0.0)
        mx = np.float32(0.0)
        my = np.float32(0.0)
        mk = np.float32(0.0)
        for i in range(n):
            w = _exp_nonpositive(weight[i] - best)
            total += w
            weight[i] = total  # the running sum: resampling reads cumulative weights
            squares += w * w
            mx += w * new_goal[i, 0]
            my += w * new_goal[i, 1]
            mk += w * new_gain[i]
        neff[t] = min(max(total * total / squares, 1.0), n)
        map_goal[t, 0] = new_goal[best_i, 0]
        map_goal[t, 1] = new_goal[best_i, 1]
        map_kp[t] = new_gain[best_i]
        mean_goal[t, 0] = mx / total
        mean_goal[t, 1] = my / total
        mean_kp[t] = mk / total
        log_evidence[t] = best + math.log(total / n)
        _systematic_into(weight, total, resample[row], new_goal, new_gain, goal, gain)


@njit(cache=True, fastmath=True, inline="always")
def _exp_nonpositive(d):
    """exp(d) for d <= 0 in float32 arithmetic alone, so the weight loop vectorises.

    exp(d) = exp(d / 64) ** 64: a degree-8 Taylor polynomial on [-1.36, 0] and six
    squarings. Relative error below 1e-5 down to d = -30 (weights under 1e-13 of the best
    are noise anyway); d is clamped at -87, where float32 underflows. libm's exp, called
    once per particle, was half the kernel's time.
    """
    s = max(d, np.float32(-87.0)) * np.float32(1.0 / 64.0)
    p = np.float32(1.0) + s * (np.float32(1.0) + s * (np.float32(1 / 2) + s * (
        np.float32(1 / 6) + s * (np.float32(1 / 24) + s * (np.float32(1 / 120) + s * (
            np.float32(1 / 720) + s * (np.float32(1 / 5040) + s * np.float32(1 / 40320))))))))
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=True)
def _systematic_into(cumulative, total, u, src_goal, src_gain, dst_goal, dst_gain):
    """Systematic resampling in O(N) from cumulative unnormalised weights summing to ``total``.

    Reading precomputed cumulative sums (rather than adding weights as it goes) keeps the
    search loop free of a floating-point dependency chain. Overwrites the last entry.
    """
    n = cumulative.shape[0]
    step = total / n
    cumulative[n - 1] = np.inf  # sentinel: the search stops at the last particle at worst
    j = 0
    for i in range(n):
        target = (u + i) * step
        while cumulative[j] <= target:
            j += 1
        dst_goal[i, 0] = src_goal[j, 0]
        dst_goal[i, 1] = src_goal[j, 1]
        dst_gain[i] = src_gain[j]


@njit(cache=True)
def _systematic_indices(weight, u):
    n = weight.shape[0]
    out = np.empty(n, np.int64)
    j = 0
    cumulative = weight[0]
    for i in range(n):
        target = (u + i) / n
        while target >= cumulative and j < n - 1:
            j += 1
            cumulative += weight[j]
        out[i] = j
    return out


def systematic_resample(weights, u: float) -> np.ndarray:
    """Ancestor indices of systematic resampling with offset ``u`` in [0, 1).

    Particle ``i`` gets ``floor(N w_i)`` or ``ceil(N w_i)`` copies, ``N w_i`` on average
    over ``u``: the scheme is unbiased with the least variance of the standard schemes.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0 or np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise InferenceError("resampling weights must be a non-empty vector of finite values >= 0")
    if not 0.0 <= u < 1.0:
        raise InferenceError(f"resampling offset must lie in [0, 1), got {u}")
    return _systematic_indices(w / w.sum(), float(u))


def effective_size(weights) -> float:
    """``1 / sum w^2`` of the normalised weights: between 1 and len(weights)."""
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    return float(1.0 / np.sum(w * w))
