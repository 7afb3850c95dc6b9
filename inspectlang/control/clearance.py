"""The clearance term of the shared model's training loss: predicted paths keep off what is solid.

The mean squared error alone lets a prediction that is off by 0.3 m cost the same whichever
side it errs on. Beside an obstacle those are not the same: one side is free floor, the other
is the obstacle, and a robot that follows the models alone (``mpc-raw``) drives into it. Most
of the models' contacts came from exactly that, paths that pass within a few centimetres of an
obstacle (docs/benchmarks.md, "Why the models alone still touch things").

So the loss also reads the predicted path against the crop the network sees: a signed
distance field of the crop's solid pixels (metres; negative inside), sampled bilinearly at the
predicted points and at points between them, from the robot out to the last horizon. A point
closer to anything solid than ``margin`` costs the square of the shortfall. The operator's own
path is the standard: a point need never keep more clearance than the label's point at the same
place along the path, so the term is zero at the labels and never pulls away from them. It
uses the crop only, which the network sees too; at run time nothing but the network is used.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

MARGIN = 0.8  # m from the robot's centre: the operator's own clearance (sim.operator)
INTERPOLATE = 4  # points read per leg of the path (robot -> 1 s -> ... -> 5 s), its end included
FAR = 1.2  # m: distances outside are exact to here and clipped beyond (the loss reads <= MARGIN)
INSIDE = 0.6  # m: distances inside what is solid, clipped (they only point the way out)


def signed_fields(crops: np.ndarray, resolution: float, chunk: int = 512) -> np.ndarray:
    """(N, S, S) float16 signed distances (m) from each pixel's centre to the nearest solid
    pixel's centre (free pixels, > 0) or free pixel's (solid ones, < 0), for (N, 1, S, S)
    uint8 crops (0 free, 255 solid; an averaged crop's pixel counts as solid when at least half
    covered), clipped to [-INSIDE, FAR]. What lies outside the crop counts as free for the
    distance outside, and as solid for the distance inside."""
    reach = int(np.ceil(FAR / resolution))
    depth = int(np.ceil(INSIDE / resolution))
    out = np.empty((len(crops), crops.shape[-2], crops.shape[-1]), np.float16)
    with torch.no_grad():
        for first in range(0, len(crops), chunk):
            solid = torch.from_numpy(crops[first:first + chunk, 0] >= 128)
            outside = _truncated_distance(solid, reach)
            inside = _truncated_distance(~solid, depth) if depth else 0
            field = (outside - inside) * resolution
            out[first:first + chunk] = field.clamp(-INSIDE, FAR).numpy().astype(np.float16)
    return out


def _truncated_distance(mask: torch.Tensor, reach: int) -> torch.Tensor:
    """(N, S, S) Euclidean distance (pixels) from each pixel to the nearest True pixel of
    ``mask`` (beyond the crop nothing is), exact up to ``reach`` pixels and ``reach`` beyond. The squared distance is
    separable, min over columns then over rows of k^2 + the other axis' part (Felzenszwalb and
    Huttenlocher), each pass a minimum over 2 * reach + 1 shifts: cheap for a small reach and
    vectorised over the whole batch, where scipy's transform runs crop by crop."""
    big = float(reach * reach + 1)
    cost = torch.where(mask, 0.0, big)
    squared = _min_plus_shifts(_min_plus_shifts(cost, reach, big).transpose(-1, -2),
                               reach, big).transpose(-1, -2)
    return squared.clamp(max=big - 1).sqrt()


def _min_plus_shifts(cost: torch.Tensor, reach: int, big: float) -> torch.Tensor:
    """min over |k| <= reach of cost[..., j + k] + k^2, along the last axis (``big`` beyond it)."""
    size = cost.shape[-1]
    padded = F.pad(cost, (reach, reach), value=big)
    best = padded[..., reach:reach + size].clone()
    for k in range(1, reach + 1):
        torch.minimum(best, padded[..., reach + k:reach + k + size] + k * k, out=best)
        torch.minimum(best, padded[..., reach - k:reach - k + size] + k * k, out=best)
    return best


def path_points(offsets: torch.Tensor, between: int = INTERPOLATE) -> torch.Tensor:
    """(B, H * between, 2) points along the path (0, 0) -> offsets[:, 0] -> ... -> offsets[:, -1]
    of (B, H, 2) robot-frame offsets: ``between`` evenly spaced points per leg, each leg's end
    included, its start left out."""
    starts = torch.cat([torch.zeros_like(offsets[:, :1]), offsets[:, :-1]], dim=1)
    t = torch.arange(1, between + 1, dtype=offsets.dtype, device=offsets.device) / between
    points = starts[:, :, None] + (offsets - starts)[:, :, None] * t[None, None, :, None]
    return points.reshape(len(offsets), -1, 2)


def sample(fields: torch.Tensor, points: torch.Tensor, resolution: float, shift: float = 0.0
           ) -> tuple[torch.Tensor, torch.Tensor]:
    """The fields (B, S, S) read bilinearly at (B, P, 2) robot-frame points (ahead, left, m), and
    whether each point lies inside the crop (B, P) bool.

    Pixel (i, j) of a heading-up crop whose centre lies ``shift`` m ahead of the robot shows the
    point ahead shift + (S//2 - i) * resolution and left (S//2 - j) * resolution of the robot
    (``sim.sensors._crop_grid``).
    """
    size = fields.shape[-1]
    half = size // 2
    row = half - (points[..., 0] - shift) / resolution
    col = half - points[..., 1] / resolution
    grid = torch.stack([col, row], dim=-1) / (size - 1) * 2 - 1  # x = column, y = row
    values = F.grid_sample(fields[:, None].float(), grid[:, None], mode="bilinear",
                           padding_mode="border", align_corners=True)[:, 0, 0]
    inside = (row >= 0) & (row <= size - 1) & (col >= 0) & (col <= size - 1)
    return values, inside


def clearance_penalty(predicted: torch.Tensor, labels: torch.Tensor, fields: torch.Tensor,
                      resolution: float, margin: float = MARGIN, shift: float = 0.0) -> torch.Tensor:
    """Mean over the batch of the summed squared shortfall (m^2) of the predicted path's
    clearance, per point: below min(margin, the label's clearance at the same place along its
    path). ``predicted`` and ``labels`` are (B, H, 2) robot-frame offsets in metres; ``shift``
    is the crop's (``sample``)."""
    points = path_points(predicted)
    with torch.no_grad():
        label_clearance, label_inside = sample(fields, path_points(labels), resolution, shift)
        wanted = torch.clamp(label_clearance, max=margin)
    clearance, inside = sample(fields, points, resolution, shift)
    shortfall = torch.relu(wanted - clearance) * (inside & label_inside)
    return (shortfall ** 2).sum(dim=1).mean()
