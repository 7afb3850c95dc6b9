"""`inspectlang infer`, `attribution train`, `library build`: goals from demonstrations."""

from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    """Add `infer`, `attribution train` and `library build` to the subcommands."""
    infer = sub.add_parser(
        "infer", help="find the goals and goal sequence of demonstrations (no labels needed)",
        description="Sequential importance sampling with the attribution prior (docs/method.md): "
        "the visiting goals (inspection areas), the transit goals on the way and the order "
        "they were visited. Several demonstrations share one set of goal names.")
    _common(infer)
    infer.add_argument("-o", "--output", metavar="FILE", help="write goals.json here (default: print a summary)")
    infer.add_argument("--plot", metavar="PNG", help="write the paper-style figure here")
    infer.set_defaults(func=infer_handler)

    attribution = sub.add_parser("attribution", help="the attribution network behind the prior")
    attribution_sub = attribution.add_subparsers(dest="attribution_command", metavar="COMMAND")
    train = attribution_sub.add_parser(
        "train", help="train an attribution network on demonstrations",
        description="Train the CNN that predicts the next 5 positions (2 s apart) from the top "
        "view; its input gradients are the saliency of the prior.")
    train.add_argument("demos", nargs="+", metavar="DEMO", help="demonstration files or folders")
    train.add_argument("-o", "--output", required=True, metavar="NET", help="network file to write (.pt)")
    train.add_argument("--epochs", type=int, default=20, help="training epochs (default 20)")
    train.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    train.add_argument("--plot", metavar="PNG", help="write the training curve here")
    train.set_defaults(func=train_handler)
    attribution.set_defaults(func=lambda args: (attribution.print_help(sys.stderr), 2)[1])

    library = sub.add_parser("library", help="build a controller library from demonstrations")
    library_sub = library.add_subparsers(dest="library_command", metavar="COMMAND")
    build = library_sub.add_parser(
        "build", help="infer over demonstrations and write library.toml, demos/, segments.json",
        description="Write LIB/library.toml (goals, start, every transition seen with its mean "
        "duration), copy the demonstrations to LIB/demos/ and save their segment labels "
        "(LIB/segments.json) for training behaviour models.")
    _common(build)
    build.add_argument("-o", "--output", required=True, metavar="LIB", help="library folder to write")
    build.add_argument("--force", action="store_true",
                       help="replace a library already in LIB (its demos/, models/ and segments.json go)")
    build.set_defaults(func=library_handler)
    library.set_defaults(func=lambda args: (library.print_help(sys.stderr), 2)[1])


def _common(parser) -> None:
    parser.add_argument("demos", nargs="+", metavar="DEMO", help="demonstration files (.npz) or folders of them")
    parser.add_argument("--attribution", metavar="NET",
                        help="attribution network (default: the one shipped in stdlib/models)")
    parser.add_argument("--baseline", action="store_true",
                        help="Burke 2019: deck-wide saliency prior, no path likelihood, no visiting/transit split")
    parser.add_argument("--particles", type=int, default=None, metavar="N", help="SIS particles (default 2000)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    parser.add_argument("--allow-partial", action="store_true",
                        help="accept recordings interrupted part-way (refused by default)")


def _config(args):
    from dataclasses import replace

    from inspectlang.errors import UsageError
    from inspectlang.inference.build import InferenceConfig

    if args.seed < 0:
        raise UsageError(f"--seed must be a non-negative integer, not {args.seed}",
                         hint="e.g. --seed 0")
    config = InferenceConfig(seed=args.seed)
    if args.particles is not None:
        if args.particles < 2:
            raise UsageError("--particles must be at least 2")
        config = replace(config, sis=replace(config.sis, n_particles=args.particles))
    return config


def _check_plot(path) -> None:
    """The figure is PNG data, so its name must say .png (a .gif name would lie about it)."""
    from inspectlang.errors import UsageError

    if path is not None and Path(path).suffix.lower() != ".png":
        raise UsageError(f"--plot writes a PNG picture; its file name must end in .png, not {path!r}",
                         hint="e.g. --plot goals.png")


def _infer(args):
    import torch

    from inspectlang.inference.build import demo_files, infer, load_demos

    torch.set_num_threads(1)
    files = demo_files(args.demos)
    demos = load_demos(files, allow_partial=args.allow_partial)
    result = infer(demos, attribution=args.attribution, baseline=args.baseline, config=_config(args),
                   progress=not args.quiet, names=[f.stem for f in files])
    return files, demos, result


def infer_handler(args) -> int:
    """`inspectlang infer`: print the goals found (or write goals.json), draw them with --plot."""
    from inspectlang.artefacts.goals import write_goals
    from inspectlang.inference.build import trace_of

    _check_plot(args.plot)
    files, demos, result = _infer(args)
    if args.output:
        write_goals(args.output, result)
        print(f"wrote {args.output}", file=sys.stderr)
    if args.plot:
        from inspectlang.plots.inference import goals_figure

        traces = [trace_of(d, f.stem) for d, f in zip(demos, files)]
        goals_figure(result, traces, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    if not args.output:
        print(summary(result))
    return 0


def summary(result) -> str:
    """Goals and sequences, as a person reads them."""
    lines = [f"{'goal':>6}  {'x':>6}  {'y':>6}  {'kind':<8}  support"]
    from inspectlang.words import natural_key

    for g in sorted(result.goals.values(), key=lambda g: (g.kind != "visiting", natural_key(g.name))):
        lines.append(f"{g.name:>6}  {g.x:6.2f}  {g.y:6.2f}  {g.kind:<8}  {g.support}")
    for d in result.demos:
        lines.append(f"{d.name}: {' '.join(d.sequence) or '(no visiting goal found)'}")
    return "\n".join(lines)


def train_handler(args) -> int:
    """`inspectlang attribution train`: train the attribution network and save it."""
    import torch

    from inspectlang.errors import UsageError
    from inspectlang.inference import attribution
    from inspectlang.inference.build import load_demos

    if args.epochs < 1:
        raise UsageError("--epochs must be at least 1")
    _check_plot(args.plot)
    torch.set_num_threads(1)
    demos = load_demos(args.demos)
    net, report = attribution.train(demos, attribution.NetSpec(),
                                    attribution.TrainConfig(epochs=args.epochs, seed=args.seed,
                                                            progress=not args.quiet))
    net.save(args.output)
    if args.plot:
        from inspectlang.plots.inference import training_figure

        training_figure(report, args.plot)
    print(f"wrote {args.output} ({report.pairs} pairs, {len(report.train_rmse)} epochs, "
          f"validation RMS {report.val_rmse[-1]:.2f} m)", file=sys.stderr)
    return 0


def library_handler(args) -> int:
    """`inspectlang library build`: infer, then write the library folder."""
    import torch

    from inspectlang.cli._output import output_folder
    from inspectlang.inference.build import build_library, demo_files, refuse_existing_library

    config = _config(args)
    refuse_existing_library(args.output, args.force)
    files = demo_files(args.demos)
    output_folder(args.output, "-o/--output")
    torch.set_num_threads(1)
    library = build_library(files, Path(args.output), attribution=args.attribution,
                            baseline=args.baseline, config=config, progress=not args.quiet,
                            allow_partial=args.allow_partial)
    print(f"wrote {Path(args.output) / 'library.toml'}: {len(library.goals)} goals, "
          f"{len(library.controllers)} transitions", file=sys.stderr)
    return 0
