"""Explanation time per frame, batched against one forward pass per patch; obstacle-ahead detection.

Targets (issue 8): <= 100 ms per explained frame on this CPU (the 19 x 19 placements of a
robot-sized patch over the 100 x 100 crop); in the evaluation, an obstacle within 3 m
ahead flagged salient on >= 90 % of frames, and no frame flagging an object the camera
cannot see. Timing uses the paper's behaviour CNN (docs/control.md) (weights do not change its cost),
on real frames of a scripted demonstration on a training rig; the per-patch baseline and
the batched variants run in the same process on the same frames.

With --detection DIR, the script also records demonstrations on the training rigs with
obstacles (--demos-per-rig, alternating lanes; --scatter N drops N more obstacles on each
one's route, a blocked-passage layout per demonstration), builds a library whose visiting
goals are the rigs' inspection areas (labels by arrival), trains its behaviour models
(--epochs, --obstacle-weight, --obstacle-reach, --wall-cutout) and runs `evaluate explain` on
it; --heldout N also evaluates on N fresh demonstrations per held-out rig.
Run: .venv/bin/python benchmarks/bench_explain.py [--frames 20] [--threads 1] [--detection DIR]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from inspectlang.control.features import state_features
from inspectlang.control.models import BehaviourModel, ModelSpec
from inspectlang.explain import CropFrame, explain, occlusion_heat, render_crop, robot_mask
from inspectlang.sim.operator import record_demo

ROUTE = "1 2 3 4 1"
DETECTION_RIGS = ("east_barrier", "west_barrels", "south_barrels", "north_crates", "mixed")


def frames(count: int):
    """``count`` evenly spread frames (rig, pose, velocity) of a demonstration with obstacles."""
    demo = record_demo("west_barrels", ROUTE, seed=0, keep_left=True)
    picks = np.linspace(0, len(demo) - 1, count).round().astype(int)
    return [(demo.rig, demo.pose[i], demo.velocity[i]) for i in picks]


def per_frame_ms(model, samples, **options) -> list[float]:
    """Milliseconds to compute the heat map of each frame (crop rendered beforehand)."""
    prepared = []
    for rig, pose, velocity in samples:
        frame = CropFrame.of(rig, pose, 100, 0.1)
        prepared.append((render_crop(model, rig, pose), state_features(pose[None], velocity[None])[0],
                         robot_mask(frame, pose)))
    times = []
    for crop, state, keep in prepared:
        started = time.perf_counter()
        occlusion_heat(model, crop, state, keep=keep, **options)
        times.append((time.perf_counter() - started) * 1000)
    return times


def full_explain_ms(model, samples) -> list[float]:
    """Milliseconds for the whole explanation: crop, heat map, objects, camera, prediction."""
    times = []
    for rig, pose, velocity in samples:
        started = time.perf_counter()
        explain(model, rig, pose, velocity)
        times.append((time.perf_counter() - started) * 1000)
    return times


def timing(frame_count: int, width: int = 1) -> None:
    model = BehaviourModel.new(ModelSpec(("1", "2"), channels=3, width=width), seed=0)
    samples = frames(frame_count)
    per_frame_ms(model, samples[:2])  # warm up torch's kernels
    everything = {"skip_blank": False}  # every placement runs, as the per-patch baseline does
    rows = [
        ("one forward pass per patch (baseline)", per_frame_ms(model, samples[: max(3, frame_count // 4)],
                                                               batch_size=1, incremental=False,
                                                               **everything)),
        ("batched, 64 crops per pass", per_frame_ms(model, samples, batch_size=64, incremental=False,
                                                    **everything)),
        ("batched, all 361 in one pass", per_frame_ms(model, samples, batch_size=512, incremental=False,
                                                      **everything)),
        ("batched + incremental first layer", per_frame_ms(model, samples, **everything)),
        ("batched + incremental, bare floor skipped (default)", per_frame_ms(model, samples)),
        ("whole explain() call (default)", full_explain_ms(model, samples)),
    ]
    print("| method | median ms/frame | min | max | frames |")
    print("|---|---:|---:|---:|---:|")
    for name, times in rows:
        print(f"| {name} | {statistics.median(times):.1f} | {min(times):.1f} | "
              f"{max(times):.1f} | {len(times)} |")
    speedup = statistics.median(rows[0][1]) / statistics.median(rows[4][1])
    print(f"\nspeed-up of the default over one pass per patch: {speedup:.1f}x; "
          f"target <= 100 ms/frame: {'met' if statistics.median(rows[5][1]) <= 100 else 'NOT met'}")


def detection_library(folder: Path, args) -> Path:
    """Demonstrations on the training rigs with obstacles, goals = the areas, trained models.
    With ``--scatter N``, each demonstration runs on its own copy of the rig with N obstacles
    dropped on the route (blocked passages, ``sim.scatter``)."""
    from inspectlang.artefacts.segments import write_segments
    from inspectlang.control.dataset import arrival_segments
    from inspectlang.control.train import TrainConfig, train_library
    from inspectlang.library import ControllerSpec, Goal, Library
    from inspectlang.sim.rig import Rig

    lib = folder / "library"
    if not (lib / "segments.json").is_file():
        areas = Rig.load("default").areas
        goals = {name: Goal(name, a.x, a.y, "visiting", a.radius) for name, a in areas.items()}
        labelled, transitions = {}, {}
        runs = [(rig, copy) for copy in range(args.demos_per_rig) for rig in DETECTION_RIGS]
        for index, (rig, copy) in enumerate(runs):
            name = f"demos/{index + 1}_{rig}.npz"
            demo = _record(rig, args.scatter, index, copy % 2 == 0)
            demo.save(lib / name)
            labelled[name] = arrival_segments(demo.pose, goals.values())
            for a, b, start, end in labelled[name]:
                transitions[(a, b)] = ControllerSpec(a, b, None, None)
        Library(goals=goals, controllers=transitions).save(lib)
        write_segments(lib, labelled)
    config = TrainConfig(epochs=args.epochs, max_pairs=args.max_pairs or None, seed=args.seed,
                         obstacle_weight=args.obstacle_weight, obstacle_reach=args.obstacle_reach,
                         wall_cutout=args.wall_cutout, cutout_count=args.cutout_count,
                         position_noise=args.position_noise, erase_passed=args.erase_passed,
                         width=args.width)
    train_library(lib, config, progress=True)
    return lib


def _record(rig: str, scatter_count: int, seed: int, keep_left: bool):
    from inspectlang.sim.scatter import record_scattered

    return record_scattered(rig, ROUTE, scatter_count, seed, keep_left=keep_left)


def heldout_demos(folder: Path, args) -> list[Path]:
    """Fresh demonstrations the models never saw: the held-out rigs, seeds from 1000, scattered
    like the training ones."""
    from inspectlang.sim.rig import list_rigs

    paths = []
    for rig in list_rigs("heldout"):
        for copy in range(args.heldout):
            path = folder / "heldout" / f"{rig}-{copy}.npz"
            if not path.is_file():
                _record(rig, args.scatter, 1000 + copy, copy % 2 == 0).save(path)
            paths.append(path)
    return paths


def detection(folder: Path, args) -> None:
    from inspectlang.evaluate.explain import evaluate, markdown

    lib = detection_library(folder, args)
    result = evaluate(lib, step=args.step, frames_file=folder / "frames.jsonl",
                      ahead_only=args.ahead_only)
    print("On the library's own demonstrations (the training rigs):\n")
    print(markdown(result))
    if args.heldout:
        result = evaluate(lib, heldout_demos(folder, args), step=args.step,
                          frames_file=folder / "frames-heldout.jsonl", ahead_only=args.ahead_only)
        print(f"On {args.heldout} fresh demonstrations per held-out rig:\n")
        print(markdown(result))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--detection", type=Path, metavar="DIR",
                        help="also build a trained library in DIR and evaluate detection")
    parser.add_argument("--epochs", type=int, default=15)
    parser.add_argument("--max-pairs", type=int, default=1500, help="per transition; 0 = all")
    parser.add_argument("--demos-per-rig", type=int, default=1,
                        help="demonstrations per rig (every other one takes the other lane)")
    parser.add_argument("--step", type=int, default=5)
    parser.add_argument("--scatter", type=int, default=0, metavar="N",
                        help="scatter N obstacles on the route of each demonstration's rig")
    parser.add_argument("--obstacle-weight", type=float, default=1.0,
                        help="loss weight of steps near an obstacle (training)")
    parser.add_argument("--obstacle-reach", type=float, default=1.5,
                        help="m: steps passing this close to an obstacle get --obstacle-weight")
    parser.add_argument("--ahead-only", action="store_true",
                        help="explain only frames with an obstacle ahead (the detection figure)")
    parser.add_argument("--wall-cutout", type=float, default=0.0, metavar="P",
                        help="share of training crops given floor notches in a wall")
    parser.add_argument("--cutout-count", type=int, default=1, metavar="K",
                        help="notches per crop --wall-cutout picks")
    parser.add_argument("--erase-passed", type=float, default=0.0, metavar="P",
                        help="share of training crops with passed obstacles painted over")
    parser.add_argument("--position-noise", type=float, default=0.0, metavar="M",
                        help="std (m) of noise on the position the network reads (training)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--width", type=int, default=1,
                        help="network width (1 = the paper's 3 filters per convolution)")
    parser.add_argument("--heldout", type=int, default=0, metavar="N",
                        help="also evaluate on N fresh demonstrations per held-out rig")
    parser.add_argument("--no-timing", action="store_true", help="skip the timing part")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, torch "
          f"{torch.__version__}, {torch.get_num_threads()} thread(s)\n")
    if not args.no_timing:
        timing(args.frames, args.width)
        print()
    if args.detection is not None:
        detection(args.detection, args)


if __name__ == "__main__":
    main()
