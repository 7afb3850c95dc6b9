"""The behaviour CNN of docs/control.md and its weights file (a state dict, loaded safely; the JSON
sidecar beside it is owned by ``inspectlang.artefacts.sidecar``)."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from inspectlang.artefacts import sidecar
from inspectlang.errors import ModelError
from inspectlang.fileio import atomic_path

HORIZONS = (10, 20, 30, 40, 50)  # control steps (0.1 s) ahead, as in the paper
STATE_FEATURES = ("x", "y", "cos_theta", "sin_theta", "vx", "vy", "omega")  # columns of a state row
# What the network reads by default: position and velocities, not the heading. The robot's
# heading when a controller starts depends on the goal it came from, which a synthesised
# program changes; the future path does not (the robot turns in place), so a model that
# reads the heading meets states it never saw and a model that does not generalises.
DEFAULT_FEATURES = ("x", "y", "vx", "vy", "omega")
BASE_FILTERS = 3  # the paper's three filters per convolution
BASE_HIDDEN = 32
# The robot-centred network's inputs besides the heading-up crop: forward speed and turn rate,
# and where the goal lies in the robot's frame (unit direction ahead/left, distance / 10 m
# capped at 1). Nothing says where on the deck the robot is, so a swerve cannot be learnt by
# position: only what the crop shows can move it.
EGO_FEATURES = ("speed", "omega", "goal_ahead", "goal_left", "goal_distance")
FRAMES = ("world", "robot")
SHARED = ("*", "*")  # the transition of a network shared by every transition


@dataclass(frozen=True)
class ModelSpec:
    """Everything needed to rebuild a model and feed it: shapes, features, normalisation.

    Inputs are a crop (``channels`` x ``crop_size`` x ``crop_size``, float in
    [0, 1]) and the ``state_features`` columns of a state row standardised with
    ``state_mean``/``state_std``. Outputs are the robot's displacement (dx, dy) at each of
    ``horizons``, divided by ``target_scale`` metres.

    ``frame="world"`` is the paper's model: a north-up crop, state rows of
    ``STATE_FEATURES``, displacements in the world frame. ``frame="robot"`` is the
    robot-centred one: a heading-up crop (``sim.sensors.crop(aligned=True)``), state rows of
    ``EGO_FEATURES`` (the goal in the robot's frame), displacements ahead/left of the robot.
    ``shared`` marks one goal-conditioned network for every transition (``transition`` is
    then ``SHARED``).
    """

    transition: tuple[str, str]
    crop_size: int = 100
    channels: int = 1
    width: int = 1
    horizons: tuple[int, ...] = HORIZONS
    state_features: tuple[str, ...] = DEFAULT_FEATURES
    state_mean: tuple[float, ...] = (0.0,) * len(DEFAULT_FEATURES)
    state_std: tuple[float, ...] = (1.0,) * len(DEFAULT_FEATURES)
    target_scale: float = 1.0
    crop_resolution: float | None = None  # metres per pixel, when known
    frame: str = "world"
    shared: bool = False
    # Paths predicted at once (a robot-centred model only), each with a probability: the one
    # path a regression predicts in front of an obstacle dead ahead is the mean of going round
    # it left and right, straight at it. 1 is one path, as in the paper.
    hypotheses: int = 1
    # Points per crop pixel side that the robot-centred crop averages (control.ego.ego_crops):
    # 1 reads each pixel's centre, solid or free; an odd S > 1 averages S x S points of a raster
    # S times finer, so a pixel an obstacle half covers reads half solid and an edge's position
    # shows to a fraction of a pixel. Model files written before the field read 1.
    crop_samples: int = 1
    # Metres the robot-centred crop's centre lies ahead of the robot (control.ego.EgoView): a
    # shifted crop sees further ahead than behind for the same pixels. Older files read 0.
    crop_shift: float = 0.0

    def __post_init__(self):
        for name in ("transition", "horizons", "state_features", "state_mean", "state_std"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def outputs(self) -> int:
        """How many numbers the network outputs: (dx, dy) per horizon for each hypothesis, then
        one logit per hypothesis when there are several."""
        k = self.hypotheses
        return k * self.outputs_per_path + (k if k > 1 else 0)

    @property
    def outputs_per_path(self) -> int:
        """(dx, dy) per horizon: the numbers of one hypothesis' path."""
        return 2 * len(self.horizons)

    @property
    def feature_names(self) -> tuple[str, ...]:
        """The columns of the state rows this model is fed."""
        return EGO_FEATURES if self.frame == "robot" else STATE_FEATURES

    def serves(self, transition) -> bool:
        """Whether this model may drive ``transition`` (a shared model drives every one)."""
        return self.shared or self.transition == tuple(transition)

    def to_json(self) -> dict:
        """The spec as JSON-ready data (the sidecar's ``spec``)."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict, where: str) -> "ModelSpec":
        """The spec a sidecar's ``spec`` describes, validated; ModelError naming ``where``."""
        try:
            spec = cls(**data)
        except TypeError as err:
            raise ModelError(f"model metadata has unexpected fields ({err})", file=where,
                             hint="retrain with `inspectlang train LIB`") from None
        spec.validate(where)
        return spec

    def validate(self, where: str) -> None:
        """ModelError naming ``where`` and listing every field out of range, if any is."""
        problems = []
        if len(self.transition) != 2 or not all(isinstance(g, str) for g in self.transition):
            problems.append("transition must be two goal labels")
        if not (isinstance(self.crop_size, int) and 16 <= self.crop_size <= 1024):
            problems.append("crop_size must be an integer in 16..1024")
        if self.channels not in (1, 3):
            problems.append("channels must be 1 or 3")
        if not (isinstance(self.width, int) and 1 <= self.width <= 16):
            problems.append("width must be an integer in 1..16")
        if not self.horizons or any(not isinstance(h, int) or h < 1 for h in self.horizons):
            problems.append("horizons must be positive step counts")
        n = len(self.state_features)
        if self.frame not in FRAMES:
            problems.append(f"frame must be one of {', '.join(FRAMES)}")
        names = self.feature_names
        unknown = [f for f in self.state_features if f not in names]
        if unknown or not n or len(set(self.state_features)) != n:
            problems.append(f"state_features must be distinct names from {', '.join(names)}")
        if self.shared and self.frame != "robot":
            problems.append("a shared network must be robot-centred (it reads the goal)")
        if not (isinstance(self.hypotheses, int) and 1 <= self.hypotheses <= 8):
            problems.append("hypotheses must be an integer in 1..8")
        elif self.hypotheses > 1 and self.frame != "robot":
            problems.append("several hypotheses need a robot-centred network")
        samples = self.crop_samples
        if not (isinstance(samples, int) and 1 <= samples <= 9 and samples % 2):
            problems.append("crop_samples must be an odd integer in 1..9")
        elif samples > 1 and self.frame != "robot":
            problems.append("averaged crop pixels need a robot-centred network")
        shift, half = self.crop_shift, self.crop_size * (self.crop_resolution or 0.1) / 2
        if not (isinstance(shift, (int, float)) and math.isfinite(shift) and 0 <= shift < half):
            problems.append("crop_shift must be at least 0 m and under half the crop's side")
        elif shift and self.frame != "robot":
            problems.append("a shifted crop needs a robot-centred network")
        if len(self.state_mean) != n or len(self.state_std) != n:
            problems.append("state normalisation does not match the state features")
        if any(not math.isfinite(s) or s <= 0 for s in self.state_std):
            problems.append("state_std must be positive")
        if not (math.isfinite(self.target_scale) and self.target_scale > 0):
            problems.append("target_scale must be positive")
        if problems:
            raise ModelError("model metadata is inconsistent: " + "; ".join(problems), file=where,
                             hint="retrain with `inspectlang train LIB`")


class BehaviourNet(nn.Module):
    """Three convolutions (3 filters; kernels 7, 5, 3; ReLU; dropout 0.5), a dense join, 10 outputs.

    The convolutions use stride 2 so that the dense layer sees 3 x 10 x 10
    features rather than 3 x 88 x 88 (the paper does not give strides); the
    dense layer joins those with the state vector and has a ReLU so that the
    pose can modulate the image features; the output layer is linear.
    ``width`` multiplies the filters and the dense units (1 = the paper's shape).
    """

    def __init__(self, spec: ModelSpec):
        super().__init__()
        filters = BASE_FILTERS * spec.width
        layers, channels, size = [], spec.channels, spec.crop_size
        for kernel in (7, 5, 3):
            layers += [nn.Conv2d(channels, filters, kernel, stride=2), nn.ReLU(), nn.Dropout(0.5)]
            channels, size = filters, (size - kernel) // 2 + 1
        self.features = nn.Sequential(*layers, nn.Flatten())
        hidden = BASE_HIDDEN * spec.width
        self.join = nn.Sequential(nn.Linear(filters * size * size + len(spec.state_features), hidden),
                                  nn.ReLU())
        self.head = nn.Linear(hidden, spec.outputs)

    def forward(self, crop: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) crops and (N, F) encoded states -> (N, outputs) scaled offsets."""
        return self.head(self.join(torch.cat([self.features(crop), state], dim=1)))


class RobotCentredNet(nn.Module):
    """The robot-centred network: three convolutions (8, 16, 16 filters x ``width``; kernels 5, 3,
    3; stride 2, padded), the features joined with the state through two dense layers (128, 64),
    a linear output.

    Wider than the paper's 3 filters because one network learns every transition and every
    obstacle encounter; no dropout, since with the data the simulator adds it only slowed
    learning (docs/benchmarks.md).
    """

    def __init__(self, spec: ModelSpec):
        super().__init__()
        w = spec.width
        widths, kernels = (8 * w, 16 * w, 16 * w), (5, 3, 3)
        layers, channels, size = [], spec.channels, spec.crop_size
        for filters, kernel in zip(widths, kernels):
            layers += [nn.Conv2d(channels, filters, kernel, stride=2, padding=kernel // 2), nn.ReLU()]
            channels, size = filters, (size + 2 * (kernel // 2) - kernel) // 2 + 1
        self.features = nn.Sequential(*layers, nn.Flatten())
        self.join = nn.Sequential(nn.Linear(channels * size * size + len(spec.state_features), 128),
                                  nn.ReLU(), nn.Linear(128, 64), nn.ReLU())
        self.head = nn.Linear(64, spec.outputs)

    def forward(self, crop: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) crops and (N, F) encoded states -> (N, outputs) scaled offsets."""
        return self.head(self.join(torch.cat([self.features(crop), state], dim=1)))


def _numpy_layers(net: RobotCentredNet) -> dict:
    """numpy views of ``net``'s weights, kept on the net. They share the tensors' memory, so they
    follow training, which updates the weights in place; they are made afresh when a tensor is
    not the one they view (a copied net, or weights replaced rather than updated)."""
    # ``_parameters`` and ``_modules`` directly: nn.Module's attribute lookup cost more than the
    # network's arithmetic when this ran through it once per control step.
    modules = [m for m in (*net._modules["features"]._modules.values(),
                           *net._modules["join"]._modules.values(), net._modules["head"])
               if isinstance(m, (nn.Conv2d, nn.Linear))]
    tensors = [t for m in modules for t in (m._parameters["weight"], m._parameters["bias"])]
    pointers = tuple(t.data_ptr() for t in tensors)
    cached = net.__dict__.get("_numpy_layers")
    if cached is not None and cached["pointers"] == pointers:
        return cached

    def view(t):
        return t.detach().numpy()

    convolutions = [(view(m.weight), view(m.bias), m.stride[0], m.padding[0])
                    for m in net.features if isinstance(m, nn.Conv2d)]
    dense = [(view(m.weight), view(m.bias)) for m in (net.join[0], net.join[2], net.head)]
    layers = {"convolutions": convolutions, "dense": dense, "pointers": pointers}
    object.__setattr__(net, "_numpy_layers", layers)
    return layers


def _conv_relu(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, stride: int, pad: int) -> np.ndarray:
    """ReLU(conv2d(x)) of one (C, H, W) image with (O, C, k, k) weights, zero padding, as torch
    computes it: the patches gathered with one precomputed index, then one matrix product."""
    channels, height, width = x.shape
    padded = np.zeros((channels, height + 2 * pad, width + 2 * pad), np.float32)
    padded[:, pad:pad + height, pad:pad + width] = x
    index, rows, cols = _patch_index(channels, height + 2 * pad, width + 2 * pad, weight.shape[-1], stride)
    out = weight.reshape(len(weight), -1) @ padded.reshape(-1)[index] + bias[:, None]
    return np.maximum(out, 0, out=out).reshape(len(weight), rows, cols)


@functools.lru_cache(maxsize=16)
def _patch_index(channels: int, height: int, width: int, k: int, stride: int):
    """Flat indices (C*k*k, rows*cols) of every patch of a (C, height, width) image."""
    rows, cols = (height - k) // stride + 1, (width - k) // stride + 1
    ch, i, j = np.meshgrid(np.arange(channels), np.arange(k), np.arange(k), indexing="ij")
    r, c = np.meshgrid(np.arange(rows) * stride, np.arange(cols) * stride, indexing="ij")
    index = (ch.reshape(-1, 1) * height + i.reshape(-1, 1) + r.reshape(1, -1)) * width \
        + j.reshape(-1, 1) + c.reshape(1, -1)
    return index, rows, cols


@contextlib.contextmanager
def one_thread():
    """Torch on one thread inside: a batch split over several threads sums in another order, so
    the control loop's few batched predictions (the heading probe's 11 headings, the paper's
    world-frame network) would differ in the last bits with the machine's cores, and a run would
    not repeat: `evaluate`'s workers run torch on one thread, and `run` then gives their runs.
    Small batches are no slower on one thread."""
    threads = torch.get_num_threads()
    if threads == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def network_for(spec: ModelSpec) -> nn.Module:
    """The network a spec describes: robot-centred or the paper's world-frame one."""
    return RobotCentredNet(spec) if spec.frame == "robot" else BehaviourNet(spec)


@dataclass
class BehaviourModel:
    """A trained network with its spec; ``predict`` maps raw crops and states to world offsets."""

    spec: ModelSpec
    net: BehaviourNet
    training: dict = field(default_factory=dict)

    @classmethod
    def new(cls, spec: ModelSpec, seed: int = 0) -> "BehaviourModel":
        """An untrained model for ``spec``, its weights drawn from ``seed``."""
        # Initialise under a private generator so that global RNG state is never used.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            net = network_for(spec)
        return cls(spec, net)

    @property
    def feature_columns(self) -> list[int]:
        """Which columns of a full state row (``spec.feature_names``) the network reads."""
        names = self.spec.feature_names
        return [names.index(f) for f in self.spec.state_features]

    def encode_states(self, states: np.ndarray) -> torch.Tensor:
        """(N, F) state rows (``spec.feature_names``) -> the model's columns, standardised."""
        states = np.asarray(states, dtype=np.float32)
        names = self.spec.feature_names
        if states.ndim != 2 or states.shape[1] != len(names):
            raise ModelError(f"state rows must have the {len(names)} columns "
                             f"{', '.join(names)}, not shape {states.shape}")
        mean = np.asarray(self.spec.state_mean, dtype=np.float32)
        std = np.asarray(self.spec.state_std, dtype=np.float32)
        return torch.from_numpy(np.ascontiguousarray((states[:, self.feature_columns] - mean) / std))

    def _encode_state(self, state: np.ndarray) -> np.ndarray:
        """``encode_states`` of one (F,) row, in numpy (the same float32 arithmetic)."""
        norm = self.__dict__.get("_state_norm")
        if norm is None or norm[0] is not self.spec:
            norm = (self.spec, np.asarray(self.feature_columns),
                    np.asarray(self.spec.state_mean, dtype=np.float32),
                    np.asarray(self.spec.state_std, dtype=np.float32))
            self.__dict__["_state_norm"] = norm
        state = np.asarray(state, dtype=np.float32)
        if state.shape != (len(self.spec.feature_names),):
            return self.encode_states(state[None]).numpy()[0]  # which explains the mismatch
        return (state[norm[1]] - norm[2]) / norm[3]

    def encode_crops(self, crops: np.ndarray) -> torch.Tensor:
        """(N, H, W), (N, H, W, C) (as the sensors render) or (N, C, H, W) crops -> (N, C, H, W)."""
        crops = np.asarray(crops, dtype=np.float32)
        if crops.ndim == 3:
            crops = crops[:, None]
        expected = (self.spec.channels, self.spec.crop_size, self.spec.crop_size)
        if crops.ndim == 4 and crops.shape[1:] != expected and crops.shape[-1] == expected[0]:
            crops = np.moveaxis(crops, -1, 1)
        if crops.shape[1:] != expected:
            raise ModelError(f"crop of shape {crops.shape[1:]} does not fit model "
                             f"{'-'.join(self.spec.transition)}, which expects {expected}",
                             hint="retrain the model for this rig's sensors")
        return torch.from_numpy(np.ascontiguousarray(crops))

    def split(self, raw):
        """The network's raw outputs (N, outputs) -> paths (N, K, 2 * H) in scaled units and
        logits (N, K) (``None`` for one hypothesis). Works on tensors and arrays alike."""
        k = self.spec.hypotheses
        paths = raw[:, :k * self.spec.outputs_per_path].reshape(len(raw), k, -1)
        return paths, (raw[:, -k:] if k > 1 else None)

    def followed(self, raw):
        """The path the robot follows, (N, 2 * H) scaled: the most probable hypothesis."""
        paths, logits = self.split(raw)
        if logits is None:
            return paths[:, 0]
        best = logits.argmax(1)
        return paths[np.arange(len(raw)) if isinstance(raw, np.ndarray) else torch.arange(len(raw)), best]

    def predict(self, crops: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Batched prediction: (N, H, W[, C]) crops and (N, 7) state rows -> (N, len(horizons), 2)
        metres; with several hypotheses, the most probable one's."""
        out = self._raw(crops, states)
        return self.followed(out).reshape(len(out), len(self.spec.horizons), 2) * self.spec.target_scale

    def predict_hypotheses(self, crops: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every hypothesis: paths (N, K, H, 2) metres and their probabilities (N, K)."""
        return self._hypotheses(self._raw(crops, states))

    def _raw(self, crops, states) -> np.ndarray:
        if self.net.training:
            self.net.eval()
        with torch.inference_mode():
            return self.net(self.encode_crops(crops), self.encode_states(states)).numpy()

    def _hypotheses(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        paths, logits = self.split(raw)
        paths = paths.reshape(len(raw), self.spec.hypotheses, len(self.spec.horizons), 2)
        if logits is None:
            return paths * self.spec.target_scale, np.ones((len(raw), 1))
        e = np.exp(logits - logits.max(1, keepdims=True))
        return paths * self.spec.target_scale, e / e.sum(1, keepdims=True)

    def predict_one(self, crop: np.ndarray, state: np.ndarray) -> np.ndarray:
        """One robot-centred prediction, (C, H, W) crop and (F,) state row -> (H, 2) metres: the
        same network as ``predict``, evaluated in numpy. The control loop asks once per 0.1 s
        step, where torch's per-call dispatch cost several times the network's own arithmetic."""
        if not isinstance(self.net, RobotCentredNet):
            return self.predict(crop[None], state[None])[0]
        out = self._raw_one(crop, state)
        if out is None:
            return self.predict(crop[None], state[None])[0]  # predict explains the mismatch
        return self.followed(out[None])[0].reshape(len(self.spec.horizons), 2) * self.spec.target_scale

    def predict_one_hypotheses(self, crop: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``predict_one`` of every hypothesis: paths (K, H, 2) metres, probabilities (K,)."""
        out = self._raw_one(crop, state) if isinstance(self.net, RobotCentredNet) else None
        if out is None:
            paths, probs = self.predict_hypotheses(crop[None], state[None])
            return paths[0], probs[0]
        paths, probs = self._hypotheses(out[None])
        return paths[0], probs[0]

    def _raw_one(self, crop: np.ndarray, state: np.ndarray) -> np.ndarray | None:
        """The robot-centred network's raw outputs for one input, in numpy; None if the crop's
        shape does not fit (``predict`` then says why)."""
        if self.net.training:
            self.net.eval()
        x = np.asarray(crop, dtype=np.float32)
        if x.shape != (self.spec.channels, self.spec.crop_size, self.spec.crop_size):
            return None
        layers = _numpy_layers(self.net)
        for weight, bias, stride, pad in layers["convolutions"]:
            x = _conv_relu(x, weight, bias, stride, pad)
        h = np.concatenate([x.reshape(-1), self._encode_state(state)])
        (w1, b1), (w2, b2), (w3, b3) = layers["dense"]
        h = np.maximum(w1 @ h + b1, 0)
        h = np.maximum(w2 @ h + b2, 0)
        return w3 @ h + b3

    # --- files ------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``path`` (.pt, tensors only) and its ``.json`` metadata, each atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().cpu().contiguous() for k, v in self.net.state_dict().items()}
        weights = _atomic_write(path, lambda f: torch.save(state, f))
        sidecar.write_behaviour(path, sha256=hashlib.sha256(weights).hexdigest(),
                                spec=self.spec.to_json(), training=self.training)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, transition: tuple[str, str] | None = None) -> "BehaviourModel":
        """Read a model safely; any missing, corrupted, unsafe or mismatched file is a ModelError."""
        path = Path(path)
        where = str(path)
        meta = sidecar.read_behaviour(path)
        spec = ModelSpec.from_json(meta["spec"], where)
        if transition is not None and not spec.serves(transition):
            raise ModelError(f"model is for transition {'->'.join(spec.transition)}, "
                             f"not {'->'.join(transition)}", file=where,
                             hint="the library's `model` field points at the wrong file")
        try:
            raw = path.read_bytes()
        except OSError as err:
            raise ModelError(f"cannot read model weights ({err.strerror})", file=where,
                             hint="run `inspectlang train LIB` to create it") from None
        if hashlib.sha256(raw).hexdigest() != meta.get("sha256"):
            raise ModelError("model weights do not match their metadata checksum (corrupted or "
                             "replaced file)", file=where, hint="retrain with `inspectlang train LIB`")
        state = _load_tensors(path, where)
        net = network_for(spec)
        try:
            net.load_state_dict(state, strict=True)
        except (RuntimeError, TypeError) as err:
            first = str(err).strip().splitlines()[0]
            raise ModelError(f"model weights do not fit the network in their metadata ({first})",
                             file=where, hint="retrain with `inspectlang train LIB`") from None
        net.eval()
        return cls(spec, net, dict(meta.get("training") or {}))


def _load_tensors(path: Path, where: str) -> dict:
    import pickle

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        # torch's own message advises weights_only=False (running the file's code): never relay it
        raise ModelError("model file holds pickled objects, not plain tensors; refused to load it "
                         "(loading it would run code from the file)", file=where,
                         hint="only load models written by `inspectlang train`; retrain this one "
                              "with `inspectlang train LIB`") from None
    except Exception as err:  # torch raises assorted types for truncated or foreign files
        raise ModelError(f"model file is not a readable tensor file ({type(err).__name__})",
                         file=where, hint="retrain with `inspectlang train LIB`") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ModelError("model file is not a state dict of tensors", file=where,
                         hint="retrain with `inspectlang train LIB`")
    return state


def _atomic_write(path: Path, write) -> bytes:
    """Write through ``fileio.atomic_path`` with a file-object writer; returns the bytes written."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            write(f)
        return tmp.read_bytes()
