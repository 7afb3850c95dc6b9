"""Goal inference on hard routes (issue 17): routes of 5, 9 and 12 goals with at least a third
of the legs between opposite corners, with and without keep-left lanes, on every shipped rig,
on generated (scattered) layouts and on the held-out inference layouts in benchmarks/rigs,
driven by the scripted operator and by the human-like one (sim/human.py); and the paper's
own sequence (two cycles of 1 2 3 4 1 4 3 2 1) on every shipped rig. Ours and the Burke 2019
baseline (with --ablate also ours without the standing test) infer from the same
demonstrations.

Run: .venv/bin/python benchmarks/bench_inference_routes.py [--seeds 1] [--ablate] [--conditions 0 1 ...]
     [--quick] [--out DIR]

Prints one table per condition and the misses of ours; writes DIR/routes.json (every score)
as it goes, so Ctrl-C keeps what was finished.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from inspectlang.evaluate.inference import RouteSettings, evaluate
from inspectlang.sim.rig import list_rigs, training_rigs

HERE = Path(__file__).parent
DIAGONAL = 0.34  # at least a third of the legs join opposite corners
PAPER = tuple("1 2 3 4 1 4 3 2 1 2 3 4 1 4 3 2 1".split())  # two cycles of 1 2 3 4 1 4 3 2 1


def conditions(quick: bool):
    """(name, rigs, scatter, operators) for each block of the benchmark."""
    shipped = sorted(list_rigs())
    own = sorted(str(p) for p in (HERE / "rigs").glob("*.toml"))
    training = list(training_rigs())
    if quick:
        shipped, own, training = shipped[:2], own[:1], training[:1]
    return [  # name, rigs, scattered obstacles, operators, seeds per --seeds
        ("shipped rigs", shipped, 0, ("scripted",), 1),
        ("scattered layouts (--scatter 4)", training, 4, ("scripted",), 1),
        ("own held-out layouts", own, 0, ("scripted",), 4),
        ("human-like operator, shipped + own", shipped + own, 0, ("human",), 1),
        ("the paper's sequence, shipped rigs", shipped, 0, ("scripted",), 1),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1, help="seeds per rig (own layouts: 4x)")
    parser.add_argument("--lengths", type=int, nargs="+", default=[5, 9, 12])
    parser.add_argument("--quick", action="store_true", help="two rigs, one seed, routes of 5")
    parser.add_argument("--out", default="/tmp/bench-inference-routes")
    parser.add_argument("--ablate", action="store_true",
                        help="also score ours without the standing test (ours-no-standing)")
    parser.add_argument("--conditions", type=int, nargs="+", metavar="I",
                        help="run only these blocks (0 shipped, 1 scattered, 2 own, 3 human, 4 paper's sequence)")
    parser.add_argument("--hesitation-clear", type=float, default=None, metavar="M",
                        help="the scripted operator never hesitates within M m of an area's rim")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    seeds, lengths = (1, [5]) if args.quick else (args.seeds, args.lengths)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"# {platform.machine()} {platform.processor() or ''}, {time.strftime('%Y-%m-%d')}, "
          f"{seeds} seed(s) per rig, diagonal share >= {DIAGONAL}")
    records = []
    try:
        methods = ("ours", "ours-no-standing", "baseline") if args.ablate else ("ours", "baseline")
        for i, (name, rigs, scatter, operators, times) in enumerate(conditions(args.quick)):
            if args.conditions and i not in args.conditions:
                continue
            for keep_left in (False, True):
                for length in ([len(PAPER)] if name.startswith("the paper") else lengths):
                    fixed = PAPER if name.startswith("the paper") else None
                    routes = RouteSettings(length, DIAGONAL, keep_left, scatter, operators, fixed,
                                           args.hesitation_clear)
                    scores = evaluate(rigs, seeds * times, routes=routes, progress=True,
                                      methods=methods)
                    for s in scores:
                        records.append({"condition": name, "keep_left": keep_left,
                                        "length": length, **asdict(s)})
                    (out / "routes.json").write_text(json.dumps(records, indent=0))
                    _row(name, keep_left, length, scores)
    except KeyboardInterrupt:
        print("interrupted: the tables above are what finished")
    _totals(records)


def _row(name, keep_left, length, scores) -> None:
    cells = []
    for method in ("ours", "ours-no-standing", "baseline"):
        mine = [s for s in scores if s.method == method]
        if mine:
            cells.append(f"{method} {np.mean([s.exact for s in mine]):.0%} of {len(mine)}")
    print(f"| {name} | keep-left {'on' if keep_left else 'off'} | {length} goals | "
          + " | ".join(cells) + " |", flush=True)
    for s in scores:
        if s.method == "ours" and not s.exact:
            print(f"    miss: {s.rig} seed {s.seed} ({s.operator}): {' '.join(s.route)} -> "
                  f"{' '.join(s.sequence)}", flush=True)


def _totals(records) -> None:
    print("\n| condition | demos | ours exact | no standing test | baseline exact | "
          "baseline, areas only | ours s/demo |")
    print("|---|---|---|---|---|---|---|")
    for name in dict.fromkeys(r["condition"] for r in records):
        def exact(method):
            mine = [r["exact"] for r in records if r["condition"] == name and r["method"] == method]
            return f"{np.mean(mine):.1%}" if mine else "n/a"
        ours = [r for r in records if r["condition"] == name and r["method"] == "ours"]
        print(f"| {name} | {len(ours)} | {exact('ours')} | {exact('ours-no-standing')} | "
              f"{exact('baseline')} | {exact('baseline-areas')} | "
              f"{np.mean([r['seconds'] for r in ours]):.2f} |")


if __name__ == "__main__":
    main()
