"""Goal inference against the simulator's ground truth: ours and the Burke 2019 baseline.

For every rig and seed, the scripted operator records a demonstration of a seeded random
route; both methods infer from the same demonstration with the same attribution network.
Only this module (and tests) read ``demo.truth``. Jobs may run in worker processes or Ray
tasks (``inspectlang.parallel``); their scores stream to a JSON Lines file, so an
interrupted evaluation keeps every finished job and the next one with the same settings
runs only the rest (``evaluate.jobs``).
"""

from __future__ import annotations

import time
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

METHODS = ("ours", "ours-no-standing", "baseline", "baseline-areas")
# "ours-no-standing" is the ablation of the standing test (segment.visited_runs): a visiting
# goal at a peak counts whether or not the robot stopped there. Run on request (``methods``).
# "baseline-areas" is a diagnostic, not a method: the baseline's own goals and peaks, with its
# sequence read through the areas' names only (what a visiting/transit split by name, which
# Burke 2019 does not have, would give). It separates the prior's effect from the split's.


@dataclass(frozen=True)
class DemoScore:
    """One demonstration, one method."""

    rig: str
    seed: int
    method: str
    route: tuple[str, ...]
    sequence: tuple[str, ...]
    exact: bool
    edit_distance: int
    position_error: float | None  # mean over the route's areas (m), None if no goal
    in_solid: float  # share of inferred goals (one per controller) inside walls/obstacles
    goals: int
    seconds: float
    operator: str = "scripted"


def expected_sequence(demo) -> tuple[str, ...]:
    """The route as inference reports it: led by the area the robot starts in, if any.

    A robot that starts inside an area is at that goal from step 0, so the inferred
    sequence opens with it (programs then open with ``execute(1)``, as the paper's do).
    """
    route = tuple(demo.truth.route)
    x, y = demo.pose[0, :2]
    for name, area in demo.rig.areas.items():
        if np.hypot(area.x - x, area.y - y) <= area.radius:
            return route if route[:1] == (name,) else (name,) + route
    return route


def edit_distance(a, b) -> int:
    """Levenshtein distance between two label sequences."""
    previous = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        current = [i]
        for j, y in enumerate(b, 1):
            current.append(min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (x != y)))
        previous = current
    return previous[-1]


def inside_solid(rig, points: np.ndarray) -> np.ndarray:
    """Whether each point lies inside a wall or an obstacle footprint."""
    from inspectlang.sim import geometry

    solids = list(rig.walls) + [o.footprint() for o in rig.obstacles]
    return np.array([any(geometry.polygon_signed_distance(s, (float(x), float(y))) < 0 for s in solids)
                     for x, y in points], dtype=bool)


def score(demo, result, method: str, seconds: float, sequence=None) -> DemoScore:
    """Compare one inference result with the demonstration's truth."""
    from inspectlang.inference.segment import collapse

    info = result.demos[0]
    route = expected_sequence(demo)
    if method == "baseline-areas":
        sequence = tuple(collapse([n for n in info.peak_labels if n in demo.rig.areas]))
    sequence = tuple(info.sequence) if sequence is None else sequence
    visiting = [g for g in result.goals.values() if g.kind == "visiting"]
    errors = []
    for name in dict.fromkeys(route):
        if name in demo.rig.areas and visiting:
            a = demo.rig.areas[name]
            errors.append(min(np.hypot(g.x - a.x, g.y - a.y) for g in visiting))
    goals = info.peak_goals
    solid = float(inside_solid(demo.rig, goals).mean()) if len(goals) else 0.0
    return DemoScore(demo.rig.name, int(demo.seed or 0), method, route, sequence,
                     sequence == route, edit_distance(sequence, route),
                     float(np.mean(errors)) if errors else None, solid, len(goals), seconds,
                     demo.operator)


@dataclass(frozen=True)
class RouteSettings:
    """Which demonstrations ``evaluate`` records: route length, diagonal share, lanes, layout.

    ``diagonal`` is the least share of legs that join opposite corners (see
    ``inference.corpus.random_route``); ``scatter`` drops that many obstacles on each route
    (a layout per seed, ``sim.scatter``); ``operators`` names who drives (``sim.human``);
    ``route``, when given, is driven in every job instead of a random route;
    ``hesitation_clear`` keeps the scripted operator's hesitations that far outside every area
    (``OperatorStyle.hesitation_clear``; None: anywhere).
    """

    route_length: int = 5
    diagonal: float = 0.0
    keep_left: bool = False
    scatter: int = 0
    operators: tuple[str, ...] = ("scripted",)
    route: tuple[str, ...] | None = None  # one fixed route for every job instead of random ones
    hesitation_clear: float | None = None


@dataclass(frozen=True)
class JobScores:
    """One job's record, a line of ``scores.jsonl``: its demonstration scored by every method."""

    rig: str
    operator: str
    seed: int
    scores: tuple[DemoScore, ...]

    @classmethod
    def from_json(cls, data) -> "JobScores":
        """The record of a JSON line; TypeError or ValueError when the line is not one."""
        from inspectlang.evaluate.jobs import flat_record

        if not isinstance(data, dict) or set(data) != {"rig", "operator", "seed", "scores"} \
                or not isinstance(data["scores"], list):
            raise TypeError("not a JobScores record")
        return cls(str(data["rig"]), str(data["operator"]), int(data["seed"]),
                   tuple(flat_record(DemoScore, item) for item in data["scores"]))


@dataclass(frozen=True)
class InferenceEvaluation:
    """What :func:`sweep` did: every score in job order, and how many jobs were kept or run."""

    scores: tuple[DemoScore, ...]
    interrupted: bool = False
    resumed: int = 0  # jobs kept from an earlier, interrupted evaluation (not run again)
    ran: int = 0  # jobs run now
    jobs: int = 0  # jobs in the sweep


def evaluate(rigs, seeds: int, **options) -> list[DemoScore]:
    """The scores of :func:`sweep` (same options), in job order. Ctrl-C stops early and
    returns the scores of the jobs finished so far (none finished: KeyboardInterrupt)."""
    result = sweep(rigs, seeds, **options)
    if result.interrupted and not result.scores:
        raise KeyboardInterrupt
    return list(result.scores)


def sweep(rigs, seeds: int, *, attribution=None, n_particles: int = 2000, route_length: int = 5,
          peak_goal: str = "mean", progress: bool = True, on_score=None,
          routes: RouteSettings | None = None, methods: tuple[str, ...] = ("ours", "baseline"),
          workers: int | None = None, backend: str = "local", address: str | None = None,
          scores_file: str | Path | None = None, resume: bool = True) -> InferenceEvaluation:
    """Record ``seeds`` demonstrations per rig (and operator) and score both methods on each.

    ``routes`` sets the route length (then ``route_length`` is ignored), the diagonal share,
    the lanes, scattered obstacles and the operators; ``methods`` may add the ablation
    ``"ours-no-standing"`` (the baseline brings its ``baseline-areas`` diagnostic along).
    Each (rig, operator, seed) is one job: here, one after another, unless ``workers``
    processes or ``backend="ray"`` are asked for (``inspectlang.parallel``). Each finished
    job is appended to ``scores_file`` as one line (a :class:`JobScores`); with ``resume``,
    the jobs an earlier, interrupted evaluation of the same settings (:func:`sweep_settings`)
    left there are kept and not run again. The scores come back in job order, and the file
    is rewritten in that order, whatever the backend. ``on_score`` is called with each new
    score as its job finishes. Ctrl-C stops early and keeps what finished.
    """
    from inspectlang.evaluate.jobs import one_thread, run_jobs, write_records
    from inspectlang.evaluate.jobs import resume as previous_jobs
    from inspectlang.progress import bar
    from inspectlang.sim.rig import Rig

    routes = routes or RouteSettings(route_length=route_length)
    net, net_digest = _network(attribution, here=workers is None and backend == "local")
    rigs = [Rig.load(r) if isinstance(r, (str, Path)) else r for r in rigs]
    jobs = [InferenceJob(rig, s, op, routes, tuple(methods), net, n_particles, peak_goal)
            for rig in rigs for op in routes.operators for s in range(seeds)]
    order = {job_key(job): i for i, job in enumerate(jobs)}
    done: list = []
    if scores_file is not None:
        settings = sweep_settings(rigs, routes, methods, net_digest, n_particles, peak_goal)
        done = previous_jobs(scores_file, settings, JobScores, record_key, wanted=order,
                             keep=resume)
    kept = {record_key(r) for r in done}
    todo = [job for job in jobs if job_key(job) not in kept]
    records, interrupted = run_jobs(
        todo, run_job, lambda: bar(total=len(jobs), enabled=progress, desc="evaluate inference",
                                   unit="demo"),
        records_file=scores_file, workers=workers, worker_init=one_thread, backend=backend,
        address=address, done=done,
        on_record=None if on_score is None else lambda r: [on_score(s) for s in r.scores])
    records.sort(key=lambda r: order.get(record_key(r), len(order)))
    if scores_file is not None:
        write_records(scores_file, records)
    return InferenceEvaluation(tuple(s for r in records for s in r.scores), interrupted,
                               len(done), len(records) - len(done), len(jobs))


def _network(attribution, here: bool) -> tuple[object, str]:
    """(the network for the jobs, its digest): loaded here, or its file's absolute path for
    workers to load once each; an AttributionNet passed in goes with each job as it is."""
    from inspectlang import parallel
    from inspectlang.inference import attribution as attr
    from inspectlang.inference.build import shipped_network_path

    if attribution is not None and not isinstance(attribution, (str, bytes, Path)):
        return attribution, network_digest(attribution)
    path = attribution or shipped_network_path()
    digest = network_digest(path)
    return (attr.load(path) if here else parallel.shared_path(path)), digest


def network_digest(net) -> str:
    """A short digest of an attribution network: of its file and sidecar, or of its weights
    and spec when it is an object (for the sweep's settings)."""
    import hashlib
    import json

    h = hashlib.sha256()
    if isinstance(net, (str, bytes, Path)):
        path = Path(net.decode() if isinstance(net, bytes) else net)
        for part in (path, path.with_suffix(".json")):
            h.update(part.read_bytes() if part.is_file() else b"")
            h.update(b"\0")
    else:
        for name, tensor in net.module.state_dict().items():
            h.update(name.encode() + b"\0" + tensor.detach().cpu().numpy().tobytes())
        h.update(json.dumps(asdict(net.spec), sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def sweep_settings(rigs, routes: RouteSettings, methods, network: str, n_particles: int,
                   peak_goal: str) -> dict:
    """Everything besides the jobs that decides a job's scores: each rig's layout, the route
    settings, the methods, the attribution network's digest, the particles and the peak goal.
    A resumed evaluation must match it; more seeds or operators may be added."""
    import hashlib

    return {"rigs": {rig.name: hashlib.sha256(rig.to_toml().encode()).hexdigest()[:16]
                     for rig in rigs},
            "routes": {k: v for k, v in asdict(routes).items() if k != "operators"},
            "methods": list(methods), "attribution": network, "particles": n_particles,
            "peak_goal": peak_goal}


def job_key(job: "InferenceJob") -> tuple[str, str, int]:
    """The :func:`record_key` the job's record will have."""
    return (job.rig.name, job.operator, job.seed)


def record_key(record: JobScores) -> tuple[str, str, int]:
    """What identifies a job among a sweep's: (rig name, operator, seed)."""
    return (record.rig, record.operator, record.seed)


@dataclass(frozen=True)
class InferenceJob:
    """One demonstration to record and score with each method (picklable, for workers)."""

    rig: object  # a Rig
    seed: int
    operator: str
    routes: RouteSettings
    methods: tuple[str, ...]
    attribution: object  # the network, or its file (loaded once per worker process)
    n_particles: int
    peak_goal: str


_NETWORKS: dict = {}  # per worker process: attribution networks loaded from files


def run_job(job: InferenceJob) -> JobScores:
    """One job's record: its demonstration scored by every method (:func:`score_job`)."""
    return JobScores(job.rig.name, job.operator, job.seed, tuple(score_job(job)))


def score_job(job: InferenceJob) -> list[DemoScore]:
    """Record the job's demonstration and score each method on it."""
    from dataclasses import replace

    from inspectlang.inference import attribution as attr
    from inspectlang.inference.build import InferenceConfig, infer

    net = job.attribution
    if isinstance(net, (str, bytes)):
        if net not in _NETWORKS:
            _NETWORKS[net] = attr.load(net)
        net = _NETWORKS[net]
    config = InferenceConfig()
    config = replace(config, sis=replace(config.sis, n_particles=job.n_particles),
                     segment=replace(config.segment, peak_goal=job.peak_goal))
    no_standing = replace(config, segment=replace(config.segment, min_dwell=0.0))
    demo = record_job(job.rig, job.seed, job.operator, job.routes)
    scores: list[DemoScore] = []
    for method in job.methods:
        started = time.perf_counter()
        result = infer([demo], attribution=net, baseline=(method == "baseline"),
                       config=no_standing if method == "ours-no-standing" else config,
                       progress=False)
        seconds = time.perf_counter() - started
        items = [score(demo, result, method, seconds)]
        if method == "baseline":
            items.append(score(demo, result, "baseline-areas", seconds))
        scores += [replace(item, rig=job.rig.name) for item in items]  # not the scattered copy's
    return scores


def record_job(rig, seed: int, operator: str, routes: RouteSettings):
    """The demonstration of one evaluation job: a random route on ``rig`` (or on a scattered
    copy of it), driven by ``operator``. The route is drawn from the seed and the rig's name,
    so each rig gets its own routes and the same seed always the same one."""
    from inspectlang.inference.corpus import random_route
    from inspectlang.sim.scatter import record_scattered

    rng = np.random.default_rng([seed, 7, zlib.crc32(rig.name.encode())])  # a route per rig too
    start_area = next((n for n, a in rig.areas.items()
                       if np.hypot(a.x - rig.start[0], a.y - rig.start[1]) <= a.radius), None)
    route = list(routes.route) if routes.route else \
        random_route(rig.areas, rng, routes.route_length, start_area, routes.diagonal)
    options = {}
    if operator == "scripted" and routes.hesitation_clear is not None:
        from inspectlang.sim.operator import OperatorStyle

        options["style"] = OperatorStyle(hesitation_clear=routes.hesitation_clear)
    return record_scattered(rig, route, routes.scatter, seed, operator=operator,
                            keep_left=routes.keep_left, **options)


def summary(scores: list[DemoScore]) -> list[dict]:
    """One row per method and operator (all rigs) with the headline figures."""
    rows = []
    for operator in dict.fromkeys(s.operator for s in scores):
        for method in METHODS:
            mine = [s for s in scores if s.method == method and s.operator == operator]
            if not mine:
                continue
            errors = [s.position_error for s in mine if s.position_error is not None]
            rows.append({
                "method": method, "operator": operator, "demos": len(mine),
                "exact_match": float(np.mean([s.exact for s in mine])),
                "edit_distance": float(np.mean([s.edit_distance for s in mine])),
                "position_error": float(np.mean(errors)) if errors else None,
                "in_solid": float(np.mean([s.in_solid for s in mine])),
                "seconds": float(np.mean([s.seconds for s in mine])),
            })
    return rows


def markdown(scores: list[DemoScore]) -> str:
    """Tables: headline per method and operator, then per rig."""
    def fmt(v, digits=2):
        return "n/a" if v is None else f"{v:.{digits}f}"

    lines = ["| method | operator | demos | exact match | mean edit distance | "
             "visiting-goal error (m) | goals in walls/obstacles | s / demo |",
             "|---|---|---|---|---|---|---|---|"]
    for r in summary(scores):
        lines.append(f"| {r['method']} | {r['operator']} | {r['demos']} | {r['exact_match']:.0%} "
                     f"| {fmt(r['edit_distance'])} | {fmt(r['position_error'])} | {r['in_solid']:.1%} "
                     f"| {fmt(r['seconds'])} |")
    lines += ["", "| rig | method | operator | exact match | mean edit distance | "
              "visiting-goal error (m) | goals in walls/obstacles |", "|---|---|---|---|---|---|---|"]
    for rig in dict.fromkeys(s.rig for s in scores):
        for r in summary([s for s in scores if s.rig == rig]):
            lines.append(f"| {rig} | {r['method']} | {r['operator']} | {r['exact_match']:.0%} "
                         f"| {fmt(r['edit_distance'])} | {fmt(r['position_error'])} "
                         f"| {r['in_solid']:.1%} |")
    return "\n".join(lines) + "\n"


def as_records(scores: list[DemoScore]) -> list[dict]:
    """The scores as plain dicts (scores.json)."""
    return [asdict(s) for s in scores]
