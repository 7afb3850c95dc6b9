"""The shared model alone, transition by transition, on held-out rigs (issue 15's episodes).

    .venv/bin/python benchmarks/bench_transitions.py [--model shipped|PATH] [--rigs R,R,...]
        [--seed 11] [--repeat 2]

Every ring transition (1 2 3 4 1 4 3 2 1) of each rig is driven by `mpc-goal` (`mpc-raw` until
the twenty-fifth session), the model alone through the planner with no obstacle term, from the
start area's centre with a random heading (drawn from ``--seed``), wheel noise 0.1, until it
arrives, touches something, stalls (8 s without moving 0.3 m) or 90 s pass
(``control.shared._drive``, what DAgger runs). Prints one line per episode, then the episodes
arrived per rig and in all. docs/benchmarks.md reports seeds 11 and 12 with ``--repeat 2`` on
the 9 held-out rigs (288 episodes).
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

import numpy as np
import torch

HELD_OUT = ("heldout_clutter,heldout_crossing,hard_approach,hard_clutter,hard_halls,"
            "hard_keepleft_inner,hard_keepleft_outer,hard_mixed,hard_weave")
RING = "1 2 3 4 1 4 3 2 1".split()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="shipped", help="'shipped' (the prior) or a shared model file")
    parser.add_argument("--rigs", default=HELD_OUT, help="comma-separated rig names")
    parser.add_argument("--seed", type=int, default=11, help="draws the start headings (default 11)")
    parser.add_argument("--repeat", type=int, default=2, help="episodes per transition (default 2)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    from inspectlang.control.controllers import MPPIController, Target
    from inspectlang.control.shared import _drive, load_prior
    from inspectlang.sim.physics import Simulator
    from inspectlang.sim.rig import Rig

    model = load_prior(args.model)
    rng = np.random.default_rng(args.seed)
    arrived, episodes = Counter(), Counter()
    for name in args.rigs.split(","):
        rig = Rig.load(name)
        for a, b in list(zip(RING, RING[1:])) * args.repeat:
            start, goal = rig.areas[a], rig.areas[b]
            heading = rng.uniform(-math.pi, math.pi)
            sim = Simulator(rig, seed=1, start=(start.x, start.y, heading), actuation_noise=0.1)
            controller = MPPIController(Target(b, goal.x, goal.y, goal.radius), model, avoid=False,
                                        seed=2, standstill="goal")
            poses, _, outcome = _drive(sim, controller, limit=90)
            episodes[name] += 1
            arrived[name] += outcome == "arrived"
            x, y = poses[-1, :2]
            print(f"{name} {a}->{b} {outcome:9s} t={sim.time:5.1f} s at ({x:.1f}, {y:.1f})", flush=True)
    print("\n| rig | arrived |\n|---|---:|")
    for name in episodes:
        print(f"| {name} | {arrived[name]} / {episodes[name]} |")
    total, count = sum(arrived.values()), sum(episodes.values())
    print(f"| **all** | **{total} / {count}** ({total / max(1, count):.1%}) |")


if __name__ == "__main__":
    main()
