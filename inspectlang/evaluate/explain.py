"""Are explanations right? On frames where an obstacle stands in the robot's way, is it flagged salient;
and is any flagged object one the camera cannot see (it never should be).

The simulator knows the truth: for every sampled frame of each demonstration
(every ``step``-th step inside a segment whose controller has a behaviour
model), ``explain.obstacles_ahead`` lists the obstacles within 3 m in the
corridor the robot faces that the camera sees. Figures: the share of those
frames whose explanation flags such an obstacle (detection rate; target ≥ 90 %),
and the share of all explained frames flagging an object the on-board camera
cannot see (must be 0; checked against a camera with four times the rays).
Frames stream to a JSON Lines file, so an interrupted evaluation keeps them.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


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

    @property
    def detected(self) -> bool:
        return bool(set(self.ahead) & set(self.flagged))


@dataclass(frozen=True)
class ExplainEvaluation:
    records: tuple[FrameRecord, ...]
    threshold: float
    step: int
    interrupted: bool = False
    ahead_only: bool = False

    @property
    def ahead_frames(self) -> tuple[FrameRecord, ...]:
        return tuple(r for r in self.records if r.ahead)

    @property
    def detection_rate(self) -> float | None:
        ahead = self.ahead_frames
        return sum(r.detected for r in ahead) / len(ahead) if ahead else None

    @property
    def unseen_rate(self) -> float | None:
        if not self.records:
            return None
        return sum(bool(r.unseen) for r in self.records) / len(self.records)

    def detection_at(self, threshold: float) -> float | None:
        """The detection rate had the salient threshold been ``threshold`` (obstacles ahead are
        in view by definition, so only their heat decides)."""
        ahead = self.ahead_frames
        return sum(r.ahead_heat >= threshold for r in ahead) / len(ahead) if ahead else None

    @property
    def ranked_first_rate(self) -> float | None:
        """Share of the frames with an obstacle ahead where one of them is the hottest obstacle
        the camera sees (ranked first, whatever its heat against walls or unseen objects)."""
        ahead = [r for r in self.ahead_frames if r.ahead_first is not None]
        return sum(r.ahead_first for r in ahead) / len(ahead) if ahead else None

    def by_transition(self) -> list[dict]:
        rows = []
        for pair in sorted({r.transition for r in self.records}):
            mine = [r for r in self.records if r.transition == pair]
            ahead = [r for r in mine if r.ahead]
            rows.append({"transition": "->".join(pair), "frames": len(mine), "ahead": len(ahead),
                         "detected": sum(r.detected for r in ahead),
                         "unseen": sum(bool(r.unseen) for r in mine)})
        return rows


def library_demos(library) -> list[Path]:
    """The demonstrations the library was built from (segments.json), as files."""
    from inspectlang.control.dataset import load_segments

    if library.root is None:
        return []
    files = dict.fromkeys(s.demo for s in load_segments(library.root))
    return [Path(library.root) / name for name in files]


def evaluate(library, demos=None, *, step: int = 10, threshold: float = 0.8, ahead_only: bool = False,
             frames_file: str | Path | None = None, progress: bool = True) -> ExplainEvaluation:
    """Explain every ``step``-th frame of each demonstration (default: the library's own).

    ``ahead_only`` explains only the frames with an obstacle ahead (the detection figure,
    at a fraction of the cost; the unseen share then covers those frames only).
    """
    from tqdm import tqdm

    from inspectlang.errors import ExplainError
    from inspectlang.library import Library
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
    loaded = [(path, Demonstration.load(path)) for path in paths]
    jobs = [(path, demo, index, pair) for path, demo in loaded
            for index, pair in _frames(path, demo, library, step)
            if not ahead_only or _obstacles_ahead(demo.rig, demo.pose[index])]
    records, interrupted, models = [], False, {}
    sink = open(frames_file, "w", encoding="utf-8") if frames_file is not None else None
    bar = tqdm(total=len(jobs), desc="evaluate explain", unit="frame", disable=not progress)
    try:
        for path, demo, index, pair in jobs:
            record = _frame(path, demo, index, pair, models, library, threshold)
            records.append(record)
            if sink is not None:
                sink.write(json.dumps(asdict(record)) + "\n")
                sink.flush()
            bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if sink is not None:
            sink.close()
    return ExplainEvaluation(tuple(records), threshold, step, interrupted, ahead_only)


def _obstacles_ahead(rig, pose):
    from inspectlang.explain import obstacles_ahead

    return obstacles_ahead(rig, pose)


def _frames(path: Path, demo, library, step: int):
    """(index, transition) of the sampled frames whose transition has a behaviour model."""
    from inspectlang.explain import demo_segments

    for a, b, start, end in demo_segments(path, demo, library):
        if library.model_path(a, b) is None:
            continue
        for index in range(start, end, step):
            yield index, (a, b)


def _frame(path, demo, index, pair, models, library, threshold) -> FrameRecord:
    from inspectlang.explain import explain, load_model, obstacles_ahead
    from inspectlang.sim.sensors import onboard

    if pair not in models:
        models[pair] = load_model(library, pair)
    pose, velocity = demo.pose[index], demo.velocity[index]
    started = time.perf_counter()
    result = explain(models[pair], demo.rig, pose, velocity, time=float(demo.t[index]),
                     threshold=threshold)
    seconds = time.perf_counter() - started
    flagged = tuple(o.id for o in result.explained)
    finer = {s.id for s in onboard(demo.rig, pose, rays=721)}
    ahead = obstacles_ahead(demo.rig, pose)
    heat = {o.id: o.heat for o in result.objects}
    ahead_heat = round(max(heat.get(i, 0.0) for i in ahead), 4) if ahead else None
    visible = [o for o in result.objects if o.seen and o.cls != "area"]  # hottest first
    ahead_first = bool(visible) and visible[0].id in ahead if ahead else None
    return FrameRecord(path.name, int(index), round(float(demo.t[index]), 2), pair, ahead, flagged,
                       tuple(i for i in flagged if i not in finer), round(seconds, 4), ahead_heat,
                       ahead_first)


def markdown(result: ExplainEvaluation) -> str:
    """The figures as a markdown table, one row per transition and a total."""
    def share(value):
        return "–" if value is None else f"{value:.1%}"

    lines = [f"Explanations on {len(result.records)} frames (one step in {result.step}; "
             f"threshold {result.threshold:g}"
             + ("; only frames with an obstacle ahead" if result.ahead_only else "") + ")"
             + (" — interrupted, partial" if result.interrupted else ""),
             "",
             "| transition | frames | obstacle ahead | flagged | detection | flagged unseen |",
             "|---|---:|---:|---:|---:|---:|"]
    for row in result.by_transition():
        rate = row["detected"] / row["ahead"] if row["ahead"] else None
        lines.append(f"| {row['transition']} | {row['frames']} | {row['ahead']} | {row['detected']} | "
                     f"{share(rate)} | {row['unseen']} |")
    ahead = result.ahead_frames
    lines.append(f"| **all** | {len(result.records)} | {len(ahead)} | "
                 f"{sum(r.detected for r in ahead)} | {share(result.detection_rate)} | "
                 f"{sum(bool(r.unseen) for r in result.records)} |")
    if result.records:
        times = np.array([r.seconds for r in result.records]) * 1000
        lines += ["", f"Detection rate (obstacle within 3 m ahead flagged salient): "
                  f"{share(result.detection_rate)} (target ≥ 90 %). Frames flagging an object the "
                  f"camera cannot see: {share(result.unseen_rate)} (must be 0). Explanation time: "
                  f"median {np.median(times):.0f} ms per frame."]
    if ahead:
        sweep = ", ".join(f"{t:g}: {share(result.detection_at(t))}" for t in (0.8, 0.6, 0.4, 0.2))
        heats = np.array([r.ahead_heat for r in ahead])
        lines += ["", f"Detection had the threshold been {sweep}. Heat of the obstacle ahead: "
                  f"median {np.median(heats):.2f}, quartiles {np.percentile(heats, 25):.2f}–"
                  f"{np.percentile(heats, 75):.2f}."]
        if result.ranked_first_rate is not None:
            lines += ["", f"An obstacle ahead is the hottest obstacle the camera sees on "
                      f"{share(result.ranked_first_rate)} of those frames (ranked, not thresholded)."]
    return "\n".join(lines) + "\n"
