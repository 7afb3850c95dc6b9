"""Training behaviour models: Adam on MSE, a held-out demonstration, early stopping, resumable."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import torch
from tqdm import tqdm

from inspectlang.artefacts.segments import load_segments
from inspectlang.artefacts.sidecar import training_fingerprint
from inspectlang.control.controllers import STANDSTILL_RULES
from inspectlang.control.dataset import (Pairs, augment, build_pairs, erase_passed,
                                         split_validation, transitions_in, wall_cutout)
from inspectlang.control.ego import CROP_RESOLUTION, CROP_SIZE
from inspectlang.control.models import DEFAULT_FEATURES, STATE_FEATURES, BehaviourModel, ModelSpec
from inspectlang.control.sizes import DAGGER_EPISODES, DAGGER_EPOCHS, DAGGER_ROUNDS, GENERATED
from inspectlang.errors import ModelError, UsageError
from inspectlang.library import ORIGIN
from inspectlang.sim.scatter import STYLES
from inspectlang.fileio import atomic_path

MODELS_DIR = "models"
MIN_PAIRS = 20  # fewer labelled steps than this teach nothing; the controller stays proportional


FINE_TUNE_RATE = 2e-4  # Adam's step when the shared model starts from a prior (cli train, tour)


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters; the defaults are the ones the benchmark and docs report."""

    epochs: int = 40
    batch_size: int = 64
    learning_rate: float = 1e-3
    patience: int = 6  # epochs without a better validation loss before stopping
    # 1 = the paper's network; larger multiplies filters and dense units (the shared model's
    # filters only; a narrower prior is widened to it, control.shared.with_width, a wider one
    # keeps its own width).
    width: int = 1
    seed: int = 0
    augment: bool = True
    max_pairs: int | None = None  # cap per transition (evenly thinned), for quick runs
    features: tuple[str, ...] = DEFAULT_FEATURES  # state columns the network reads
    # Loss weight of steps whose next 5 s pass within obstacle_reach m of an obstacle (dataset.
    # obstacle_gap; the operator keeps 0.8 m), against 1 for the rest. Those steps are where an
    # obstacle decides the motion; unweighted, the walls, which shape every step, teach the
    # network nearly everything.
    obstacle_weight: float = 1.0
    obstacle_reach: float = 1.5
    wall_cutout: float = 0.0  # share of training crops given floor-coloured notches in a wall
    cutout_count: int = 1  # notches per such crop
    # Std (m) of noise on the position the network reads (the crop stays at the true pose).
    # Where the robot swerves differs from layout to layout, so an exact position lets the
    # network learn each training layout's swerves by heart instead of seeing the obstacle.
    position_noise: float = 0.0
    # Share of training crops with the obstacles the robot has passed painted over (dataset.
    # passed_obstacles): the way ahead, not the obstacle just left behind, decides the motion.
    erase_passed: float = 0.0
    # Share of the steps with an obstacle in view (of recordings by the scripted operator) also
    # learnt with one such obstacle removed, the target moved by the operator's own change
    # (dataset.counterfactual_pairs): which obstacles change the way, and which do not.
    counterfactuals: float = 0.0
    # Which obstacle such a shared-model DAgger state is learnt without: "uniform" (any one in
    # the crop) or "largest" (the one whose removal moves the expert's path most, the operator's
    # own top obstacle: what an explanation by removal is scored against).
    counterfactual_pick: str = "uniform"
    # Which model: "shared" (default) is one robot-centred, goal-conditioned network for every
    # transition (control.shared); "transition" is the paper's one network per transition.
    model: str = "shared"
    # The shared model's data beyond the user's demonstrations (simulator-generated, reported
    # apart): layouts generated from the demonstrations' own, obstacles scattered on each, and
    # DAgger rounds with the scripted operator as the expert. 0 and 0: demonstrations only.
    generated: int = GENERATED
    scatter: int = 6
    # Where the scattered obstacles go (sim.scatter.STYLES): "spread" keeps them 2.5 m apart and
    # 1.2 m clear of the areas; "near" 2.5 m and 0.4 m (obstacles beside the areas); "tight"
    # 1.7 m and 0.4 m (clutter with one way through, and beside the areas).
    layout_style: str = "spread"
    dagger_rounds: int = DAGGER_ROUNDS
    dagger_episodes: int = DAGGER_EPISODES
    dagger_epochs: int = DAGGER_EPOCHS
    # Share of the DAgger episodes that arrived followed by one driving on from there, still
    # moving, to a next goal (control.shared.dagger_pairs' ``chain``): a program's legs run on.
    dagger_chain: float = 0.0
    # Contacts that end a DAgger episode (1: the first). More let the model drive on after
    # touching something, so the expert labels the states where a run gets stuck as well.
    dagger_contacts: int = 1
    # How far from its start goal's centre a DAgger episode may begin, as a share of the goal's
    # radius (control.shared.DAGGER_START_REACH; 1 reaches the edge, where a program's legs start).
    dagger_start_reach: float = 0.5
    # What the model does in DAgger where it predicts standing still away from the goal
    # (controllers.STANDSTILL_RULES): "goal" drives at it, as every shipped prior was trained
    # (`mpc-goal`); "probe" asks the model the way out, as `mpc-raw` drives; "stand" stands.
    dagger_standstill: str = "goal"
    every: int = 3  # the shared model takes every n-th recorded step (neighbours say the same)
    # Weight of the shared model's clearance term (control.clearance): predicted points closer
    # to anything solid in the crop than the operator's 0.8 m, and than the label's own point,
    # cost the squared shortfall. 0 is the mean squared error alone. At 5 and 20 the models alone
    # touched an obstacle in 6 % of held-out transitions, against 13 % at 0 (docs/benchmarks.md).
    clearance: float = 5.0
    # How many paths the shared model predicts, each with its probability (control.shared.
    # path_loss); None: as many as the prior it starts from (1 from scratch). A one-path prior
    # asked for more is widened (control.shared.with_hypotheses).
    hypotheses: int | None = None
    # Points per crop pixel side that the shared model's crops average (ModelSpec.crop_samples:
    # 5 shows where an edge lies to 0.04 m). None: as the prior it starts from (control.ego.
    # CROP_SAMPLES from scratch); a prior that read its crops another way is trained on these.
    crop_samples: int | None = None
    # Metres the shared model's crop's centre lies ahead of the robot (ModelSpec.crop_shift: 1.6
    # shows 5.6 m ahead and 2.4 m behind for 4 and 4). None: as the prior it starts from (0 from
    # scratch); a prior is moved by whole 1.6 m feature cells (control.shared.with_crop_shift).
    crop_shift: float | None = None
    # Where the shared model starts: "shipped" (stdlib/models/shared-prior.pt, pretrained by
    # `inspectlang models --shared` on layouts generated from the training rigs: simulator
    # data), a path to another shared model, or None to start from scratch.
    prior: str | None = "shipped"
    # Share of the prior's weights in the shared model written, the rest the fine-tuned ones
    # (control.shared.blend_toward, WiSE-FT); 0 keeps the fine-tuned weights alone. Nothing
    # without a prior. The tour's library at 0.75 completed 300 of 318 held-out runs with the
    # models alone, against 287 fine-tuned alone, 289 at 0.5 and 290 for the prior untouched
    # (docs/benchmarks.md, sixteenth session).
    keep_prior: float = 0.75

    def __post_init__(self):
        object.__setattr__(self, "features", tuple(self.features))
        check_settings(dataclasses.asdict(self))
        if self.model not in MODEL_KINDS:
            raise UsageError(f"model must be one of {', '.join(map(repr, MODEL_KINDS))}, "
                             f"not {self.model!r}")
        if self.layout_style not in LAYOUT_STYLES:
            raise UsageError(f"layout_style must be one of {', '.join(map(repr, LAYOUT_STYLES))}, "
                             f"not {self.layout_style!r}")
        if self.dagger_standstill not in DAGGER_STANDSTILLS:
            raise UsageError(f"dagger_standstill must be one of "
                             f"{', '.join(map(repr, DAGGER_STANDSTILLS))}, "
                             f"not {self.dagger_standstill!r}")
        if self.counterfactual_pick not in COUNTERFACTUAL_PICKS:
            raise UsageError(f"counterfactual_pick must be one of "
                             f"{', '.join(map(repr, COUNTERFACTUAL_PICKS))}, not {self.counterfactual_pick!r}")

    def to_json(self) -> dict:
        """The settings as JSON-ready data (what a model's sidecar records as ``config``)."""
        return dataclasses.asdict(self)


MODEL_KINDS = ("shared", "transition")
LAYOUT_STYLES = tuple(STYLES)
DAGGER_STANDSTILLS = tuple(STANDSTILL_RULES)  # what DAgger may do at a predicted standstill
COUNTERFACTUAL_PICKS = ("uniform", "largest")  # control.shared.counterfactual_pairs' ``pick``
AT_LEAST_ONE = ("epochs", "patience", "batch_size", "width", "cutout_count", "dagger_episodes",
                "dagger_epochs", "hypotheses", "crop_samples", "dagger_contacts")
AT_LEAST_ZERO = ("seed", "generated", "scatter", "dagger_rounds")
PROBABILITIES = ("wall_cutout", "erase_passed", "counterfactuals", "dagger_chain",
                 "dagger_start_reach")


def _as_field(name: str) -> str:
    return name


def _as_field_example(name: str, value: str) -> str:
    return f"{name}={value}"


def check_settings(values: Mapping[str, Any], name: Callable[[str], str] = _as_field,
                   example: Callable[[str, str], str] = _as_field_example) -> None:
    """UsageError for the first training setting out of range: counts below 1 (0 for the
    seed, generated layouts, scatter and DAgger rounds), a learning rate, obstacle weight or
    reach that is not a positive number, negative position noise, a share outside 0..1.

    ``values`` maps TrainConfig field names to values (None: not given, not checked);
    ``name(field)`` and ``example(field, value)`` spell a setting in the caller's terms (the
    CLI's ``--batch-size``, ``--seed 0``; TrainConfig's ``batch_size``, ``seed=0``).
    """
    for key in AT_LEAST_ONE:
        if values.get(key) is not None and values[key] < 1:
            raise UsageError(f"{name(key)} must be at least 1, not {values[key]}")
    for key in AT_LEAST_ZERO:
        if values.get(key) is not None and values[key] < 0:
            raise UsageError(f"{name(key)} must be 0 or more, not {values[key]}",
                             hint=f"e.g. {example(key, '0')}")
    rate = values.get("learning_rate")
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"{name('learning_rate')} must be a positive number, not {rate:g}",
                         hint=f"e.g. {example('learning_rate', '0.001')} (the default)")
    for key in ("obstacle_weight", "obstacle_reach"):
        value = values.get(key)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{name(key)} must be a positive number, not {value:g}",
                             hint=f"e.g. {example('obstacle_weight', '8')} "
                                  f"{example('obstacle_reach', '1.5')}")
    noise = values.get("position_noise")
    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        raise UsageError(f"{name('position_noise')} must be 0 or a positive number, not {noise:g}",
                         hint=f"e.g. {example('position_noise', '0.5')}")
    weight = values.get("clearance")
    if weight is not None and not (math.isfinite(weight) and weight >= 0):
        raise UsageError(f"{name('clearance')} must be 0 or a positive number, not {weight:g}",
                         hint=f"e.g. {example('clearance', '5')}")
    if values.get("hypotheses") is not None and values["hypotheses"] > 8:
        raise UsageError(f"{name('hypotheses')} must be 1 to 8, not {values['hypotheses']}",
                         hint=f"e.g. {example('hypotheses', '3')}")
    shift, half = values.get("crop_shift"), CROP_SIZE * CROP_RESOLUTION / 2
    if shift is not None and not (math.isfinite(shift) and 0 <= shift < half):
        raise UsageError(f"{name('crop_shift')} must be from 0 m to under {half:g} m (half the "
                         f"crop), not {shift:g}", hint=f"e.g. {example('crop_shift', '1.6')}")
    samples = values.get("crop_samples")
    if samples is not None and (samples > 9 or samples % 2 == 0):
        raise UsageError(f"{name('crop_samples')} must be an odd number from 1 to 9, not {samples}",
                         hint=f"e.g. {example('crop_samples', '5')}")
    for key in PROBABILITIES:
        if values.get(key) is not None and not 0.0 <= values[key] <= 1.0:
            raise UsageError(f"{name(key)} is a probability from 0 to 1, not {values[key]:g}")
    kept = values.get("keep_prior")
    if kept is not None and not 0.0 <= kept <= 1.0:
        raise UsageError(f"{name('keep_prior')} is a share of the weights from 0 to 1, not {kept:g}",
                         hint=f"e.g. {example('keep_prior', '0.75')} (the default)")
    if values.get("max_pairs") is not None and values["max_pairs"] < 1:
        raise UsageError(f"{name('max_pairs')} must be at least 1, not {values['max_pairs']}",
                         hint="leave it out to use every pair")


@dataclass(frozen=True)
class TransitionReport:
    """What training did for one transition: the model written (or why none was), its pairs,
    epochs, best validation loss and time."""

    transition: tuple[str, str]
    model: str | None  # path relative to the library, None when skipped
    pairs: int  # pairs the model was trained on (after --max-pairs thinning)
    epochs: int
    val_loss: float | None
    seconds: float
    skipped: str | None = None  # why nothing was trained
    available: int | None = None  # labelled pairs before thinning, when that is more than used


@dataclass(frozen=True)
class TrainReport:
    """What ``train_library`` did: one report per transition, and the shared model's."""

    library: Path
    transitions: tuple[TransitionReport, ...] = field(default_factory=tuple)
    shared: object | None = None  # control.shared.SharedReport when one shared model was trained


def model_filename(transition: tuple[str, str]) -> str:
    """The file name of a per-transition model: ("1", "2") -> ``1-2.pt``."""
    return f"{transition[0]}-{transition[1]}.pt"


# --- one transition ---------------------------------------------------------------------


def fit(pairs: Pairs, config: TrainConfig = TrainConfig(), *, checkpoint: Path | None = None,
        fingerprint: str = "", progress: bool = True) -> BehaviourModel:
    """Train one model on ``pairs``; validation is a held-out demonstration.

    With ``checkpoint``, the state after every epoch is saved there and a
    matching checkpoint found at start is resumed; the file is removed once
    training finishes.
    """
    pairs = _thin(pairs, config.max_pairs)
    train, val = split_validation(pairs)
    if len(train) == 0:
        raise ModelError(f"no training pairs for {'->'.join(pairs.transition)}")
    spec = _spec_for(pairs, train, config)
    model = BehaviourModel.new(spec, seed=config.seed)
    optimiser = torch.optim.Adam(model.net.parameters(), lr=config.learning_rate)
    state = _TrainingState.fresh(config.seed)
    if checkpoint is not None:
        state = _resume(checkpoint, fingerprint, model, optimiser) or state
    started = time.perf_counter() - state.seconds
    inputs = _tensors(model, train, config), _tensors(model, val, config) if len(val) else None
    bar = tqdm(total=config.epochs, initial=state.epoch, desc="->".join(pairs.transition),
               unit="epoch", disable=not progress, leave=False)
    try:
        with torch.random.fork_rng(devices=[]):  # dropout draws from torch's RNG; keep it private
            torch.set_rng_state(state.torch_rng)
            while state.epoch < config.epochs and state.since_best < config.patience:
                rng = _generator(state.numpy_rng)
                train_loss = _epoch(model, optimiser, train, inputs[0], config, rng)
                val_loss = _evaluate(model, inputs[1]) if inputs[1] is not None else train_loss
                state = state.after_epoch(train_loss, val_loss, model, rng)
                state = dataclasses.replace(state, torch_rng=torch.get_rng_state(),
                                            seconds=time.perf_counter() - started)
                if checkpoint is not None:
                    _save_checkpoint(checkpoint, fingerprint, state, optimiser, model)
                bar.update(1)
                bar.set_postfix(train=f"{train_loss:.4f}", val=f"{val_loss:.4f}")
    finally:
        bar.close()
    model.net.load_state_dict(state.best_state)
    model.training = _figures(pairs, train, val, state, config, model, inputs[1])
    return model


@dataclass(frozen=True)
class _TrainingState:
    epoch: int
    best_loss: float
    best_epoch: int
    since_best: int
    best_state: dict | None
    history: tuple[tuple[float, float], ...]
    numpy_rng: dict
    torch_rng: torch.Tensor
    seconds: float

    @classmethod
    def fresh(cls, seed: int) -> "_TrainingState":
        """The state before the first epoch, its numpy and torch generators seeded from ``seed``
        (torch's global generator is left as it was)."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            torch_rng = torch.get_rng_state()
        return cls(0, float("inf"), -1, 0, None, (),
                   np.random.PCG64(seed).state, torch_rng, 0.0)

    def after_epoch(self, train_loss, val_loss, model, rng) -> "_TrainingState":
        """The state after one more epoch: the losses appended, and the model's weights kept when
        its validation loss is the best so far."""
        better = val_loss < self.best_loss
        best_state = ({k: v.detach().clone() for k, v in model.net.state_dict().items()}
                      if better else self.best_state)
        return dataclasses.replace(
            self, epoch=self.epoch + 1, best_loss=min(val_loss, self.best_loss),
            best_epoch=self.epoch if better else self.best_epoch,
            since_best=0 if better else self.since_best + 1, best_state=best_state,
            history=self.history + ((train_loss, val_loss),), numpy_rng=rng.bit_generator.state)


def _generator(bit_state: dict) -> np.random.Generator:
    bits = np.random.PCG64()
    bits.state = bit_state
    return np.random.Generator(bits)


def _thin(pairs: Pairs, cap: int | None) -> Pairs:
    if cap is None or len(pairs) <= cap:
        return pairs
    keep = np.zeros(len(pairs), dtype=bool)
    keep[np.linspace(0, len(pairs) - 1, cap).round().astype(int)] = True
    return pairs.subset(keep)


def _spec_for(pairs: Pairs, train: Pairs, config: TrainConfig) -> ModelSpec:
    states = train.states[:, [STATE_FEATURES.index(f) for f in config.features]]
    std = states.std(axis=0)
    std = np.where(std < 1e-3, 1.0, std)  # constant features (e.g. a fixed heading) stay as is
    scale = float(np.sqrt(np.mean(train.targets.astype(np.float64) ** 2)))
    return ModelSpec(transition=pairs.transition, crop_size=pairs.crops.shape[-1],
                     channels=pairs.crops.shape[1], width=config.width, state_features=config.features,
                     state_mean=tuple(map(float, states.mean(0))), state_std=tuple(map(float, std)),
                     target_scale=max(scale, 0.1))


def _tensors(model: BehaviourModel, pairs: Pairs, config: TrainConfig):
    targets = torch.from_numpy(pairs.targets.reshape(len(pairs), -1) / model.spec.target_scale)
    weights = torch.ones(len(pairs))
    if pairs.gap is not None:
        weights[torch.from_numpy(pairs.gap < config.obstacle_reach)] = float(config.obstacle_weight)
    return model.encode_crops(pairs.crops), model.encode_states(pairs.states), targets.float(), weights


def _weighted_mse(predicted, targets, weights) -> torch.Tensor:
    """Mean squared error with a weight per pair (all ones: plain MSE)."""
    per_pair = ((predicted - targets) ** 2).mean(dim=1)
    return (per_pair * weights).sum() / weights.sum()


def _epoch(model, optimiser, pairs: Pairs, tensors, config: TrainConfig, rng) -> float:
    crops, states, targets, weights = tensors
    model.net.train()
    order = rng.permutation(len(pairs))
    total = 0.0
    for first in range(0, len(order), config.batch_size):
        idx = order[first:first + config.batch_size]
        batch_crops, batch_states = crops[idx], states[idx]
        if config.augment:
            if config.erase_passed > 0 and pairs.passed is not None:
                batch_crops = erase_passed(batch_crops, pairs.passed_masks(idx), rng, config.erase_passed)
            if config.wall_cutout > 0:
                batch_crops = wall_cutout(batch_crops, rng, config.wall_cutout,
                                          count=config.cutout_count)
            batch_crops, noisy_states = augment(batch_crops, pairs.states[idx], rng,
                                                position_noise=config.position_noise)
            batch_states = model.encode_states(noisy_states)
        loss = _weighted_mse(model.net(batch_crops, batch_states), targets[idx], weights[idx])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        total += float(loss.detach()) * len(idx)
    return total / len(order)


def _evaluate(model, tensors) -> float:
    crops, states, targets, weights = tensors
    model.net.eval()
    with torch.inference_mode():
        return float(_weighted_mse(model.net(crops, states), targets, weights))


def _held_out(pairs: Pairs, val: Pairs) -> list[str]:
    """Names of the demonstrations validation holds out whole (none: a single one's tail)."""
    if len(pairs.demos) < 2:
        return []
    return [pairs.demos[i] for i in sorted({int(d) for d in val.demo})]


def _figures(pairs, train, val, state, config, model, val_tensors) -> dict:
    figures = {"pairs": len(pairs), "train_pairs": len(train), "val_pairs": len(val),
               "demos": list(pairs.demos), "validation_demos": _held_out(pairs, val),
               "epochs": state.epoch, "best_epoch": state.best_epoch,
               "train_loss": [h[0] for h in state.history], "val_loss": [h[1] for h in state.history],
               "seconds": round(state.seconds, 3), "config": config.to_json(),
               "mean_duration_s": float(np.mean(pairs.durations)) if pairs.durations else None,
               "obstacle_pairs": None if pairs.gap is None else int(np.sum(pairs.gap < config.obstacle_reach))}
    if val_tensors is not None:
        predicted = model.predict(val.crops, val.states)
        error = np.linalg.norm(predicted - val.targets, axis=-1).mean(axis=0)
        figures["val_error_m"] = {str(h): round(float(e), 4) for h, e in zip(model.spec.horizons, error)}
    return figures


# --- checkpoints ------------------------------------------------------------------------------


def _save_checkpoint(path: Path, fingerprint: str, state: _TrainingState, optimiser, model) -> None:
    payload = {"fingerprint": fingerprint, "epoch": state.epoch, "best_loss": state.best_loss,
               "best_epoch": state.best_epoch, "since_best": state.since_best,
               "best_state": state.best_state, "history": [list(h) for h in state.history],
               "numpy_rng": json.dumps(state.numpy_rng), "torch_rng": state.torch_rng,
               "seconds": state.seconds, "optimiser": optimiser.state_dict(),
               "last_state": model.net.state_dict()}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _resume(path: Path, fingerprint: str, model, optimiser) -> _TrainingState | None:
    """The state saved in ``path`` when it belongs to this very training run, else None."""
    if not path.exists():
        return None
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        if data.get("fingerprint") != fingerprint or data.get("best_state") is None:
            return None
        optimiser.load_state_dict(data["optimiser"])
        model.net.load_state_dict(data["last_state"])
        return _TrainingState(int(data["epoch"]), float(data["best_loss"]), int(data["best_epoch"]),
                              int(data["since_best"]), data["best_state"],
                              tuple(tuple(h) for h in data["history"]),
                              json.loads(data["numpy_rng"]), data["torch_rng"], float(data["seconds"]))
    except Exception:  # an unreadable checkpoint only costs the epochs it held
        return None


# --- a whole library ----------------------------------------------------------------------------


def train_library(folder: str | Path, config: TrainConfig = TrainConfig(), *,
                  transitions: list[tuple[str, str]] | None = None, force: bool = False,
                  progress: bool = True, workers: int | None = None, backend: str = "local",
                  address: str | None = None) -> TrainReport:
    """Train a model for every labelled transition of the library in ``folder``.

    Each finished model is written to ``models/a-b.pt`` (+ ``.json``) and the
    library's ``model`` field updated at once (atomically), so an interrupted
    run keeps every finished model; a model whose data and settings have not
    changed is skipped unless ``force``; an interrupted transition resumes from
    its checkpoint.

    Per-transition models (``config.model == "transition"``) are independent trainings, one
    task each through the execution seam (``inspectlang.parallel``): here, one after another,
    unless ``workers`` processes or ``backend="ray"`` are asked for. The weights do not
    depend on which. The shared model is one training: it runs here, and ``workers`` or
    ``backend="ray"`` with it is a UsageError.
    """
    from inspectlang.library import Library
    from inspectlang.sim.demo import Demonstration

    check_seam(config.model, workers, backend, address)
    library = Library.load(folder)
    root = Path(library.root)
    segments = load_segments(root)
    wanted = transitions or [t for t in transitions_in(segments) if t in library.controllers]
    unknown = [t for t in wanted if t not in library.controllers]
    if unknown:
        raise ModelError(f"the library has no controller {'->'.join(unknown[0])}",
                         file=str(root / "library.toml"),
                         hint="train only transitions listed in library.toml")
    demos = {name: Demonstration.load(root / name) for name in dict.fromkeys(s.demo for s in segments)}
    if config.model == "shared":
        return _train_shared(root, library, segments, demos, wanted, config, force, progress)
    here = workers is None and backend == "local"
    if here:  # the demonstrations loaded above serve every transition
        run = lambda job: _train_one(root, segments, demos, job.transition, config, force,  # noqa: E731
                                     progress)
    else:  # each task loads the segments and demonstrations of its transition, by path
        from inspectlang.parallel import shared_path

        run, root = train_transition, Path(shared_path(root))
    jobs = [TransitionJob(str(root), tuple(t), config, force) for t in wanted]
    return TrainReport(root, _run_transitions(jobs, run, library, progress, workers, backend,
                                              address))


def check_seam(model: str, workers: int | None, backend: str, address: str | None) -> None:
    """UsageError for workers or Ray asked of the shared model (one training, run here), for
    fewer than one worker, an unknown backend or an address without Ray."""
    from inspectlang.parallel import check_backend

    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, not {workers}",
                         hint="leave it out to train one transition after another here")
    check_backend(backend, address)
    if model == "shared" and (workers is not None or backend != "local"):
        raise UsageError("the shared model is one training, run in this process: --workers, "
                         "--backend ray and --address train per-transition models side by side",
                         hint="add --model transition, or leave those options out")


@dataclass(frozen=True)
class TransitionJob:
    """One per-transition training, as a task elsewhere gets it: the library folder (an
    absolute path, on storage every worker mounts), the transition and the settings."""

    library: str
    transition: tuple[str, str]
    config: TrainConfig
    force: bool = False


def train_transition(job: TransitionJob) -> TransitionReport:
    """Train (or skip, when up to date) one transition's model in a worker process or Ray
    task: its model file is written atomically; library.toml is the driver's to update."""
    root = Path(job.library)
    return _train_one(root, load_segments(root), None, job.transition, job.config, job.force,
                      progress=False)


def _run_transitions(jobs, run, library, progress, workers, backend, address) -> tuple:
    """Run the trainings through the seam; point library.toml at each finished model as it
    arrives (under the library's lock), and return the reports in the order of ``jobs``."""
    from contextlib import closing

    from inspectlang import parallel
    from inspectlang.evaluate.jobs import one_thread

    reports: dict[int, TransitionReport] = {}
    outer = tqdm(total=len(jobs), desc="training", unit="model", disable=not progress)
    try:
        with closing(parallel.imap(run, jobs, backend=backend, workers=workers,
                                   address=address, worker_init=one_thread)) as results, \
                one_torch_thread():  # here as in every worker: the same weights, bit for bit
            for index, report in results:
                reports[index] = report
                outer.set_postfix_str("->".join(report.transition))
                outer.update(1)
                if report.model is not None and \
                        library.controllers[report.transition].model != report.model:
                    _point_at(Path(jobs[index].library), report.transition, report.model)
    finally:
        outer.close()
    return tuple(reports[i] for i in sorted(reports))


@contextmanager
def one_torch_thread():
    """Torch on one thread while the block runs, as in a worker (``evaluate.jobs.one_thread``):
    a different thread count may sum in a different order and change the weights' last bits."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _point_at(root: Path, transition, relative: str) -> None:
    """Re-read library.toml under its lock and point ``transition`` at its model file, so
    that writers side by side (tasks, other commands) cannot lose each other's entries."""
    from inspectlang.library import update_library

    def change(library):
        spec = library.controllers.get(tuple(transition))
        if spec is None or spec.model == relative:
            return library  # removed meanwhile, or already pointed at it
        controllers = {**library.controllers, tuple(transition): dataclasses.replace(
            spec, model=relative)}
        return dataclasses.replace(library, controllers=controllers)

    update_library(root, change)


def _train_one(root, segments, demos, transition, config, force, progress) -> TransitionReport:
    relative = f"{MODELS_DIR}/{model_filename(transition)}"
    target = root / relative
    chosen = [s for s in segments if (s.from_, s.to) == tuple(transition)]
    fingerprint = _fingerprint(chosen, config, root)
    if not force and _is_current(target, fingerprint):
        return TransitionReport(transition, relative, 0, 0, None, 0.0, skipped="up to date")
    steps = sum(s.end - s.start for s in chosen)
    if steps < MIN_PAIRS:
        return TransitionReport(transition, None, steps, 0, None, 0.0,
                                skipped=f"only {steps} labelled steps (need {MIN_PAIRS})")
    pairs = build_pairs(root, segments, transition, demos=demos, passed=config.erase_passed > 0,
                        counterfactuals=config.counterfactuals, seed=config.seed, progress=progress)
    checkpoint = target.with_name(f".{target.stem}.ckpt")
    model = fit(pairs, config, checkpoint=checkpoint, fingerprint=fingerprint, progress=progress)
    model.training["fingerprint"] = fingerprint
    model.save(target)
    checkpoint.unlink(missing_ok=True)
    val = model.training["val_loss"][model.training["best_epoch"]]
    used = model.training["pairs"]
    return TransitionReport(transition, relative, used, model.training["epochs"], val,
                            model.training["seconds"],
                            available=len(pairs) if len(pairs) > used else None)


def _train_shared(root, library, segments, demos, wanted, config, force, progress) -> TrainReport:
    """One shared model for every controller of the library (control.shared)."""
    from inspectlang.control.shared import MODEL_FILE, train_shared

    target = root / MODEL_FILE
    fingerprint = _fingerprint(segments, config, root)
    served = [t for t in library.controllers if t[0] != ORIGIN or t in wanted]
    if not force and _is_current(target, fingerprint):
        return TrainReport(root, tuple(TransitionReport(t, MODEL_FILE, 0, 0, None, 0.0,
                                                        skipped="up to date") for t in served))

    def point_library_at_it():
        nonlocal library
        for transition in served:
            if library.controllers[transition].model != MODEL_FILE:
                library = _with_model(library, transition, MODEL_FILE, root)

    def save(model):
        # Stages before the last are kept and used (Ctrl-C loses at most one) but never count
        # as up to date: a rerun trains again.
        model.training["fingerprint"] = "partial"
        model.save(target)
        point_library_at_it()

    model, report = train_shared(root, library, segments, demos, config, progress, save=save)
    model.training["fingerprint"] = fingerprint
    model.save(target)
    point_library_at_it()
    epochs = len(model.training["train_loss"])
    reports = tuple(TransitionReport(t, MODEL_FILE, sum(report.pairs.values()), epochs,
                                     model.training["train_loss"][-1], report.seconds)
                    for t in served)
    return TrainReport(root, reports, shared=report)


def _fingerprint(segments, config: TrainConfig, root: Path) -> str:
    """Changes whenever the labels, the demonstrations' files or the settings change."""
    digest = hashlib.sha256(json.dumps(config.to_json(), sort_keys=True).encode())
    for seg in segments:
        digest.update(json.dumps(dataclasses.asdict(seg), sort_keys=True).encode())
        stat = (root / seg.demo).stat()
        digest.update(f"{stat.st_size}:{stat.st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


def _is_current(target: Path, fingerprint: str) -> bool:
    """Whether the model at ``target`` was trained on these labels with these settings."""
    return target.exists() and training_fingerprint(target) == fingerprint


def _with_model(library, transition, relative: str, root: Path):
    """Point the library's controller at its new model and save library.toml atomically."""
    spec = library.controllers[transition]
    controllers = dict(library.controllers)
    controllers[transition] = dataclasses.replace(spec, model=relative)
    updated = dataclasses.replace(library, controllers=controllers)
    updated.save(root)
    return updated

