"""Are explanations right? On frames where an obstacle stands in the robot's way, is it flagged salient;
and is any flagged object one the camera cannot see (it never should be).

The simulator knows the truth: for every sampled frame of each demonstration
(every ``step``-th step inside a segment whose controller has a behaviour
model), ``explain.obstacles_ahead`` lists the obstacles within 3 m in the
corridor the robot faces that the camera sees. Figures: the share of those
frames whose explanation flags such an obstacle (detection rate; target ≥ 90 %),
and the share of all explained frames flagging an object the on-board camera
cannot see (must be 0; checked against a camera with four times the rays).
Frames stream to a JSON Lines file, so an interrupted evaluation keeps them and the next one
with the same settings explains only the rest (``evaluate.jobs``); they may be explained in
worker processes or Ray tasks (``inspectlang.parallel``).

With ``oracle``, each frame of a scripted recording is also explained by the
operator itself: its own future with each object of the crop removed in turn
(``sim.operator.operator_future``), under the same rule (heat ≥ threshold of the
frame's peak, then only what the camera sees). That is the ground truth a
faithful explanation would reproduce, and its detection rate is the ceiling of
the model's under this definition.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inspectlang.evaluate.jobs import run_jobs
from inspectlang.words import plural


@dataclass(frozen=True)
class FrameRecord:
    demo: str
    index: int
    time: float
    transition: tuple[str, str]
    ahead: tuple[str, ...]  # obstacles in the robot's way (truth)
    flagged: tuple[str, ...]  # the explanation: salient objects in view
    unseen: tuple[str, ...]  # flagged objects a finer camera does not see (should be empty)
    seconds: float  # time to explain this frame
    ahead_heat: float | None = None  # highest heat of an obstacle ahead (None: none ahead)
    ahead_first: bool | None = None  # an obstacle ahead is the hottest obstacle the camera sees
    operator_heat: dict[str, float] | None = None  # oracle: normalised change of its future
    operator_flagged: tuple[str, ...] | None = None  # oracle: salient by that heat, in view
    # Objects rule: metres the prediction moves with the obstacle ahead taken away (the most of
    # any ahead); None under the pixels rule or with nothing ahead.
    ahead_change: float | None = None

    @property
    def detected(self) -> bool:
        """Whether the explanation flags an obstacle that is ahead."""
        return bool(set(self.ahead) & set(self.flagged))

    @property
    def operator_detected(self) -> bool | None:
        """Whether the operator's own counterfactual flags an obstacle ahead (None: not asked)."""
        return None if self.operator_flagged is None else bool(set(self.ahead) & set(self.operator_flagged))


@dataclass(frozen=True)
class ExplainEvaluation:
    records: tuple[FrameRecord, ...]
    threshold: float
    step: int
    interrupted: bool = False
    ahead_only: bool = False
    oracle: bool = False
    saliency: str = "objects"

    @property
    def ahead_frames(self) -> tuple[FrameRecord, ...]:
        """The frames with an obstacle ahead."""
        return tuple(r for r in self.records if r.ahead)

    @property
    def detection_rate(self) -> float | None:
        """Share of the frames with an obstacle ahead whose explanation flags one (None: no such
        frame)."""
        return _rate(self.ahead_frames, lambda r: r.detected)

    @property
    def unseen_rate(self) -> float | None:
        """Share of the frames flagging an object the finer camera does not see (None: no frames)."""
        return _rate(self.records, lambda r: bool(r.unseen))

    def detection_at(self, threshold: float) -> float | None:
        """The detection rate had the salient threshold been ``threshold`` (obstacles ahead are
        in view by definition, so only their heat decides)."""
        return _rate(self.ahead_frames, lambda r: r.ahead_heat >= threshold)

    @property
    def ranked_first_rate(self) -> float | None:
        """Share of the frames with an obstacle ahead where one of them is the hottest obstacle
        the camera sees (ranked first, whatever its heat against walls or unseen objects)."""
        return _rate([r for r in self.ahead_frames if r.ahead_first is not None], lambda r: r.ahead_first)

    @property
    def operator_frames(self) -> tuple[FrameRecord, ...]:
        """Frames with an obstacle ahead that the operator's counterfactual answered."""
        return tuple(r for r in self.ahead_frames if r.operator_flagged is not None)

    @property
    def operator_detection_rate(self) -> float | None:
        """The detection rate of the ground truth itself: the ceiling of any faithful explanation."""
        return _rate(self.operator_frames, lambda r: r.operator_detected)

    @property
    def operator_agreement(self) -> float | None:
        """Share of those frames where the model's explanation and the operator's agree on
        whether an obstacle ahead is salient."""
        return _rate(self.operator_frames, lambda r: r.detected == r.operator_detected)

    @property
    def detection_where_operator_detects(self) -> float | None:
        """The model's detection rate on the frames where the operator's counterfactual detects."""
        return _rate([r for r in self.operator_frames if r.operator_detected], lambda r: r.detected)

    def by_transition(self) -> list[dict]:
        """Per transition: its frames, those with an obstacle ahead, those detected and those
        flagging an unseen object."""
        rows = []
        for pair in sorted({r.transition for r in self.records}):
            mine = [r for r in self.records if r.transition == pair]
            ahead = [r for r in mine if r.ahead]
            rows.append({"transition": "->".join(pair), "frames": len(mine), "ahead": len(ahead),
                         "detected": sum(r.detected for r in ahead),
                         "unseen": sum(bool(r.unseen) for r in mine)})
        return rows


def _rate(frames, holds) -> float | None:
    """Share of ``frames`` for which ``holds(frame)`` is true (None when there are none)."""
    return sum(bool(holds(r)) for r in frames) / len(frames) if frames else None


def library_demos(library) -> list[Path]:
    """The demonstrations the library was built from (segments.json), as files."""
    from inspectlang.artefacts.segments import load_segments

    if library.root is None:
        return []
    files = dict.fromkeys(s.demo for s in load_segments(library.root))
    return [Path(library.root) / name for name in files]


def evaluate(library, demos=None, *, step: int = 10, threshold: float = 0.8, ahead_only: bool = False,
             oracle: bool = False, saliency: str = "objects", frames_file: str | Path | None = None,
             progress: bool = True, workers: int | None = None, backend: str = "local",
             address: str | None = None, resume: bool = False,
             chunk: int | str = "auto") -> ExplainEvaluation:
    """Explain every ``step``-th frame of each demonstration (default: the library's own).

    ``ahead_only`` explains only the frames with an obstacle ahead (the detection figure,
    at a fraction of the cost; the unseen share then covers those frames only). ``oracle``
    also asks the scripted operator what it would have done with each object removed
    (frames of other recordings are left without that answer). Frames are explained here,
    one after another, unless ``workers`` processes or ``backend="ray"`` are asked for
    (``inspectlang.parallel``; the library must then be a folder), ``chunk`` frames a task
    (a frame takes tens of milliseconds: "auto" puts up to 16 in one; the records do not
    depend on it). With ``resume``, frames an interrupted evaluation of the same settings
    left in ``frames_file`` are kept. ``saliency`` is the explanation's rule for a salient
    object (``explain.SALIENCY_RULES``).
    """
    from inspectlang.errors import ExplainError
    from inspectlang.evaluate.jobs import resume as previous_frames
    from inspectlang.evaluate.jobs import write_records
    from inspectlang.explain.explanation import SALIENCY_RULES
    from inspectlang.library import Library
    from inspectlang.progress import bar as progress_bar
    from inspectlang.sim.demo import Demonstration

    library = library if isinstance(library, Library) else Library.load(library)
    if not any(library.model_path(a, b) is not None for a, b in library.controllers):
        raise ExplainError("the library has no behaviour models to explain",
                           file=str(library.root) if library.root is not None else None,
                           hint="train them first: `inspectlang train LIB`")
    paths = [Path(p) for p in (demos or library_demos(library))]
    if not paths:
        raise ExplainError("no demonstrations to evaluate on",
                           hint="pass demonstrations, or a library built by `library build`")
    if step < 1:
        raise ExplainError(f"step must be at least 1, not {step}")
    if saliency not in SALIENCY_RULES:
        raise ExplainError(f"no saliency rule {saliency!r}",
                           hint=f"use one of: {', '.join(SALIENCY_RULES)}")
    loaded = [(path, Demonstration.load(path)) for path in paths]
    jobs = [(path, demo, index, pair) for path, demo in loaded
            for index, pair in _frames(path, demo, library, step)
            if not ahead_only or _obstacles_ahead(demo.rig, demo.pose[index])]
    order = {(path.name, int(index)): i for i, (path, _, index, _) in enumerate(jobs)}
    done: list = []
    if frames_file is not None and library.root is not None:  # without resume: saves the settings
        settings = _settings(library, paths, step, threshold, ahead_only, oracle, saliency)
        done = previous_frames(frames_file, settings, FrameRecord, frame_key, wanted=order, keep=resume)
    kept = {frame_key(r) for r in done}
    jobs = [job for job in jobs if (job[0].name, int(job[2])) not in kept]
    make_bar = lambda: progress_bar(total=len(order), enabled=progress,  # noqa: E731
                                    desc="evaluate explain", unit="frame")
    if workers is None and backend == "local":
        models: dict = {}
        records, interrupted = run_jobs(
            jobs, lambda job: _frame(*job, models, library, threshold, oracle, saliency), make_bar,
            records_file=frames_file, done=done)
    else:
        from inspectlang.evaluate.jobs import one_thread
        from inspectlang.parallel import shared_path

        if library.root is None:
            raise ExplainError("explaining in workers needs a library saved in a folder")
        tasks = [FrameJob(shared_path(library.root), shared_path(path), int(index), pair,
                          threshold, oracle, saliency) for path, _, index, pair in jobs]
        records, interrupted = run_jobs(tasks, explain_frame, make_bar, records_file=frames_file,
                                        workers=workers, worker_init=one_thread,
                                        backend=backend, address=address, done=done,
                                        chunk=chunk)
    records.sort(key=lambda r: order.get(frame_key(r), len(order)))
    if frames_file is not None:
        write_records(frames_file, records)
    return ExplainEvaluation(tuple(records), threshold, step, interrupted, ahead_only, oracle,
                             saliency)


def frame_key(record: FrameRecord) -> tuple[str, int]:
    """What identifies a frame among an evaluation's: (demonstration file name, step)."""
    return (record.demo, record.index)


def _settings(library, paths, step, threshold, ahead_only, oracle, saliency) -> dict:
    """Everything besides the frames that decides a record (see ``evaluate.jobs.resume``)."""
    from inspectlang.evaluate.jobs import digest

    root = Path(library.root)
    models = sorted({str(p) for a, b in library.controllers if (p := library.model_path(a, b))})
    return {"library": str(root.resolve()),
            "library_files": digest(root / "library.toml", root / "segments.json", *models),
            "demos": {p.name: digest(p) for p in paths}, "step": step, "threshold": threshold,
            "ahead_only": ahead_only, "oracle": oracle, "saliency": saliency}


@dataclass(frozen=True)
class FrameJob:
    """One frame to explain in a worker: everything by path (see ``inspectlang.parallel``)."""

    library: str
    demo: str
    index: int
    transition: tuple[str, str]
    threshold: float
    oracle: bool
    saliency: str = "objects"


_CACHE: dict = {}  # per worker process: the library, demonstrations and models it loaded


def explain_frame(job: FrameJob) -> FrameRecord:
    """One frame in a worker process; the library, demonstration and model load once each."""
    from inspectlang.library import Library
    from inspectlang.sim.demo import Demonstration

    def cached(key, make):
        if key not in _CACHE:
            _CACHE[key] = make()
        return _CACHE[key]

    library = cached(("library", job.library), lambda: Library.load(job.library))
    demo = cached(("demo", job.demo), lambda: Demonstration.load(job.demo))
    models = cached(("models", job.library), dict)
    return _frame(Path(job.demo), demo, job.index, tuple(job.transition), models, library,
                  job.threshold, job.oracle, job.saliency)


def _obstacles_ahead(rig, pose):
    from inspectlang.sim.sensors import obstacles_ahead

    return obstacles_ahead(rig, pose)


def _frames(path: Path, demo, library, step: int):
    """(index, transition) of the sampled frames whose transition has a behaviour model."""
    from inspectlang.explain import demo_segments

    for a, b, start, end in demo_segments(path, demo, library):
        if library.model_path(a, b) is None:
            continue
        for index in range(start, end, step):
            yield index, (a, b)


def _frame(path, demo, index, pair, models, library, threshold, oracle=False,
           saliency="objects") -> FrameRecord:
    from inspectlang.explain import explain, goal_of, load_model
    from inspectlang.sim.sensors import obstacles_ahead, onboard

    if pair not in models:
        models[pair] = load_model(library, pair)
    pose, velocity = demo.pose[index], demo.velocity[index]
    started = time.perf_counter()
    result = explain(models[pair], demo.rig, pose, velocity, time=float(demo.t[index]),
                     threshold=threshold, goal=goal_of(library, pair), transition=pair,
                     saliency=saliency)
    seconds = time.perf_counter() - started
    flagged = tuple(o.id for o in result.explained)
    finer = {s.id for s in onboard(demo.rig, pose, rays=721)}
    ahead = obstacles_ahead(demo.rig, pose)
    heat = {o.id: o.heat for o in result.objects}
    ahead_heat = round(max(heat.get(i, 0.0) for i in ahead), 4) if ahead else None
    changes = [o.change for o in result.objects if o.id in ahead and o.change is not None]
    ahead_change = round(max(changes), 4) if changes else None
    visible = [o for o in result.objects if o.seen and o.cls != "area"]  # hottest first
    ahead_first = bool(visible) and visible[0].id in ahead if ahead else None
    operator_heat, operator_flagged = (_operator_answer(demo, index, result.objects, threshold)
                                       if oracle else (None, None))
    return FrameRecord(path.name, int(index), round(float(demo.t[index]), 2), pair, ahead, flagged,
                       tuple(i for i in flagged if i not in finer), round(seconds, 4), ahead_heat,
                       ahead_first, operator_heat, operator_flagged, ahead_change)


def operator_heat(demo, index: int, ids, steps=None) -> dict[str, float]:
    """For each obstacle id, the Euclidean change (m) of the scripted operator's future positions
    (the behaviour models' horizons by default) had that obstacle not been there."""
    from inspectlang.control.models import HORIZONS
    from inspectlang.explain import Remove, apply_edits
    from inspectlang.sim.operator import operator_future

    steps = HORIZONS if steps is None else steps
    base = operator_future(demo, index, steps)
    return {i: float(np.linalg.norm(operator_future(demo, index, steps, apply_edits(demo.rig, [Remove(i)]))
                                    - base)) for i in ids}


def _operator_answer(demo, index, objects, threshold):
    """(normalised heat, salient ids in view) of the operator's counterfactual over the crop's
    obstacles, by the explanation's own rule; (None, None) for a recording it did not make."""
    from inspectlang.errors import SimulationError

    obstacles = [o for o in objects if o.cls != "area"]  # an area is a goal, not something to remove
    try:
        raw = operator_heat(demo, index, [o.id for o in obstacles])
    except SimulationError:
        return None, None
    peak = max(raw.values(), default=0.0)
    heat = {i: round(h / peak, 4) if peak > 0 else 0.0 for i, h in raw.items()}
    flagged = tuple(o.id for o in obstacles if peak > 0 and heat[o.id] >= threshold and o.seen)
    return heat, flagged


def _share(value: float | None) -> str:
    return "–" if value is None else f"{value:.1%}"


def _oracle_line(result: ExplainEvaluation) -> str:
    frames = result.operator_frames
    if not frames:
        return ("Ground truth: no frame with an obstacle ahead comes from a recording by the "
                "scripted operator, so the operator cannot say what it would have done.")
    return (f"Ground truth (the scripted operator's own future with each obstacle in the crop "
            f"removed in turn, by the same rule): it flags an obstacle ahead on "
            f"{_share(result.operator_detection_rate)} of {plural(len(frames), 'frame')}, the most a faithful "
            f"explanation can score under this definition. The model's explanation agrees with it "
            f"on {_share(result.operator_agreement)} of them; where the operator flags the obstacle "
            f"ahead, the model does on {_share(result.detection_where_operator_detects)}.")


def markdown(result: ExplainEvaluation) -> str:
    """The figures as a markdown table, one row per transition and a total."""
    lines = [f"Explanations on {plural(len(result.records), 'frame')} (one step in {result.step}; "
             f"threshold {result.threshold:g}; saliency rule: {result.saliency}"
             + ("; only frames with an obstacle ahead" if result.ahead_only else "") + ")"
             + (" — interrupted, partial" if result.interrupted else ""),
             "",
             "| transition | frames | obstacle ahead | flagged | detection | flagged unseen |",
             "|---|---:|---:|---:|---:|---:|"]
    for row in result.by_transition():
        rate = row["detected"] / row["ahead"] if row["ahead"] else None
        lines.append(f"| {row['transition']} | {row['frames']} | {row['ahead']} | {row['detected']} | "
                     f"{_share(rate)} | {row['unseen']} |")
    ahead = result.ahead_frames
    lines.append(f"| **all** | {len(result.records)} | {len(ahead)} | "
                 f"{sum(r.detected for r in ahead)} | {_share(result.detection_rate)} | "
                 f"{sum(bool(r.unseen) for r in result.records)} |")
    if result.records:
        times = np.array([r.seconds for r in result.records]) * 1000
        lines += ["", f"Detection rate (obstacle within 3 m ahead flagged salient): "
                  f"{_share(result.detection_rate)} (target ≥ 90 %). Frames flagging an object the "
                  f"camera cannot see: {_share(result.unseen_rate)} (must be 0). Explanation time: "
                  f"median {np.median(times):.0f} ms per frame."]
    if ahead:
        sweep = ", ".join(f"{t:g}: {_share(result.detection_at(t))}" for t in (0.8, 0.6, 0.4, 0.2))
        heats = np.array([r.ahead_heat for r in ahead])
        lines += ["", f"Detection had the threshold been {sweep}. Heat of the obstacle ahead: "
                  f"median {np.median(heats):.2f}, quartiles {np.percentile(heats, 25):.2f}–"
                  f"{np.percentile(heats, 75):.2f}."]
        if result.ranked_first_rate is not None:
            lines += ["", f"An obstacle ahead is the hottest obstacle the camera sees on "
                      f"{_share(result.ranked_first_rate)} of those frames (ranked, not thresholded)."]
    if result.oracle:
        lines += ["", _oracle_line(result)]
    return "\n".join(lines) + "\n"
