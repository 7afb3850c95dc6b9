"""`inspectlang evaluate control`: MPC vs the proportional baseline over rigs, programs and seeds."""

from __future__ import annotations

from inspectlang.cli.control import CONTROLLER_CHOICES, CONTROLLER_HELP
from inspectlang.parallel import add_chunk_option, add_options


def register(experiments) -> None:
    """Add `inspectlang evaluate control` to the experiments."""
    parser = experiments.add_parser(
        "control", help="MPC vs the proportional baseline on training and held-out layouts",
        description="Run each program on each rig with both controllers for the same seeds, in "
                    "one run, and report completion, collisions, time and path deviation from "
                    "the demonstrations as a markdown table and a figure.")
    parser.add_argument("--library", required=True, metavar="LIB", help="trained library folder")
    parser.add_argument("--rigs", nargs="+", metavar="R",
                        help="rig names or files (default: every shipped train and held-out rig)")
    parser.add_argument("--programs", nargs="+", required=True, metavar="FILE", help=".insp programs")
    parser.add_argument("--seeds", type=int, default=5, metavar="N", help="seeds 0..N-1 (default 5)")
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLER_CHOICES + ("operator",),
                        default=["mpc", "mpc-raw", "proportional"],
                        help=CONTROLLER_HELP + "; operator: the scripted operator itself driving the "
                             "goals of the program's dry run on the same layout, without its "
                             "inspection stops (the reference for time and path; not a controller) "
                             "(default: mpc mpc-raw proportional)")
    parser.add_argument("--noise", type=float, default=0.1,
                        help="relative wheel-speed noise, so that seeds differ (default 0.1)")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes, or Ray tasks at once (default: CPU count; with --backend "
                             "ray, every CPU of the cluster)")
    add_options(parser)
    add_chunk_option(parser, "runs")
    parser.add_argument("--no-resume", action="store_true",
                        help="run every job again (default: keep the runs an interrupted "
                             "evaluation with the same settings left in runs.jsonl)")
    parser.add_argument("--out", default="eval-control", metavar="DIR",
                        help="folder for control.md, control.png, runs.jsonl (default eval-control)")
    parser.add_argument("--fixed-start", action="store_true",
                        help="start every run at the rig's start pose (default: a pose drawn from "
                             "the seed, up to 0.5 m away, any heading)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(func=_evaluate)


def _evaluate(args) -> int:
    import sys
    from pathlib import Path

    from inspectlang.errors import UsageError
    from inspectlang.evaluate.control import check_programs, evaluate, markdown
    from inspectlang.fileio import write_atomic
    from inspectlang.library import Library
    from inspectlang.parallel import check_backend, parse_chunk
    from inspectlang.plots.control import plot_evaluation
    from inspectlang.sim.rig import list_rigs
    from inspectlang.words import plural

    if args.seeds < 1:
        raise UsageError("--seeds must be at least 1")
    if not 0 <= args.noise < 1:
        raise UsageError("--noise must be in [0, 1)")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, not {args.workers}",
                         hint="leave it out to use one process per CPU")
    check_backend(args.backend, args.address)
    chunk = parse_chunk(args.chunk)
    out = Path(args.out)
    _check_out_folder(out)
    Library.load(args.library)  # a bad library is reported before any process starts
    for program in args.programs:
        if not Path(program).is_file():
            raise UsageError(f"program {program} does not exist")
    check_programs(args.library, args.programs)
    rigs = args.rigs or list_rigs("train") + list_rigs("heldout")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(f"--out {out}: cannot create the folder: {err.strerror}",
                         hint="pass --out a folder you can write to") from None
    result = evaluate(args.library, rigs, args.programs, args.seeds, tuple(args.controllers),
                      workers=args.workers, runs_file=out / "runs.jsonl",
                      progress=not args.no_progress, noise=args.noise,
                      jitter=not args.fixed_start, backend=args.backend, address=args.address,
                      resume=not args.no_resume, chunk=chunk)
    if result.resumed:
        print(f"kept {plural(result.resumed, 'run')} of an earlier evaluation with the same "
              f"settings ({out / 'runs.jsonl'}); ran the rest", file=sys.stderr)
    table = markdown(result)
    write_atomic(out / "control.md", table)
    if result.records:
        plot_evaluation(result, out / "control.png")
    print(table)
    return 130 if result.interrupted else 0


def _check_out_folder(out) -> None:
    """--out must be a folder or a new name, checked before any run so no work is thrown away."""
    from inspectlang.errors import UsageError

    blocked = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise UsageError(f"--out {out}: {blocked} exists and is not a folder",
                         hint="pass --out a new or existing folder (e.g. --out eval-control)")
