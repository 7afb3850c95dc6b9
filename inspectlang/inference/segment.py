"""From per-step SIS output to symbols: N_eff peaks, MAP goals, K-means, visiting/transit, names.

* Peaks: ``scipy.signal.find_peaks`` on N_eff smoothed by a centred moving average of
  ``smooth_steps``; a peak must rise ``prominence`` x N above its surroundings and lie
  ``distance_steps`` from the next (a controller lasts at least that long).
* Goals: the posterior's goal at each peak. ``peak_goal = "map"`` takes the paper's
  highest-weight particle; the default ``"mean"`` takes the weighted mean, because at a
  peak N_eff is high by definition: hundreds of particles weigh about the same and the
  single heaviest one is a noisy pick among them (on synthetic routes it put area goals
  up to 1.2 m off and lost a visit; the mean did not).
* Clusters: K-means (scikit-learn's algorithm, ``inference.kmeans``; fixed seed, 4 restarts)
  over the goals of all demonstrations together, so one place gets one name everywhere.
  The number of clusters is chosen by the Kneedle elbow held to a goal's size (see
  ``choose_k``), then centres closer than ``merge_radius`` are merged (over-splitting one
  area is harmless, merging two areas loses the route).
* Kinds: a goal is visiting when the saliency at it (read in the saliency map of its own
  instant, normalised to [0, 1]) reaches ``visiting_threshold``; visiting and transit goals
  are then clustered separately, so a cluster's kind is that of all its goals. The
  baseline makes no split: every goal is visiting.
* Visits: a visiting goal the robot only drove past is not a visit. Each run of consecutive
  peaks with one visiting label counts as a visit only when, between the peaks either side
  of the run, the robot stood still (speed under ``still_speed``, turn rate under
  ``still_turn``) for at least ``min_dwell`` seconds at the goal: inside the rig area
  nearest the cluster (within 3 m), else within ``dwell_radius`` of the cluster's centre:
  the operator stops to inspect an area, and turns on the spot or sweeps round a corner it
  passes. A visiting cluster with no visit at all becomes transit (a corner passed on the
  way); a transit cluster near a rig area, with saliency from ``stood_threshold``, that
  the robot stood at inside the area becomes visiting (an area the network sees dimly), or
  counts for the area's visiting cluster if it has one (``inference.build._visits``). Where the recording starts, the robot
  is at its first goal: that run is a visit.
  The baseline (``min_dwell = 0``) has no such test.
* Names: the nearest rig area (visiting) or lane waypoint (transit) when the rig is known
  and it lies within ``name_radius``; otherwise ``g1, g2, ...`` in order of first visit,
  visiting goals first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inspectlang.errors import InferenceError
from inspectlang.inference.kmeans import KMeansFit, kmeans, single_threaded


@dataclass(frozen=True)
class SegmentConfig:
    """Documented constants of segmentation (docs/method.md)."""

    smooth_steps: int = 5  # moving average of N_eff before peak finding (0.5 s)
    prominence: float = 0.05  # share of N a peak must rise above its surroundings
    distance_steps: int = 20  # minimum steps between peaks (2 s)
    k_max: int = 16  # largest cluster count the elbow considers
    max_spread: float = 1.0  # m: RMS radius a cluster may have (the elbow's resolution)
    merge_radius: float = 1.0  # m: cluster centres closer than this are one goal
    split: bool = True  # visiting/transit split (off for the Burke 2019 baseline)
    visiting_threshold: float = 0.5  # saliency (in [0, 1]) from which a goal is visiting
    stood_threshold: float = 0.25  # ... and from which it is, where the robot stood at it
    name_radius: float = 3.0  # m: farther than this from any named place -> g1, g2, ...
    seed: int = 0  # K-means initialisation
    min_dwell: float = 0.5  # s standing still at a visiting goal that makes a visit (0: off)
    dwell_radius: float = 1.0  # m from the goal where that standing counts (an area's size)
    still_speed: float = 0.05  # m/s: slower than this is standing
    still_turn: float = 0.1  # rad/s: turning slower than this is standing
    peak_goal: str = "mean"  # "mean" (posterior mean at the peak) or "map" (heaviest particle)


@dataclass(frozen=True)
class Candidate:
    """A MAP goal at an N_eff peak of one demonstration."""

    demo: int
    step: int
    x: float
    y: float
    saliency: float


@dataclass(frozen=True)
class GoalCluster:
    """One symbol: a cluster of candidate goals with its name, kind and statistics."""

    name: str
    x: float
    y: float
    kind: str  # "visiting" | "transit"
    spread: float  # RMS distance of its candidates to the centre (m)
    support: int  # candidates in it
    saliency: float  # mean saliency of its candidates


def neff_peaks(neff: np.ndarray, n_particles: int, config: SegmentConfig) -> np.ndarray:
    """Step indices of the N_eff peaks (documented prominence and distance)."""
    from scipy.signal import find_peaks

    neff = np.asarray(neff, dtype=np.float64)
    width = max(1, config.smooth_steps)
    padded = np.pad(neff, (width // 2, width - 1 - width // 2), mode="edge")
    smooth = np.convolve(padded, np.ones(width) / width, mode="valid")
    # A floor at both ends lets a plateau that runs into the start or the end (the robot
    # already driving, or standing at its last goal) count as a peak.
    floor = smooth.min()
    framed = np.concatenate([[floor], smooth, [floor]])
    peaks, _ = find_peaks(framed, prominence=config.prominence * n_particles,
                          distance=max(1, config.distance_steps))
    return np.clip(peaks - 1, 0, len(neff) - 1)


def _kmeans_fits(points: np.ndarray, k_max: int, seed: int) -> list[KMeansFit]:
    """K-means for k = 1..k_max (single-threaded: a few dozen points, threads only cost);
    each fit is scikit-learn's ``KMeans(n_clusters=k, n_init=4, random_state=seed)``'s."""
    with single_threaded():
        return [kmeans(points, k, n_init=4, seed=seed) for k in range(1, k_max + 1)]


def choose_k(points: np.ndarray, k_max: int, seed: int = 0,
             max_spread: float = 1.0) -> tuple[int, np.ndarray]:
    """Number of clusters: the Kneedle elbow of the inertia curve, held to a goal's size.

    1. Kneedle: inertia I(k), k = 1..k_max, normalised to [0, 1] on both axes; the elbow is
       the k farthest below the chord from (1, I(1)) to (k_max, I(k_max)). Unlike the
       largest second difference (which nearly always answers 2: the first split removes
       the most inertia), it keeps going while splits pay off relative to the whole curve.
    2. Resolution: the smallest k whose clusters all have an RMS radius within
       ``max_spread`` (m, the size of a goal area). Evenly spaced places along a line give
       an inertia curve with no sharp knee, where Kneedle alone stops early.
    The answer is the larger of the two (over-splitting is undone by merging close centres).
    Returns (k, inertias).
    """
    k, fits = _choose(np.asarray(points, dtype=np.float64), k_max, seed, max_spread)
    return k, np.array([f.inertia for f in fits])


def _choose(points, k_max, seed, max_spread):
    distinct = len(np.unique(points.round(3), axis=0))
    fits = _kmeans_fits(points, max(1, min(k_max, distinct)), seed)
    inertia = np.array([f.inertia for f in fits])
    if len(fits) == 1 or inertia[0] <= 1e-6 * len(points):
        return 1, fits
    resolution = next((k for k, f in enumerate(fits, 1)
                       if _widest(points, f) <= max_spread), len(fits))
    if len(fits) == 2:
        return resolution, fits
    x = np.linspace(0.0, 1.0, len(fits))
    y = (inertia - inertia[-1]) / (inertia[0] - inertia[-1])
    knee = int(np.argmax((1.0 - x) - y)) + 1
    return max(knee, resolution), fits


def _widest(points, fit) -> float:
    """The largest RMS radius among a fit's clusters."""
    d2 = ((points - fit.centres[fit.labels]) ** 2).sum(1)
    per = np.bincount(fit.labels, d2) / np.maximum(np.bincount(fit.labels), 1)
    return float(np.sqrt(per.max()))


def cluster(points: np.ndarray, config: SegmentConfig) -> tuple[np.ndarray, np.ndarray]:
    """Labels (n,) and centres (k, 2): elbow-chosen K-means, then close centres merged."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        raise InferenceError("no candidate goals to cluster: the N_eff trace has no peaks",
                             hint="the demonstration may be too short or the robot never moved")
    k, fits = _choose(points, config.k_max, config.seed, config.max_spread)
    return _merge_close(points, fits[k - 1].labels, config.merge_radius)


def _merge_close(points, labels, radius) -> tuple[np.ndarray, np.ndarray]:
    """Merge clusters whose centres are within ``radius``, closest pair first."""
    labels = np.unique(labels, return_inverse=True)[1]
    while True:
        centres = np.array([points[labels == c].mean(0) for c in range(labels.max() + 1)])
        if len(centres) < 2:
            return labels, centres
        d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        a, b = np.unravel_index(np.argmin(d), d.shape)
        if d[a, b] >= radius:
            return labels, centres
        labels = np.where(labels == max(a, b), min(a, b), labels)
        labels = np.unique(labels, return_inverse=True)[1]


def classify(saliency: np.ndarray, config: SegmentConfig) -> np.ndarray:
    """Per candidate: True (visiting) where its saliency reaches the threshold."""
    s = np.asarray(saliency, dtype=np.float64)
    if not config.split:
        return np.ones(len(s), bool)
    return s >= config.visiting_threshold


def split_and_cluster(points: np.ndarray, saliency: np.ndarray, config: SegmentConfig
                      ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Labels, centres and kinds: visiting and transit candidates clustered separately.

    Splitting first keeps hall goals from dragging an area's centre down the hall (or
    merging two areas into one cluster); the baseline makes no split and clusters all.
    """
    visiting = classify(saliency, config)
    labels = np.zeros(len(points), np.int64)
    centres, kinds = [], []
    for kind, mask in (("visiting", visiting), ("transit", ~visiting)):
        if not mask.any():
            continue
        sub_labels, sub_centres = cluster(points[mask], config)
        labels[mask] = sub_labels + len(centres)
        centres += list(sub_centres)
        kinds += [kind] * len(sub_centres)
    return labels, np.array(centres), kinds


def name_clusters(centres: np.ndarray, kinds: list[str], first_seen: np.ndarray,
                  places: dict[str, dict[str, tuple[float, float]]] | None,
                  config: SegmentConfig) -> list[str]:
    """A name per cluster: the nearest area / waypoint, else g1, g2, ... by first visit
    (visiting goals before transit ones).

    ``places`` maps a kind to named positions: {"visiting": areas, "transit": waypoints}.
    Two clusters that would take the same place name keep it only for the nearer one;
    the other falls back to a generic name.
    """
    names: list[str | None] = [None] * len(centres)
    if places:
        claims: dict[str, tuple[float, int]] = {}
        for i, (centre, kind) in enumerate(zip(centres, kinds)):
            options = places.get(kind) or {}
            if not options:
                continue
            label, dist = min(((n, float(np.hypot(*(centre - np.asarray(p))))) for n, p in
                               options.items()), key=lambda item: item[1])
            if dist <= config.name_radius and (label not in claims or dist < claims[label][0]):
                claims[label] = (dist, i)
        for label, (_, i) in claims.items():
            names[i] = label
    taken = {n for n in names if n}
    counter = 0
    # Visiting goals first, so a program over generic names reads g1, g2, ... in route order.
    order = np.lexsort((np.asarray(first_seen), [k != "visiting" for k in kinds]))
    for i in order:
        if names[i] is None:
            counter += 1
            while f"g{counter}" in taken:
                counter += 1
            names[i] = f"g{counter}"
    return [str(n) for n in names]


def standing(t: np.ndarray, pose: np.ndarray, velocity: np.ndarray, config: SegmentConfig
             ) -> np.ndarray:
    """Per step: whether the robot stands still (neither drives nor turns on the spot)."""
    t = np.asarray(t, np.float64)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    heading = np.unwrap(np.asarray(pose[:, 2], np.float64))
    turn = np.abs(np.gradient(heading, t)) if len(t) > 1 else np.zeros(len(t))
    return (speed < config.still_speed) & (turn < config.still_turn)


def label_runs(labels) -> list[tuple[int, int]]:
    """(first, last) indices of each run of equal consecutive labels."""
    runs, start = [], 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            runs.append((start, i - 1))
            start = i
    return runs


def visited_runs(peaks: np.ndarray, labels, places: dict, t: np.ndarray, xy: np.ndarray,
                 still: np.ndarray, config: SegmentConfig) -> list[bool]:
    """Per run of ``label_runs(labels)`` whose label is in ``places`` (the visiting goals):
    whether the robot stood at that goal for ``min_dwell`` s between the peaks either side
    of the run. ``places`` maps a label to ``(x, y)`` (standing counts within
    ``dwell_radius``) or ``(x, y, radius)`` (an area of the rig: standing counts inside it).
    Runs of other labels answer False; with ``min_dwell`` 0 every visiting run is a visit."""
    out = []
    dt = np.diff(t, append=2 * t[-1] - t[-2]) if len(t) > 1 else np.zeros(len(t))  # per step
    for first, last in label_runs(labels):
        place = places.get(labels[first])
        if place is None:
            out.append(False)
            continue
        if config.min_dwell <= 0:
            out.append(True)
            continue
        radius = float(place[2]) if len(place) > 2 else config.dwell_radius
        distance = np.hypot(xy[:, 0] - place[0], xy[:, 1] - place[1])
        lo, hi = _visit_window(peaks, first, last, distance, 2.0 * radius)
        near = distance[lo:hi] <= radius
        starts_there = lo == 0 and distance[0] <= radius  # the start is a visit
        out.append(starts_there or
                   float(dt[lo:hi][near & still[lo:hi]].sum()) >= config.min_dwell - 1e-9)
    return out


def _visit_window(peaks, first: int, last: int, distance: np.ndarray, leave: float
                  ) -> tuple[int, int]:
    """Steps [lo, hi) where a run of peaks may have stood at its goal: from the peak before
    the run to the peak after it, stretched on either side while the robot is still within
    ``leave`` of the goal (N_eff peaks while it approaches, so the stop often comes after the
    run's own peaks)."""
    lo = int(peaks[first - 1]) + 1 if first > 0 else 0
    hi = int(peaks[last + 1]) if last + 1 < len(peaks) else len(distance)
    away = np.flatnonzero(distance[hi:] > leave)
    hi = hi + int(away[0]) if away.size else len(distance)
    away = np.flatnonzero(distance[:lo] > leave)
    lo = int(away[-1]) + 1 if away.size else 0
    return lo, hi


def collapse(labels) -> list[str]:
    """The sequence with consecutive repeats removed."""
    out: list[str] = []
    for label in labels:
        if not out or out[-1] != label:
            out.append(label)
    return out


def summarise(points: np.ndarray, labels: np.ndarray, centres: np.ndarray,
              saliency: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cluster: spread (RMS radius), support (count), mean saliency."""
    k = len(centres)
    spread = np.array([np.sqrt(((points[labels == c] - centres[c]) ** 2).sum(1).mean())
                       for c in range(k)])
    support = np.bincount(labels, minlength=k)
    mean_saliency = np.array([saliency[labels == c].mean() for c in range(k)])
    return spread, support, mean_saliency
