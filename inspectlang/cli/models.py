"""`inspectlang models`: reproducibly train the shipped attribution network into stdlib/models/."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    parser = sub.add_parser(
        "models",
        help="train the shipped attribution network from the training layouts (make models)",
        description="Record demonstrations on the training layouts (default + train split; half "
        "with the areas moved), train the attribution network on them with a fixed seed, and "
        "write attribution.pt (+ .json metadata) and its training figures.",
    )
    parser.add_argument("-o", "--out", type=Path, default=None,
                        help="folder to write into (default: the package's stdlib/models)")
    parser.add_argument("--per-rig", type=int, default=6, help="demonstrations per layout (default 6)")
    parser.add_argument("--epochs", type=int, default=20, help="training epochs (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of recording and training (default 0)")
    parser.set_defaults(func=handler)


def handler(args) -> int:
    import sys

    import numpy as np
    import torch

    from inspectlang.errors import UsageError
    from inspectlang.inference import attribution
    from inspectlang.inference.build import shipped_network_path
    from inspectlang.inference.corpus import training_corpus
    from inspectlang.plots.inference import saliency_figure, training_figure
    from inspectlang.sim.rig import training_rigs

    if args.per_rig < 1 or args.epochs < 1:
        raise UsageError("--per-rig and --epochs must be at least 1")
    torch.set_num_threads(1)  # reproducible numbers and a fair share of a shared machine
    out = args.out or shipped_network_path().parent
    rigs = training_rigs()
    print(f"recording {args.per_rig} demonstrations on each of {', '.join(rigs)}", file=sys.stderr)
    demos = training_corpus(rigs, per_rig=args.per_rig, seed=args.seed, progress=not args.quiet)
    net, report = attribution.train(demos, attribution.NetSpec(),
                                    attribution.TrainConfig(epochs=args.epochs, seed=args.seed,
                                                            progress=not args.quiet))
    net.meta.update(command=f"inspectlang models --per-rig {args.per_rig} --epochs {args.epochs} "
                    f"--seed {args.seed}", demonstrations=len(demos))
    path = out / "attribution.pt"
    net.save(path)
    training_figure(report, out / "attribution-training.png")
    demo = demos[0]
    steps = np.linspace(0, len(demo.t) - 1, 5).astype(int)
    saliency_figure(demo.rig, net.saliency(demo.rig, demo.pose[steps]), demo.pose[steps],
                    out / "attribution-saliency.png", grid=attribution.grid_for(demo.rig, net.spec),
                    title=f"saliency along a demonstration on {demo.rig.name}")
    print(f"wrote {path} ({report.pairs} pairs, {len(report.train_rmse)} epochs, "
          f"validation RMS {report.val_rmse[-1]:.2f} m, {report.seconds:.0f} s)")
    return 0
