"""`inspectlang rigs`, `demo record|batch`, `render` and `teleop`: the simulated rig from the shell."""

from __future__ import annotations

import argparse
import math
import sys

from inspectlang.parallel import add_options
from inspectlang.progress import showing


def register(sub) -> None:
    """Add `rigs`, `demo`, `render` and `teleop` to the CLI's subcommands."""
    rigs = sub.add_parser("rigs", help="list the shipped rigs",
                          description="List the shipped rigs with their split (default, train, "
                                      "heldout), obstacle count and description.")
    rigs.add_argument("--split", choices=("default", "train", "heldout"), help="only this split")
    rigs.set_defaults(func=_rigs)

    demo = sub.add_parser("demo", help="record demonstrations with the scripted operator",
                          description="Record demonstrations (.npz) with the seeded scripted "
                                      "operator.")
    demo_sub = demo.add_subparsers(dest="demo_command", metavar="ACTION")
    demo.set_defaults(func=lambda args: _usage(demo))
    record = demo_sub.add_parser("record", help="record one demonstration",
                                 description="Drive a route on a rig and save the demonstration.")
    _route_options(record)
    record.add_argument("--rig", default="default", metavar="R",
                        help="shipped rig name or rig .toml (default: default)")
    record.add_argument("--seed", type=_whole(0), default=0, help="operator seed (default 0)")
    record.add_argument("-o", "--output", required=True, metavar="OUT.npz", help="where to save it")
    record.set_defaults(func=_record)

    batch = demo_sub.add_parser(
        "batch", help="record many demonstrations in parallel",
        description="Record COUNT demonstrations per rig (seeds SEED..SEED+COUNT-1) into DIR as "
                    "RIG-sSEED.npz, one process per core (or Ray tasks, --backend ray). Files that already hold a valid "
                    "demonstration are kept, so an interrupted batch resumes.")
    _route_options(batch)
    batch.add_argument("--rigs", required=True, metavar="A,B,...", help="comma-separated rigs")
    batch.add_argument("--count", type=_whole(1), default=1,
                       help="demonstrations per rig (default 1)")
    batch.add_argument("--seed", type=_whole(0), default=0, help="first seed (default 0)")
    batch.add_argument("--jobs", type=_whole(1), default=None,
                       help="processes, or Ray tasks at once (default: one per core; with "
                            "--backend ray, every CPU of the cluster)")
    add_options(batch, "--jobs")
    batch.add_argument("--overwrite", action="store_true", help="re-record existing files")
    batch.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    batch.set_defaults(func=_batch)

    render = sub.add_parser(
        "render", help="draw a rig or a demonstration (PNG, SVG or PDF, or a GIF animation)",
        description="Draw the deck, its obstacles, areas and waypoints; for a demonstration "
                    "(.npz) also the path coloured by time, or an animation with --gif.")
    render.add_argument("source", metavar="RIG_OR_DEMO", help="rig name, rig .toml or demo .npz")
    render.add_argument("-o", "--output", metavar="OUT.png",
                        help="picture to write: PNG, SVG or PDF, as its extension says")
    render.add_argument("--gif", metavar="OUT.gif", help="GIF animation (demonstrations only)")
    render.add_argument("--speed", type=_positive_float, default=10.0,
                        help="GIF playback as a multiple of real time (default 10)")
    render.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    render.set_defaults(func=_render)

    teleop = sub.add_parser(
        "teleop", help="drive the robot with the keyboard and record a demonstration",
        description="Open a window (needs the [viewer] extra: pygame) and drive with the arrow "
                    "keys; Esc, closing the window or Ctrl-C ends and saves the recording.")
    teleop.add_argument("--rig", default="default", metavar="R", help="rig (default: default)")
    teleop.add_argument("--seed", type=_whole(0), default=0, help="simulator seed (default 0)")
    teleop.add_argument("-o", "--output", required=True, metavar="OUT.npz", help="where to save it")
    teleop.set_defaults(func=_teleop)


def _route_options(parser) -> None:
    parser.add_argument("--route", default="1 2 3 4 1 4 3 2 1",
                        help='goals in order, areas or lane waypoints (default "1 2 3 4 1 4 3 2 1")')
    parser.add_argument("--keep-left", action="store_true",
                        help="drive each leg between neighbouring areas in the left lane")
    parser.add_argument("--time-limit", type=_positive_float, default=None, metavar="S",
                        help="give up after S simulated seconds (default 120 per goal)")
    parser.add_argument("--scatter", type=_whole(0), default=0, metavar="N",
                        help="blocked passages: drive a copy of the rig with N more obstacles "
                             "dropped on the route, a fresh layout for each seed (default 0)")
    parser.add_argument("--operator", choices=("scripted", "human"), default="scripted",
                        help="who drives: the scripted operator (default) or the human-like one "
                             "(varying speed, arcs, short stops in halls, 1-10 s inspections)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _whole(least: int):
    """An argparse type: a whole number >= ``least`` (argparse reports anything else)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < least:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, not {text!r}")
        return value
    return parse


def _positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, not {text!r}")
    return value


def _usage(parser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _rigs(args) -> int:
    from inspectlang.sim.rig import Rig, list_rigs
    from inspectlang.words import plural

    names = list_rigs(args.split)
    width = max((len(n) for n in names), default=4)
    for name in names:
        rig = Rig.load(name)
        print(f"{name:<{width}}  {rig.split:<8}  {plural(len(rig.obstacles), 'obstacle'):<12}  {rig.description}")
    return 0


def _require_suffix(path: str | None, suffix: str, example: str) -> None:
    """Refuse an output whose name hides its format (a .npz named .txt, a GIF named .png)."""
    if path is not None and not path.lower().endswith(suffix):
        from inspectlang.errors import UsageError

        raise UsageError(f"the output must be a {suffix} file", file=path,
                         hint=f"name it with {suffix}, e.g. {example}")


def _record(args) -> int:
    from inspectlang.sim.scatter import record_scattered
    from inspectlang.words import plural

    _require_suffix(args.output, ".npz", "-o OUT.npz")
    demo = record_scattered(args.rig, args.route, args.scatter, args.seed, keep_left=args.keep_left,
                            time_limit=args.time_limit, progress=showing(not args.no_progress),
                            interruptible=True, operator=args.operator)
    if demo.interrupted:  # complete or absent: the requested name never holds a part
        from inspectlang.sim.demo import partial_path

        saved = demo.save(partial_path(args.output))
        print(f"{args.output}: interrupted, not written; saved the first {demo.duration:.1f} s "
              f"as {saved} ({len(demo.truth.arrivals)}/{len(demo.truth.route)} goals reached). "
              "Record again for the whole route; library build refuses a partial recording "
              "unless given --allow-partial", file=sys.stderr)
        return 130
    demo.save(args.output)
    print(f"{args.output}: recorded {demo.duration:.1f} s on {demo.rig.name}, "
          f"{len(demo.truth.arrivals)}/{len(demo.truth.route)} goals reached, "
          f"{plural(demo.truth.collisions, 'collision')}", file=sys.stderr)
    return 0


def _batch(args) -> int:
    from inspectlang.parallel import check_backend
    from inspectlang.sim.batch import plan_batch, record_batch

    check_backend(args.backend, args.address)
    rigs = [r.strip() for r in args.rigs.split(",") if r.strip()]
    if not rigs:
        from inspectlang.errors import UsageError

        raise UsageError("--rigs names no rig", hint="e.g. --rigs default,west_barrels")
    jobs = plan_batch(rigs, args.route, args.count, args.output, seed=args.seed,
                      keep_left=args.keep_left, time_limit=args.time_limit, scatter=args.scatter,
                      operator=args.operator)
    try:
        paths = record_batch(jobs, workers=args.jobs, overwrite=args.overwrite,
                             progress=showing(not args.no_progress), backend=args.backend,
                             address=args.address)
    except KeyboardInterrupt:
        print(f"interrupted: finished demonstrations are in {args.output}; run the same "
              "command again to record the rest", file=sys.stderr)
        return 130
    print(f"{len(paths)} demonstrations in {args.output}", file=sys.stderr)
    return 0


def _render(args) -> int:
    from inspectlang.errors import UsageError

    if not args.output and not args.gif:
        raise UsageError("nothing to write", hint="give -o OUT.png and/or --gif OUT.gif")
    from inspectlang.plots import check_picture_name

    check_picture_name(args.output, "-o", "OUT")
    _require_suffix(args.gif, ".gif", "--gif OUT.gif")
    from inspectlang.plots import deck

    if args.source.endswith(".npz"):
        from inspectlang.sim.demo import Demonstration

        demo = Demonstration.load(args.source)
        if args.output:
            deck.demo_picture(demo, args.output)
        if args.gif:
            deck.demo_animation(demo, args.gif, speed=args.speed,
                                progress=showing(not args.no_progress))
    else:
        from inspectlang.sim.rig import Rig

        if args.gif:
            raise UsageError("--gif animates a demonstration (.npz), not a rig")
        deck.rig_picture(Rig.load(args.source), args.output)
    for out in (args.output, args.gif):
        if out:
            print(out, file=sys.stderr)
    return 0


def _teleop(args) -> int:
    from inspectlang.sim.teleop import teleop

    _require_suffix(args.output, ".npz", "-o OUT.npz")
    demo = teleop(args.rig, args.output, seed=args.seed)
    print(f"{args.output}: recorded {demo.duration:.1f} s, areas "
          f"{' '.join(demo.truth.route) or '(none)'}", file=sys.stderr)
    return 0
