"""`inspectlang tour`: the whole method end to end, with a report."""

from __future__ import annotations

# The stage names are listed here too so that `--help` needs no import of the pipeline.
STAGE_NAMES = ("demos", "infer", "induce", "check", "train", "run", "explain")


def register(sub) -> None:
    """Add `inspectlang tour` to the CLI's subcommands."""
    parser = sub.add_parser(
        "tour",
        help="run the whole method end to end on the built-in rigs and write a report",
        description="Record demonstrations, infer goals, induce the program, check programs, "
        "train behaviour models, run the paper's Listing 2 (timer_patrol.insp, written by hand "
        "from the induced program) on a held-out deck (ours vs the baseline) and explain one "
        "decision. Stages are cached by content: a second run takes seconds, and a changed input "
        "reruns only what depends on it.",
    )
    parser.add_argument("--out", default="tour-out", metavar="DIR",
                        help="folder for every stage's outputs, report.html and summary.json "
                        "(default: tour-out)")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes (what CI runs): fewer demonstrations, particles and epochs")
    parser.add_argument("--force", action="store_true", help="rerun every stage, ignoring the cache")
    parser.add_argument("--until", metavar="STAGE", choices=STAGE_NAMES,
                        help=f"stop after this stage ({', '.join(STAGE_NAMES)})")
    parser.set_defaults(func=_tour)


def _tour(args) -> int:
    from inspectlang.tour import TourConfig, tour

    config = TourConfig.quick() if args.quick else TourConfig()
    tour(args.out, config, force=args.force, until=args.until)
    return 0
