"""Goal inference on hard routes (issue 17): routes of 5, 9 and 12 goals with at least a third
of the legs between opposite corners, with and without keep-left lanes, on every shipped rig,
on generated (scattered) layouts and on the held-out inference layouts in benchmarks/rigs,
driven by the scripted operator and by the human-like one (sim/human.py). Ours and the
Burke 2019 baseline infer from the same demonstrations.

Run: .venv/bin/python benchmarks/bench_inference_routes.py [--seeds 2] [--quick] [--out DIR]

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


def conditions(quick: bool):
    """(name, rigs, scatter, operators) for each block of the benchmark."""
    shipped = sorted(list_rigs())
    own = sorted(str(p) for p in (HERE / "rigs").glob("*.toml"))
    training = list(training_rigs())
    if quick:
        shipped, own, training = shipped[:2], own[:1], training[:1]
    return [
        ("shipped rigs", shipped, 0, ("scripted",)),
        ("scattered layouts (--scatter 4)", training, 4, ("scripted",)),
        ("own held-out layouts", own, 0, ("scripted",)),
        ("human-like operator, shipped + own", shipped + own, 0, ("human",)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--lengths", type=int, nargs="+", default=[5, 9, 12])
    parser.add_argument("--quick", action="store_true", help="two rigs, one seed, routes of 5")
    parser.add_argument("--out", default="/tmp/bench-inference-routes")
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
        for name, rigs, scatter, operators in conditions(args.quick):
            for keep_left in (False, True):
                for length in lengths:
                    routes = RouteSettings(length, DIAGONAL, keep_left, scatter, operators)
                    scores = evaluate(rigs, seeds, routes=routes, progress=True)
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
    for method in ("ours", "baseline"):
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
    print("\n| condition | ours exact | baseline exact | demos | ours s/demo |")
    print("|---|---|---|---|---|")
    for name in dict.fromkeys(r["condition"] for r in records):
        ours = [r for r in records if r["condition"] == name and r["method"] == "ours"]
        base = [r for r in records if r["condition"] == name and r["method"] == "baseline"]
        print(f"| {name} | {np.mean([r['exact'] for r in ours]):.1%} | "
              f"{np.mean([r['exact'] for r in base]):.1%} | {len(ours)} | "
              f"{np.mean([r['seconds'] for r in ours]):.2f} |")


if __name__ == "__main__":
    main()
