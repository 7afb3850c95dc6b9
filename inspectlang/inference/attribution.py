"""The attribution network: top view + robot -> next 5 relative positions (2 s apart); saliency.

Input: the deck's top-view image (``sim.sensors.render_top_view``) resampled onto a square
grid of ``size`` cells (row 0 = south, column 0 = west, the ``DeckGrid`` convention),
plus two robot channels: a Gaussian blob at the robot and one 0.75 m ahead of it (the
heading). Output: the robot's displacement (dx, dy) after 2, 4, 6, 8, 10 s, in units of
``OUTPUT_SCALE`` metres. A small CNN (three strided convolutions, one hidden dense layer)
trained with Adam on the training demonstrations, CPU, seeded.

Saliency at a pose = |deck pixel x d ||y||^2 / d deck pixel| (input-gradient magnitude
weighted by the input) summed over the deck channels, smoothed by a Gaussian
(``SMOOTH_SIGMA`` cells) and normalised to [0, 1]: the things on the deck (walls, markers,
obstacles) whose change would most change where the network thinks the robot goes next.
Bare floor is black (zero), so it carries no attribution.

Files: ``torch.save`` of the state dict (loaded with ``weights_only=True``) plus a JSON
sidecar ``<file>.json`` with the architecture and training metadata (its schema, reader and
writer: ``inspectlang.artefacts.sidecar``); mismatches between the two, or a corrupt file,
raise ``ModelError``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from inspectlang.artefacts import sidecar
from inspectlang.errors import InferenceError, ModelError
from inspectlang.fileio import atomic_path

HORIZONS_S = (2.0, 4.0, 6.0, 8.0, 10.0)  # the paper's 5 future positions, 2 s apart
OUTPUT_SCALE = 10.0  # metres per output unit: displacements up to ~10 m become O(1)
SMOOTH_SIGMA = 1.5  # cells, Gaussian smoothing of the saliency map
HEADING_OFFSET = 0.75  # m, the heading blob sits this far ahead of the robot
BLOB_SIGMA = 0.5  # m, width of the robot blobs


@dataclass(frozen=True)
class NetSpec:
    """Architecture: input grid size, deck channels, convolution widths, hidden units."""

    size: int = 48
    deck_channels: int = 3
    widths: tuple[int, ...] = (8, 16, 16)
    hidden: int = 64

    @property
    def in_channels(self) -> int:
        """Input channels: the deck's, and the two robot blobs (position and heading)."""
        return self.deck_channels + 2


@dataclass(frozen=True)
class TrainConfig:
    """Training settings of the attribution network (Adam on MSE; the names of
    ``control.train.TrainConfig`` for the settings both have)."""

    epochs: int = 30
    batch_size: int = 64
    learning_rate: float = 2e-3
    every: int = 5  # take one training pair every this many steps
    seed: int = 0
    progress: bool = True

    def __post_init__(self):
        from inspectlang.errors import UsageError

        for key in ("epochs", "batch_size", "every"):
            if getattr(self, key) < 1:
                raise UsageError(f"{key} must be at least 1, not {getattr(self, key)}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise UsageError(f"learning_rate must be a positive number, not {self.learning_rate:g}",
                             hint="e.g. learning_rate=0.002 (the default)")


@dataclass(frozen=True)
class TrainReport:
    """Loss per epoch (train and held-back validation, metres RMS)."""

    train_rmse: tuple[float, ...]
    val_rmse: tuple[float, ...]
    pairs: int
    seconds: float


@dataclass
class AttributionNet:
    """A trained network with its spec and metadata; ``module`` is the torch model."""

    spec: NetSpec
    module: object
    meta: dict = field(default_factory=dict)
    _decks: dict = field(default_factory=dict, repr=False)  # rig hash -> deck channels

    # ---- images -----------------------------------------------------------------

    def deck_image(self, rig) -> np.ndarray:
        """(deck_channels, size, size) float32 deck channels of a rig (cached per rig)."""
        key = hash(rig)
        if key not in self._decks:
            self._decks[key] = deck_channels(rig, self.spec)
        return self._decks[key]

    def inputs(self, rig, poses: np.ndarray) -> np.ndarray:
        """(n, C, size, size) float32 network inputs at poses (n, 3)."""
        deck = self.deck_image(rig)
        robot = robot_channels(poses, grid_for(rig, self.spec))
        stacked = np.broadcast_to(deck, (len(poses), *deck.shape))
        return np.concatenate([stacked, robot], axis=1).astype(np.float32, copy=False)

    # ---- prediction and saliency --------------------------------------------------

    def predict(self, rig, poses: np.ndarray) -> np.ndarray:
        """(n, 5, 2) predicted displacements in metres."""
        import torch

        with torch.no_grad():
            x = torch.from_numpy(self.inputs(rig, np.asarray(poses, np.float64)))
            y = self.module(x).numpy()
        return y.reshape(len(poses), len(HORIZONS_S), 2) * OUTPUT_SCALE

    def saliency(self, rig, poses: np.ndarray, batch: int = 128) -> np.ndarray:
        """(n, rows, cols) saliency maps in [0, 1] on ``grid_for(rig)`` at poses (n, 3)."""
        import torch
        from scipy.ndimage import gaussian_filter

        grid = grid_for(rig, self.spec)
        rows, cols = grid.shape
        poses = np.asarray(poses, np.float64)
        out = np.empty((len(poses), rows, cols), np.float32)
        for start in range(0, len(poses), batch):
            x = torch.from_numpy(self.inputs(rig, poses[start:start + batch])).requires_grad_(True)
            y = self.module(x)
            # the gradient of the input alone: backward() also computed every weight's
            # gradient (a quarter of the time) and left it accumulating in the module
            (x_grad,) = torch.autograd.grad((y * y).sum(), x)
            deck = slice(0, self.spec.deck_channels)
            # gradient x input: bare floor (all zero) carries no attribution, so the map
            # lights the walls, markers and obstacles the prediction depends on
            grad = (x_grad[:, deck] * x[:, deck]).abs().sum(1).detach().numpy()
            grad = gaussian_filter(grad, sigma=(0, SMOOTH_SIGMA, SMOOTH_SIGMA))[:, :rows, :cols]
            peak = grad.reshape(len(grad), -1).max(1)[:, None, None]
            out[start:start + batch] = grad / np.maximum(peak, 1e-12)
        return out

    # ---- files ----------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write the state dict and its JSON sidecar, each atomically."""
        import torch

        path = Path(path)
        with atomic_path(path) as tmp:
            torch.save(self.module.state_dict(), tmp)
        sidecar.write_attribution(path, asdict(self.spec), self.meta)


def sidecar_path(path: Path) -> Path:
    """The JSON sidecar of a network file: ``attribution.pt`` -> ``attribution.pt.json``."""
    return sidecar.attribution_path(path)


# What a sidecar may ask for: generous round the shipped network (48 cells, widths 8 16 16,
# 64 hidden units, 40 k weights), and small enough that building it cannot exhaust memory.
SPEC_LIMITS = {"size": (8, 1024), "deck_channels": (1, 3), "width": (1, 1024),
               "layers": (1, 8), "hidden": (1, 65536)}
MAX_WEIGHTS = 20_000_000


def spec_from_json(raw) -> NetSpec:
    """The NetSpec a sidecar describes; ValueError saying what is out of range, checked
    before any module is built (a size of 10**6 would ask torch for 64 TB)."""
    if not isinstance(raw, dict):
        raise ValueError("'spec' must be an object with size, deck_channels, widths, hidden")
    widths = raw.get("widths")
    if not isinstance(widths, list):
        raise ValueError("'spec.widths' must be a list of whole numbers")
    low, high = SPEC_LIMITS["layers"]
    if not low <= len(widths) <= high:
        raise ValueError(f"'spec.widths' lists {len(widths)} layers, not {low} to {high}")
    spec = NetSpec(size=_whole(raw.get("size"), "size", "size"),
                   deck_channels=_whole(raw.get("deck_channels"), "deck_channels", "deck_channels"),
                   widths=tuple(_whole(w, f"widths[{i}]", "width") for i, w in enumerate(widths)),
                   hidden=_whole(raw.get("hidden"), "hidden", "hidden"))
    weights = weight_count(spec)
    if weights > MAX_WEIGHTS:
        raise ValueError(f"the architecture would have {weights:,} weights, more than "
                         f"{MAX_WEIGHTS:,}")
    return spec


def _whole(value, name: str, limit: str) -> int:
    """``value`` when it is a whole number within ``SPEC_LIMITS[limit]``."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(f"'spec.{name}' must be a whole number, not {value!r}")
    low, high = SPEC_LIMITS[limit]
    if not low <= value <= high:
        raise ValueError(f"'spec.{name}' is {value}, outside {low} to {high}")
    return value


def weight_count(spec: NetSpec) -> int:
    """How many weights ``build_module(spec)`` makes (computed, not allocated)."""
    count, channels, size = 0, spec.in_channels, spec.size
    for i, width in enumerate(spec.widths):
        kernel = 5 if i == 0 else 3
        count += channels * width * kernel * kernel + width
        channels, size = width, (size + 1) // 2
    flat = channels * size * size
    return count + flat * spec.hidden + spec.hidden + spec.hidden * 2 * len(HORIZONS_S) \
        + 2 * len(HORIZONS_S)


def build_module(spec: NetSpec, seed: int = 0):
    """The CNN: strided 3x3/5x5 convolutions with ReLU, a dense hidden layer, 10 outputs."""
    import torch
    from torch import nn

    torch.manual_seed(seed)  # only to initialise; training uses its own Generator
    layers: list = []
    channels = spec.in_channels
    size = spec.size
    for i, width in enumerate(spec.widths):
        kernel = 5 if i == 0 else 3
        layers += [nn.Conv2d(channels, width, kernel, stride=2, padding=kernel // 2), nn.ReLU()]
        channels = width
        size = (size + 1) // 2
    layers += [nn.Flatten(), nn.Linear(channels * size * size, spec.hidden), nn.ReLU(),
               nn.Linear(spec.hidden, 2 * len(HORIZONS_S))]
    return nn.Sequential(*layers)


def load(path: str | Path) -> AttributionNet:
    """Load a network saved by ``AttributionNet.save``; ModelError on anything amiss."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise ModelError("attribution network file not found", file=str(path),
                         hint="train one with `inspectlang attribution train DEMO... -o net.pt`")
    meta, spec = sidecar.read_attribution(path, spec_from_json)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # torch raises many types for corrupt or unsafe files
        # torch's own message advises weights_only=False (running the file's code): never relay it
        raise ModelError("not a weights file inspectlang can load safely", file=str(path),
                         hint="the file is corrupt, or holds pickled objects rather than tensors; "
                              "retrain it with `inspectlang attribution train`") from None
    module = build_module(spec)
    try:
        module.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as err:
        raise ModelError("network weights do not match the architecture in the metadata",
                         file=str(path), hint=f"retrain the network ({str(err).splitlines()[0][:160]})") from None
    module.eval()
    return AttributionNet(spec, module, {k: v for k, v in meta.items() if k not in ("spec",)})


# ---- rasters ------------------------------------------------------------------------------

def grid_for(rig, spec: NetSpec):
    """The saliency grid of a rig: square cells, the longer side spanning ``spec.size`` cells."""
    from inspectlang.inference.prior import DeckGrid

    return DeckGrid(rig.width, rig.height, max(rig.width, rig.height) / spec.size)


def deck_channels(rig, spec: NetSpec) -> np.ndarray:
    """The top view averaged onto the grid: (deck_channels, size, size), row 0 south, [0, 1].

    Rendered at a quarter of the cell size and block-averaged, so thin walls and small
    barrels stay visible as partial cells instead of vanishing between samples.
    """
    from inspectlang.sim import sensors

    grid = grid_for(rig, spec)
    rows, cols = grid.shape
    fine = 4
    image = np.asarray(sensors.render_top_view(rig, resolution=grid.resolution / fine), np.float32)
    image = image[::-1]  # the top view puts north at row 0; the deck grid puts south there
    padded = np.zeros((rows * fine, cols * fine, image.shape[2]), np.float32)
    h, w = min(len(image), rows * fine), min(image.shape[1], cols * fine)
    padded[:h, :w] = image[:h, :w]
    blocks = padded.reshape(rows, fine, cols, fine, -1).mean(axis=(1, 3))
    out = np.zeros((spec.deck_channels, spec.size, spec.size), np.float32)
    channels = min(spec.deck_channels, blocks.shape[2])
    out[:channels, :rows, :cols] = np.moveaxis(blocks[..., :channels], -1, 0)
    return out


def robot_channels(poses: np.ndarray, grid) -> np.ndarray:
    """(n, 2, size, size): Gaussian blobs at the robot and 0.75 m along its heading."""
    poses = np.asarray(poses, np.float64)
    rows, cols = grid.shape
    size = max(rows, cols)
    ys = (np.arange(size) + 0.5) * grid.resolution
    xs = ys
    out = np.empty((len(poses), 2, size, size), np.float32)
    for ch, offset in enumerate((0.0, HEADING_OFFSET)):
        px = poses[:, 0] + offset * np.cos(poses[:, 2])
        py = poses[:, 1] + offset * np.sin(poses[:, 2])
        gx = np.exp(-0.5 * ((xs[None, :] - px[:, None]) / BLOB_SIGMA) ** 2)
        gy = np.exp(-0.5 * ((ys[None, :] - py[:, None]) / BLOB_SIGMA) ** 2)
        out[:, ch] = gy[:, :, None] * gx[:, None, :]
    return out


# ---- training ------------------------------------------------------------------------------

def training_pairs(demos, every: int) -> tuple[list, np.ndarray, np.ndarray]:
    """(demo index per pair, poses (n, 3), targets (n, 10)) from demonstrations."""
    index, poses, targets = [], [], []
    for d, demo in enumerate(demos):
        dt = float(np.median(np.diff(demo.t)))
        offsets = [int(round(h / dt)) for h in HORIZONS_S]
        last = len(demo.t) - offsets[-1]
        if last <= 0:
            continue
        steps = np.arange(0, last, every)
        pose = np.asarray(demo.pose, np.float64)
        future = np.stack([pose[steps + o, :2] - pose[steps, :2] for o in offsets], axis=1)
        index += [d] * len(steps)
        poses.append(pose[steps])
        targets.append(future.reshape(len(steps), -1) / OUTPUT_SCALE)
    if not poses:
        raise InferenceError(f"no demonstration is longer than {HORIZONS_S[-1]:.0f} s: "
                             "nothing to train the attribution network on")
    return index, np.concatenate(poses), np.concatenate(targets).astype(np.float32)


def train(demos, spec: NetSpec = NetSpec(), config: TrainConfig = TrainConfig()) -> tuple[AttributionNet, TrainReport]:
    """Train a network on demonstrations; 10 % of the pairs are held back for validation."""
    import time

    import torch
    from inspectlang.progress import bar

    started = time.perf_counter()
    module = build_module(spec, config.seed)
    net = AttributionNet(spec, module)
    index, poses, targets = training_pairs(demos, config.every)
    inputs = np.concatenate([
        net.inputs(demos[d].rig, poses[np.asarray(index) == d]) for d in sorted(set(index))
    ])
    targets = np.concatenate([targets[np.asarray(index) == d] for d in sorted(set(index))])
    gen = torch.Generator().manual_seed(config.seed)
    order = torch.randperm(len(inputs), generator=gen).numpy()
    n_val = max(1, len(order) // 10) if len(order) >= 10 else 0
    val, tr = order[:n_val], order[n_val:]
    x_all, y_all = torch.from_numpy(inputs), torch.from_numpy(targets)
    optimiser = torch.optim.Adam(module.parameters(), lr=config.learning_rate)
    train_rmse, val_rmse = [], []
    epochs = bar(range(config.epochs), enabled=config.progress, desc="attribution", leave=False)
    try:
        for _ in epochs:
            module.train()
            perm = tr[torch.randperm(len(tr), generator=gen).numpy()]
            total = 0.0
            for start in range(0, len(perm), config.batch_size):
                idx = perm[start:start + config.batch_size]
                loss = torch.mean((module(x_all[idx]) - y_all[idx]) ** 2)
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                total += loss.item() * len(idx)
            train_rmse.append(_rmse(total / max(1, len(perm))))
            val_rmse.append(_evaluate(module, x_all, y_all, val))
            epochs.set_postfix(train=f"{train_rmse[-1]:.2f}m", val=f"{val_rmse[-1]:.2f}m")
    except KeyboardInterrupt:
        if not train_rmse:
            raise
        # keep the epochs finished so far: the caller saves a usable network
    module.eval()
    report = TrainReport(tuple(train_rmse), tuple(val_rmse), len(inputs),
                         time.perf_counter() - started)
    net.meta.update(trained_on=len(demos), pairs=len(inputs), epochs=len(train_rmse),
                    seed=config.seed, train_rmse_m=train_rmse, val_rmse_m=val_rmse,
                    rigs=sorted({d.rig.name for d in demos}))
    return net, report


def _rmse(mse_scaled: float) -> float:
    """RMS error per coordinate, in metres, from a mean squared error in output units."""
    return math.sqrt(max(mse_scaled, 0.0)) * OUTPUT_SCALE


def _evaluate(module, x_all, y_all, val) -> float:
    import torch

    if len(val) == 0:
        return float("nan")
    module.eval()
    with torch.no_grad():
        return _rmse(float(torch.mean((module(x_all[val]) - y_all[val]) ** 2)))
