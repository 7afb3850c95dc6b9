"""Control benchmark: MPC loop speed, training time per transition, and MPC vs the baseline.

    .venv/bin/python benchmarks/bench_control.py [--out DIR] [--seeds 20] [--library LIB]

Without ``--library`` it builds the paper's set-up: one demonstration of the
patrol (stdlib patrol.insp, "two full cycles") on each of the five training
layouts, ``library build`` on them, and a model for every transition the
synthesised program (stdlib timer_patrol.insp) may run, capped at ~2,000 pairs
per transition as in the paper. Then it measures

* the control loop (inference + physics + crop) as a multiple of real time,
  for MPC and the proportional baseline;
* training seconds per transition;
* the synthesised program on the held-out layouts (``--seeds`` seeds) and on
  the training layouts (``--train-seeds``), for MPC, the model-only ablation
  (mpc-raw), the proportional baseline, and the baseline with MPC's clearance
  constraint (proportional-clear), in one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from importlib.resources import files
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
# MPC, the model-only ablation, the baseline, and the baseline with MPC's clearance constraint.
CONTROLLERS = ("mpc", "mpc-raw", "proportional", "proportional-clear")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-out/control")
    parser.add_argument("--library", default=None, help="reuse a trained library")
    parser.add_argument("--seeds", type=int, default=20, help="seeds per held-out layout")
    parser.add_argument("--train-seeds", type=int, default=5, help="seeds per training layout")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--max-pairs", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--noise", type=float, default=0.1)
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    program_file = Path(str(files("inspectlang.stdlib") / "programs" / "timer_patrol.insp"))
    print(f"# bench_control on {platform.machine()} ({os.cpu_count()} cores), "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    library = Path(args.library) if args.library else build_and_train(out, program_file, args)
    measure_speed(library, program_file)
    evaluate_all(library, program_file, out, args)
    return 0


def build_and_train(out: Path, program_file: Path, args) -> Path:
    from inspectlang.checker import possible_transitions
    from inspectlang.control.train import TrainConfig, train_library
    from inspectlang.inference.build import build_library
    from inspectlang.language.expand import expand
    from inspectlang.language.parser import parse
    from inspectlang.library import Library
    from inspectlang.sim.operator import record_demo
    from inspectlang.sim.rig import list_rigs

    patrol = parse(Path(str(files("inspectlang.stdlib") / "programs" / "patrol.insp")).read_bytes())
    route = " ".join(expand(patrol))
    demo_dir = out / "demos"
    demo_dir.mkdir(exist_ok=True)
    started = time.perf_counter()
    paths = [record_demo(rig, route, seed=i).save(demo_dir / f"{rig}.npz")
             for i, rig in enumerate(list_rigs("train"))]
    print(f"recorded {len(paths)} demonstrations of '{route}' in {time.perf_counter() - started:.1f} s")
    library_dir = out / "library"
    started = time.perf_counter()
    library = build_library(paths, library_dir, progress=False)
    print(f"library build: {len(library.goals)} goals, {len(library.controllers)} controllers "
          f"in {time.perf_counter() - started:.1f} s")
    program = parse(program_file.read_bytes(), filename=str(program_file))
    needed = [t for t in possible_transitions(program, library) if t in library.controllers]
    config = TrainConfig(epochs=args.epochs, max_pairs=args.max_pairs)
    started = time.perf_counter()
    report = train_library(library_dir, config, transitions=needed, progress=True)
    print(f"\n## Training ({config.epochs} epochs max, patience {config.patience}, "
          f"<= {config.max_pairs} pairs per transition)\n")
    print("| transition | pairs | epochs | s / epoch | total s | validation loss |")
    print("|---|---:|---:|---:|---:|---:|")
    for item in report.transitions:
        if item.skipped:
            print(f"| {'->'.join(item.transition)} | - | - | - | - | {item.skipped} |")
            continue
        used = min(item.pairs, config.max_pairs)
        print(f"| {'->'.join(item.transition)} | {used} | {item.epochs} | "
              f"{item.seconds / max(item.epochs, 1):.2f} | {item.seconds:.1f} | {item.val_loss:.4f} |")
    print(f"\ntraining wall time {time.perf_counter() - started:.1f} s")
    Library.load(library_dir)
    return library_dir


def measure_speed(library: Path, program_file: Path) -> None:
    from inspectlang.interpreter import run
    from inspectlang.language.parser import parse

    program = parse(program_file.read_bytes(), filename=str(program_file))
    print("\n## Control loop speed (timer_patrol, heldout_crossing, seed 0, 1 thread)\n")
    print("| controller | steps | simulated s | wall s | steps / s | x real time | outcome |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for controller in ("mpc", "proportional"):
        started = time.perf_counter()
        result = run(program, library, "heldout_crossing", controller=controller, seed=0)
        wall = time.perf_counter() - started
        steps = len(result.path) - 1
        outcome = "completed" if result.completed else result.fault.reason
        print(f"| {controller} | {steps} | {result.time:.1f} | {wall:.2f} | {steps / wall:.0f} | "
              f"{result.time / wall:.0f} | {outcome} |")


def evaluate_all(library: Path, program_file: Path, out: Path, args) -> None:
    from inspectlang.evaluate.control import ControlEvaluation, evaluate, markdown
    from inspectlang.fileio import write_atomic
    from inspectlang.plots.control import plot_evaluation
    from inspectlang.sim.rig import list_rigs

    started = time.perf_counter()
    heldout = evaluate(library, list_rigs("heldout"), [program_file], args.seeds, CONTROLLERS,
                       workers=args.workers, runs_file=out / "runs-heldout.jsonl", noise=args.noise,
                       resume=False)  # a benchmark times every run
    train = evaluate(library, list_rigs("train"), [program_file], args.train_seeds, CONTROLLERS,
                     workers=args.workers, runs_file=out / "runs-train.jsonl", noise=args.noise,
                     resume=False)
    both = ControlEvaluation(train.records + heldout.records, train.interrupted or heldout.interrupted)
    table = markdown(both)
    write_atomic(out / "control.md", table)
    plot_evaluation(both, out / "control.png")
    print(f"\n## timer_patrol: {args.seeds} seeds x held-out layouts, {args.train_seeds} seeds x "
          f"training layouts, wheel noise {args.noise} ({time.perf_counter() - started:.0f} s)\n")
    print(table)


if __name__ == "__main__":
    sys.exit(main())
