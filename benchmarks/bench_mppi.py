"""Speed of the control loop per controller, and the profile of one MPPI step.

    .venv/bin/python benchmarks/bench_mppi.py [--library tour-out/train/library] [--steps 600]

Prints, for each controller, control steps per second and the multiple of real time (a step
is 0.1 s of simulated time) on the synthesised program on `heldout_crossing`, then where the
time of one `mpc` step goes (mean ms per step of each part; the model's share is per step, so
it is halved when `mpc` asks the model every other step), and what one ask of `mpc-probe`'s
heading probe costs beside one ordinary prediction. ``--predict-every N`` overrides how
often `mpc` asks the model, for an A/B in one checkout. Each controller runs the program
twice in the same process: the figures are the second run's, and "first run" is the wall time
of the first, which also pays the process's one-off start-up (loading the compiled numba
kernels, rendering the deck's views and distance field, loading the models).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", type=Path, default=Path("tour-out/train/library"),
                        help="a trained library (default: the tour's, tour-out/train/library)")
    parser.add_argument("--rig", default="heldout_crossing")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--controllers", nargs="+",
                        default=["mpc", "mpc-raw", "mpc-probe", "mpc-veto", "proportional-clear",
                                 "proportional"])
    parser.add_argument("--predict-every", type=int, default=None, metavar="N",
                        help="mpc asks the model every N-th step (default: "
                             "controllers.MPC_PREDICT_EVERY)")
    args = parser.parse_args()
    if not (args.library / "library.toml").is_file():
        parser.error(f"no trained library at {args.library}: run `make tour` first, or give --library")
    torch.set_num_threads(1)
    from inspectlang.control import controllers

    if args.predict_every is not None:  # what `mpc` is made with, for an A/B in one checkout
        controllers.MPC_PREDICT_EVERY = args.predict_every
    print(f"{args.rig}; mpc asks the model every {controllers.MPC_PREDICT_EVERY} step(s)\n")
    from inspectlang.interpreter import Limits, run
    from inspectlang.stdlib import __file__ as stdlib_file

    program = (Path(stdlib_file).parent / "programs" / "timer_patrol.insp").read_text()
    limits = Limits(default_time_limit=args.steps / 10)
    print("| controller | steps | wall s | steps / s | x real time | outcome | first run, s |\n"
          "|---|---:|---:|---:|---:|---|---:|")
    for controller in args.controllers:
        runs = []
        for _ in range(2):  # the first run in a process also pays the one-off start-up
            started = time.perf_counter()
            result = run(program, args.library, args.rig, controller=controller, seed=0,
                         limits=limits, explain_fault=False)
            runs.append(time.perf_counter() - started)
        wall, steps = runs[1], len(result.times)
        outcome = "completed" if result.completed else result.fault.reason
        print(f"| {controller} | {steps} | {wall:.2f} | {steps / wall:.0f} | "
              f"{steps * 0.1 / wall:.1f} | {outcome} | {runs[0]:.2f} |")
    first = first_transition(args)
    profile(args, first)
    probe_cost(args, first)


def probe_cost(args, first, repeats: int = 200) -> None:
    """ms per ordinary prediction and per heading probe (``HeadingProbe.path``: the model asked
    with the crop turned to each of ``PROBE_TURNS``), at the rig's start; ``first`` is
    ``first_transition``'s answer."""
    from inspectlang.control.controllers import PROBE_TURNS, HeadingProbe, Observation, predict_points
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Rig

    library, (a, b), model = first
    if model.spec.frame != "robot":
        return
    goal, start = library.goals[b], library.goals[a]
    sim = Simulator(Rig.load(args.rig), seed=0, start=(start.x, start.y, 0.0))
    observation = Observation(0.0, tuple(sim.pose), (0.0, 0.0, 0.0), None, sim.scene)
    timings = {}
    for name, ask in (("one prediction", lambda: predict_points(model, observation, (goal.x, goal.y))),
                      (f"one probe ({len(PROBE_TURNS)} headings)",
                       lambda: HeadingProbe().path(model, observation, (goal.x, goal.y), 0.5))):
        ask()
        started = time.perf_counter()
        for _ in range(repeats):
            ask()
        timings[name] = 1000 * (time.perf_counter() - started) / repeats
    print("\n" + "; ".join(f"{name}: {ms:.2f} ms" for name, ms in timings.items())
          + " (mpc-probe asks the probe only at steps whose prediction is a standstill)")


def first_transition(args):
    """(the library, its first modelled transition (a, b), that transition's model)."""
    from inspectlang.control.models import BehaviourModel
    from inspectlang.library import Library

    library = Library.load(args.library)
    (a, b) = next(t for t, s in library.controllers.items() if s.model and t[0] != "origin")
    return library, (a, b), BehaviourModel.load(library.model_path(a, b), (a, b))


def profile(args, first) -> None:
    """Time each part of an `mpc` step on the robot driving the first transition (``first``:
    ``first_transition``'s answer)."""
    from inspectlang.control import mppi
    from inspectlang.control.controllers import (FIELD_WINDOW, MPPIController, Observation, Target,
                                                 field_window, predict_points)
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Rig

    library, (a, b), model = first
    goal, start = library.goals[b], library.goals[a]
    rig = Rig.load(args.rig)
    sim = Simulator(rig, seed=0, start=(start.x, start.y, 0.0))
    controller = MPPIController(Target(b, goal.x, goal.y, goal.radius), model, seed=0)
    parts = defaultdict(float)
    steps = 200
    every = controller.config.predict_every
    for k in range(steps):
        t0 = time.perf_counter()
        pose, velocity = tuple(sim.pose), tuple(sim.velocity)
        scene = sim.scene  # what the interpreter hands the planner (no crop: needs_crop is False)
        t1 = time.perf_counter()
        observation = Observation(sim.time, pose, velocity, None, scene)
        if k % every == 0:
            points = predict_points(model, observation, (goal.x, goal.y))
        t2 = time.perf_counter()
        field = mppi.DistanceField.of(field_window(scene, pose, FIELD_WINDOW), pose, 0.1)
        t3 = time.perf_counter()
        reference = mppi.reference_path(np.asarray(pose), points,
                                        np.asarray(model.spec.horizons) - k % every,
                                        controller.config.horizon, controller.config.dt)
        state = (pose[0], pose[1], pose[2], float(np.hypot(velocity[0], velocity[1])), velocity[2])
        command = controller.planner.step(state, reference, (goal.x, goal.y), goal.radius, field)
        t4 = time.perf_counter()
        sim.step(command)
        t5 = time.perf_counter()
        for name, dt in (("scene", t1 - t0), ("model (crop + forward)", t2 - t1),
                         ("distance field", t3 - t2), ("MPPI sample + rollout + cost", t4 - t3),
                         ("physics (10 substeps)", t5 - t4)):
            parts[name] += dt
        if controller.arrived(sim.pose):
            break
    steps = k + 1  # the mean is over the steps driven, which end on arrival
    total = sum(parts.values())
    print(f"\nOne mpc step ({steps} steps of {a} -> {b} on {args.rig}): {1000 * total / steps:.2f} ms")
    for name, seconds in parts.items():
        print(f"  {name:32s} {1000 * seconds / steps:6.2f} ms  ({seconds / total:5.1%})")


if __name__ == "__main__":
    main()
