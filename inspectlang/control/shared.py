"""Training the shared robot-centred model: the user's demonstrations, generated layouts, DAgger.

``train_shared(root, library, segments, demos, config)`` is what ``inspectlang train`` does
by default:

1. pairs from the library's labelled demonstrations (``control.ego.stretch_pairs``);
2. with ``config.generated = N > 0``: N copies of the demonstrations' own layouts with about
   ``config.scatter`` obstacles scattered on the route (``sim.scatter``), the scripted operator
   driving the library's transitions on each, labelled by arrival at the library's goals like
   the user's demonstrations;
3. a first fit, from the weights of ``config.prior`` when given (the shipped prior by default,
   ``train_prior``: the same recipe on the training rigs alone); then ``config.dagger_rounds`` rounds of DAgger: the model drives every
   transition on fresh generated layouts through the planner with no obstacle term (as
   ``mpc-goal`` drives: `mpc-raw` until the twenty-fifth session), the scripted operator
   labels the states it reached (``sim.expert``), and the model is trained further on
   everything gathered so far;
4. with ``config.keep_prior = k > 0`` (and a prior): the weights written are ``k`` of the
   prior's and ``1 - k`` of the fine-tuned ones (``blend_toward``, WiSE-FT).

The model is written after the first fit and after every round (atomically), so Ctrl-C keeps
the last finished stage. Its JSON lists the pairs from each source.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from inspectlang.artefacts import segments as segments_file
from inspectlang.control.clearance import clearance_penalty, signed_fields
from inspectlang.control.ego import (CROP_RESOLUTION, CROP_SAMPLES, CROP_SIZE, SOURCES, EgoPairs, EgoView,
                                     stretch_pairs)
from inspectlang.control.models import EGO_FEATURES, HORIZONS, SHARED, BehaviourModel, ModelSpec
from inspectlang.errors import ModelError, UsageError
from inspectlang.library import ORIGIN

MODEL_FILE = "models/shared.pt"
VALIDATION_EVERY = 8  # every 8th demonstration and generated layout is held out for validation
DAGGER_NOISE = 0.1  # wheel-speed noise of the DAgger rollouts, as in `evaluate control`
# How far from the start goal's centre a DAgger episode may begin, as a share of its radius. A
# program's next leg starts where the robot entered the last goal's radius, at its edge, but a
# prior continued with DAgger episodes starting anywhere up to the edge (1.0) completed fewer
# held-out runs (81 of 90 against 88; docs/benchmarks.md, fourteenth session).
DAGGER_START_REACH = 0.5
# DAgger drives the planner as every shipped prior was trained with it: 80 rollouts, no heading
# along the model's path (``MPPIController``'s ``face_path``), and the goal rule where the model
# predicts a standstill (`mpc-goal`), though `evaluate control` plans the models alone with 160
# (controllers.MODELS_ALONE_SAMPLES), that heading (twenty-fourth session) and, under `mpc-raw`,
# the heading probe (twenty-fifth), so that `train` makes the models it made before.
# DAgger with 160, labelling the states of the planner the models now run under, gained nothing:
# `train`'s defaults then had 136 contacts on the held-out sets' 672 runs against 117, and the
# tour's settings 128 against 136 (docs/benchmarks.md, twenty-third session).
DAGGER_SAMPLES = 80


@dataclass(frozen=True)
class Goal:
    """A goal the shared model drives to: its name, position and radius (m)."""

    name: str
    x: float
    y: float
    radius: float


def demonstration_pairs(root: Path, segments, demos, goals: dict[str, Goal], every: int,
                        view: EgoView = EgoView()) -> EgoPairs:
    """Pairs from every labelled stretch of the user's demonstrations (to a known goal), their
    crops rendered through ``view``."""
    pairs = EgoPairs.empty()
    names = list(dict.fromkeys(s.demo for s in segments))
    for seg in segments:
        goal = goals.get(seg.to)
        if goal is None:
            continue
        demo = demos[seg.demo]
        if seg.end > len(demo.pose):
            raise ModelError(f"segment {seg.from_}->{seg.to} [{seg.start}, {seg.end}) lies beyond "
                             f"the end of {seg.demo} ({len(demo.pose)} steps)",
                             file=str(segments_file.path(root)),
                             hint="rebuild the library with `inspectlang library build`")
        pairs = pairs.extend(stretch_pairs(demo.rig, demo.pose, demo.velocity, seg.start, seg.end,
                                           (goal.x, goal.y), "demonstrations", names.index(seg.demo),
                                           every, view=view))
    return pairs


def route_of(segments_of_demo, rig, goals: dict[str, Goal]) -> list[str]:
    """The demonstration's sequence of library goals, as the rig's own goal names (the nearest
    area or waypoint within the goal's radius + 1 m; goals with none are left out)."""
    names = list(rig.goal_names)
    positions = np.array([rig.goal_position(n) for n in names])
    route = []
    for seg in segments_of_demo:
        for label in ((seg.from_,) if not route else ()) + (seg.to,):
            goal = goals.get(label)
            if goal is None:
                continue
            d = np.hypot(*(positions - (goal.x, goal.y)).T)
            if d.min() <= goal.radius + 1.0:
                name = names[int(np.argmin(d))]
                if not route or route[-1] != name:
                    route.append(name)
    return _first_cover(route)


def _first_cover(route: list[str]) -> list[str]:
    """The shortest start of ``route`` that drives each of its legs at least once: generated
    layouts need every transition, not every repeat (the paper's patrol repeats itself)."""
    legs = set(zip(route, route[1:]))
    seen = set()
    for k, leg in enumerate(zip(route, route[1:])):
        seen.add(leg)
        if seen == legs:
            return route[:k + 2]
    return route


def generated_pairs(sources, goals_of, count: int, scatter: int, seed: int, every: int,
                    progress: bool, view: EgoView = EgoView(), style: str = "spread"
                    ) -> tuple[EgoPairs, list[Task]]:
    """Pairs from the scripted operator on ``count`` generated layouts, and a Task per layout.

    ``sources`` are (rig, route) pairs to generate from, in turn; ``goals_of(rig)`` gives the
    goals (name -> Goal) the recordings are labelled by (arrival in their radius), and the
    transitions between them are what the layout's Task practises. ``style`` names where the
    obstacles go (``sim.scatter.STYLES``).
    """
    from inspectlang.control.dataset import arrival_segments
    from inspectlang.errors import SimulationError
    from inspectlang.sim.scatter import STYLES, record_scattered

    pairs, tasks = EgoPairs.empty(), []
    sources = [(rig, route) for rig, route in sources if len(route) >= 2]
    if not sources or count <= 0:
        return pairs, tasks
    for i in tqdm(range(count), desc="generated layouts", unit="layout", disable=not progress,
                  leave=False):
        rig, route = sources[i % len(sources)]
        count_here = (scatter, scatter + 2, max(1, scatter // 2))[i % 3]  # sparse to dense
        try:
            demo = record_scattered(rig, route, count_here, seed=seed * 100_003 + i,
                                    keep_left=bool(i % 2), scatter_style=STYLES[style])
        except SimulationError:
            continue  # this draw left no drivable layout; the next one will do
        goals = goals_of(rig)
        found = []
        for a, b, start, end in arrival_segments(demo.pose[:, :2], list(goals.values()),
                                                 start=ORIGIN):
            if a == ORIGIN:
                continue
            found.append((a, b))
            goal = goals[b]
            pairs = pairs.extend(stretch_pairs(demo.rig, demo.pose, demo.velocity, start, end,
                                               (goal.x, goal.y), "generated", 1000 + i, every,
                                               view=view))
        tasks.append(Task(demo.rig, goals, tuple(dict.fromkeys(found))))
    return pairs, tasks


@dataclass(frozen=True)
class Task:
    """A layout to practise on, its goals, and the transitions to drive between them."""

    layout: object  # Rig
    goals: dict
    transitions: tuple


def dagger_pairs(model: BehaviourModel, tasks: list[Task], rng: np.random.Generator, episodes: int,
                 every: int, progress: bool, counterfactuals: float = 0.0, pick: str = "uniform",
                 chain: float = 0.0, contacts: int = 1, reach: float = DAGGER_START_REACH,
                 standstill: str = "goal") -> tuple[EgoPairs, dict]:
    """Let ``model`` drive (as ``mpc-goal`` does) ``episodes`` transitions drawn from ``tasks``;
    the expert labels every ``every``-th state it reached. With ``counterfactuals`` P > 0, a
    share P of those states with an obstacle in the crop is also learnt with one such obstacle
    taken out of the layout (``counterfactual_pairs``; ``pick`` says which). With ``chain``
    C > 0, an episode that arrived is followed, with probability C, by one that drives on from
    there to a goal a transition of the layout leads to, as the next leg of a program does
    (still moving). An episode ends at its ``contacts``-th contact: with more than 1, the states
    after touching something, where a run gets stuck, are labelled too. A fresh episode starts
    within ``reach`` of its start goal's radius (``dagger_start``). Where the model predicts
    standing still away from the goal, ``standstill`` says what it does
    (``controllers.STANDSTILL_RULES``: "goal", as every shipped prior was trained, or "probe",
    as `mpc-raw` drives). Returns the pairs and how the episodes ended (with how many
    counterfactual pairs were made, and how many episodes drove on after a contact)."""
    from inspectlang.control.controllers import MPPIController, Target, models_alone_config
    from inspectlang.control.ego import ego_features, to_robot
    from inspectlang.sim.expert import expert_for
    from inspectlang.sim.physics import Simulator

    planner = models_alone_config(DAGGER_SAMPLES)
    pairs, outcomes = EgoPairs.empty(), {"arrived": 0, "collided": 0, "stuck": 0, "timeout": 0}
    tasks = [t for t in tasks if t.transitions]
    if not tasks:
        return pairs, outcomes
    view = EgoView.of(model.spec)
    sim = task = b = None  # the episode before, when the next one runs on from its arrival
    for k in tqdm(range(episodes), desc="DAgger", unit="episode", disable=not progress, leave=False):
        onward = [t for t in task.transitions if t[0] == b] if sim is not None else []
        # A program's next leg starts where the last one arrived, still moving.
        running_on = chain > 0 and onward and rng.random() < chain
        if not running_on:
            task = tasks[int(rng.integers(len(tasks)))]
        layout = task.layout
        choices = onward if running_on else task.transitions
        a, b = choices[int(rng.integers(len(choices)))]
        goal = task.goals[b]
        expert = expert_for(layout, (goal.x, goal.y))
        if not running_on:
            pose0 = dagger_start(task.goals[a], rng, reach)
            if not expert.reachable_from(pose0[:2]):
                sim = None
                continue
            sim = Simulator(layout, seed=int(rng.integers(2**31)), start=pose0,
                            actuation_noise=DAGGER_NOISE)
        controller = MPPIController(Target(b, goal.x, goal.y, goal.radius), model, avoid=False,
                                    seed=int(rng.integers(2**31)), config=planner,
                                    standstill=standstill, face_path=False)
        touched = sim.collisions
        poses, velocities, outcome = _drive(sim, controller, limit=sim.time + EPISODE_LIMIT,
                                            contacts=touched + contacts)
        outcomes[outcome] += 1
        if sim.collisions > touched and outcome != "collided":
            outcomes["touched"] = outcomes.get("touched", 0) + 1
        if outcome != "arrived":
            sim = None
        # A state the model drove into a corner (no clear cell within 1 m) has no expert label.
        steps = np.array([i for i in range(0, len(poses), every) if expert.reachable_from(poses[i, :2])],
                         dtype=int)
        if not len(steps):
            continue
        labels = np.stack([expert.future(poses[i], velocities[i], HORIZONS) for i in steps])
        offsets = labels - poses[steps, None, :2]
        pairs = pairs.extend(EgoPairs(view.crops(layout, poses[steps]),
                                      ego_features(poses[steps], velocities[steps], (goal.x, goal.y)),
                                      to_robot(offsets, poses[steps, 2]),
                                      np.full(len(steps), SOURCES.index("dagger"), np.int8),
                                      np.full(len(steps), 2000 + k, np.int32)))
        if counterfactuals > 0:
            extra = counterfactual_pairs(layout, (goal.x, goal.y), poses[steps], velocities[steps],
                                         counterfactuals, rng, 2000 + k, pick, view)
            outcomes["counterfactual_pairs"] = outcomes.get("counterfactual_pairs", 0) + len(extra)
            pairs = pairs.extend(extra)
    return pairs, outcomes


def dagger_start(start: Goal, rng: np.random.Generator, reach: float = DAGGER_START_REACH
                 ) -> tuple[float, float, float]:
    """Where a DAgger episode from ``start`` begins: anywhere within ``reach`` of its radius
    (``DAGGER_START_REACH`` by default), facing any way."""
    angle, offset = rng.uniform(0, 2 * math.pi), rng.uniform(0, reach * start.radius)
    return (start.x + offset * math.cos(angle), start.y + offset * math.sin(angle),
            rng.uniform(-math.pi, math.pi))


def counterfactual_pairs(layout, goal: tuple[float, float], poses: np.ndarray, velocities: np.ndarray,
                         share: float, rng: np.random.Generator, group: int, pick: str = "uniform",
                         view: EgoView = EgoView()) -> EgoPairs:
    """For a ``share`` of the states with an obstacle in the model's crop: one of those obstacles
    taken out of ``layout``, the crop rendered without it and the expert's label on the edited
    layout. The model then learns, in the very form an explanation asks it (``explain`` by
    removal), which obstacles change the way and which do not. ``pick`` "uniform" takes any one
    of them; "largest" the one whose removal moves the expert's path most (mean over the
    horizons), the operator's own top obstacle. One expert per removed obstacle serves every
    state of the stretch."""
    from inspectlang.control.ego import ego_features, to_robot
    from inspectlang.control.train import COUNTERFACTUAL_PICKS

    if pick not in COUNTERFACTUAL_PICKS:
        raise ValueError(f"pick must be one of {COUNTERFACTUAL_PICKS}, not {pick!r}")
    chosen: list[tuple[int, list[str]]] = []  # (state, the obstacles it may be learnt without)
    for i, pose in enumerate(poses):
        near = _obstacles_in_crop(layout, pose, view)
        if near and rng.random() < share:
            chosen.append((i, [near[int(rng.integers(len(near)))]] if pick == "uniform" else near))
    future = _futures_without(layout, goal, poses, velocities, chosen)
    if pick == "largest":
        picks = _largest_moves(layout, goal, poses, velocities, chosen, future)
    else:
        picks = {i: near[0] for i, near in chosen if (i, near[0]) in future}
    by_obstacle: dict[str, list[int]] = {}
    for i, ident in picks.items():
        by_obstacle.setdefault(ident, []).append(i)
    out = EgoPairs.empty()
    for ident, rows in by_obstacle.items():
        edited = layout.without_obstacle(ident)
        labels = np.stack([future[i, ident] for i in rows])
        out = out.extend(EgoPairs(view.crops(edited, poses[rows]),
                                  ego_features(poses[rows], velocities[rows], goal),
                                  to_robot(labels - poses[rows, None, :2], poses[rows, 2]),
                                  np.full(len(rows), SOURCES.index("dagger"), np.int8),
                                  np.full(len(rows), group, np.int32)))
    return out


def _futures_without(layout, goal, poses, velocities, chosen) -> dict:
    """{(state, obstacle): the expert's label on ``layout`` without that obstacle}, for every
    obstacle each chosen state may be learnt without, where the expert can drive from there."""
    from inspectlang.sim.expert import expert_for

    experts = {ident: expert_for(layout.without_obstacle(ident), goal)
               for ident in dict.fromkeys(o for _, near in chosen for o in near)}
    return {(i, ident): experts[ident].future(poses[i], velocities[i], HORIZONS)
            for i, near in chosen for ident in near if experts[ident].reachable_from(poses[i, :2])}


def _largest_moves(layout, goal, poses, velocities, chosen, future) -> dict[int, str]:
    """{state: the obstacle whose removal moves the expert's path most there} (mean distance
    over the horizons between the label without it and the label on ``layout``)."""
    from inspectlang.sim.expert import expert_for

    base = expert_for(layout, goal)
    picks = {}
    for i, near in chosen:
        options = [o for o in near if (i, o) in future]
        if options and base.reachable_from(poses[i, :2]):
            now = base.future(poses[i], velocities[i], HORIZONS)
            picks[i] = max(options, key=lambda o: float(np.linalg.norm(future[i, o] - now, axis=1).mean()))
    return picks


def _obstacles_in_crop(layout, pose, view: EgoView = EgoView()) -> list[str]:
    """Ids of the obstacles whose footprint may reach the robot-centred crop at ``pose``."""
    half = view.size * view.resolution / 2
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    found = []
    for o in layout.obstacles:
        dx, dy = o.x - float(pose[0]), o.y - float(pose[1])
        ahead, left = c * dx + s * dy - view.shift, -s * dx + c * dy
        if max(abs(ahead), abs(left)) <= half + o.radius:
            found.append(o.id)
    return found


EPISODE_LIMIT = 60.0  # s of simulated time a DAgger episode may take


def _drive(sim, controller, limit: float = EPISODE_LIMIT, stuck_after: float = 8.0, contacts: int = 1):
    """Run one controller until it arrives, touches something ``contacts`` times, stalls or runs
    out of time."""
    from inspectlang.control.controllers import Observation

    poses, velocities = [], []
    anchor, anchor_time = sim.pose[:2], sim.time
    while sim.time < limit:
        pose, velocity = tuple(sim.pose), tuple(sim.velocity)
        poses.append(pose)
        velocities.append(velocity)
        command = controller.act(Observation(sim.time, pose, velocity, sim.crop(100), sim.scene))
        if controller.done:
            return np.array(poses), np.array(velocities), "arrived"
        sim.step(command)
        if sim.collisions >= contacts:
            return np.array(poses), np.array(velocities), "collided"
        if math.dist(sim.pose[:2], anchor) > 0.3:
            anchor, anchor_time = sim.pose[:2], sim.time
        elif sim.time - anchor_time > stuck_after:
            return np.array(poses), np.array(velocities), "stuck"
    return np.array(poses), np.array(velocities), "timeout"


# --- fitting ------------------------------------------------------------------------------------


def new_model(pairs: EgoPairs, width: int, seed: int, hypotheses: int = 1,
              view: EgoView = EgoView(samples=CROP_SAMPLES)) -> BehaviourModel:
    """A fresh shared model whose normalisation comes from ``pairs``, reading crops through
    ``view``."""
    std = np.maximum(pairs.states.std(0), 1e-3)
    scale = float(np.sqrt((pairs.targets ** 2).mean())) if len(pairs) else 1.0
    spec = ModelSpec(transition=SHARED, crop_size=view.size, channels=1, width=width,
                     horizons=HORIZONS, state_features=EGO_FEATURES,
                     state_mean=tuple(map(float, pairs.states.mean(0))), state_std=tuple(map(float, std)),
                     target_scale=max(scale, 0.1), crop_resolution=view.resolution, frame="robot",
                     shared=True, hypotheses=hypotheses, crop_samples=view.samples,
                     crop_shift=view.shift)
    model = BehaviourModel.new(spec, seed=seed)
    if hypotheses > 1:
        with torch.no_grad():
            model.net.head.bias[:hypotheses * spec.outputs_per_path] += _spread(spec)
    return model


# Where the hypotheses of a widened model start apart: bent left and right by up to this much
# (m) at the last horizon, so that from the first batch each one wins its own side's swerves.
SPREAD = 1.0
# Loss weights of a multi-hypothesis model: the share of the squared error every hypothesis
# pays, winner or not (so that none is left behind where it never wins), and the weight of the
# cross-entropy that teaches which hypothesis the label is nearest.
RUNNER_UP_SHARE = 0.05
CHOICE_WEIGHT = 0.1


def _spread(spec: ModelSpec) -> torch.Tensor:
    """(K * 2H,) scaled offsets that bend hypothesis k's path left by (k - (K-1)/2) / (K-1) *
    2 * SPREAD m at the last horizon, in proportion along the way."""
    k, h = spec.hypotheses, len(spec.horizons)
    side = (torch.arange(k, dtype=torch.float32) - (k - 1) / 2) / max(1, (k - 1) / 2)
    along = torch.arange(1, h + 1, dtype=torch.float32) / h
    offsets = torch.zeros(k, h, 2)
    offsets[..., 1] = side[:, None] * along[None] * SPREAD / spec.target_scale
    return offsets.reshape(-1)


def view_for(config, prior: BehaviourModel | None) -> EgoView:
    """The crop a training run renders its pairs with: the prior's (the default crop from
    scratch), with ``config.crop_samples`` (``ModelSpec.crop_samples``) and ``config.crop_shift``
    (``ModelSpec.crop_shift``) in its place where given."""
    view = EgoView.of(prior.spec) if prior is not None else EgoView(CROP_SIZE, CROP_RESOLUTION,
                                                                   CROP_SAMPLES)
    if config.crop_samples:
        view = replace(view, samples=config.crop_samples)
    if config.crop_shift is not None:
        view = replace(view, shift=float(config.crop_shift))
    return view


def with_crop_samples(model: BehaviourModel, samples: int) -> BehaviourModel:
    """A copy of ``model`` that reads crops averaged over ``samples`` points per pixel side,
    with the same weights: training on such crops then adapts it (a solid pixel still reads
    255 and a free one 0; only pixels on an edge read between)."""

    if model.spec.crop_samples == samples:
        return model
    spec = replace(model.spec, crop_samples=samples)
    return BehaviourModel(spec, model.net, dict(model.training))


def with_crop_shift(model: BehaviourModel, shift: float) -> BehaviourModel:
    """A copy of a robot-centred shared model whose crop's centre lies ``shift`` m ahead of the
    robot, reading what it still sees as it did.

    The convolutions (stride 2, three times) map each 8 x 8 px block of the crop to one cell of
    the features the dense layers read, so a crop moved ahead by a whole number of cells moves
    the same features that many rows down. The first dense layer's weights move with them: a
    cell keeps the weights it had where it showed the same ground, the rows that newly show
    ground ahead start at zero (the model ignores them until training teaches it to read them)
    and the rows that fell off behind are dropped. Training on shifted crops then adapts it.
    """
    if math.isclose(model.spec.crop_shift, shift, abs_tol=1e-9):
        return model
    if model.spec.frame != "robot":
        raise ModelError("only the robot-centred shared model reads a shifted crop",
                         hint="leave --crop-shift out for the paper's world-frame models")
    join = model.net.join[0].weight.detach()
    channels = [m for m in model.net.features if isinstance(m, torch.nn.Conv2d)][-1].out_channels
    cells = (join.shape[1] - len(model.spec.state_features)) // channels
    side = math.isqrt(cells)
    cell = model.spec.crop_size * (model.spec.crop_resolution or CROP_RESOLUTION) / side  # m per cell
    rows = (shift - model.spec.crop_shift) / cell
    if not math.isclose(rows, round(rows), abs_tol=1e-6) or abs(round(rows)) >= side:
        raise UsageError(f"a crop shift of {shift:g} m moves this model's crop by {rows:.2f} "
                         f"of its {cell:g} m feature cells; it can only move by whole cells",
                         hint=f"use a multiple of {cell:g} m, e.g. --crop-shift {cell:g}")
    k = round(rows)
    grid = join[:, :cells * channels].reshape(len(join), channels, side, side)
    moved = torch.zeros_like(grid)
    if k >= 0:
        moved[:, :, k:] = grid[:, :, :side - k]
    else:
        moved[:, :, :side + k] = grid[:, :, -k:]
    net = copy.deepcopy(model.net)
    with torch.no_grad():
        net.join[0].weight[:, :cells * channels] = moved.reshape(len(join), -1)
    return BehaviourModel(replace(model.spec, crop_shift=float(shift)), net, dict(model.training))


# Relative size of the noise that sets a widened network's copied filters apart: copies that
# stayed equal would get equal gradients and never learn anything the original did not.
WIDEN_NOISE = 0.001


def with_width(model: BehaviourModel, width: int, seed: int = 0, noise: float = WIDEN_NOISE
               ) -> BehaviourModel:
    """A copy of a robot-centred shared model with ``width`` times the base filters per
    convolution, computing (nearly) the same function (Net2WiderNet, Chen et al. 2016).

    Every new filter copies one of the old ones (in turn), and the next layer reads each copy
    with its weight divided by the number of copies, so the sum is unchanged; the copies' input
    weights then get ``noise`` relative noise so that training can set them apart.
    A model as wide already, or wider, is returned as it is.
    """

    from inspectlang.control.models import network_for

    if width <= model.spec.width:
        return model
    if model.spec.frame != "robot":
        raise ModelError("only the robot-centred shared model can be widened",
                         hint="train the paper's world-frame models with --width from scratch")
    spec = replace(model.spec, width=width)
    wider = BehaviourModel(spec, network_for(spec), dict(model.training))
    old, new = model.net.state_dict(), wider.net.state_dict()
    generator = torch.Generator().manual_seed(int(seed))
    convolutions = [name[:-len(".weight")] for name in old
                    if name.startswith("features.") and name.endswith(".weight")]
    source = torch.arange(old[f"{convolutions[0]}.weight"].shape[1])  # the crop's channels
    copies = torch.ones(len(source))
    for name in convolutions:
        weight, bias = old[f"{name}.weight"], old[f"{name}.bias"]
        chosen = torch.arange(new[f"{name}.weight"].shape[0]) % len(weight)  # old filter of each new
        widened = weight[chosen][:, source] / copies[None, :, None, None]
        jitter = torch.randn(widened.shape, generator=generator) * noise * weight.std()
        new[f"{name}.weight"] = widened + jitter * (torch.arange(len(chosen)) >= len(weight))[:, None, None, None]
        new[f"{name}.bias"] = bias[chosen]
        source, copies = chosen, torch.bincount(chosen, minlength=len(weight)).to(weight.dtype)[chosen]
    # The flattened features are channel-major: each old channel's cells, read once per copy.
    join = old["join.0.weight"]
    cells = (join.shape[1] - len(spec.state_features)) // len(weight)
    columns = (source[:, None] * cells + torch.arange(cells)[None]).reshape(-1)
    scale = copies.repeat_interleave(cells)
    new["join.0.weight"] = torch.cat([join[:, columns] / scale[None], join[:, len(weight) * cells:]], dim=1)
    for name, value in old.items():
        if not name.startswith("features.") and name != "join.0.weight":
            new[name] = value
    wider.net.load_state_dict(new)
    wider.net.eval()
    return wider


def with_hypotheses(model: BehaviourModel, hypotheses: int) -> BehaviourModel:
    """A copy of a one-path shared model that predicts ``hypotheses`` paths: the same features,
    every hypothesis starting as the one path bent apart (``SPREAD``), equally probable."""

    from inspectlang.control.models import network_for

    if model.spec.hypotheses == hypotheses:
        return model
    if model.spec.hypotheses != 1:
        raise ModelError(f"the model predicts {model.spec.hypotheses} hypotheses, not 1 or "
                         f"{hypotheses}", hint="start from a one-path model, or ask for its count")
    spec = replace(model.spec, hypotheses=hypotheses)
    widened = BehaviourModel(spec, network_for(spec), dict(model.training))
    state = dict(model.net.state_dict())
    weight, bias = state.pop("head.weight"), state.pop("head.bias")
    # Every path's rows copied, bent apart; the logits' rows zero (equally probable).
    state["head.weight"] = torch.cat([weight.repeat(hypotheses, 1), weight.new_zeros(hypotheses, weight.shape[1])])
    state["head.bias"] = torch.cat([bias.repeat(hypotheses) + _spread(spec), bias.new_zeros(hypotheses)])
    widened.net.load_state_dict(state)
    widened.net.eval()
    return widened


def path_loss(model: BehaviourModel, predicted: torch.Tensor, targets: torch.Tensor,
              fields: torch.Tensor | None, clearance: float) -> torch.Tensor:
    """The training loss of a batch: (B, outputs) raw outputs, (B, 2H) scaled targets.

    One path: its mean squared error. Several: the winner takes all (Rupprecht et al. 2017;
    the hypothesis nearest the label pays its squared error, every one a small share of its
    own), plus the cross-entropy of the logits against the winner. The clearance term
    (``control.clearance``), with a field per pair, is paid by every hypothesis.
    """
    scale = model.spec.target_scale
    paths, logits = model.split(predicted)  # (B, K, 2H)
    error = ((paths - targets[:, None]) ** 2).mean(dim=-1)  # (B, K)
    if logits is None:
        loss = error[:, 0].mean()
    else:
        winner = error.detach().argmin(dim=1)
        best = error.gather(1, winner[:, None])[:, 0]
        loss = ((1 - RUNNER_UP_SHARE) * best + RUNNER_UP_SHARE * error.mean(dim=1)).mean() \
            + CHOICE_WEIGHT * torch.nn.functional.cross_entropy(logits, winner)
    if fields is not None:
        k = paths.shape[1]
        shape = (len(predicted) * k, -1, 2)
        loss = loss + clearance / scale ** 2 * clearance_penalty(
            paths.reshape(shape) * scale, targets.repeat_interleave(k, dim=0).view(shape) * scale,
            fields.repeat_interleave(k, dim=0) if k > 1 else fields,
            model.spec.crop_resolution or CROP_RESOLUTION, shift=model.spec.crop_shift)
    return loss


def fit(model: BehaviourModel, train: EgoPairs, epochs: int, batch_size: int, learning_rate: float,
        rng: np.random.Generator, progress: bool, desc: str, clearance: float = 0.0) -> list[float]:
    """Adam on ``path_loss`` of the scaled targets (the mean squared error, or the winner takes
    all of several hypotheses), plus ``clearance`` times the clearance term
    (``control.clearance``, in the same scaled units); the loss per epoch."""
    net = model.net
    optimiser = torch.optim.Adam(net.parameters(), lr=learning_rate)
    states = model.encode_states(train.states)
    scale = model.spec.target_scale
    targets = torch.from_numpy(train.targets.reshape(len(train), -1) / scale).float()
    resolution = model.spec.crop_resolution or CROP_RESOLUTION
    fields = torch.from_numpy(signed_fields(train.crops, resolution)) if clearance > 0 else None
    losses = []
    bar = tqdm(range(epochs), desc=desc, unit="epoch", disable=not progress, leave=False)
    for _ in bar:
        net.train()
        order = rng.permutation(len(train))
        total = 0.0
        for first in range(0, len(order), batch_size):
            idx = np.sort(order[first:first + batch_size])
            crops = torch.from_numpy(train.crops[idx]).float().div_(255.0)
            loss = path_loss(model, net(crops, states[idx]), targets[idx],
                             None if fields is None else fields[idx], clearance)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / max(1, len(order)))
        bar.set_postfix(loss=f"{losses[-1]:.4f}")
    net.eval()
    return losses


def validation_error(model: BehaviourModel, val: EgoPairs) -> dict[str, float] | None:
    """Mean error (m) per horizon on held-out pairs."""
    if not len(val):
        return None
    predicted = np.concatenate([model.predict(val.crops[i:i + 512].astype(np.float32) / 255.0,
                                              val.states[i:i + 512]) for i in range(0, len(val), 512)])
    error = np.linalg.norm(predicted - val.targets, axis=-1).mean(axis=0)
    return {str(h): round(float(e), 4) for h, e in zip(model.spec.horizons, error)}


def held_out(pairs: EgoPairs) -> np.ndarray:
    """(N,) bool: the pairs of every ``VALIDATION_EVERY``-th demonstration or layout."""
    return (pairs.group % VALIDATION_EVERY) == VALIDATION_EVERY - 1


@dataclass(frozen=True)
class SharedReport:
    """What training the shared model did: its pairs per source, time, validation error and
    the outcome of each DAgger round."""

    model: str
    pairs: dict  # per source
    seconds: float
    val_error_m: dict | None
    dagger: list  # per round: how the episodes ended
    prior: str | None = None  # the model training started from (simulator data), if any
    kept_prior: float = 0.0  # share of the prior's weights in the model written (blend_toward)


def train_shared(root: Path, library, segments, demos, config, progress: bool = True,
                 save=None) -> tuple[BehaviourModel, SharedReport]:
    """Build the data and train the shared model (see the module docstring)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small batches: one thread is faster, and fair to a shared machine
    try:
        return _train_shared(root, library, segments, demos, config, progress, save)
    finally:
        torch.set_num_threads(threads)


def _train_shared(root, library, segments, demos, config, progress, save):
    goals = {name: Goal(name, g.x, g.y, g.radius) for name, g in library.goals.items()}
    prior = load_prior(config.prior) if config.prior else None
    data = demonstration_pairs(root, segments, demos, goals, max(1, config.every),
                               view_for(config, prior))
    if not len(data):
        raise ModelError("no labelled demonstration step drives to a goal of the library",
                         file=str(segments_file.path(root)),
                         hint="rebuild the library with `inspectlang library build`")
    labelled = {g for seg in segments for g in (seg.from_, seg.to) if g in goals}
    visiting = {name: goal for name, goal in goals.items() if name in labelled}
    by_demo: dict[str, list] = {}
    for seg in segments:
        by_demo.setdefault(seg.demo, []).append(seg)
    sources = [(demos[name].rig, route_of(segs, demos[name].rig, goals)) for name, segs in by_demo.items()]
    return fit_with_dagger(data, sources, lambda rig: visiting, config, progress, save, prior)


def fit_with_dagger(data: EgoPairs, sources, goals_of, config, progress: bool, save=None,
                    prior: BehaviourModel | None = None):
    """Generated layouts, a first fit (from ``prior``'s weights when given), DAgger rounds."""
    started = time.perf_counter()
    # Read before training: the model trained is the prior itself, and every stamp replaces its
    # metadata, so later stamps would find the prior's source gone.
    source = None if prior is None else prior.training.get("source")
    rng = np.random.default_rng([config.seed, 0x5A4ED])
    every = max(1, config.every)
    view = view_for(config, prior)
    model = start = None
    if prior is not None:  # first, so that a setting the prior cannot take fails before the data
        model = with_hypotheses(with_width(prior, config.width, config.seed),
                                config.hypotheses or prior.spec.hypotheses)
        model = with_crop_shift(with_crop_samples(model, view.samples), view.shift)
        if config.keep_prior:  # a copy: the model trained may be the prior object itself
            start = copy.deepcopy(model.net.state_dict())

    def finished(model):  # what is written after a stage: the blend with the prior, if asked
        if start is None:
            return model
        blended = blend_toward(model, start, config.keep_prior)
        blended.training = {**model.training, "kept_prior": config.keep_prior,
                            "val_error_m": validation_error(blended, val),
                            "val_error_m_before_blend": model.training.get("val_error_m")}
        return blended
    generated, tasks = generated_pairs(sources, goals_of, config.generated, config.scatter,
                                       config.seed, every, progress, view, config.layout_style)
    data = data.extend(generated)
    val_mask = held_out(data)
    val, train = data.subset(val_mask), data.subset(~val_mask)
    if model is None:
        model = new_model(train, config.width, config.seed, config.hypotheses or 1, view)
    losses = fit(model, train, config.epochs, config.batch_size, config.learning_rate, rng,
                 progress, "shared model", config.clearance)
    rounds: list[dict] = []
    _stamp(model, data, val, losses, rounds, started, config, tasks, source)
    if save is not None:
        save(finished(model))
    practice = [t for i, t in enumerate(tasks) if i % VALIDATION_EVERY != VALIDATION_EVERY - 1] or tasks
    for r in range(config.dagger_rounds):
        extra, outcomes = dagger_pairs(model, practice, rng, config.dagger_episodes, every, progress,
                                       config.counterfactuals, config.counterfactual_pick,
                                       config.dagger_chain, config.dagger_contacts,
                                       config.dagger_start_reach, config.dagger_standstill)
        rounds.append(outcomes)
        train, data = train.extend(extra), data.extend(extra)
        losses += fit(model, train, config.dagger_epochs, config.batch_size,
                      config.learning_rate * 0.5, rng, progress, f"DAgger round {r + 1}",
                      config.clearance)
        _stamp(model, data, val, losses, rounds, started, config, tasks, source)
        if save is not None:
            save(finished(model))
    model = finished(model)
    report = SharedReport(MODEL_FILE, data.counts(), round(time.perf_counter() - started, 3),
                          model.training.get("val_error_m"), rounds, source,
                          config.keep_prior if start is not None else 0.0)
    return model, report


def blend_toward(model: BehaviourModel, start: dict, share: float) -> BehaviourModel:
    """A copy of ``model`` whose weights are ``share`` of ``start``'s (a state dict of the same
    network: the prior fine-tuning began from) and ``1 - share`` of its own: WiSE-FT (Wortsman
    et al., "Robust fine-tuning of zero-shot models", 2022).

    Fine-tuning on a user's few demonstrations, all on one deck, pulls the prior toward that
    deck; the blend keeps what the prior knew of obstacles on other decks, and the fine-tuned
    share what the demonstrations add (``TrainConfig.keep_prior`` has the figures).
    """
    out = copy.deepcopy(model)
    out.net.load_state_dict(_weighted_mean([model.net.state_dict(), start], [1 - share, share]))
    return out


def _weighted_mean(states: list[dict], weights: list[float]) -> dict:
    """The weighted mean of state dicts of one network, in double precision; buffers that are
    not floating point (counters) are the first's."""
    total = sum(weights)
    return {name: (sum(w * s[name].double() for w, s in zip(weights, states)) / total).to(value.dtype)
            if value.is_floating_point() else value for name, value in states[0].items()}


# --- the shipped prior ------------------------------------------------------------------------

PRIOR_FILE = "shared-prior.pt"
RING_ROUTE = "1 2 3 4 1 4 3 2 1"  # every transition of the shipped decks, both ways round


def shipped_prior_path() -> Path:
    """Where the shipped prior of the shared model lies (stdlib/models/shared-prior.pt)."""
    from importlib import resources

    return Path(str(resources.files("inspectlang.stdlib") / "models" / PRIOR_FILE))


def load_prior(spec: str) -> BehaviourModel:
    """``"shipped"`` (stdlib/models/shared-prior.pt, made by `inspectlang models --shared`) or a
    path to a shared model to start from."""
    path = shipped_prior_path() if spec == "shipped" else Path(spec)
    if spec == "shipped" and not path.is_file():
        raise ModelError("the shipped prior of the shared model is missing", file=str(path),
                         hint="make it with `make models` (`inspectlang models --shared`), or train "
                              "from scratch with `--prior none`")
    model = BehaviourModel.load(path)
    if not model.spec.shared:
        raise ModelError("the prior is not a shared robot-centred model", file=str(path),
                         hint="give a models/shared.pt, or `--prior none` to start from scratch")
    model.training = {**model.training, "source": str(path) if spec != "shipped" else
                      f"stdlib/models/{PRIOR_FILE}"}
    return model


def average_models(models: list[BehaviourModel], sources: list[str]) -> BehaviourModel:
    """The weight average of shared models of one shape (a "model soup", Wortsman et al. 2022).

    DAgger continuations of one prior stay in one basin of the loss, so their average is a model
    too, with less of either one's layout-to-layout error (docs/benchmarks.md, twelfth session:
    fewer failed runs and collisions on the held-out rigs than the uniform sibling alone). Every
    model must have the same spec: shape, inputs and scaling.
    """
    if len(models) < 2:
        raise UsageError("averaging needs at least two models", hint="give two or more PT files")
    first = models[0]
    for model, source in zip(models[1:], sources[1:]):
        if model.spec == first.spec:
            continue
        if replace(model.spec, crop_shift=first.spec.crop_shift) == first.spec:
            raise ModelError(f"the models to average differ in shape, inputs or scaling: this one's "
                             f"crop is shifted {model.spec.crop_shift:g} m, the first's "
                             f"{first.spec.crop_shift:g} m", file=source,
                             hint="move them onto one crop first: add --crop-shift M")
        raise ModelError("the models to average differ in shape, inputs or scaling", file=source,
                         hint="average only models continued from one prior (--start-from)")
    out = copy.deepcopy(first)
    out.net.load_state_dict(_weighted_mean([m.net.state_dict() for m in models], [1] * len(models)))
    parents, ancestors = lineage(models)
    out.training = {"averaged": [{"source": src, "record": rid} for src, rid in zip(sources, parents)],
                    "parents": parents, "lineage": ancestors}
    return out


# --- provenance: every ancestor recorded once --------------------------------------------------
#
# A prior's JSON says how it was made: its own step (``command``, the stage's figures), the
# records of the models it was made from (``parents``, by record id), and every ancestor's
# record once (``lineage``, by id). Nesting each parent's whole record instead doubled the file
# whenever a model was averaged with one of its own ancestors.


def record_id(record: dict) -> str:
    """A training record's identity: 16 hex digits of the sha256 of its canonical JSON."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def lineage(models: list[BehaviourModel]) -> tuple[list[str], dict[str, dict]]:
    """(the record ids of ``models``, every record of them and their ancestors by id): the
    provenance of a model made from ``models``."""
    ancestors: dict[str, dict] = {}
    parents = []
    for model in models:
        record = own_record(model.training, ancestors)
        parents.append(record_id(record))
        ancestors[parents[-1]] = record
    return parents, ancestors


def own_record(training: dict, ancestors: dict[str, dict]) -> dict:
    """``training`` without its ancestors, which are added to ``ancestors`` by id, nor where it
    was loaded from (``load_prior``'s ``source``, which the child records).

    Reads the nested form that priors written before the lineage had: ``averaged`` holding each
    parent's whole record, and a ``command`` holding the whole chain, of which an averaged
    record keeps only its own step (its parents' records carry theirs)."""
    record = {key: value for key, value in training.items() if key not in ("lineage", "source")}
    ancestors.update(training.get("lineage", {}))
    averaged = record.get("averaged")
    if isinstance(averaged, list) and any(isinstance(e, dict) and "record" not in e for e in averaged):
        entries = []
        for entry in averaged:
            parent = own_record(entry, ancestors)
            rid = record_id(parent)
            ancestors[rid] = parent
            entries.append({"source": entry.get("source"), "record": rid})
        record["averaged"], record["parents"] = entries, [e["record"] for e in entries]
        if isinstance(record.get("command"), str):
            record["command"] = record["command"].rsplit(" && ", 1)[-1]
    return record


def train_prior(config, progress: bool = True, start: BehaviourModel | None = None
                ) -> tuple[BehaviourModel, SharedReport]:
    """The shipped prior: the scripted operator and DAgger on layouts generated from the training
    rigs (never a held-out one), each labelled by its own areas. Simulator data only."""
    from inspectlang.sim.rig import Rig, training_rigs

    rigs = [Rig.load(name) for name in training_rigs()]

    def goals_of(rig):
        return {name: Goal(name, a.x, a.y, a.radius) for name, a in rig.areas.items()}

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return fit_with_dagger(EgoPairs.empty(), [(rig, RING_ROUTE.split()) for rig in rigs],
                               goals_of, config, progress, prior=start)
    finally:
        torch.set_num_threads(threads)


def _stamp(model, data: EgoPairs, val: EgoPairs, losses, rounds, started, config, tasks,
           prior: str | None = None) -> None:
    """The model's metadata after a stage of training; ``prior`` names the model it started from."""
    model.training = {
        "kind": "shared robot-centred",
        "pairs": len(data), "pairs_by_source": data.counts(),
        "simulator_data": bool(data.counts()["generated"] or data.counts()["dagger"] or prior),
        "prior": prior,
        "generated_layouts": [task.layout.name for task in tasks],
        "validation_pairs": len(val), "train_loss": losses,
        "val_error_m": validation_error(model, val),
        "dagger_rounds": rounds, "seconds": round(time.perf_counter() - started, 3),
        "config": config.to_json()}
