"""`inspectlang evaluate inference`: ours vs the Burke 2019 baseline against ground truth."""

from __future__ import annotations

from inspectlang.parallel import add_options


def register(experiments) -> None:
    """Add `evaluate inference` to the `evaluate` subcommands."""
    parser = experiments.add_parser(
        "inference", help="goal inference, ours vs the Burke 2019 baseline, on recorded ground truth",
        description="Record one demonstration per rig, seed and operator (a seeded random route, "
        "optionally biased to diagonal legs, on the rig or a scattered copy of it), "
        "infer its goals with both methods in the same run, and report exact-match rate and "
        "mean edit distance against the route, visiting-goal position error, the share of "
        "inferred goals inside walls or obstacles and the time per demonstration.")
    parser.add_argument("--rigs", nargs="+", metavar="R",
                        help="rig names or files (default: the training layouts, default + train)")
    parser.add_argument("--seeds", type=int, default=10, metavar="N", help="seeds 0..N-1 per rig (default 10)")
    parser.add_argument("--particles", type=int, default=2000, metavar="N", help="SIS particles (default 2000)")
    parser.add_argument("--route-length", type=int, default=5, metavar="L", help="goals per route (default 5)")
    parser.add_argument("--route", metavar="GOALS",
                        help='drive this route in every job instead of random ones, e.g. "1 2 3 4 1"')
    parser.add_argument("--diagonal", type=float, default=0.0, metavar="P",
                        help="least share of legs that join opposite corners, 0..1 (default 0: all legs random)")
    parser.add_argument("--keep-left", action="store_true",
                        help="the operator drives each leg between neighbouring areas through its left lane")
    parser.add_argument("--scatter", type=int, default=0, metavar="N",
                        help="drop N obstacles on each route: a generated layout per seed (default 0)")
    parser.add_argument("--operator", choices=("scripted", "human", "both"), default="scripted",
                        help="who drives: the scripted operator (default), the human-like one, or both "
                             "(a row each)")
    parser.add_argument("--hesitation-clear", type=float, default=None, metavar="M",
                        help="the scripted operator never hesitates within M metres of an area's rim, as "
                             "the human-like one keeps its short stops out of them (default: it may "
                             "hesitate anywhere)")
    parser.add_argument("--peak-goal", choices=("mean", "map"), default="mean",
                        help="goal read at each N_eff peak: posterior mean (default) or the paper's MAP particle")
    parser.add_argument("--ablate-standing", action="store_true",
                        help="also score ours without the standing test (a visiting goal counts "
                             "whether or not the robot stopped there)")
    parser.add_argument("--attribution", metavar="NET", help="attribution network (default: the shipped one)")
    parser.add_argument("--out", default="eval-inference", metavar="DIR",
                        help="folder for inference.md, inference.png, scores.json and the "
                             "finished jobs as they come, scores.jsonl (default eval-inference)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes, or Ray tasks at once (default: one demonstration "
                             "after another here; with --backend ray, every CPU of the cluster)")
    add_options(parser)
    parser.add_argument("--no-resume", action="store_true",
                        help="run every demonstration again (default: keep the ones an "
                             "interrupted evaluation with the same settings left in scores.jsonl)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(func=_evaluate)


def _evaluate(args) -> int:
    import torch

    from inspectlang.cli._output import output_folder
    from inspectlang.evaluate.inference import sweep
    from inspectlang.parallel import check_backend

    _check_flags(args)
    check_backend(args.backend, args.address)
    out = output_folder(args.out, "--out")  # before the long run, not after it
    torch.set_num_threads(1)
    result = sweep(_rigs(args), args.seeds, attribution=args.attribution,
                   n_particles=args.particles, peak_goal=args.peak_goal,
                   progress=not args.no_progress, routes=_routes(args),
                   methods=("ours", "ours-no-standing", "baseline") if args.ablate_standing
                   else ("ours", "baseline"), workers=args.workers, backend=args.backend,
                   address=args.address, scores_file=out / "scores.jsonl",
                   resume=not args.no_resume)
    return _report(result, out)


def _check_flags(args) -> None:
    """Numbers out of range are a usage error before any work."""
    from inspectlang.errors import UsageError

    if args.seeds < 1 or args.particles < 2 or args.route_length < 1:
        raise UsageError("--seeds and --route-length must be at least 1, --particles at least 2")
    if not 0.0 <= args.diagonal <= 1.0 or args.scatter < 0:
        raise UsageError(f"--diagonal must lie in [0, 1] and --scatter be at least 0 "
                         f"(got {args.diagonal:g} and {args.scatter})")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, not {args.workers}")
    if args.hesitation_clear is not None and args.hesitation_clear < 0:
        raise UsageError(f"--hesitation-clear must be 0 or more metres, not {args.hesitation_clear:g}")


def _rigs(args) -> list[str]:
    from inspectlang.sim.rig import training_rigs

    return args.rigs or training_rigs()


def _routes(args):
    """The route settings the flags ask for."""
    from inspectlang.evaluate.inference import RouteSettings
    from inspectlang.sim.operator import parse_route

    operators = ("scripted", "human") if args.operator == "both" else (args.operator,)
    fixed = tuple(parse_route(args.route)) if args.route else None
    return RouteSettings(args.route_length, args.diagonal, args.keep_left, args.scatter, operators,
                         fixed, args.hesitation_clear)


def _report(result, out) -> int:
    """Write inference.md, scores.json and inference.png from every score; 130 if interrupted."""
    import json
    import sys

    from inspectlang.evaluate.inference import as_records, markdown, summary
    from inspectlang.fileio import write_atomic
    from inspectlang.plots.inference import evaluation_figure
    from inspectlang.words import plural

    jsonl = out / "scores.jsonl"
    if result.resumed:
        print(f"kept {plural(result.resumed, 'demonstration')} of an earlier evaluation with the "
              f"same settings ({jsonl}); ran the rest", file=sys.stderr)
    if result.interrupted:
        print(f"interrupted: {result.resumed + result.ran} of {result.jobs} demonstrations are "
              f"done and kept in {jsonl}; run the same command again to run the rest",
              file=sys.stderr)
    if not result.scores:
        return 130
    scores = list(result.scores)
    table = markdown(scores)
    write_atomic(out / "inference.md", table)
    write_atomic(out / "scores.json", json.dumps(as_records(scores), indent=1) + "\n")
    evaluation_figure(summary(scores), out / "inference.png")
    print(table)
    print(f"wrote {out / 'inference.md'}, {out / 'inference.png'}, {out / 'scores.json'}")
    return 130 if result.interrupted else 0
