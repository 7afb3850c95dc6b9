"""Why the robot moved as it did: occlusion sensitivity, salient objects and counterfactual
scenes (docs/explain.md).

A behaviour model predicts where the robot will be 1 … 5 s ahead from the
100 × 100 crop of the top view centred on it and its velocities. To explain one
prediction:

* **occlusion sensitivity** — a black patch the robot's size (in crop pixels)
  slides over the crop with a stride of half its size; at every placement the
  Euclidean change of the predicted positions (all horizons together, metres) is
  recorded, spread over the pixels the patch covered (mean over the placements
  covering a pixel) and normalised so the largest change is 1. Occluded crops go
  through the network in batches, one forward pass per batch; a placement over
  nothing but black floor changes nothing, so it gets 0 without a pass. The robot's own
  drawing is never painted over: it is where the robot is, not a cause.
* **salient objects** — the obstacles (and inspection areas) in the crop whose
  footprint reaches a heat of at least ``threshold`` (0.8, the paper's value);
  of those, the explanation keeps the ones the on-board camera sees.
* **counterfactuals** — remove, add or move objects on a copy of the rig,
  render the crop again and compare the two predictions horizon by horizon.

``explain`` and ``counterfactual`` take a model, a rig and the robot's state and
return frozen values; ``load_moment`` reads that state from a demonstration or
an interpreter trace; ``explain_moment`` puts the pieces together for the CLI.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from inspectlang.errors import ExplainError

DEFAULT_THRESHOLD = 0.8  # the paper's binary decision on the normalised heat
DEFAULT_BATCH = 512  # occluded crops per forward pass (the default grid of 361 fits in one)
DEFAULT_RESOLUTION = 0.1  # m per crop pixel when the model does not say
CONTROL_DT = 0.1  # s per step: horizons are counted in control steps
CAMERA = {"fov_deg": 90.0, "range_m": 8.0}
# Below this change (metres) a prediction has not moved: float round-off, not sensitivity.
# Without it a model blind to the image would have its round-off normalised to heat 1.
MIN_CHANGE = 1e-4


# ----- occlusion sensitivity ------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HeatMap:
    """Occlusion sensitivity of one prediction.

    ``heat`` (H, W) in [0, 1] per crop pixel; ``change`` (rows, cols) the raw change
    of the predicted positions in metres for the patch placed with its top-left
    corner at (``rows[i]``, ``cols[j]``); ``peak`` the largest change (heat 1; 0 when
    the model ignores the image). ``passes`` counts the forward passes it took.
    """

    heat: np.ndarray
    change: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    patch: tuple[int, int]
    stride: tuple[int, int]
    peak: float
    passes: int


def robot_patch(resolution: float = DEFAULT_RESOLUTION) -> tuple[tuple[int, int], tuple[int, int]]:
    """The patch (rows, cols) the robot's size in crop pixels, and its stride (half of it).

    The crop keeps north up while the robot turns, so the patch is a square of the
    robot's length (its larger side) rather than a box tied to one heading.
    """
    from inspectlang.sim.rig import ROBOT_LENGTH

    side = max(1, int(round(ROBOT_LENGTH / resolution)))
    step = max(1, side // 2)
    return (side, side), (step, step)


def _starts(size: int, patch: int, stride: int) -> np.ndarray:
    """Top-left offsets along one axis; a last placement flush with the edge covers the rest."""
    starts = list(range(0, max(size - patch, 0) + 1, stride))
    if starts[-1] + patch < size:
        starts.append(size - patch)
    return np.asarray(starts)


def _cover(starts: np.ndarray, patch: int, size: int) -> np.ndarray:
    """(placements, size) bool: which pixels each placement covers along one axis."""
    idx = np.arange(size)
    return (idx[None, :] >= starts[:, None]) & (idx[None, :] < starts[:, None] + patch)


def model_input(model, crops: np.ndarray) -> np.ndarray:
    """Rendered (N, H, W, 3) crops in the channel layout the model was trained on."""
    crops = np.asarray(crops, dtype=np.float32)
    if model.spec.channels == 1 and crops.ndim == 4 and crops.shape[-1] == 3:
        return crops.mean(axis=-1)
    return crops


def occlusion_heat(model, crop: np.ndarray, state: np.ndarray, *, patch: tuple[int, int] | None = None,
                   stride: tuple[int, int] | None = None, keep: np.ndarray | None = None,
                   batch_size: int = DEFAULT_BATCH, resolution: float = DEFAULT_RESOLUTION,
                   incremental: bool = True, skip_blank: bool = True) -> HeatMap:
    """Occlusion heat map of ``model``'s prediction for one (H, W, C) crop and (7,) state.

    ``keep`` (H, W) bool marks pixels the patch never paints (the robot's own body).
    ``batch_size`` occluded crops share one forward pass; 1 gives one pass per patch.
    ``incremental`` reuses the unoccluded first convolution (see ``_Occluder``); the
    result is the same as running every occluded crop through the whole network.
    ``skip_blank`` gives placements that would paint only black floor (or kept pixels) their
    exact change, 0, without running them; False runs every placement.
    """
    import torch

    crop = np.asarray(crop, dtype=np.float32)
    size_r, size_c = crop.shape[:2]
    default_patch, default_stride = robot_patch(resolution)
    patch, stride = tuple(patch or default_patch), tuple(stride or default_stride)
    if min(patch) < 1 or min(stride) < 1 or patch[0] > size_r or patch[1] > size_c:
        raise ExplainError(f"patch {patch} with stride {stride} does not fit a {size_r}x{size_c} crop",
                           hint="use a patch no larger than the crop and a stride of at least 1")
    rows, cols = _starts(size_r, patch[0], stride[0]), _starts(size_c, patch[1], stride[1])
    placements = np.stack(np.meshgrid(rows, cols, indexing="ij"), -1).reshape(-1, 2)
    keep = np.zeros((size_r, size_c), bool) if keep is None else np.asarray(keep, bool)
    # A patch over nothing but black floor (and the robot, never painted) leaves the crop as it
    # is: its change is exactly 0 and it needs no forward pass.
    active = (np.flatnonzero(_paints_something(crop, keep, placements, patch)) if skip_blank
              else np.arange(len(placements)))
    change = np.zeros(len(placements))
    batch_size = max(1, int(batch_size))
    with torch.inference_mode():
        occluder = _Occluder(model, crop, np.asarray(state, np.float32), patch, keep, incremental)
        base = occluder.base()
        for first in range(0, len(active), batch_size):
            chunk = active[first:first + batch_size]
            change[chunk] = occluder.change(placements[chunk], base)
    change = change.reshape(len(rows), len(cols))
    heat = _pixel_heat(change, _cover(rows, patch[0], size_r), _cover(cols, patch[1], size_c))
    return HeatMap(heat, change, rows, cols, patch, stride, float(change.max(initial=0.0)),
                   1 + -(-len(active) // batch_size))


def _paints_something(crop: np.ndarray, keep: np.ndarray, placements: np.ndarray,
                      patch: tuple[int, int]) -> np.ndarray:
    """(placements,) bool: the patch at each placement covers a pixel that is not black and
    not kept (a summed-area table of the paintable pixels)."""
    paintable = (np.abs(crop).reshape(*crop.shape[:2], -1).max(axis=-1) > 0) & ~keep
    table = np.pad(paintable.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    r, c = placements[:, 0], placements[:, 1]
    pr, pc = patch
    return (table[r + pr, c + pc] - table[r, c + pc] - table[r + pr, c] + table[r, c]) > 0


class _Occluder:
    """Runs occluded copies of one crop through a behaviour network, a batch at a time.

    The first layer of the behaviour CNN is a convolution, which is linear: the
    response to an occluded crop is the response to the whole crop minus the
    response to the occluded pixels alone, and that difference is nonzero only
    near the patch. With ``incremental`` the first convolution runs once on the
    whole crop and once per placement on a small window round the patch; the
    rest of the network runs on the full batch as usual.
    """

    def __init__(self, model, crop, state, patch, keep, incremental: bool):
        import torch

        # Built under torch.inference_mode (see occlusion_heat): nothing here needs gradients.
        self.model, self.net, self.patch = model, model.net, patch
        self.net.eval()
        self.image = model.encode_crops(model_input(model, crop[None]))[0]  # (C, H, W)
        self.state = model.encode_states(state[None])
        # Per-pixel factor the patch applies: 0 where it paints black, 1 where the robot stays.
        self.keep = torch.from_numpy(keep.astype(np.float32))
        self.first = _first_convolution(self.net) if incremental else None
        if self.first is not None:
            self._prepare_first_layer()

    def base(self):
        return self._outputs(self._forward(self.image[None]))[0]

    def change(self, chunk: np.ndarray, base) -> np.ndarray:
        """Euclidean change of the predicted positions (metres) for each placement in ``chunk``."""
        if self.first is None:
            outputs = self._forward(self._occluded(chunk))
        else:
            outputs = self._forward_after_first(self._first_layer(chunk), len(chunk))
        predicted = self._outputs(outputs)
        return (predicted - base).flatten(1).norm(dim=1).numpy()

    def _occluded(self, chunk):
        pr, pc = self.patch
        batch = self.image.expand(len(chunk), *self.image.shape).clone()
        for k, (r, c) in enumerate(chunk):
            batch[k, :, r:r + pr, c:c + pc] *= self.keep[r:r + pr, c:c + pc]
        return batch

    def _first_layer(self, chunk):
        """The first convolution's output for every occluded crop of ``chunk``, (n, F, Ho, Wo)."""
        import torch
        import torch.nn.functional as F

        conv, (pr, pc) = self.first, self.patch
        (kr, kc), (sr, sc) = conv.kernel_size, conv.stride
        span_r, span_c = _affected(pr, kr, sr), _affected(pc, kc, sc)
        r, c = torch.from_numpy(chunk[:, 0]), torch.from_numpy(chunk[:, 1])
        o_r, o_c = -((kr - 1 - r) // sr), -((kc - 1 - c) // sc)  # first output row/col touched
        # Windows of the occluded pixels alone, one per placement, gathered in one indexing step.
        win_r = torch.arange((span_r - 1) * sr + kr)
        win_c = torch.arange((span_c - 1) * sc + kc)
        rows = (o_r * sr + self._pad)[:, None] + win_r
        cols = (o_c * sc + self._pad)[:, None] + win_c
        inside_r = (rows - self._pad >= r[:, None]) & (rows - self._pad < (r + pr)[:, None])
        inside_c = (cols - self._pad >= c[:, None]) & (cols - self._pad < (c + pc)[:, None])
        windows = self._removable[:, rows[:, :, None], cols[:, None, :]].transpose(0, 1)
        windows = windows * (inside_r[:, :, None] & inside_c[:, None, :])[:, None]
        removed = F.conv2d(windows, conv.weight, stride=conv.stride)  # (n, F, span_r, span_c)
        # Subtract each window's response where it lands (a margin absorbs the image edges).
        out_r, out_c = self._whole.shape[1:]
        margin = int(max(0, -o_r.min(), -o_c.min(), (o_r + span_r).max() - out_r,
                         (o_c + span_c).max() - out_c))
        padded = F.pad(self._whole, (margin,) * 4)
        layer = padded.expand(len(chunk), *padded.shape).clone()
        at_r = (o_r + margin)[:, None, None] + torch.arange(span_r)[None, :, None]
        at_c = (o_c + margin)[:, None, None] + torch.arange(span_c)[None, None, :]
        which = torch.arange(len(chunk))[:, None, None]
        layer.permute(0, 2, 3, 1).index_put_((which, at_r, at_c), -removed.permute(0, 2, 3, 1),
                                             accumulate=True)
        return layer[:, :, margin:margin + out_r, margin:margin + out_c]

    def _prepare_first_layer(self):
        import torch.nn.functional as F

        conv = self.first
        self._whole = conv(self.image[None])[0]  # (F, Ho, Wo), bias included once
        self._pad = max(conv.kernel_size) + max(conv.stride)
        extra = self._pad + 2 * max(self.patch) + max(conv.kernel_size)
        self._removable = F.pad(self.image * (1.0 - self.keep), (self._pad, extra, self._pad, extra))

    def _forward(self, crops):
        return self.net(crops, self.state.expand(len(crops), -1))

    def _forward_after_first(self, layer, n: int):
        import torch

        features = self.net.features[1:](layer)
        return self.net.head(self.net.join(torch.cat([features, self.state.expand(n, -1)], dim=1)))

    def _outputs(self, raw):
        return raw.reshape(len(raw), -1, 2) * self.model.spec.target_scale


def _affected(patch: int, kernel: int, stride: int) -> int:
    """Most outputs along one axis a patch of ``patch`` pixels can touch."""
    return max((start + patch - 1) // stride - (-((kernel - 1 - start) // stride)) + 1
               for start in range(stride))


def _first_convolution(net):
    """The network's first convolution when the incremental shortcut applies to it, else None."""
    from torch import nn

    features = getattr(net, "features", None)
    first = features[0] if isinstance(features, nn.Sequential) and len(features) else None
    if (isinstance(first, nn.Conv2d) and first.padding == (0, 0) and first.dilation == (1, 1)
            and first.groups == 1 and hasattr(net, "join") and hasattr(net, "head")):
        return first
    return None


def _pixel_heat(change: np.ndarray, row_cover: np.ndarray, col_cover: np.ndarray) -> np.ndarray:
    """Mean change over the placements covering each pixel, scaled so the largest is 1."""
    r, c = row_cover.astype(np.float64), col_cover.astype(np.float64)
    total = r.T @ change @ c
    count = r.T @ np.ones_like(change) @ c
    heat = total / np.maximum(count, 1.0)
    peak = heat.max(initial=0.0)
    if change.max(initial=0.0) < MIN_CHANGE:
        return np.zeros_like(heat, dtype=np.float32)
    return np.clip(heat / peak, 0.0, 1.0).astype(np.float32)


# ----- the crop in world coordinates ----------------------------------------------------------


@dataclass(frozen=True)
class CropFrame:
    """Where a north-up crop lies on the deck: pixel (i, j) has its centre at ``centres()``."""

    left: float
    top: float
    size: int
    resolution: float

    @classmethod
    def of(cls, rig, pose, size: int, resolution: float) -> "CropFrame":
        from inspectlang.sim.sensors import crop_corner

        return cls(*crop_corner(rig.height, pose, size, resolution), size, resolution)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(left, right, bottom, top) metres, as matplotlib's imshow takes it."""
        span = self.size * self.resolution
        return (self.left, self.left + span, self.top - span, self.top)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and y of every pixel centre, each (size, size)."""
        offsets = (np.arange(self.size) + 0.5) * self.resolution
        return np.meshgrid(self.left + offsets, self.top - offsets)


def _convex_mask(polygon, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pixels whose centres lie inside a convex counter-clockwise polygon."""
    mask = np.ones(X.shape, bool)
    for (x0, y0), (x1, y1) in zip(polygon, (*polygon[1:], polygon[0])):
        mask &= (x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0) >= 0
    return mask


def robot_mask(frame: CropFrame, pose) -> np.ndarray:
    """(size, size) bool: the crop pixels the robot's body is drawn on."""
    from inspectlang.sim.rig import ROBOT_LENGTH, ROBOT_WIDTH

    X, Y = frame.centres()
    dx, dy = X - float(pose[0]), Y - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    return (np.abs(c * dx + s * dy) <= ROBOT_LENGTH / 2) & (np.abs(-s * dx + c * dy) <= ROBOT_WIDTH / 2)


# ----- salient objects ------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneObject:
    """An object in the crop: its heat (max over its footprint), where it is from the robot
    (``distance`` m to its centre, ``bearing`` rad, left positive), and whether the on-board
    camera sees it."""

    id: str
    cls: str
    x: float
    y: float
    heat: float
    distance: float
    bearing: float
    seen: bool
    pixels: int  # footprint pixels inside the crop

    def to_json(self) -> dict:
        return {"id": self.id, "class": self.cls, "heat": round(self.heat, 4),
                "distance": round(self.distance, 3), "bearing": round(self.bearing, 4),
                "bearing_deg": round(math.degrees(self.bearing), 1), "seen": self.seen,
                "x": round(self.x, 3), "y": round(self.y, 3)}


def _footprints(rig, X: np.ndarray, Y: np.ndarray, areas: bool):
    """(id, class, x, y, mask) of every obstacle (and area) with a pixel in the crop."""
    for obstacle in rig.obstacles:
        if obstacle.shape == "circle":
            mask = (X - obstacle.x) ** 2 + (Y - obstacle.y) ** 2 <= obstacle.dims[0] ** 2
        else:
            mask = _convex_mask(obstacle.footprint(), X, Y)
        yield obstacle.id, obstacle.cls, obstacle.x, obstacle.y, mask
    if areas:
        for area in rig.areas.values():
            mask = (X - area.x) ** 2 + (Y - area.y) ** 2 <= area.radius ** 2
            yield f"area-{area.name}", "area", area.x, area.y, mask


def detect_objects(rig, pose, heat: np.ndarray, frame: CropFrame, seen_ids, *,
                   areas: bool = True) -> tuple[SceneObject, ...]:
    """Every object with part of its footprint in the crop, hottest first."""
    X, Y = frame.centres()
    x, y, theta = (float(v) for v in pose[:3])
    found = []
    for ident, cls, ox, oy, mask in _footprints(rig, X, Y, areas):
        pixels = int(mask.sum())
        if pixels == 0:
            continue
        bearing = math.remainder(math.atan2(oy - y, ox - x) - theta, math.tau)
        found.append(SceneObject(ident, cls, float(ox), float(oy), float(heat[mask].max()),
                                 math.hypot(ox - x, oy - y), bearing, ident in seen_ids, pixels))
    return tuple(sorted(found, key=lambda o: (-o.heat, o.distance, o.id)))


# ----- one explanation ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Explanation:
    """Why the model predicted what it did at one moment.

    ``predicted`` (len(horizons), 2) world positions; ``objects`` everything in the
    crop; ``salient`` those with heat ≥ ``threshold``; ``explained`` the salient ones
    the on-board camera sees (the answer); ``hidden`` salient but unseen.
    """

    transition: tuple[str, str] | None
    time: float | None
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    horizons: tuple[int, ...]
    predicted: np.ndarray
    crop: np.ndarray
    frame: CropFrame
    heat: HeatMap
    threshold: float
    objects: tuple[SceneObject, ...]
    seen: tuple  # sensors.Seen, everything the on-board camera sees
    rig: object = None  # the scene explained (for pictures)

    @property
    def salient(self) -> tuple[SceneObject, ...]:
        return tuple(o for o in self.objects if o.heat >= self.threshold)

    @property
    def explained(self) -> tuple[SceneObject, ...]:
        return tuple(o for o in self.salient if o.seen)

    @property
    def hidden(self) -> tuple[SceneObject, ...]:
        return tuple(o for o in self.salient if not o.seen)

    def to_json(self) -> dict:
        return {
            "time": None if self.time is None else round(self.time, 3),
            "transition": list(self.transition) if self.transition else None,
            "pose": [round(v, 4) for v in self.pose],
            "velocity": [round(v, 4) for v in self.velocity],
            "threshold": self.threshold,
            "predicted": _points_json(self.horizons, self.predicted),
            "heat": {"patch": list(self.heat.patch), "stride": list(self.heat.stride),
                     "placements": int(self.heat.change.size), "peak_change_m": round(self.heat.peak, 4),
                     "forward_passes": self.heat.passes},
            "crop_extent": [round(v, 3) for v in self.frame.extent],
            "explained": [o.to_json() for o in self.explained],
            "salient_not_seen": [o.to_json() for o in self.hidden],
            "objects": [o.to_json() for o in self.objects],
            "seen": [{"id": s.id, "class": s.cls, "distance": round(s.distance, 3),
                      "bearing": round(s.bearing, 4)} for s in self.seen],
        }


def _points_json(horizons, points) -> list[dict]:
    return [{"steps": int(h), "seconds": round(h * CONTROL_DT, 2), "x": round(float(p[0]), 3),
             "y": round(float(p[1]), 3)} for h, p in zip(horizons, points)]


def _state(pose, velocity, model=None, goal=None) -> np.ndarray:
    """The model's state row: the world-frame pose and velocity, or for a robot-centred model
    the speed, turn rate and the goal in the robot's frame (which needs ``goal``)."""
    pose = np.asarray(pose, float)[None, :3]
    velocity = np.asarray(velocity, float)[None, :3]
    if _robot_frame(model):
        from inspectlang.control.ego import ego_features

        if goal is None:
            raise ExplainError("this behaviour model is conditioned on the goal, so explaining it "
                               "needs the goal the robot was driving to",
                               hint="pass goal=(x, y), or explain a moment of a recording whose "
                                    "transition the library knows")
        return ego_features(pose, velocity, np.asarray(goal, float)[None, :2])[0]
    from inspectlang.control.dataset import state_features

    return state_features(pose, velocity)[0]


def _robot_frame(model) -> bool:
    return getattr(getattr(model, "spec", None), "frame", "world") == "robot"


def _outputs_to_world(model, pose, offsets: np.ndarray) -> np.ndarray:
    """(H, 2) model outputs -> world positions (a robot-centred model's are ahead/left)."""
    if _robot_frame(model):
        from inspectlang.control.ego import to_world

        offsets = to_world(np.asarray(offsets, float), float(pose[2]))
    return np.asarray(pose[:2], float) + offsets


def _north_up_heat(model, pose, heat: np.ndarray, frame: "CropFrame") -> np.ndarray:
    """A robot-centred model's heat (its heading-up crop) resampled onto the north-up ``frame``,
    so that objects, pictures and ground truth all read it in world coordinates."""
    X, Y = frame.centres()
    dx, dy = X - float(pose[0]), Y - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    res, half = _resolution(model), heat.shape[0] // 2
    rows = np.floor(half - (c * dx + s * dy) / res + 0.5).astype(int)
    cols = np.floor(half - (-s * dx + c * dy) / res + 0.5).astype(int)
    inside = (rows >= 0) & (rows < heat.shape[0]) & (cols >= 0) & (cols < heat.shape[1])
    out = np.zeros(X.shape)
    out[inside] = heat[rows[inside], cols[inside]]
    return out


def _resolution(model) -> float:
    return float(model.spec.crop_resolution or DEFAULT_RESOLUTION)


def render_crop(model, rig, pose) -> np.ndarray:
    """The crop the model sees at ``pose`` on ``rig`` (as the controllers and training render it):
    (H, W, 3) class colours, or (H, W, 1) occupancy in [0, 1] for a robot-centred model."""
    if _robot_frame(model):
        from inspectlang.control.ego import ego_crops

        occupancy = ego_crops(rig, [pose], model.spec.crop_size, _resolution(model))[0]
        return np.moveaxis(occupancy, 0, -1).astype(np.float32) / 255.0
    from inspectlang.sim.sensors import crop

    return crop(rig, pose, size=model.spec.crop_size, resolution=_resolution(model))


DISPLAY_SIZE = 100  # px of the north-up crop a robot-centred model's explanation is shown on


def display_frame(model, rig, pose) -> tuple[np.ndarray, "CropFrame"]:
    """The north-up crop and frame an explanation is read and drawn in."""
    from inspectlang.sim.sensors import crop

    if not _robot_frame(model):
        return (render_crop(model, rig, pose),
                CropFrame.of(rig, pose, model.spec.crop_size, _resolution(model)))
    return (crop(rig, pose, size=DISPLAY_SIZE, resolution=DEFAULT_RESOLUTION),
            CropFrame.of(rig, pose, DISPLAY_SIZE, DEFAULT_RESOLUTION))


def predict(model, rig, pose, velocity, goal=None) -> np.ndarray:
    """World positions the model predicts at each horizon, (len(horizons), 2)."""
    image = render_crop(model, rig, pose)
    offsets = model.predict(model_input(model, image[None]), _state(pose, velocity, model, goal)[None])[0]
    return _outputs_to_world(model, pose, offsets)


def explain(model, rig, pose, velocity, *, time: float | None = None,
            threshold: float = DEFAULT_THRESHOLD, patch: tuple[int, int] | None = None,
            stride: tuple[int, int] | None = None, batch_size: int = DEFAULT_BATCH,
            areas: bool = True, camera: dict | None = None, goal=None,
            transition: tuple[str, str] | None = None) -> Explanation:
    """Explain ``model``'s prediction for a robot at ``pose`` (x, y, θ) moving at ``velocity``
    (vx, vy, ω, world frame) on ``rig``; ``goal`` (x, y) for a goal-conditioned model.
    Deterministic: the model runs in eval mode. A robot-centred model is occluded in its own
    heading-up crop; its heat is then read on the north-up crop round the robot."""
    from inspectlang.sim.sensors import onboard

    _require_model(model)
    if not 0.0 <= threshold <= 1.0:
        raise ExplainError(f"threshold must lie in [0, 1], not {threshold}",
                           hint="heat is normalised; the paper uses 0.8")
    pose = tuple(float(v) for v in pose[:3])
    velocity = tuple(float(v) for v in velocity[:3])
    resolution = _resolution(model)
    image = render_crop(model, rig, pose)
    state = _state(pose, velocity, model, goal)
    ego = _robot_frame(model)
    keep = None if ego else robot_mask(CropFrame.of(rig, pose, model.spec.crop_size, resolution), pose)
    heat = occlusion_heat(model, image, state, patch=patch, stride=stride, batch_size=batch_size,
                          keep=keep, resolution=resolution, incremental=not ego)
    shown, frame = display_frame(model, rig, pose)
    if ego:
        heat = dataclasses.replace(heat, heat=_north_up_heat(model, pose, heat.heat, frame))
    seen = tuple(onboard(rig, pose, **(camera or CAMERA)))
    objects = detect_objects(rig, pose, heat.heat, frame, {s.id for s in seen}, areas=areas)
    offsets = model.predict(model_input(model, image[None]), state[None])[0]
    return Explanation(tuple(transition or model.spec.transition), time, pose, velocity,
                       tuple(model.spec.horizons), _outputs_to_world(model, pose, offsets), shown,
                       frame, heat, float(threshold), objects, seen, rig)


def _require_model(model) -> None:
    """A Library (or anything else) in the model's place is the caller's mistake, not a crash:
    the README lists ``explain`` beside ``Library``, so say how to get the model from one."""
    if hasattr(model, "spec") and hasattr(model, "predict"):
        return
    from inspectlang.library import Library

    if isinstance(model, Library):
        raise ExplainError("explain() takes a behaviour model, not a Library",
                           hint="load the model of one transition first: "
                                "from inspectlang.explain import load_model; "
                                "explain(load_model(library, ('1', '2')), rig, pose, velocity)")
    raise ExplainError(f"explain() takes a behaviour model, not {type(model).__name__}",
                       hint="load one with load_model(library, (A, B)) from inspectlang.explain "
                            "or BehaviourModel.load(PATH)")


# ----- counterfactual scenes ------------------------------------------------------------------


@dataclass(frozen=True)
class Remove:
    """Take an object out of the scene."""

    id: str

    def describe(self) -> str:
        return f"remove {self.id}"


@dataclass(frozen=True)
class Add:
    """Put a new object of a known class at (x, y), turned by ``theta`` rad."""

    cls: str
    x: float
    y: float
    theta: float = 0.0
    id: str | None = None

    def describe(self) -> str:
        return f"add {self.cls} at ({self.x:g}, {self.y:g})" + (
            f" turned {self.theta:g} rad" if self.theta else "")


@dataclass(frozen=True)
class Move:
    """Move an object to (x, y), optionally turning it to ``theta``."""

    id: str
    x: float
    y: float
    theta: float | None = None

    def describe(self) -> str:
        return f"move {self.id} to ({self.x:g}, {self.y:g})"


Edit = Union[Remove, Add, Move]
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_AT = re.compile(rf"\s*([A-Za-z0-9_.\-]+)\s*@\s*({_NUMBER})\s*,\s*({_NUMBER})\s*(?:,\s*({_NUMBER}))?\s*\Z")


def parse_edit(kind: str, text: str) -> Edit:
    """``remove ID``, ``add CLASS@X,Y[,θ]`` or ``move ID@X,Y[,θ]`` as the CLI spells them."""
    if kind == "remove":
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", text.strip()):
            raise ExplainError(f"--remove takes an object id, not {text!r}",
                               hint="e.g. --remove barrier-1 (ids are listed in explanation.json)")
        return Remove(text.strip())
    match = _AT.match(text)
    if kind not in ("add", "move") or match is None:
        what = "CLASS@X,Y[,THETA]" if kind == "add" else "ID@X,Y[,THETA]"
        raise ExplainError(f"--{kind} takes {what}, not {text!r}",
                           hint=f"e.g. --{kind} {'barrel' if kind == 'add' else 'barrel-1'}@4.5,10"
                                " (metres on the deck, angle in radians)")
    name, x, y, theta = match.groups()
    theta_value = None if theta is None else float(theta)
    if kind == "add":
        return Add(name, float(x), float(y), theta_value or 0.0)
    return Move(name, float(x), float(y), theta_value)


def apply_edits(rig, edits: Sequence[Edit]):
    """A copy of ``rig`` with the edits applied in order; the rig itself is untouched."""
    for edit in edits:
        rig = _apply(rig, edit)
    return rig


def _apply(rig, edit: Edit):
    from inspectlang.sim.rig import OBSTACLE_CLASSES, Obstacle

    if isinstance(edit, Add):
        if edit.cls not in OBSTACLE_CLASSES:
            article = "an" if edit.cls[:1].lower() in "aeiou" else "a"
            raise ExplainError(f"cannot add {article} {edit.cls!r}: no such object class",
                               hint=f"classes: {', '.join(OBSTACLE_CLASSES)}")
        _inside_deck(rig, edit.x, edit.y, edit.describe())
        ident = edit.id or rig.fresh_obstacle_id(f"added-{edit.cls}-")
        if any(o.id == ident for o in rig.obstacles):
            raise ExplainError(f"cannot add object {ident!r}: the scene already has one",
                               hint="pick another id, or use move")
        added = Obstacle.make(ident, edit.cls, edit.x, edit.y, edit.theta)
        return dataclasses.replace(rig, obstacles=rig.obstacles + (added,))
    obstacle = _existing(rig, edit.id, edit.describe())
    if isinstance(edit, Remove):
        return dataclasses.replace(rig, obstacles=tuple(o for o in rig.obstacles if o.id != edit.id))
    _inside_deck(rig, edit.x, edit.y, edit.describe())
    moved = obstacle.moved(edit.x, edit.y, edit.theta)
    return dataclasses.replace(rig, obstacles=tuple(moved if o.id == edit.id else o
                                                    for o in rig.obstacles))


def _existing(rig, ident: str, action: str):
    for obstacle in rig.obstacles:
        if obstacle.id == ident:
            return obstacle
    known = ", ".join(o.id for o in rig.obstacles) or "none"
    raise ExplainError(f"cannot {action}: the scene has no object {ident!r}",
                       hint=f"objects in rig {rig.name!r}: {known}")


def _inside_deck(rig, x: float, y: float, action: str) -> None:
    if not (0.0 <= x <= rig.width and 0.0 <= y <= rig.height and math.isfinite(x + y)):
        raise ExplainError(f"cannot {action}: ({x:g}, {y:g}) is off the {rig.width:g} m x "
                           f"{rig.height:g} m deck", hint="give deck coordinates in metres")


@dataclass(frozen=True, eq=False)
class Counterfactual:
    """The prediction in the scene as it was and in the edited copy, compared per horizon."""

    edits: tuple[Edit, ...]
    transition: tuple[str, str] | None
    time: float | None
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    horizons: tuple[int, ...]
    rig: object
    edited_rig: object
    original: np.ndarray  # (len(horizons), 2) world positions
    edited: np.ndarray
    original_crop: np.ndarray
    edited_crop: np.ndarray
    frame: CropFrame

    @property
    def divergence(self) -> np.ndarray:
        """Metres between the two predicted positions at each horizon."""
        return np.linalg.norm(self.edited - self.original, axis=1)

    @property
    def changed_pixels(self) -> int:
        """Crop pixels the edits changed (0: the model cannot see them from here)."""
        return int(np.any(self.original_crop != self.edited_crop, axis=-1).sum())

    def to_json(self) -> dict:
        return {
            "edits": [{"edit": type(e).__name__.lower(), "description": e.describe(),
                       **{k: v for k, v in dataclasses.asdict(e).items() if v is not None}}
                      for e in self.edits],
            "transition": list(self.transition) if self.transition else None,
            "time": None if self.time is None else round(self.time, 3),
            "pose": [round(v, 4) for v in self.pose],
            "original": _points_json(self.horizons, self.original),
            "edited": _points_json(self.horizons, self.edited),
            "divergence_m": [{"steps": int(h), "seconds": round(h * CONTROL_DT, 2),
                              "metres": round(float(d), 3)}
                             for h, d in zip(self.horizons, self.divergence)],
            "max_divergence_m": round(float(self.divergence.max(initial=0.0)), 3),
            "changed_crop_pixels": self.changed_pixels,
        }


def counterfactual(model, rig, pose, velocity, edits: Sequence[Edit], *,
                   time: float | None = None, goal=None,
                   transition: tuple[str, str] | None = None) -> Counterfactual:
    """What the model would predict at the same pose and velocity in the edited scene."""
    edits = tuple(edits)
    if not edits:
        raise ExplainError("a counterfactual needs at least one edit",
                           hint="use --remove ID, --add CLASS@X,Y or --move ID@X,Y")
    pose = tuple(float(v) for v in pose[:3])
    velocity = tuple(float(v) for v in velocity[:3])
    edited_rig = apply_edits(rig, edits)
    state = _state(pose, velocity, model, goal)[None]
    crops = np.stack([render_crop(model, rig, pose), render_crop(model, edited_rig, pose)])
    offsets = model.predict(model_input(model, crops), np.repeat(state, 2, 0))
    before, frame = display_frame(model, rig, pose)
    after, _ = display_frame(model, edited_rig, pose)
    return Counterfactual(edits, tuple(transition or model.spec.transition), time, pose, velocity,
                          tuple(model.spec.horizons), rig, edited_rig,
                          _outputs_to_world(model, pose, offsets[0]),
                          _outputs_to_world(model, pose, offsets[1]), before, after, frame)


# ----- moments of demonstrations and traces ---------------------------------------------------


@dataclass(frozen=True)
class Moment:
    """The robot's state at one instant of a recording, and the controller active then."""

    source: str
    kind: str  # "demonstration" or "trace"
    time: float  # s since the recording began
    index: int
    rig: object
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    transition: tuple[str, str] | None


def load_moment(path: str | Path, at: float, library=None, rig=None) -> Moment:
    """The state at ``at`` seconds of a demonstration (.npz) or an interpreter trace (.jsonl).

    ``rig`` overrides the rig (needed for a trace of a rig that is not shipped).
    The transition is the labelled segment (demonstrations, with ``library``) or
    the running controller (traces) at that time, when known.
    """
    path = Path(path)
    trace = _trace_file(path)
    if trace is not None:
        return _trace_moment(trace, at, rig)
    from inspectlang.sim.demo import Demonstration

    demo = Demonstration.load(path)
    index = _index_at(demo.t, at, path)
    scene = _as_rig(rig) if rig is not None else demo.rig
    transition = _demo_transition(path, demo, index, library)
    return Moment(str(path), "demonstration", float(demo.t[index] - demo.t[0]), index, scene,
                  tuple(map(float, demo.pose[index])), tuple(map(float, demo.velocity[index])),
                  transition)


def _as_rig(rig):
    from inspectlang.sim.rig import Rig

    return rig if isinstance(rig, Rig) else Rig.load(rig)


def _trace_file(path: Path) -> Path | None:
    """The trace's JSON Lines file when ``path`` is a trace (its .jsonl or the .npz beside it)."""
    if path.suffix == ".jsonl":
        return path
    events = path.with_suffix(".jsonl")
    if path.suffix == ".npz" and events.is_file():
        return events
    return None


def _index_at(times: np.ndarray, at: float, path: Path) -> int:
    rel = np.asarray(times, float) - float(times[0])
    if not (math.isfinite(at) and -1e-9 <= at <= rel[-1] + 0.05):
        raise ExplainError(f"--at {at:g} s is outside the recording, which lasts {rel[-1]:.1f} s",
                           file=str(path), hint=f"pick a time between 0 and {rel[-1]:.1f}")
    return int(np.argmin(np.abs(rel - at)))


def demo_segments(path: Path, demo, library) -> list[tuple[str, str, int, int]]:
    """(a, b, start, end) labels of a demonstration: the library's own (segments.json) when it
    is one of the library's demonstrations, else arrivals at the library's visiting goals."""
    labelled = _library_segments(Path(path), library)
    if labelled is not None:
        return labelled
    from inspectlang.control.dataset import arrival_segments

    goals = [g for g in library.goals.values() if g.kind == "visiting"] or list(library.goals.values())
    return arrival_segments(demo.pose, goals, start=library.start) if goals else []


def _demo_transition(path: Path, demo, index: int, library) -> tuple[str, str] | None:
    if library is None:
        return None
    labelled = demo_segments(path, demo, library)
    at_goal = library.start
    for a, b, start, end in labelled:
        if start <= index < end:
            return (a, b)
        if end <= index:
            at_goal = b
    # Past the last arrival the next goal is unknown, unless only one controller leaves this one.
    leaving = library.successors(at_goal)
    return (at_goal, leaving[0]) if len(leaving) == 1 else None


def _library_segments(path: Path, library):
    """The library's own labels for this file, when it is one of the library's demonstrations."""
    if library.root is None or not (Path(library.root) / "segments.json").is_file():
        return None
    from inspectlang.control.dataset import load_segments

    target = path.resolve()
    segments = [s for s in load_segments(library.root) if (Path(library.root) / s.demo).resolve() == target]
    return [(s.from_, s.to, s.start, s.end) for s in segments] or None


def _trace_moment(events_file: Path, at: float, rig) -> Moment:
    events = _read_events(events_file)
    arrays_file = events_file.with_suffix(".npz")
    t, pose = _trace_arrays(arrays_file)
    if len(t) < 2 or pose.shape != (len(t), 3):
        raise ExplainError("the trace's arrays are empty or malformed", file=str(arrays_file))
    if rig is None:
        started = next((e for e in events if e.get("event") == "program_started"), {})
        if not started.get("rig"):
            raise ExplainError("the trace does not name its rig", file=str(events_file),
                               hint="pass --rig NAME_OR_FILE")
        rig = _named_rig(started["rig"], events_file)
    index = _index_at(t, at, events_file)
    time = float(t[index] - t[0])
    return Moment(str(events_file), "trace", time, index, _as_rig(rig), tuple(map(float, pose[index])),
                  _finite_velocity(t, pose, index), _running_controller(events, time))


def _trace_arrays(arrays_file: Path) -> tuple[np.ndarray, np.ndarray]:
    """Times and poses from the .npz beside a trace; ExplainError when missing or damaged."""
    import zipfile
    import zlib

    hint = ("a trace is the .jsonl written by `inspectlang run --trace` with its .npz beside it; "
            "run the program again with --trace to write both afresh")
    if not arrays_file.is_file():
        raise ExplainError("the trace's arrays file is missing", file=str(arrays_file), hint=hint)
    try:
        with np.load(arrays_file, allow_pickle=False) as data:
            return np.asarray(data["t"], float), np.asarray(data["pose"], float)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        # truncated or empty files surface as any of these, depending on where they end
        raise ExplainError("trace arrays are corrupted", file=str(arrays_file), hint=hint) from None


def _named_rig(name: str, trace: Path):
    """The shipped rig a trace names; a rig loaded from a file must be passed again."""
    from inspectlang.errors import RigError

    try:
        return _as_rig(name)
    except RigError:
        raise ExplainError(f"the trace was recorded on rig {name!r}, which is not a shipped rig",
                           file=str(trace), hint="pass --rig with that rig's TOML file") from None


def _read_events(path: Path) -> list[dict]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ExplainError(f"cannot read trace ({err})", file=str(path)) from None
    events = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as err:
            raise ExplainError(f"trace line is not JSON ({err.msg})", file=str(path), line=number,
                               source_line=line, column=err.colno) from None
        if not isinstance(event, dict):
            raise ExplainError("trace line is not a JSON object", file=str(path), line=number)
        events.append(event)
    return events


def _finite_velocity(t: np.ndarray, pose: np.ndarray, index: int) -> tuple[float, float, float]:
    """World-frame (vx, vy, ω) by central differences: a trace records poses, not velocities."""
    lo, hi = max(index - 1, 0), min(index + 1, len(t) - 1)
    dt = max(t[hi] - t[lo], 1e-9)
    dtheta = math.remainder(pose[hi, 2] - pose[lo, 2], math.tau)
    return ((pose[hi, 0] - pose[lo, 0]) / dt, (pose[hi, 1] - pose[lo, 1]) / dt, dtheta / dt)


def _running_controller(events: list[dict], time: float) -> tuple[str, str] | None:
    running = None
    for event in events:
        if float(event.get("time", 0.0)) > time + 1e-9:
            break
        if event.get("event") == "controller_started":
            running = (str(event.get("from")), str(event.get("to")))
        elif event.get("event") in ("controller_ended", "fault", "finished"):
            running = None
    return running


# ----- everything at once (what the CLI calls) ------------------------------------------------


def load_model(library, transition: tuple[str, str]):
    """The behaviour model of ``transition`` in ``library``, or an ExplainError saying what has one."""
    from inspectlang.control.models import BehaviourModel

    path = library.model_path(*transition)
    if path is None:
        with_models = sorted(f"{a}-{b}" for a, b in library.controllers if library.model_path(a, b))
        raise ExplainError(f"the library has no behaviour model for {transition[0]} -> {transition[1]}",
                           hint="pick one with --transition A-B: "
                                + (", ".join(with_models) if with_models else
                                   "none has a model; train them with `inspectlang train LIB`"))
    return BehaviourModel.load(path, transition)


def goal_of(library, transition) -> tuple[float, float] | None:
    """Where the transition's destination lies, from the library (None when it has no such goal)."""
    goal = library.goals.get(transition[1]) if transition is not None else None
    return None if goal is None else (goal.x, goal.y)


def explain_moment(path: str | Path, at: float, library, *, transition: tuple[str, str] | None = None,
                   edits: Sequence[Edit] = (), rig=None, threshold: float = DEFAULT_THRESHOLD
                   ) -> tuple[Moment, Explanation, Counterfactual | None]:
    """Explain the moment ``at`` s of a recording with the library's model for its transition."""
    moment = load_moment(path, at, library, rig)
    transition = transition or moment.transition
    if transition is None:
        raise ExplainError(f"no controller is known to be running at {moment.time:.1f} s",
                           file=moment.source, hint="name one with --transition A-B")
    if edits:
        apply_edits(moment.rig, edits)  # a bad edit is reported before any work is done
    model = load_model(library, tuple(transition))
    goal = goal_of(library, transition)
    explanation = explain(model, moment.rig, moment.pose, moment.velocity, time=moment.time,
                          threshold=threshold, goal=goal, transition=tuple(transition))
    edited = (counterfactual(model, moment.rig, moment.pose, moment.velocity, edits, time=moment.time,
                             goal=goal, transition=tuple(transition)) if edits else None)
    return moment, explanation, edited


# ----- ground truth: what lies in the robot's way ---------------------------------------------

AHEAD_REACH = 3.0  # m ahead of the robot's centre that counts as "in its path"
AHEAD_CLEARANCE = 0.5  # m either side of the robot's body


def obstacles_ahead(rig, pose, *, reach: float = AHEAD_REACH, clearance: float = AHEAD_CLEARANCE,
                    visible_only: bool = True) -> tuple[str, ...]:
    """Ids of obstacles in the corridor the robot faces: up to ``reach`` m ahead, the robot's
    width plus ``clearance`` either side; with ``visible_only``, those the camera also sees
    (one behind a wall is not in the robot's path). Nearest first. Simulator truth."""
    from inspectlang.sim import geometry
    from inspectlang.sim.rig import ROBOT_WIDTH
    from inspectlang.sim.sensors import onboard

    x, y, theta = (float(v) for v in pose[:3])
    centre = (x + math.cos(theta) * reach / 2, y + math.sin(theta) * reach / 2)
    corridor = geometry.box_polygon(*centre, theta, reach, ROBOT_WIDTH + 2 * clearance)
    inside = [o for o in rig.obstacles if o.penetration(corridor) > 0]
    if visible_only and inside:
        seen = {s.id for s in onboard(rig, pose, include_areas=False, **CAMERA)}
        inside = [o for o in inside if o.id in seen]
    return tuple(o.id for o in sorted(inside, key=lambda o: (math.hypot(o.x - x, o.y - y), o.id)))


# ----- the tour's explanation stage -----------------------------------------------------------


def explain_tour_frame(library_dir: str | Path, run_folder: str | Path, rig, out: str | Path,
                       candidates: int = 30) -> dict:
    """Explain one decision of the tour's MPC run, with a counterfactual removing the most
    salient obstacle. The moment: of up to ``candidates`` moments with an obstacle in the
    robot's way, the one where the model attends to it most (else the middle of the first
    learned stage). Writes the pictures to ``out``; returns the summary the report shows."""
    from inspectlang.library import Library
    from inspectlang.plots.explain import plot_counterfactual, plot_explanation

    library = Library.load(library_dir)
    trace = Path(run_folder) / "trace_mpc.jsonl"
    scene = _as_rig(rig)
    times, fallback = _tour_moments(trace, library, scene, candidates)
    if not times and fallback is None:
        return {"text": "no learned controller ran in the tour's run, so there is nothing to explain",
                "salient": [], "figures": [], "time": None}
    moment, explanation = _most_telling(trace, times or [fallback], library, scene)
    out = Path(out)
    plot_explanation(explanation, out / "explanation.png")
    figures = [("explanation.png", "(a) occlusion heat map, (b) objects in the crop, (c) objects "
                "with heat ≥ 0.8, (d) on-board camera, (e) salient objects in view and the "
                "predicted positions.")]
    summary = {"time": round(moment.time, 1), "transition": list(explanation.transition),
               "salient": [{"id": o.id, "cls": o.cls, "heat": round(o.heat, 3),
                            "distance": round(o.distance, 2),
                            "bearing": round(math.degrees(o.bearing), 1)} for o in explanation.explained]}
    chosen = (f"the moment, of {len(times)} with an obstacle in the robot's way, where the model "
              "attended to it most" if times else "no obstacle stood in the robot's way; the "
              "middle of the first learned stage")
    text = (f"At t = {moment.time:.1f} s ({chosen}), driving {explanation.transition[0]} → "
            f"{explanation.transition[1]}, the salient objects in view were "
            + (", ".join(f"{o.id} ({o.cls}, heat {o.heat:.2f}, {o.distance:.1f} m)"
                         for o in explanation.explained) or "none") + ".")
    removable = [o for o in explanation.objects if o.cls != "area" and o.seen]
    if removable:
        target = removable[0]  # objects come hottest first
        edited = counterfactual(load_model(library, explanation.transition), moment.rig, moment.pose,
                                moment.velocity, [Remove(target.id)], time=moment.time,
                                goal=goal_of(library, explanation.transition),
                                transition=explanation.transition)
        plot_counterfactual(edited, out / "counterfactual.png")
        figures.append(("counterfactual.png", f"Counterfactual: the prediction with "
                        f"{target.id} removed from the scene."))
        summary["counterfactual"] = edited.to_json()
        text += (f" Without {target.id} the predicted position {edited.horizons[-1] * CONTROL_DT:g} s "
                 f"ahead moves by {edited.divergence[-1]:.2f} m.")
    summary.update(text=text, figures=figures)
    return summary


def _most_telling(trace: Path, times: list[float], library, rig):
    """The moment whose explanation gives an obstacle ahead the most heat."""
    best = None
    for at in times:
        moment, explanation, _ = explain_moment(trace, at, library, rig=rig)
        ahead = set(obstacles_ahead(rig, moment.pose))
        score = max((o.heat for o in explanation.objects if o.id in ahead), default=-1.0)
        if best is None or score > best[0]:
            best = (score, moment, explanation)
    return best[1], best[2]


def _tour_moments(trace: Path, library, rig, candidates: int) -> tuple[list[float], float | None]:
    """Times a learned controller runs with an obstacle ahead (evenly thinned to ``candidates``),
    and the middle of the first learned stage as a fallback."""
    events = _read_events(trace)
    t, pose = _trace_arrays(trace.with_suffix(".npz"))
    rel = t - t[0]
    learned = [(float(e["time"]), (str(e.get("from")), str(e.get("to")))) for e in events
               if e.get("event") == "controller_started"
               and library.model_path(str(e.get("from")), str(e.get("to"))) is not None]
    if not learned:
        return [], None
    ahead = []
    for index in range(0, len(rel), 5):
        pair = _running_controller(events, rel[index])
        if pair and library.model_path(*pair) is not None and obstacles_ahead(rig, pose[index]):
            ahead.append(float(rel[index]))
    if len(ahead) > candidates:
        ahead = [ahead[i] for i in np.linspace(0, len(ahead) - 1, candidates).round().astype(int)]
    start = learned[0][0]
    ends = [float(e["time"]) for e in events if e.get("event") in ("controller_ended", "fault")
            and float(e["time"]) > start]
    return ahead, (start + (ends[0] if ends else rel[-1])) / 2

