"""Training pairs per transition a->b: (robot-centred crop, state) -> future displacements.

Labels come from ``segments.json`` (written by ``library build``): each segment
is the stretch of a demonstration from arriving at goal a until arriving at
goal b. For every step i of a segment the input is the 100 x 100 crop of the
top view centred on the robot and the state (x, y, cos θ, sin θ, vx, vy, ω);
the target is the robot's displacement in the world frame at i + 10, 20, ...,
50 steps. Targets past the segment's end are the position at its end: once at
b the controller hands over, so "where the robot will be" is b.

Augmentation is limited to what does not change the physics the labels
describe (see ``augment``): sensor noise on the image and on the measured
velocities, and optionally a 1 m notch of floor in a wall (``wall_cutout``), which opens
no way the robot fits through. No flips, rotations or shifts: the deck, its goals and the world
frame of the targets are not symmetric, so a flipped sample would teach a
route nobody drove.

For recordings by the scripted operator, ``counterfactual_pairs`` adds what no
demonstration shows: the same step with one obstacle of the crop removed, the
target moved by exactly the change the operator itself makes without it
(``sim.operator.operator_future``). An imitation network otherwise learns
whatever correlates with the motion, such as the obstacle being passed, which the
operator no longer steers by ("causal confusion", de Haan et al. 2019); these
pairs show it which obstacles change the way and which do not.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inspectlang.artefacts import segments as segments_file
from inspectlang.control.features import state_features
from inspectlang.control.models import HORIZONS
from inspectlang.errors import ModelError
from inspectlang.library import ORIGIN

PIXEL_NOISE = 0.02  # std of additive image noise (fraction of full scale)
VELOCITY_NOISE = 0.02  # std of additive velocity noise (m/s, rad/s)
PASSED_BEHIND = 0.5  # m: an obstacle wholly this far behind the robot (half its length) ...
PASSED_GAP = 1.5  # m: ... that the next 5 s of path keep this far from is "passed"
VALIDATION_SHARE = 0.15  # of the demonstrations, held out whole for validation
CUTOUT_PATCH = 10  # px (1 m): the robot-sized square wall_cutout paints, as occlusion does


@dataclass(frozen=True)
class Pairs:
    """Training pairs of one transition; ``demo`` says which demonstration each pair came from."""

    transition: tuple[str, str]
    crops: np.ndarray  # (N, C, H, W) float32 in [0, 1]
    states: np.ndarray  # (N, 7) float32
    targets: np.ndarray  # (N, len(horizons), 2) float32 metres, world frame
    demo: np.ndarray  # (N,) int index into ``demos``
    demos: tuple[str, ...]
    durations: tuple[float, ...]  # seconds of each segment used
    gap: np.ndarray | None = None  # (N,) m from the next 5 s of path to an obstacle (obstacle_gap)
    passed: np.ndarray | None = None  # (N, H, ceil(W/8)) packed bits: pixels of passed obstacles

    def passed_masks(self, index) -> np.ndarray:
        """(n, H, W) bool: the crop pixels of obstacles the robot has passed (``passed_obstacles``)."""
        width = self.crops.shape[-1]
        return np.unpackbits(self.passed[index], axis=-1, count=width).astype(bool)

    def __len__(self) -> int:
        return len(self.states)

    def subset(self, mask: np.ndarray) -> "Pairs":
        """The pairs where ``mask`` holds (a boolean mask or indices)."""
        return Pairs(self.transition, self.crops[mask], self.states[mask], self.targets[mask],
                     self.demo[mask], self.demos, self.durations,
                     None if self.gap is None else self.gap[mask],
                     None if self.passed is None else self.passed[mask])


def future_offsets(xy: np.ndarray, start: int, end: int,
                   horizons: tuple[int, ...] = HORIZONS) -> np.ndarray:
    """Displacements from each step of [start, end) to ``h`` steps later, clamped at end - 1."""
    steps = np.arange(start, end)
    ahead = np.minimum(steps[:, None] + np.asarray(horizons)[None, :], end - 1)
    return (xy[ahead] - xy[steps][:, None, :]).astype(np.float32)


def segment_arrays(pose: np.ndarray, velocity: np.ndarray, start: int, end: int,
                   horizons: tuple[int, ...] = HORIZONS) -> tuple[np.ndarray, np.ndarray]:
    """States (N, 7) and targets (N, H, 2) for one segment of a demonstration's arrays."""
    if not 0 <= start < end <= len(pose):
        raise ModelError(f"segment [{start}, {end}) lies outside a demonstration of "
                         f"{len(pose)} steps", hint="rebuild the library with `library build`")
    return (state_features(pose[start:end], velocity[start:end]),
            future_offsets(np.asarray(pose)[:, :2], start, end, horizons))


def obstacle_gap(xy: np.ndarray, targets: np.ndarray, obstacles) -> np.ndarray:
    """(N,) metres: how close the robot comes to an obstacle's edge between now and the last
    horizon (its position now and at each horizon, to the obstacle's true outline; inf when the
    rig has none). Small gaps mark the steps where an obstacle, not the walls, decides the way."""
    if not len(obstacles):
        return np.full(len(xy), np.inf, dtype=np.float32)
    points = np.concatenate([xy[:, None, :], xy[:, None, :] + targets], axis=1)  # (N, H+1, 2)
    gaps = np.stack([o.distance(points) for o in obstacles], axis=-1)
    return gaps.min(axis=(1, 2)).astype(np.float32)


def passed_obstacles(pose, targets: np.ndarray, obstacles, *, behind: float = PASSED_BEHIND,
                     gap: float = PASSED_GAP) -> list[list[int]]:
    """Per step, the indices of the obstacles the robot has passed: every point of the outline
    at least ``behind`` m behind the robot (along its heading), and the next 5 s of path
    (``targets``, offsets from the pose) never within ``gap`` m of it.

    The operator's path from here on is the best one around the obstacles that are left, and it
    keeps away from these ones, so without them it would be the same path: a crop with them
    erased still has the demonstrated motion as its label (``erase_passed``).
    """
    pose = np.asarray(pose, np.float64)
    xy, heading = pose[:, :2], np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)
    path = np.concatenate([xy[:, None, :], xy[:, None, :] + targets], axis=1)  # (N, H+1, 2)
    result = [[] for _ in range(len(pose))]
    for k, obstacle in enumerate(obstacles):
        ahead = _furthest_along(obstacle, xy, heading)  # (N,) m of its outline ahead of the robot
        away = obstacle.distance(path).min(axis=1) > gap
        for step in np.flatnonzero((ahead < -behind) & away):
            result[step].append(k)
    return result


def _furthest_along(obstacle, xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(N,) the largest projection of the obstacle's outline on each heading, from each point."""
    if obstacle.shape == "circle":
        centre = np.array([obstacle.x, obstacle.y])
        return ((centre - xy) * heading).sum(axis=-1) + obstacle.dims[0]
    corners = np.asarray(obstacle.footprint(), np.float64)  # (4, 2)
    return np.einsum("nkd,nd->nk", corners[None] - xy[:, None], heading).max(axis=1)


def passed_obstacle_pixels(rig, pose, targets: np.ndarray, crops: np.ndarray, size: int,
                           resolution: float = 0.1) -> np.ndarray:
    """(N, size, size) bool: the pixels of each (N, C, size, size) crop that show an obstacle
    the robot has passed (``passed_obstacles``), where painting floor over them leaves the
    plain floor an empty deck would show (an obstacle over an inspection area is kept)."""
    from inspectlang.sim.sensors import crop_corner

    masks = np.zeros((len(pose), size, size), bool)
    erasable = [not _over_area(rig, o) for o in rig.obstacles]
    for step, indices in enumerate(passed_obstacles(pose, targets, rig.obstacles)):
        left, top = crop_corner(rig.height, pose[step], size, resolution)
        for k in (k for k in indices if erasable[k]):
            obstacle = rig.obstacles[k]
            # Only the pixels round the obstacle: its enclosing circle, clipped to the crop.
            reach = obstacle.radius
            c0, c1 = (max(0, math.floor((v - left) / resolution)) for v in (obstacle.x - reach, obstacle.x + reach))
            r0, r1 = (max(0, math.floor((top - v) / resolution)) for v in (obstacle.y + reach, obstacle.y - reach))
            rows, cols = np.arange(r0, min(size, r1 + 1)), np.arange(c0, min(size, c1 + 1))
            if not len(rows) or not len(cols):
                continue
            X, Y = np.meshgrid(left + (cols + 0.5) * resolution, top - (rows + 0.5) * resolution)
            inside = obstacle.distance(np.stack([X, Y], axis=-1)) <= 0.0
            window = crops[step][None, :, rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
            masks[step, rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1] |= inside & _painted(window, obstacle.cls)[0]
    return masks


def _over_area(rig, obstacle) -> bool:
    return any(obstacle.distance(np.array([a.x, a.y])) < a.radius for a in rig.areas.values())


def erase_passed(crops, masks: np.ndarray, rng: np.random.Generator, probability: float):
    """Paint floor over the passed obstacles (``masks``, (N, H, W) bool) of a share
    ``probability`` of the crops; returns a new (N, C, H, W) tensor.

    Honest for the same reason as the wall cutout: the demonstrated motion is still what the
    operator would have done (``passed_obstacles``). It teaches the network that an obstacle
    the robot has left behind does not decide where it goes next, which is what an
    explanation of the way ahead needs to see.
    """
    import torch

    chosen = rng.random(len(crops)) < probability
    erase = torch.from_numpy(masks & chosen[:, None, None])
    return crops.masked_fill(erase[:, None], 0.0)


def augment(crops, states: np.ndarray, rng: np.random.Generator,
            pixel_noise: float = PIXEL_NOISE, velocity_noise: float = VELOCITY_NOISE,
            position_noise: float = 0.0):
    """Sensor noise only: the image, the velocity and (optionally) the position readings a real
    robot would see vary this much.

    ``crops`` is a float tensor (N, C, H, W) in [0, 1], ``states`` raw (N, 7)
    features. Poses and targets are untouched, so every augmented pair still
    describes a motion that was demonstrated: the crop is still the view from where the
    robot was, only its position reading (``position_noise`` m, x and y) is off, as a
    localiser's would be. The image noise is drawn by a torch generator seeded from
    ``rng`` (fast, and still reproducible).
    """
    import torch

    generator = torch.Generator().manual_seed(int(rng.integers(2 ** 62)))
    noise = torch.randn(crops.shape, generator=generator, dtype=crops.dtype)
    noisy_crops = (crops + noise * pixel_noise).clamp_(0.0, 1.0)
    noisy_states = np.array(states, dtype=np.float32, copy=True)
    noisy_states[:, 4:] += rng.normal(0.0, velocity_noise, (len(states), 3)).astype(np.float32)
    if position_noise > 0:
        noisy_states[:, :2] += rng.normal(0.0, position_noise, (len(states), 2)).astype(np.float32)
    return noisy_crops, noisy_states


def wall_cutout(crops, rng: np.random.Generator, probability: float, patch: int = CUTOUT_PATCH,
                count: int = 1):
    """Paint up to ``count`` ``patch`` x ``patch`` squares of floor over wall, in a share
    ``probability`` of the crops; returns a new (N, C, H, W) tensor.

    Each square lies where the crop holds wall and nothing but wall and floor (never an
    obstacle, area, marker or the robot), so every notch changes the image. Physically honest
    where other edits are not: a 1 m notch in a wall opens no way the robot fits through (the
    operator keeps 0.8 m either side), so the demonstrated motion is still the right label. It
    teaches the network that the exact outline of a wall does not decide the motion, which is
    what occlusion explanations then see (explain.md): occluding a wall with the black patch is
    exactly such a notch.
    """
    out = crops.clone()
    chosen = np.flatnonzero(rng.random(len(out)) < probability)
    _, _, height, width = out.shape
    if not len(chosen) or count < 1 or patch > min(height, width):
        return out
    # Rejection sampling, vectorised: draw several squares per crop, keep the first plain ones.
    # Uniform over the allowed places; walls fill about half a crop, so few draws suffice.
    tries = 4 * count + 8
    rows = rng.integers(0, height - patch + 1, (len(chosen), tries))
    cols = rng.integers(0, width - patch + 1, (len(chosen), tries))
    allowed = _plain_wall(crops.numpy(), chosen, rows, cols, patch)  # (n, tries)
    out_pixels = out.numpy()  # shares memory with out
    for k, i in enumerate(chosen):
        picked = dict.fromkeys(zip(rows[k][allowed[k]], cols[k][allowed[k]]))  # distinct, in order
        for r, c in list(picked)[:count]:
            out_pixels[i, :, r:r + patch, c:c + patch] = 0.0
    return out


def _plain_wall(pixels: np.ndarray, chosen, rows, cols, patch: int) -> np.ndarray:
    """(n, tries) bool: the square at (rows, cols) of crop ``chosen`` holds only wall and floor
    pixels (by the class colours the crops are rendered in) and some wall."""
    images = pixels[chosen]  # (n, C, H, W)
    wall = _painted(images, "wall")
    plain = wall | _painted(images, "floor")
    offsets = np.arange(patch)
    at = (np.arange(len(chosen))[:, None, None, None], rows[:, :, None, None] + offsets[:, None],
          cols[:, :, None, None] + offsets)  # indexes (n, tries, patch, patch)
    return plain[at].all(axis=(2, 3)) & wall[at].any(axis=(2, 3))


def _painted(images: np.ndarray, cls: str) -> np.ndarray:
    """(N, H, W) bool: the pixels of (N, C, H, W) rendered crops in ``cls``'s class colour."""
    from inspectlang.sim.sensors import CLASS_COLOURS

    colour = np.asarray(CLASS_COLOURS[cls], np.float32)[:images.shape[1], None, None]
    return (np.abs(images - colour) < 0.05).all(axis=1)


# --- assembling a transition's pairs ----------------------------------------------------


def transitions_in(segments: list[segments_file.Segment]) -> list[tuple[str, str]]:
    """The labelled transitions, in order of first appearance."""
    return list(dict.fromkeys((s.from_, s.to) for s in segments))


def build_pairs(root: str | Path, segments: list[segments_file.Segment],
                transition: tuple[str, str], crop_size: int = 100,
                horizons: tuple[int, ...] = HORIZONS, demos=None, passed: bool = False,
                counterfactuals: float = 0.0, seed: int = 0, progress: bool = False) -> Pairs:
    """Load every segment of ``transition`` with its demonstration and render the crops.

    ``demos``, when given, maps a segment's demo path to an already loaded
    Demonstration (saves reloading one file per transition). ``passed`` also finds the
    pixels of the obstacles the robot has passed (``Pairs.passed``, for ``erase_passed``).
    ``counterfactuals`` is the share of the steps with an obstacle in view of a scripted
    recording that get a second pair with one such obstacle removed (``counterfactual_pairs``;
    drawn with ``numpy.random.default_rng(seed)``).
    """
    from inspectlang.sim.demo import Demonstration
    from inspectlang.sim.sensors import crop, render_top_view

    chosen = [s for s in segments if (s.from_, s.to) == tuple(transition)]
    if not chosen:
        raise ModelError(f"no demonstration step is labelled {'->'.join(transition)}",
                         hint="record a demonstration that drives this transition")
    names = tuple(dict.fromkeys(s.demo for s in chosen))
    crops, states, targets, demo_idx, durations, gaps, masks = [], [], [], [], [], [], []
    loaded = dict(demos or {})
    rng = np.random.default_rng(seed)
    for seg in chosen:
        demo = loaded.get(seg.demo) or Demonstration.load(Path(root) / seg.demo)
        loaded[seg.demo] = demo
        if seg.end > len(demo):
            raise ModelError(f"segment {seg.from_}->{seg.to} of {seg.demo} ends at step {seg.end}, "
                             f"past the end of that demonstration ({len(demo)} steps)",
                             file=str(segments_file.path(root)),
                             hint="segments.json no longer matches its demonstrations: rebuild "
                                  "the library with `inspectlang library build`")
        s, t = segment_arrays(demo.pose, demo.velocity, seg.start, seg.end, horizons)
        view = render_top_view(demo.rig)
        crops.append(np.stack([_channels_first(crop(view, p, size=crop_size))
                               for p in demo.pose[seg.start:seg.end]]))
        states.append(s)
        targets.append(t)
        gaps.append(obstacle_gap(demo.pose[seg.start:seg.end, :2], t, demo.rig.obstacles))
        if passed:
            masks.append(np.packbits(passed_obstacle_pixels(demo.rig, demo.pose[seg.start:seg.end], t,
                                                            crops[-1], crop_size), axis=-1))
        demo_idx.append(np.full(len(s), names.index(seg.demo)))
        durations.append(float(demo.t[seg.end - 1] - demo.t[seg.start]))
        if counterfactuals > 0 and demo.operator == "scripted":
            extra = counterfactual_pairs(demo, seg.start, seg.end, t, counterfactuals, rng, crop_size,
                                         horizons, passed=passed, progress=progress)
            crops.append(extra.crops)
            states.append(extra.states)
            targets.append(extra.targets)
            gaps.append(extra.gaps)
            demo_idx.append(np.full(len(extra.states), names.index(seg.demo)))
            if passed:
                masks.append(np.packbits(extra.passed, axis=-1))
    return Pairs(tuple(transition), np.concatenate(crops), np.concatenate(states),
                 np.concatenate(targets), np.concatenate(demo_idx), names, tuple(durations),
                 np.concatenate(gaps), np.concatenate(masks) if passed else None)


@dataclass(frozen=True)
class Counterfactuals:
    """Extra pairs from ``counterfactual_pairs``: the arrays ``Pairs`` holds, and which
    obstacle each pair removes."""

    steps: np.ndarray  # (N,) the demonstration's sample each pair is made from
    crops: np.ndarray  # (N, C, H, W)
    states: np.ndarray
    targets: np.ndarray
    gaps: np.ndarray
    removed: tuple[str, ...]
    passed: np.ndarray | None  # (N, H, W) bool, when asked for


def counterfactual_pairs(demo, start: int, end: int, targets: np.ndarray, share: float,
                         rng: np.random.Generator, crop_size: int = 100,
                         horizons: tuple[int, ...] = HORIZONS, *, passed: bool = False,
                         progress: bool = False) -> Counterfactuals:
    """Pairs for a ``share`` of the steps in [start, end) with an obstacle in the crop: one of
    those obstacles (uniformly) removed from the scene and the crop, and ``targets`` (the
    recorded ones, (end - start, H, 2)) moved by the change the scripted operator's own future
    makes without it. Where it would drive the same way the target stays as recorded. Each
    pair keeps the obstacle gap of the step it is made from (so ``obstacle_weight`` weights
    it alike). Steps where the operator cannot replan (boxed in) are left out."""
    from tqdm import tqdm

    from inspectlang.errors import SimulationError
    from inspectlang.sim.operator import operator_future
    from inspectlang.sim.sensors import crop, render_top_view

    pose, velocity = np.asarray(demo.pose), np.asarray(demo.velocity)
    picks = []
    for i in range(start, end):
        ids = _obstacles_in_crop(demo.rig, pose[i], crop_size)
        if ids and rng.random() < share:
            picks.append((i, ids[int(rng.integers(len(ids)))]))
    scenes, kept, images, moved, removed = {}, [], [], [], []
    for i, ident in tqdm(picks, desc="counterfactual pairs", unit="pair", leave=False,
                         disable=not progress):
        if ident not in scenes:
            rig = dataclasses.replace(demo.rig, obstacles=tuple(o for o in demo.rig.obstacles
                                                                if o.id != ident))
            scenes[ident] = (rig, render_top_view(rig))
        rig, view = scenes[ident]
        steps = np.minimum(i + np.asarray(horizons), end - 1) - i  # clamped as the targets are
        try:
            change = operator_future(demo, i, steps, rig) - operator_future(demo, i, steps)
        except SimulationError:
            continue
        kept.append(i)
        images.append(_channels_first(crop(view, pose[i], size=crop_size)))
        moved.append(targets[i - start] + change)
        removed.append(ident)
    kept = np.asarray(kept, dtype=np.int64)
    crops = (np.stack(images) if images else
             np.zeros((0, 3, crop_size, crop_size), np.float32)).astype(np.float32)
    moved = np.asarray(moved, np.float32).reshape(len(kept), len(horizons), 2)
    # Weighted like the step it is made from: the lesson "this obstacle does not change the way"
    # matters exactly where the recorded step passes close to it.
    gaps = (obstacle_gap(pose[kept, :2], targets[kept - start], demo.rig.obstacles) if len(kept)
            else np.zeros(0, np.float32))
    masks = None
    if passed:
        masks = np.zeros((len(kept), crop_size, crop_size), bool)
        for k, (i, r) in enumerate(zip(kept, removed)):
            masks[k] = passed_obstacle_pixels(scenes[r][0], pose[i:i + 1], moved[k:k + 1],
                                              crops[k:k + 1], crop_size)[0]
    return Counterfactuals(kept, crops, state_features(pose[kept], velocity[kept]), moved, gaps,
                           tuple(removed), masks)


def _obstacles_in_crop(rig, pose, size: int, resolution: float = 0.1) -> list[str]:
    """Ids of the obstacles whose enclosing circle reaches into the crop centred on ``pose``."""
    half = size * resolution / 2
    x, y = float(pose[0]), float(pose[1])
    return [o.id for o in rig.obstacles
            if abs(o.x - x) < half + o.radius and abs(o.y - y) < half + o.radius]


def _channels_first(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image, dtype=np.float32)
    if image.ndim == 2:
        return image[None]
    return np.moveaxis(image, -1, 0) if image.shape[-1] in (1, 3) else image


def split_validation(pairs: Pairs) -> tuple[Pairs, Pairs]:
    """Hold out whole demonstrations for validation: the last ``VALIDATION_SHARE`` of them,
    at least one (with 2 to 6 demonstrations, the last one). With a single demonstration,
    hold out its last 20 % of steps instead (never a random mix of neighbouring steps, which
    would leak).

    More than one held-out demonstration matters once demonstrations differ in layout
    (``demo batch --scatter``): the best epoch is chosen on the validation loss, and one
    layout's few obstacle passages make that loss noisy enough to keep a model after its
    first epoch."""
    count = len(pairs.demos)
    if count > 1:
        held_out = min(count - 1, max(1, math.ceil(count * VALIDATION_SHARE - 1e-9)))
        held = pairs.demo >= count - held_out
    else:
        cut = int(len(pairs) * 0.8)
        held = np.arange(len(pairs)) >= cut
    if held.all() or not held.any():
        held = np.zeros(len(pairs), dtype=bool)
    return pairs.subset(~held), pairs.subset(held)


# --- labelling by goal arrival ------------------------------------------------------------------


def arrival_segments(xy: np.ndarray, goals, start: str = ORIGIN) -> list[tuple[str, str, int, int]]:
    """Label a path by arrivals at known goals: (a, b, start, end) per stretch.

    ``goals`` is a sequence of objects with ``name, x, y, radius`` (library
    goals). The robot arrives at a goal on the step it first comes within the
    goal's radius; the stretch from arriving at a (exclusive) to arriving at b
    (inclusive) is labelled a->b. What ``library build`` writes to
    segments.json for visiting goals, for libraries whose goals were declared
    by hand rather than inferred.
    """
    goals = list(goals)
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    centres = np.array([[g.x, g.y] for g in goals])
    radii = np.array([g.radius for g in goals])
    distance = np.linalg.norm(xy[:, None, :] - centres[None], axis=2)
    nearest = np.where((distance <= radii).any(axis=1), np.argmin(distance / radii, axis=1), -1)
    segments, current, first = [], start, 0
    changes = np.flatnonzero(np.diff(nearest, prepend=-2) != 0)
    for step in changes:
        if nearest[step] < 0:
            continue
        name = goals[nearest[step]].name
        if name != current:
            if step >= first:
                segments.append((current, name, first, int(step) + 1))
            current, first = name, int(step) + 1
    return segments
