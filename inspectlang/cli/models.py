"""`inspectlang models`: reproducibly train the shipped attribution network into stdlib/models/."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    """Add `inspectlang models` to the CLI's subcommands."""
    from inspectlang.cli.control import add_dagger_contacts, add_dagger_standstill, add_layout_style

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
    parser.add_argument("--shared", action="store_true",
                        help="instead, pretrain the shared behaviour model's prior "
                             "(stdlib/models/shared-prior.pt) on layouts generated from the "
                             "training rigs, with DAgger (simulator data only)")
    parser.add_argument("--layouts", type=int, default=48,
                        help="--shared: generated layouts (default 48)")
    parser.add_argument("--scatter", type=int, default=6, metavar="K",
                        help="--shared: obstacles scattered on the route of each generated layout "
                             "(K, K + 2 and K / 2 in turn; default 6)")
    add_layout_style(parser, "--shared")
    parser.add_argument("--dagger-rounds", type=int, default=3, help="--shared: default 3")
    parser.add_argument("--dagger-episodes", type=int, default=100, help="--shared: default 100")
    parser.add_argument("--dagger-chain", type=float, default=0.0, metavar="C",
                        help="--shared: a share C of the DAgger episodes that arrive are followed by "
                             "one that drives on from there, still moving, as a program's next leg "
                             "does (default 0)")
    parser.add_argument("--dagger-start-reach", type=float, default=0.5, metavar="R",
                        help="--shared: how far from its start goal's centre a DAgger episode may "
                             "begin, as a share of the goal's radius (1: up to the edge, where a "
                             "program's legs start; default 0.5)")
    add_dagger_contacts(parser, "--shared")
    add_dagger_standstill(parser, "--shared")
    parser.add_argument("--clearance", type=float, default=0.0, metavar="W",
                        help="--shared: weight of the clearance term of the loss (predicted paths "
                             "keep the operator's 0.8 m from what is solid in the crop; default 0)")
    parser.add_argument("--width", type=int, default=1, metavar="W",
                        help="--shared: multiply the network's filters (default 1); a narrower "
                             "--start-from model is widened to W, computing the same function at "
                             "first")
    parser.add_argument("--hypotheses", type=int, default=None, metavar="K",
                        help="--shared: paths the model predicts, each with its probability (a "
                             "one-path --start-from model is widened; default: as many as "
                             "--start-from's, 1 from scratch)")
    parser.add_argument("--crop-samples", type=int, default=None, metavar="S",
                        help="--shared: points per crop pixel side the model's crop averages (1: "
                             "each pixel's centre; an odd S: the share of each pixel that is "
                             "solid, from S x S points, so 5 shows where an edge lies to 0.04 m; "
                             "default: as --start-from's, 1 from scratch)")
    parser.add_argument("--crop-shift", type=float, default=None, metavar="M",
                        help="--shared: metres the model's crop's centre lies ahead of the robot, so "
                             "it sees further ahead than behind (1.6: 5.6 m ahead, 2.4 m behind; "
                             "a --start-from model moves by whole 1.6 m cells; default: as "
                             "--start-from's, 0 from scratch)")
    parser.add_argument("--counterfactuals", type=float, default=0.0, metavar="P",
                        help="--shared: a share P of the DAgger states with an obstacle in the "
                             "crop is also learnt with one such obstacle taken out of the layout "
                             "and the expert's label there (default 0)")
    parser.add_argument("--counterfactual-pick", choices=("uniform", "largest"), default="uniform",
                        help="--shared: which obstacle such a state is learnt without: any one in the "
                             "crop (default), or the one whose removal moves the expert's path most")
    parser.add_argument("--average", nargs="+", default=None, metavar="PT",
                        help="--shared: instead of training, write the weight average of these shared "
                             "models (continued from one prior; 'shipped' names the package's); "
                             "with --crop-shift, each is first moved onto that crop")
    parser.add_argument("--start-from", default=None, metavar="PT",
                        help="--shared: continue from this shared model ('shipped': the package's "
                             "prior; more DAgger rounds on new layouts) instead of starting from "
                             "scratch")
    parser.set_defaults(func=handler)


def handler(args) -> int:
    """`inspectlang models`: train the shipped attribution network (with ``--shared``, the shared
    model's prior) and write it with its figures."""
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
    if args.shared:
        return _shared_prior(args, out)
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


def _shared_prior(args, out: Path) -> int:
    from inspectlang.control.shared import PRIOR_FILE, train_prior
    from inspectlang.control.train import TrainConfig
    from inspectlang.errors import UsageError

    if args.average:
        return _average(args.average, out / PRIOR_FILE, args.crop_shift)

    if min(args.layouts, args.dagger_episodes) < 1 or min(args.dagger_rounds, args.scatter) < 0:
        raise UsageError("--layouts and --dagger-episodes must be at least 1, --dagger-rounds and "
                         "--scatter 0 or more")
    config = TrainConfig(epochs=min(args.epochs, 12), generated=args.layouts, scatter=args.scatter,
                         layout_style=args.layout_style, dagger_chain=args.dagger_chain,
                         dagger_contacts=args.dagger_contacts, dagger_start_reach=args.dagger_start_reach,
                         dagger_standstill=args.dagger_standstill,
                         dagger_rounds=args.dagger_rounds, dagger_episodes=args.dagger_episodes,
                         dagger_epochs=4, seed=args.seed, prior=None, batch_size=128,
                         learning_rate=2e-3, clearance=args.clearance,
                         hypotheses=args.hypotheses, width=args.width, crop_samples=args.crop_samples,
                         crop_shift=args.crop_shift, counterfactuals=args.counterfactuals,
                         counterfactual_pick=args.counterfactual_pick,
                         keep_prior=0.0)  # a --start-from model is continued, not blended
    start = None
    if args.start_from:
        from inspectlang.control.shared import load_prior

        start = load_prior(args.start_from)
    # The starting model's provenance, read before training replaces its record.
    ancestry = None
    if start is not None:
        from inspectlang.control.shared import lineage

        ancestry = lineage([start])
    model, report = train_prior(config, progress=not args.quiet, start=start)
    model.training["command"] = (
        f"inspectlang models --shared --layouts {args.layouts} --dagger-rounds {args.dagger_rounds} "
        f"--dagger-episodes {args.dagger_episodes} --epochs {config.epochs} --seed {args.seed}"
        + (f" --scatter {args.scatter}" if args.scatter != 6 else "")
        + (f" --layout-style {args.layout_style}" if args.layout_style != "spread" else "")
        + (f" --dagger-chain {args.dagger_chain:g}" if args.dagger_chain else "")
        + (f" --dagger-contacts {args.dagger_contacts}" if args.dagger_contacts != 1 else "")
        + (f" --dagger-start-reach {args.dagger_start_reach:g}" if args.dagger_start_reach != 0.5 else "")
        + (f" --dagger-standstill {args.dagger_standstill}"
           if args.dagger_standstill != "goal" else "")
        + (f" --clearance {args.clearance:g}" if args.clearance else "")
        + (f" --hypotheses {args.hypotheses}" if args.hypotheses else "")
        + (f" --width {args.width}" if args.width != 1 else "")
        + (f" --crop-samples {args.crop_samples}" if args.crop_samples else "")
        + (f" --crop-shift {args.crop_shift:g}" if args.crop_shift is not None else "")
        + (f" --counterfactuals {args.counterfactuals:g}" if args.counterfactuals else "")
        + (" --counterfactual-pick largest" if args.counterfactual_pick == "largest" else "")
        + (f" --start-from {args.start_from}" if start is not None else ""))
    if ancestry is not None:
        model.training["parents"], model.training["lineage"] = ancestry
    path = out / PRIOR_FILE
    model.save(path)
    error = report.val_error_m or {}
    print(f"wrote {path} ({sum(report.pairs.values())} simulator pairs: {report.pairs}; "
          f"validation error at 5 s {error.get('50', float('nan')):.2f} m; DAgger "
          f"{report.dagger}; {report.seconds:.0f} s)")
    return 0


def _average(sources: list[str], path: Path, shift: float | None = None) -> int:
    """`models --shared --average A B ...`: the weight average of shared models, as the prior;
    with ``shift``, each moved onto a crop shifted that far ahead first (``with_crop_shift``)."""
    from inspectlang.control.shared import average_models, load_prior, with_crop_shift

    models = [load_prior(source) for source in sources]  # read all before writing over one
    if shift is not None:
        models = [with_crop_shift(m, shift) for m in models]
    model = average_models(models, sources)  # records each parent's provenance
    model.training["command"] = "inspectlang models --shared --average " + " ".join(sources) + \
        (f" --crop-shift {shift:g}" if shift is not None else "")
    model.save(path)
    print(f"wrote {path} (the weight average of {len(models)} models)")
    return 0
