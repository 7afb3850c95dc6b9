"""`inspectlang evaluate explain`: is the obstacle in the robot's way flagged, and nothing unseen."""

from __future__ import annotations

from inspectlang.parallel import add_chunk_option, add_options


def register(experiments) -> None:
    """Add `inspectlang evaluate explain` to the experiments."""
    parser = experiments.add_parser(
        "explain", help="salient-object explanations against the simulator's truth",
        description="Explain sampled frames of demonstrations with the library's behaviour "
                    "models. Reports the share of frames with an obstacle within 3 m ahead in "
                    "the robot's path where that obstacle is flagged salient (target >= 90%), "
                    "and the share of frames flagging an object the on-board camera cannot see "
                    "(must be 0). Writes explain.md and frames.jsonl to DIR.")
    parser.add_argument("--library", required=True, metavar="LIB", help="trained library folder")
    parser.add_argument("--demos", nargs="+", metavar="DEMO",
                        help="demonstrations (default: the library's own, from segments.json)")
    parser.add_argument("--step", type=int, default=10, metavar="N",
                        help="explain every Nth step (default 10)")
    parser.add_argument("--threshold", type=float, default=0.8, help="salient heat (default 0.8)")
    parser.add_argument("--saliency", choices=("objects", "pixels"), default="objects",
                        help="what makes an object salient, as in `inspectlang explain` (default "
                             "objects: taking it out of the scene moves the prediction most)")
    parser.add_argument("--ahead-only", action="store_true",
                        help="explain only frames with an obstacle ahead (the detection figure, "
                             "much faster; the unseen share then covers those frames only)")
    parser.add_argument("--oracle", action="store_true",
                        help="also explain each frame of a scripted recording by the operator "
                             "itself: its own future with each obstacle removed in turn, by the "
                             "same rule (the ground truth, and the ceiling of the detection rate)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes, or Ray tasks at once (default: explain here, one "
                             "frame after another; with --backend ray, every CPU of the cluster)")
    add_options(parser)
    add_chunk_option(parser, "frames", default="auto")
    parser.add_argument("--no-resume", action="store_true",
                        help="explain every frame again (default: keep the frames an interrupted "
                             "evaluation with the same settings left in frames.jsonl)")
    parser.add_argument("--out", default="eval-explain", metavar="DIR",
                        help="folder for explain.md and frames.jsonl (default eval-explain)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(func=_evaluate)


def _evaluate(args) -> int:
    from inspectlang.cli._output import output_folder
    from inspectlang.errors import UsageError
    from inspectlang.evaluate.explain import evaluate, markdown
    from inspectlang.fileio import write_atomic
    from inspectlang.parallel import check_backend, parse_chunk

    if args.step < 1:
        raise UsageError("--step must be at least 1")
    if not 0.0 <= args.threshold <= 1.0:
        raise UsageError("--threshold must lie in [0, 1]")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, not {args.workers}")
    check_backend(args.backend, args.address)
    chunk = parse_chunk(args.chunk)
    out = output_folder(args.out, "--out")
    result = evaluate(args.library, args.demos, step=args.step, threshold=args.threshold,
                      saliency=args.saliency,
                      ahead_only=args.ahead_only, oracle=args.oracle, frames_file=out / "frames.jsonl",
                      progress=not args.no_progress, workers=args.workers, backend=args.backend,
                      address=args.address, resume=not args.no_resume, chunk=chunk)
    table = markdown(result)
    write_atomic(out / "explain.md", table)
    print(table, end="")
    return 130 if result.interrupted else 0
