"""Occlusion sensitivity: which pixels of the crop a behaviour model's prediction depends on.

A black patch the robot's size (in crop pixels) slides over the crop with a stride of
half its size; at every placement the Euclidean change of the predicted positions (all
horizons together, metres) is recorded, spread over the pixels the patch covered (mean
over the placements covering a pixel) and normalised so the largest change is 1.
Occluded crops go through the network in batches, one forward pass per batch; a
placement over nothing but black floor changes nothing, so it gets 0 without a pass.
The robot's own drawing is never painted over: it is where the robot is, not a cause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inspectlang.errors import ExplainError

DEFAULT_BATCH = 512  # occluded crops per forward pass (the default grid of 361 fits in one)
DEFAULT_RESOLUTION = 0.1  # m per crop pixel when the model does not say
# Below this change (metres) a prediction has not moved: float round-off, not sensitivity.
# Without it a model blind to the image would have its round-off normalised to heat 1.
MIN_CHANGE = 1e-4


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
        """The predicted positions for the whole crop, nothing occluded."""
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
        # The path the robot would follow: with several hypotheses, the most probable one, so
        # a patch that makes the model go round the other side moves it by the whole swerve.
        return self.model.followed(raw).reshape(len(raw), -1, 2) * self.model.spec.target_scale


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

