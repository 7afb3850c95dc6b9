"""Demonstrations -> goals, goal sequences and a library: the whole inference pipeline.

``infer`` runs, per demonstration, the attribution prior (Algorithm 2) and SIS, takes the
MAP goals at the N_eff peaks, clusters the goals of all demonstrations together, splits
them into visiting and transit by saliency, names them, and reads off each demonstration's
goal sequence. ``build_library`` turns that into ``library.toml`` + the demos + the segment
labels the behaviour models train on. Ground truth stored in a demonstration is never read.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from inspectlang.artefacts import goals as goals_file
from inspectlang.artefacts import segments as segments_file
from inspectlang.artefacts.segments import Segment
from inspectlang.errors import DemoError, InferenceError
from inspectlang.library import FILENAME as LIBRARY_FILE
from inspectlang.library import ORIGIN
from inspectlang.inference.prior import PriorConfig, Saliency, build_prior
from inspectlang.inference.segment import (Candidate, GoalCluster, SegmentConfig, collapse,
                                           label_runs, name_clusters, neff_peaks, split_and_cluster,
                                           standing, summarise, visited_runs)
from inspectlang.inference.sis import SISConfig, SISResult, check_trace, run_sis

MIN_STEPS = 50  # 5 s at 10 Hz: shorter traces hold no controller switch worth inferring
DECK_MARGIN = 0.5  # m a pose may lie outside its rig's deck before the rig is called wrong
AREA_REACH = 3.0  # m: a cluster this near a rig area is that area's goal for the standing test
DEMOS_DIR = "demos"  # where a library folder keeps its demonstrations
MODELS_DIR = "models"  # and where `train` writes its models (control.train.MODELS_DIR)


@dataclass(frozen=True)
class InferenceConfig:
    """Every constant of the pipeline; ``as_baseline()`` gives Burke 2019."""

    sis: SISConfig = SISConfig()
    prior: PriorConfig = PriorConfig()
    segment: SegmentConfig = SegmentConfig()
    baseline: bool = False
    seed: int = 0

    def as_baseline(self) -> "InferenceConfig":
        """The same constants with the baseline's prior stages and no visiting/transit split."""
        prior = replace(self.prior, path_ahead=False, use_path_distance=False)
        segment = replace(self.segment, split=False, min_dwell=0.0)
        return replace(self, prior=prior, segment=segment, baseline=True)


@dataclass(frozen=True)
class Trace:
    """What inference reads from a demonstration: time, pose, planar velocity, the rig."""

    name: str
    t: np.ndarray  # (T,)
    pose: np.ndarray  # (T, 3) x, y, theta
    velocity: np.ndarray  # (T, 2) world-frame vx, vy
    rig: object | None = None  # sim.rig.Rig when known
    deck: tuple[float, float] = (20.0, 20.0)  # width, height (m)

    @property
    def xy(self) -> np.ndarray:
        """Positions (T, 2) in metres."""
        return self.pose[:, :2]


@dataclass(frozen=True)
class DemoInference:
    """Per-demonstration output."""

    name: str
    sequence: tuple[str, ...]  # visiting goals, repeats collapsed (what the inducer reads)
    symbols: tuple[str, ...]  # every goal incl. transit, repeats collapsed
    peaks: np.ndarray  # step indices of the N_eff peaks
    peak_labels: tuple[str, ...]  # goal name at each peak
    peak_goals: np.ndarray  # (P, 2) the goal at each peak (SegmentConfig.peak_goal)
    neff: np.ndarray  # (T,)
    arrivals: tuple[tuple[str, int], ...]  # (goal, step) in sequence order
    segments: tuple[Segment, ...]
    seconds: float  # wall-clock time of this demonstration's inference


@dataclass(frozen=True)
class InferenceResult:
    """Goals shared by all demonstrations and what each demonstration did with them."""

    goals: dict[str, GoalCluster]
    demos: tuple[DemoInference, ...]
    config: InferenceConfig
    rig: str | None
    n_particles: int

    def to_json(self) -> dict:
        """The goals.json document (its schema: ``artefacts.goals``)."""
        return goals_file.document(self)


# ---- reading demonstrations ---------------------------------------------------------------

def trace_of(demo, name: str | None = None, rig=None) -> Trace:
    """The inference view of a Demonstration (never its ground truth), validated."""
    name = name or getattr(demo, "name", None) or "demo"
    pose = np.asarray(demo.pose, np.float64)
    t = np.asarray(demo.t, np.float64)
    velocity = np.asarray(demo.velocity, np.float64)
    if pose.ndim != 2 or pose.shape[1] != 3 or len(t) != len(pose) or velocity.shape[0] != len(pose):
        raise InferenceError(f"demonstration {name}: arrays disagree in shape "
                             f"(t {t.shape}, pose {pose.shape}, velocity {velocity.shape})")
    if len(pose) < MIN_STEPS:
        raise InferenceError(
            f"demonstration {name} is too short: {len(pose)} steps, need at least {MIN_STEPS}",
            hint="record a longer demonstration (a few seconds between areas at least)")
    for label, arr in (("poses", pose), ("velocities", velocity[:, :2]), ("times", t)):
        bad = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(1))
        if bad.size:
            raise InferenceError(
                f"demonstration {name}: {label} hold NaN or infinite values at {bad.size} steps "
                f"(first at step {bad[0]}, t = {t[bad[0]] if np.isfinite(t[bad[0]]) else 'nan'})",
                hint="re-record the demonstration or cut the broken steps out")
    demo_rig = getattr(demo, "rig", None)
    if rig is not None and demo_rig is not None and not same_deck(rig, demo_rig):
        raise InferenceError(
            f"demonstration {name} was recorded on rig '{demo_rig.name}', not on '{rig.name}'",
            hint="infer with the rig the demonstration was recorded on (or leave the rig out)")
    rig = rig or demo_rig
    deck = (float(rig.width), float(rig.height)) if rig is not None else _deck_of(pose)
    if rig is not None:
        _check_inside(name, pose, rig)
    return Trace(name, t, pose, velocity[:, :2].copy(), rig, deck)


def same_deck(a, b) -> bool:
    """Whether two rigs share the deck geometry goals are named on (size, areas, waypoints)."""
    return (a.width, a.height) == (b.width, b.height) and \
        {k: (v.x, v.y) for k, v in a.areas.items()} == {k: (v.x, v.y) for k, v in b.areas.items()} \
        and dict(a.waypoints) == dict(b.waypoints)


def _check_inside(name, pose, rig) -> None:
    outside = ((pose[:, 0] < -DECK_MARGIN) | (pose[:, 0] > rig.width + DECK_MARGIN) |
               (pose[:, 1] < -DECK_MARGIN) | (pose[:, 1] > rig.height + DECK_MARGIN))
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InferenceError(
            f"demonstration {name}: pose at step {i} ({pose[i, 0]:.2f}, {pose[i, 1]:.2f}) lies "
            f"outside rig '{rig.name}' ({rig.width:g} m x {rig.height:g} m)",
            hint="the demonstration does not belong to this rig")


def _deck_of(pose) -> tuple[float, float]:
    return (float(max(1.0, pose[:, 0].max() + 2.0)), float(max(1.0, pose[:, 1].max() + 2.0)))


def load_demos(paths: Sequence[str | os.PathLike], *, allow_partial: bool = False) -> list:
    """Load demonstration files (sim.demo.Demonstration), each named by its file stem.

    A recording interrupted part-way is refused unless ``allow_partial``: taken for the
    whole route it would teach a library the wrong transitions.
    """
    from inspectlang.sim.demo import Demonstration

    if not paths:
        raise InferenceError("no demonstrations given", hint="pass one or more DEMO.npz files")
    demos = []
    for path in demo_files(paths):
        demo = Demonstration.load(path)
        if demo.interrupted and not allow_partial:
            raise DemoError("an interrupted recording: it holds only part of the route "
                            f"({len(demo.truth.arrivals)}/{len(demo.truth.route)} goals reached)",
                            file=str(path), hint="record the demonstration again, or pass "
                            "--allow-partial to use it as it is")
        demos.append(demo)
    return demos


def demo_files(paths) -> list[Path]:
    """Files as given; a folder stands for the .npz files inside it (sorted)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.npz"))
            if not found:
                raise DemoError(f"folder {p} holds no .npz demonstrations", file=str(p))
            out += found
        else:
            out.append(p)
    return out


# ---- inference -----------------------------------------------------------------------------

class NetSaliency:
    """Saliency maps from an attribution network, one per prior block."""

    def __init__(self, net):
        self.net = net

    def __call__(self, trace: Trace, steps: np.ndarray) -> Saliency | None:
        from inspectlang.inference.attribution import grid_for

        if trace.rig is None:
            return None
        maps = self.net.saliency(trace.rig, trace.pose[steps])
        return Saliency(maps, grid_for(trace.rig, self.net.spec))


def infer(demos, *, attribution=None, baseline: bool = False, config: InferenceConfig | None = None,
          rig=None, progress: bool = True, names: Sequence[str] | None = None) -> InferenceResult:
    """Infer goals and goal sequences from demonstrations (or ``Trace`` objects).

    ``attribution``: an AttributionNet, a path to one, a callable ``(trace, steps) ->
    Saliency``, ``False`` for none, or ``None`` for the network shipped in stdlib/models.
    ``baseline`` switches to Burke 2019 (deck-wide saliency prior, no L_b, no split).
    """
    from inspectlang.progress import bar as progress_bar

    config = config or InferenceConfig()
    if baseline and not config.baseline:
        config = config.as_baseline()
    if not demos:
        raise InferenceError("no demonstrations given", hint="pass one or more DEMO.npz files")
    names = list(names) if names is not None else [None] * len(demos)
    traces = [d if isinstance(d, Trace) else trace_of(d, n, rig) for d, n in zip(demos, names)]
    traces = _unique_names(traces)
    _check_same_deck(traces)
    saliency_of = _saliency_source(attribution, traces)
    runs = []
    bar = progress_bar(traces, enabled=progress, desc="infer", unit="demo", leave=False)
    for i, trace in enumerate(bar):
        started = time.perf_counter()
        rng = np.random.default_rng([config.seed, i])
        steps = np.arange(0, len(trace.t), config.prior.stride)
        saliency = saliency_of(trace, steps) if saliency_of else None
        prior = build_prior(trace.xy, trace.deck, config.prior, rng, saliency)
        result = run_sis(trace.xy, trace.velocity, prior, config.sis, rng)
        peaks = neff_peaks(result.neff, config.sis.n_particles, config.segment)
        runs.append(_Run(trace, result, peaks, saliency, time.perf_counter() - started))
    return _symbolise(runs, config)


@dataclass
class _Run:
    trace: Trace
    sis: SISResult
    peaks: np.ndarray
    saliency: Saliency | None
    seconds: float
    candidates: list = field(default_factory=list)


def _unique_names(traces: list[Trace]) -> list[Trace]:
    seen: dict[str, int] = {}
    out = []
    for tr in traces:
        count = seen.get(tr.name, 0)
        seen[tr.name] = count + 1
        out.append(tr if count == 0 else replace(tr, name=f"{tr.name}-{count + 1}"))
    return out


def _check_same_deck(traces: list[Trace]) -> None:
    rigs = [t.rig for t in traces if t.rig is not None]
    for other, tr in zip(rigs[1:], [t for t in traces if t.rig is not None][1:]):
        if not same_deck(rigs[0], other):
            raise InferenceError(
                f"demonstration {tr.name} comes from rig '{other.name}', whose areas or waypoints "
                f"differ from rig '{rigs[0].name}': one clustering needs one deck",
                hint="infer demonstrations of different decks separately")


def _saliency_source(attribution, traces):
    if attribution is False:
        return None
    if callable(attribution) and not hasattr(attribution, "saliency"):
        return attribution
    if not any(t.rig is not None for t in traces):
        return None  # no rig, no top view: the network has nothing to look at
    from inspectlang.inference import attribution as attr

    if attribution is None:
        attribution = shipped_network_path()
    net = attr.load(attribution) if isinstance(attribution, (str, os.PathLike)) else attribution
    return NetSaliency(net)


def shipped_network_path() -> Path:
    """The attribution network shipped in stdlib/models (trained by `make models`)."""
    from importlib.resources import files

    return Path(str(files("inspectlang.stdlib") / "models" / "attribution.pt"))


def _symbolise(runs: list[_Run], config: InferenceConfig) -> InferenceResult:
    cands = []
    for d, run in enumerate(runs):
        source = run.sis.map_goal if config.segment.peak_goal == "map" else run.sis.mean_goal
        goals = source[run.peaks].astype(np.float64)
        if run.saliency is not None and len(run.peaks):
            sal = run.saliency.at(run.peaks // config.prior.stride, goals)
        else:
            sal = np.ones(len(run.peaks))
        cands += [Candidate(d, int(s), float(g[0]), float(g[1]), float(v))
                  for s, g, v in zip(run.peaks, goals, sal)]
    if not cands:
        raise InferenceError("no controller found: the N_eff trace has no peaks",
                             hint="the demonstrations may be too short or the robot never moved")
    points = np.array([[c.x, c.y] for c in cands])
    saliency = np.array([c.saliency for c in cands])
    labels, centres, kinds = split_and_cluster(points, saliency, config.segment)
    rig = next((r.trace.rig for r in runs if r.trace.rig is not None), None)
    spread, support, mean_sal = summarise(points, labels, centres, saliency)
    visits = _visits(runs, cands, labels, centres, kinds, mean_sal, rig, config.segment)
    # Visiting is what the robot stood at: a salient corner it only drove past is transit,
    # a dimmer goal it stood at (saliency from `stood_threshold`) is visiting.
    kinds = ["visiting" if any(c in v.values() for v in visits) else "transit"
             for c in range(len(centres))]
    kinds = _start_goals(runs, centres, kinds, rig)
    order_key = np.array([min(c.demo * 10**9 + c.step for c, l in zip(cands, labels) if l == k)
                          for k in range(len(centres))])
    names = name_clusters(centres, kinds, order_key, _places(rig), config.segment)
    goals = {names[k]: GoalCluster(names[k], float(centres[k, 0]), float(centres[k, 1]), kinds[k],
                                   float(spread[k]), int(support[k]), float(mean_sal[k]))
             for k in range(len(centres))}
    radius = {names[k]: _radius(names[k], rig) for k in range(len(centres))}
    demos = []
    for d, run in enumerate(runs):
        mine = [(c, labels[i]) for i, c in enumerate(cands) if c.demo == d]
        peak_labels = tuple(names[l] for _, l in mine)
        sequence = tuple(collapse(names[c] for c in visits[d].values()))
        arrivals = _arrivals(run.trace, sequence, goals, radius,
                             [(c.step, names[l]) for c, l in mine])
        # A robot that starts inside an area is at that goal from step 0: it stays the first
        # goal of the sequence (the paper's programs open with `execute(1)`), and origin -> it
        # is a controller of zero length that the library still records.
        sequence, arrivals = _with_start_goal(run.trace, sequence, arrivals, goals, radius)
        demos.append(DemoInference(
            run.trace.name, sequence, tuple(collapse(peak_labels)), run.peaks, peak_labels,
            np.array([[c.x, c.y] for c, _ in mine]).reshape(-1, 2), run.sis.neff, tuple(arrivals),
            tuple(_segments(arrivals)), run.seconds))
    return InferenceResult(goals, tuple(demos), config, getattr(rig, "name", None),
                           config.sis.n_particles)


def _visits(runs: list[_Run], cands, labels, centres, kinds, mean_saliency, rig,
            config: SegmentConfig) -> list[dict[int, int]]:
    """Per demonstration: {first peak index of a visited run: cluster}, in time order.

    A run of consecutive peaks with one visiting cluster is a visit only where the robot
    stood at that goal (``segment.visited_runs``): inside the rig area nearest the cluster
    when there is one, else near the cluster's centre. Runs that merely passed
    it are dropped. A transit cluster near a rig area that has a visiting cluster counts
    its runs as runs of that cluster; near an area with none, a transit cluster whose
    saliency reaches ``stood_threshold`` is tried the same way (an area the attribution
    network sees dimly, as on a deck unlike the training ones).
    """
    visiting = [c for c, k in enumerate(kinds) if k == "visiting"]
    others = [c for c, k in enumerate(kinds) if k != "visiting" and config.min_dwell > 0
              and config.split]
    places = _visit_places(centres, visiting, rig)
    owner = {p: c for c, p in places.items() if len(p) > 2}  # area -> its visiting cluster
    alias = {}
    # Near an area that has a visiting cluster, standing inside the area during another
    # cluster's run is a visit to that cluster, whatever that cluster's saliency. Near an
    # area with none, a dim goal the robot stood at is the area's goal; out in a hall,
    # standing at a dim goal is a hesitation.
    for c, p in _visit_places(centres, others, rig).items():
        if len(p) > 2 and p in owner:
            alias[c] = owner[p]
        elif len(p) > 2 and mean_saliency[c] >= config.stood_threshold:
            places[c] = p
    out = []
    for d, run in enumerate(runs):
        mine = [alias.get(int(labels[i]), int(labels[i])) for i, c in enumerate(cands)
                if c.demo == d]
        trace = run.trace
        still = standing(trace.t, trace.pose, trace.velocity, config)
        ok = visited_runs(run.peaks, mine, places, trace.t, trace.xy, still, config)
        out.append({first: mine[first] for (first, _), hit in zip(label_runs(mine), ok) if hit})
    return out


def _visit_places(centres, clusters: list[int], rig) -> dict:
    """Where standing makes a visit, per cluster: the rig area nearest its centre, when
    within ``AREA_REACH`` (x, y, radius), else its centre (x, y)."""
    places = {}
    for c in clusters:
        x, y = float(centres[c, 0]), float(centres[c, 1])
        area = min(rig.areas.values(), key=lambda a: np.hypot(a.x - x, a.y - y), default=None) \
            if rig is not None else None
        near = area is not None and np.hypot(area.x - x, area.y - y) <= AREA_REACH
        places[c] = (area.x, area.y, area.radius) if near else (x, y)
    return places


def _start_goals(runs: list[_Run], centres, kinds, rig) -> list[str]:
    """Kinds with the goal each demonstration starts at made visiting.

    A robot that starts inside a rig area is at that goal from step 0 (the paper's programs
    open with ``execute(1)``), whether or not the attribution network lights the area up
    from there: the cluster nearest the area's centre, when it lies inside the area, is that
    goal.
    """
    kinds = list(kinds)
    if rig is None or not len(centres):
        return kinds
    for run in runs:
        x, y = run.trace.xy[0]
        area = next((a for a in rig.areas.values() if np.hypot(a.x - x, a.y - y) <= a.radius), None)
        if area is None:
            continue
        gap = np.hypot(centres[:, 0] - area.x, centres[:, 1] - area.y)
        inside = gap <= area.radius
        if inside.any() and not any(kinds[c] == "visiting" for c in np.flatnonzero(inside)):
            kinds[int(np.argmin(gap))] = "visiting"
    return kinds


def _with_start_goal(trace: Trace, sequence, arrivals, goals, radius):
    """Prepend the visiting goal the robot stands in at step 0 when the sequence misses it."""
    x, y = trace.xy[0]
    inside = [n for n, g in goals.items() if g.kind == "visiting"
              and np.hypot(g.x - x, g.y - y) <= radius[n]]
    if not inside or (sequence and sequence[0] in inside and arrivals and arrivals[0][1] == 0):
        return sequence, arrivals
    start = min(inside, key=lambda n: np.hypot(goals[n].x - x, goals[n].y - y))
    if sequence and sequence[0] == start:
        return sequence, [(start, 0)] + list(arrivals[1:])
    return (start,) + tuple(sequence), [(start, 0)] + list(arrivals)


def _places(rig):
    if rig is None:
        return None
    return {"visiting": {n: (a.x, a.y) for n, a in rig.areas.items()},
            "transit": dict(rig.waypoints)}


def _radius(name, rig) -> float:
    if rig is not None and name in rig.areas:
        return float(rig.areas[name].radius)
    return 1.0


def _arrivals(trace: Trace, sequence, goals, radius, peaks) -> list[tuple[str, int]]:
    """When the robot reached each goal of the sequence, in order.

    The first step (after the previous arrival) within the goal's radius; when the path
    never enters it (a goal inferred a little off), the first N_eff peak labelled with it.
    """
    xy = trace.xy
    out = []
    after = 0
    for name in sequence:
        g = goals[name]
        inside = np.flatnonzero(np.hypot(xy[after:, 0] - g.x, xy[after:, 1] - g.y) <= radius[name])
        if inside.size:
            step = after + int(inside[0])
        else:
            later = [s for s, n in peaks if n == name and s >= after]
            step = later[0] if later else after
        out.append((name, step))
        # the next goal must be reached after leaving this one's disc
        left = np.flatnonzero(np.hypot(xy[step:, 0] - g.x, xy[step:, 1] - g.y) > radius[name])
        after = step + int(left[0]) if left.size else step
    return out


def _segments(arrivals) -> list[Segment]:
    """origin -> first goal, then goal -> goal, each from one arrival to the next."""
    out = []
    previous, start = ORIGIN, 0
    for name, step in arrivals:
        if step > start:
            out.append(Segment(previous, name, start, step))
        previous, start = name, step
    return out


def sequences_from_demos(paths, **kwargs) -> list[list[str]]:
    """Goal sequences of demonstration files (one shared clustering)."""
    demos = load_demos(paths)
    result = infer(demos, names=[Path(p).stem for p in demo_files(paths)], **kwargs)
    return [list(d.sequence) for d in result.demos]


# ---- library --------------------------------------------------------------------------------

def build_library(demos, out_dir, *, names: Sequence[str] | None = None,
                  sources: Sequence[str | os.PathLike] | None = None, result: InferenceResult | None = None,
                  allow_partial: bool = False, **kwargs):
    """Infer over all demos, then write ``out_dir``: library.toml, demos/, segments.json,
    goals.json (docs/files.md).

    ``demos`` are Demonstration objects or paths to demonstration files (an interrupted
    recording among the files is refused unless ``allow_partial``); ``sources`` (the files
    the objects came from) are copied byte for byte when given, otherwise the demos are saved.
    Every transition seen (origin -> first goal included) becomes a controller with its mean
    duration in seconds. Returns the saved Library.

    A folder that already holds a library is rebuilt cleanly: once inference has succeeded,
    the old library's demos/, models/ and segments.json go, so no trained model or
    demonstration of the old library is left behind looking like part of the new one (the
    CLI asks for --force first; see ``refuse_existing_library``).
    """
    from inspectlang.library import Library

    demos, sources, names = _demos_and_sources(demos, sources, names, allow_partial)
    result = result or infer(demos, names=names, **kwargs)
    out = Path(out_dir)
    if (out / LIBRARY_FILE).exists():
        _remove_old_library(out)
    files = _save_demos(out, demos, result, sources)
    _library_of(result, demos).save(out)
    segments_file.write_segments(out, [(f, info.segments) for f, info in zip(files, result.demos)])
    goals_file.write_goals(out / goals_file.FILENAME, result)
    return Library.load(out)


def _demos_and_sources(demos, sources, names, allow_partial: bool):
    """The demonstrations as objects, the files they came from (None: unknown) and their names."""
    if demos and isinstance(demos[0], (str, os.PathLike)):
        sources = demo_files(demos)
        demos = load_demos(sources, allow_partial=allow_partial)
    if sources is not None:
        sources = [Path(s) for s in sources]
        names = names or [s.stem for s in sources]
    return demos, sources, names


def _save_demos(out: Path, demos, result: InferenceResult, sources) -> list[str]:
    """Copy each demonstration file into ``out/demos/`` (or save the object, without one);
    returns their paths relative to ``out``, in the order of ``result.demos``."""
    from inspectlang.sim.demo import copy_file

    (out / DEMOS_DIR).mkdir(parents=True, exist_ok=True)
    files = []
    for i, (demo, info) in enumerate(zip(demos, result.demos)):
        target = out / DEMOS_DIR / f"{_safe(info.name)}.npz"
        if sources is not None:
            copy_file(sources[i], target)
        else:
            demo.save(target)
        files.append(f"{DEMOS_DIR}/{target.name}")
    return files


def _library_of(result: InferenceResult, demos):
    """The Library an inference teaches: its goals (with the rig's area radii), and a controller
    for every transition seen (origin -> first goal included) with its mean duration in seconds."""
    from inspectlang.library import ControllerSpec, Goal, Library

    rig = _rig_of(demos)
    goals = {n: Goal(n, round(g.x, 3), round(g.y, 3), g.kind, _radius(n, rig))
             for n, g in result.goals.items()}
    controllers = {key: ControllerSpec(key[0], key[1], None,
                                       round(float(np.mean(v)), 2) if v else None)
                   for key, v in sorted(_durations(demos, result).items())}
    return Library(goals=goals, controllers=controllers, start=ORIGIN, rig=result.rig)


def _durations(demos, result: InferenceResult) -> dict[tuple[str, str], list[float]]:
    """Seconds per segment of each transition, over every demonstration."""
    durations: dict[tuple[str, str], list[float]] = {}
    for demo, info in zip(demos, result.demos):
        t = np.asarray(demo.t, np.float64)
        for seg in info.segments:
            durations.setdefault((seg.from_, seg.to), []).append(float(t[seg.end] - t[seg.start]))
        if info.arrivals:  # origin -> first goal, even when the robot started inside it
            durations.setdefault((ORIGIN, info.arrivals[0][0]), [])
    return durations


def refuse_existing_library(out_dir, force: bool) -> None:
    """UsageError when ``out_dir`` already holds a library and ``force`` is not set."""
    from inspectlang.errors import UsageError

    existing = Path(out_dir) / LIBRARY_FILE
    if existing.exists() and not force:
        raise UsageError("the output folder already holds a library; rebuilding would orphan its "
                         "trained models and demonstrations", file=str(existing),
                         hint="choose a new folder, or pass --force to replace that library "
                              "(its demos/, models/ and segments.json are removed)")


def _remove_old_library(out: Path) -> None:
    """Delete what a previous build and training wrote into ``out`` (never through a link);
    library.toml goes too, so an interrupted rebuild cannot look like a whole library."""
    for name in (DEMOS_DIR, MODELS_DIR):
        folder = out / name
        if folder.is_symlink() or folder.is_file():
            folder.unlink()
        elif folder.is_dir():
            shutil.rmtree(folder)
    for name in (segments_file.FILENAME, goals_file.FILENAME, LIBRARY_FILE):
        (out / name).unlink(missing_ok=True)


def _rig_of(demos):
    """The rig of the first demonstration that names one (None when none does)."""
    return next((getattr(d, "rig", None) for d in demos if getattr(d, "rig", None) is not None), None)


def _safe(name: str) -> str:
    """A file stem that cannot leave the demos folder."""
    stem = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in Path(name).name)
    return stem.strip(".") or "demo"
