"""Simulator speed against bare pymunk on the default rig; sensor and recording costs.

Targets (issue 5): the simulator's stepping within 2x of the bare pymunk space of the same
scene (measured in the same run); a crop well under 1 ms; recording a 5-minute
demonstration in <= 2 s (>= 150x real time).
Run: .venv/bin/python benchmarks/bench_sim.py [--seconds 300] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

from inspectlang.sim import sensors
from inspectlang.sim.operator import record_demo
from inspectlang.sim.physics import ACTION_COMMANDS, Action, Simulator, build_world
from inspectlang.sim.rig import Rig

ROUTE = "1 2 3 4 1 4 3 2 1 2 3"  # about five minutes of driving with pauses


def operator_actions(rig: Rig, seconds: float) -> list[Action]:
    """A realistic command stream: the scripted operator's actions, repeated to ``seconds``."""
    recorded = [Action(int(a)) for a in record_demo(rig, ROUTE, seed=0).action]
    steps = int(seconds * 10)
    return [recorded[i % len(recorded)] for i in range(steps)]


def best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def interleaved(fns: dict, repeats: int) -> dict:
    """Best time of each function, run in turns so that load on a shared machine hits all alike."""
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: min(values) for name, values in times.items()}


def bare_pymunk(rig: Rig, plan: list[Action]) -> None:
    """The floor: the same space, wheels set once per control step, nothing recorded."""
    world = build_world(rig)
    space, robot, control = world.space, world.robot, world.control
    for action in plan:
        v, omega = ACTION_COMMANDS[action]
        angle = robot.angle
        control.velocity = (v * math.cos(angle), v * math.sin(angle))
        control.angular_velocity = omega
        for _ in range(10):
            space.step(0.01)


def stepping(rig: Rig, plan: list[Action]) -> None:
    """The simulator alone: commands in, nothing read back."""
    sim = Simulator(rig)
    for action in plan:
        sim.step(action)


def simulator(rig: Rig, plan: list[Action], with_crop: bool = False) -> None:
    """The simulator as a recorder uses it: the state read and stored every control step."""
    sim = Simulator(rig)
    samples = []
    for action in plan:
        samples.append((sim.time, *sim.pose, *sim.velocity, int(action)))
        if with_crop:
            sim.crop()
        sim.step(action)
    np.array(samples)


def per_call(fn, n: int) -> float:
    fn()
    start = time.perf_counter()
    for i in range(n):
        fn()
    return (time.perf_counter() - start) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=300.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    args = parser.parse_args()
    rig = Rig.load("default")
    plan = operator_actions(rig, args.seconds)
    physics_steps = len(plan) * 10

    print(f"# bench_sim: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}, {args.seconds:.0f} s simulated, best of {args.repeats}")
    timed = interleaved({"bare": lambda: bare_pymunk(rig, plan),
                         "step": lambda: stepping(rig, plan),
                         "record": lambda: simulator(rig, plan),
                         "crop": lambda: simulator(rig, plan, with_crop=True)}, args.repeats)
    bare = timed["bare"]
    print(f"bare pymunk (floor)            {physics_steps / bare:10.0f} physics steps/s")
    for name, label in (("step", "simulator stepping"), ("record", "simulator + recording"),
                        ("crop", "  + a crop every step")):
        print(f"{label:<30} {physics_steps / timed[name]:10.0f} physics steps/s  "
              f"({timed[name] / bare:.2f}x bare{'; target <= 2x' if name != 'crop' else ''})")

    pose = (2.7, 9.3, 1.3)
    cold = best(lambda: (sensors.top_view.cache_clear(), sensors.render_top_view(rig)), args.repeats)
    print(f"top view render (cold, 200x200) {cold * 1e3:9.2f} ms")
    print(f"crop 100x100 north-up           {per_call(lambda: sensors.crop(rig, pose), 2000) * 1e6:9.1f} us")
    print(f"crop 100x100 robot-aligned      "
          f"{per_call(lambda: sensors.crop(rig, pose, aligned=True), 2000) * 1e6:9.1f} us")
    busy = Rig.load("mixed")
    print(f"on-board camera (181 rays)      {per_call(lambda: sensors.onboard(busy, pose), 500) * 1e6:9.1f} us")

    durations = []

    def record():
        demo = record_demo(rig, ROUTE, seed=0)
        durations.append(demo.duration)

    elapsed = best(record, args.repeats)
    simulated = durations[-1]
    print(f"scripted demonstration          {simulated:9.1f} s simulated in {elapsed:.2f} s "
          f"= {simulated / elapsed:.0f}x real time; a 5-minute one takes "
          f"{300 * elapsed / simulated:.2f} s (target <= 2 s)")


if __name__ == "__main__":
    main()
