"""`inspectlang train` (behaviour models for a library) and `inspectlang run` (a program on the rig)."""

from __future__ import annotations

import sys

from inspectlang.parallel import add_options

# Mirrors inspectlang.interpreter.CONTROLLER_KINDS (not imported: the CLI starts without numpy).
CONTROLLER_CHOICES = ("mpc", "mpc-raw", "mpc-strict", "mpc-goal", "mpc-probe", "mpc-veto",
                      "pursuit-raw", "proportional", "proportional-clear", "proportional-mppi")
CONTROLLER_HELP = ("mpc: receding-horizon control (MPPI) tracking the behaviour models' predicted "
                   "path, with the crop's obstacles in its cost (default); mpc-raw: the same "
                   "planner following the models alone, no obstacle term; where they predict "
                   "standing still it asks them which way they would go had the robot faced "
                   "elsewhere, and goes that way (standing still where no way is found; "
                   "mpc-probe is another name for it); mpc-strict: the models alone standing "
                   "still there; mpc-goal: the models alone driving at the goal there (mpc-raw "
                   "until the twenty-fifth session); mpc-veto: "
                   "pure pursuit "
                   "of the models with the aim vetoed by the crop (the earlier mpc); pursuit-raw: "
                   "pure pursuit of the models alone; proportional: the baseline, straight at "
                   "the goal; proportional-clear: the baseline with the veto; proportional-mppi: "
                   "the planner straight at the goal with the obstacle term")


# Mirror inspectlang.control.train.LAYOUT_STYLES and DAGGER_STANDSTILLS (not imported, for the
# same reason).
LAYOUT_STYLES = ("spread", "near", "tight")
DAGGER_STANDSTILLS = ("goal", "probe", "stand")


def add_layout_style(parser, scope: str) -> None:
    """``--layout-style``, as `train` and `models --shared` take it (``scope`` begins the help)."""
    parser.add_argument("--layout-style", choices=LAYOUT_STYLES, default="spread",
                        help=f"{scope}: where the scattered obstacles go: at least 2.5 m apart and "
                             "1.2 m clear of the areas (spread, default), 2.5 m and 0.4 m (near: "
                             "obstacles beside the areas), or 1.7 m and 0.4 m (tight: clutter "
                             "with one way through, and beside the areas)")


def add_dagger_contacts(parser, scope: str) -> None:
    """``--dagger-contacts``, as `train` and `models --shared` take it."""
    parser.add_argument("--dagger-contacts", type=int, default=1, metavar="N",
                        help=f"{scope}: contacts that end a DAgger episode; more than 1 labels the "
                             "states after touching something too, where runs get stuck (default 1)")


def add_dagger_standstill(parser, scope: str) -> None:
    """``--dagger-standstill``, as `train` and `models --shared` take it."""
    parser.add_argument("--dagger-standstill", choices=DAGGER_STANDSTILLS, default="goal",
                        help=f"{scope}: what the model does in a DAgger episode where it predicts "
                             "standing still away from the goal: drive at the goal (goal, as "
                             "mpc-goal does; default), ask the model the way out (probe, as "
                             "mpc-raw does) or stand (stand)")


def register(sub) -> None:
    """Add `train` and `run` to the command line's subcommands."""
    train = sub.add_parser(
        "train", help="learn the behaviour models of a library",
        description="Train the library's behaviour models (docs/control.md) from its "
                    "demonstrations and segments.json. By default one robot-centred network, "
                    "conditioned on the goal, serves every transition (LIB/models/shared.pt); "
                    "besides the user's demonstrations it learns from simulator-generated data: "
                    "the scripted operator on copies of the demonstrations' own layouts with "
                    "obstacles scattered on the route (--generated, --scatter), and DAgger "
                    "rounds in which the model drives and the scripted operator labels the "
                    "states it reaches (--dagger-rounds). --generated 0 --dagger-rounds 0 "
                    "--prior none trains on the demonstrations alone; the model's JSON lists the "
                    "pairs from each source. --model transition trains the paper's one network per "
                    "transition a->b instead (LIB/models/a-b.pt): independent trainings, which "
                    "--workers N runs side by side in worker processes, or --backend ray as Ray "
                    "tasks (the same weights, bit for bit, whatever the backend and worker "
                    "count). The shared model is one training and always runs in this process. "
                    "Interrupted runs keep every finished model or stage.")
    train.add_argument("library", metavar="LIB", help="library folder (holding library.toml)")
    train.add_argument("--model", choices=("shared", "transition"), default="shared",
                       help="shared: one robot-centred goal-conditioned network for all "
                            "transitions (default); transition: the paper's network per transition")
    train.add_argument("--generated", type=int, default=16, metavar="N",
                       help="shared model: layouts generated from the demonstrations' own, with "
                            "the scripted operator driving them (simulator data; default 16)")
    train.add_argument("--scatter", type=int, default=6, metavar="K",
                       help="shared model: obstacles scattered on the route of each generated "
                            "layout (default 6)")
    add_layout_style(train, "shared model")
    train.add_argument("--dagger-rounds", type=int, default=2, metavar="R",
                       help="shared model: rounds of DAgger on the generated layouts (default 2)")
    train.add_argument("--dagger-episodes", type=int, default=40, metavar="E",
                       help="shared model: transitions the model drives per DAgger round (default 40)")
    add_dagger_contacts(train, "shared model")
    add_dagger_standstill(train, "shared model")
    train.add_argument("--dagger-epochs", type=int, default=6, metavar="N",
                       help="shared model: epochs after each DAgger round (default 6)")
    train.add_argument("--epochs", type=int, default=None,
                       help="epochs of the first fit (shared, default 12) or most epochs per "
                            "model (transition, default 40)")
    train.add_argument("--patience", type=int, default=6,
                       help="stop after this many epochs without a better validation loss (default 6)")
    train.add_argument("--batch-size", type=int, default=None,
                       help="default 128 (shared) or 64 (transition)")
    train.add_argument("--learning-rate", type=float, default=None,
                       help="Adam's (default 0.0002 for shared fine-tuned from a prior, 0.002 "
                            "for shared from scratch, 0.001 for transition)")
    train.add_argument("--prior", default="shipped", metavar="P",
                       help="shared model: start from the shipped pretrained prior (default "
                            "'shipped': stdlib/models/shared-prior.pt, pretrained by `inspectlang "
                            "models --shared` on layouts generated from the training rigs, "
                            "simulator data), a shared model file, or 'none' (from scratch)")
    train.add_argument("--keep-prior", type=float, default=None, metavar="K",
                       help="shared model: share of the prior's weights in the model written, "
                            "the rest the fine-tuned ones (WiSE-FT; default 0.75: fine-tuned "
                            "alone, the models completed fewer runs on held-out decks; 0: the "
                            "fine-tuned weights alone). Nothing with --prior none")
    train.add_argument("--width", type=int, default=1,
                       help="multiply the network's filters and dense units (1 = the paper's "
                            "shape); the shared model's filters only, and a narrower prior is "
                            "widened to it, computing the same function at first")
    train.add_argument("--seed", type=int, default=0, help="default 0")
    train.add_argument("--max-pairs", type=int, default=None,
                       help="use at most this many pairs per transition (evenly thinned)")
    train.add_argument("--obstacle-weight", type=float, default=1.0, metavar="W",
                       help="loss weight of steps that pass close to an obstacle, where it and not "
                            "the walls decides the motion (default 1: unweighted)")
    train.add_argument("--obstacle-reach", type=float, default=1.5, metavar="M",
                       help="how close counts for --obstacle-weight, in m (default 1.5)")
    train.add_argument("--clearance", type=float, default=None, metavar="W",
                       help="shared model: weight of the loss term that keeps predicted paths "
                            "the operator's 0.8 m from what is solid in the crop (default 5; 0: "
                            "the squared error alone)")
    train.add_argument("--hypotheses", type=int, default=None, metavar="K",
                       help="shared model: paths it predicts, each with its probability; the "
                            "robot follows the most probable (default: as many as the prior's; "
                            "1 with --prior none; a one-path prior is widened)")
    train.add_argument("--wall-cutout", type=float, default=0.0, metavar="P",
                       help="share of training crops given 1 m notches of floor in a wall "
                            "(augmentation; default 0)")
    train.add_argument("--cutout-count", type=int, default=1, metavar="K",
                       help="notches per crop --wall-cutout picks (default 1)")
    train.add_argument("--erase-passed", type=float, default=0.0, metavar="P",
                       help="share of training crops with the obstacles the robot has passed "
                            "painted over (augmentation; default 0)")
    train.add_argument("--position-noise", type=float, default=0.0, metavar="M",
                       help="std in m of noise on the position the network reads while training "
                            "(augmentation; default 0)")
    train.add_argument("--counterfactuals", type=float, default=0.0, metavar="P",
                       help="share of steps with an obstacle in view also learnt with one such "
                            "obstacle removed: for --model transition, the target moved by the "
                            "scripted operator's own change (its recordings only); for the shared "
                            "model, the DAgger states, labelled by the expert on the layout "
                            "without it (default 0)")
    train.add_argument("--transition", action="append", metavar="A-B",
                       help="train only this transition (repeatable)")
    train.add_argument("--force", action="store_true", help="retrain models that are up to date")
    train.add_argument("--workers", type=int, default=None, metavar="N",
                       help="--model transition: worker processes, or Ray tasks at once, each "
                            "training one transition (default: one after another here; with "
                            "--backend ray, every CPU of the cluster). Not for the shared model, "
                            "which is one training")
    add_options(train)
    train.add_argument("--no-progress", action="store_true", help="hide progress bars")
    train.set_defaults(func=_train)

    run = sub.add_parser(
        "run", help="run a checked program on the simulated rig",
        description="Play a .insp program on the simulated robot with the library's controllers: "
                    "behaviour models (mpc) or the proportional baseline. Exits 1 on a runtime "
                    "fault (time limit, stuck, collisions), 130 on Ctrl-C; the trace is written "
                    "either way.")
    run.add_argument("file", metavar="FILE", help="the .insp program")
    run.add_argument("--library", required=True, metavar="LIB", help="library folder or library.toml")
    run.add_argument("--rig", required=True, metavar="R", help="shipped rig name or rig .toml")
    run.add_argument("--seed", type=int, default=0, help="simulator seed (default 0)")
    run.add_argument("--controller", choices=CONTROLLER_CHOICES, default="mpc",
                     help=CONTROLLER_HELP)
    run.add_argument("--noise", type=float, default=0.0,
                     help="relative wheel-speed noise drawn from the seed (default 0)")
    run.add_argument("--trace", metavar="OUT.jsonl", help="write events (JSON Lines) and OUT.npz poses")
    run.add_argument("--plot", metavar="OUT.png", help="draw the deck with the run's path")
    run.add_argument("--gif", metavar="OUT.gif", help="animate the run")
    run.add_argument("--unchecked", action="store_true", help="run even if the checker rejects it")
    run.add_argument("--collision-budget", type=int, default=None, metavar="N",
                     help="contacts allowed before the run stops (default 5)")
    run.add_argument("--limit-factor", type=float, default=None, metavar="F",
                     help="controller time limit as a multiple of its demonstrated duration (default 3)")
    run.add_argument("--no-explain-fault", action="store_true",
                     help="on a fault (stuck, collisions, time limit), skip re-simulating the stage "
                          "without each nearby obstacle to say which one caused it")
    run.add_argument("--no-stages", action="store_true", help="do not print stages as they start")
    run.set_defaults(func=_run)


def _train(args) -> int:
    from inspectlang.control.sizes import SHARED_BATCH, SHARED_EPOCHS
    from inspectlang.control.train import TrainConfig, check_seam, train_library
    from inspectlang.errors import UsageError
    from inspectlang.progress import showing

    _check_train_flags(args)
    check_seam(args.model, args.workers, args.backend, args.address)
    transitions = [_transition(t) for t in args.transition] if args.transition else None
    shared = args.model == "shared"
    config = TrainConfig(epochs=_default(args.epochs, SHARED_EPOCHS if shared else 40),
                         batch_size=_default(args.batch_size, SHARED_BATCH if shared else 64),
                         learning_rate=_default(args.learning_rate, _rate(shared, args.prior)),
                         patience=args.patience, prior=None if args.prior == "none" else args.prior,
                         width=args.width, seed=args.seed, max_pairs=args.max_pairs,
                         obstacle_weight=args.obstacle_weight, obstacle_reach=args.obstacle_reach,
                         wall_cutout=args.wall_cutout, cutout_count=args.cutout_count,
                         position_noise=args.position_noise, erase_passed=args.erase_passed,
                         counterfactuals=args.counterfactuals, model=args.model,
                         generated=args.generated, scatter=args.scatter,
                         layout_style=args.layout_style, dagger_contacts=args.dagger_contacts,
                         dagger_standstill=args.dagger_standstill,
                         dagger_rounds=args.dagger_rounds, dagger_episodes=args.dagger_episodes,
                         dagger_epochs=args.dagger_epochs,
                         clearance=_default(args.clearance, TrainConfig.clearance),
                         keep_prior=_default(args.keep_prior, TrainConfig.keep_prior),
                         hypotheses=args.hypotheses)
    try:
        report = train_library(args.library, config, transitions=transitions, force=args.force,
                               progress=showing(not args.no_progress), workers=args.workers,
                               backend=args.backend, address=args.address)
    except KeyboardInterrupt:
        print("training interrupted: every finished model is saved and in library.toml (the shared "
              "model as of its last finished stage); run the same command again to finish: a "
              "per-transition model resumes from its checkpoint, the shared one trains again",
              file=sys.stderr)
        return 130
    if report.shared is not None:
        print(shared_report_line(report.shared, len(report.transitions)))
        return 0
    for item in report.transitions:
        print(report_line(item))
    return 0


def _rate(shared: bool, prior: str) -> float:
    """The default learning rate. Fine-tuning the shared prior takes steps ten times smaller than
    training from scratch: at 0.002 a few epochs on the user's demonstrations undid part of what
    the prior knows about obstacles (held-out transitions driven by the model alone: 53 of 64
    arrived, against 58 at 0.0002 and 61 for the prior untouched; docs/benchmarks.md)."""
    from inspectlang.control.train import FINE_TUNE_RATE

    if not shared:
        return 1e-3
    return 2e-3 if prior == "none" else FINE_TUNE_RATE


def _default(value, fallback):
    return fallback if value is None else value


def shared_report_line(shared, served: int) -> str:
    """One line for the shared model: its pairs by source (simulator data said as such)."""
    from inspectlang.words import plural

    sources = ", ".join(f"{count} {name}" for name, count in shared.pairs.items() if count)
    error = shared.val_error_m or {}
    held = f", validation error {error['50']:.2f} m at 5 s" if "50" in error else ""
    simulated = shared.pairs.get("generated", 0) + shared.pairs.get("dagger", 0)
    if simulated:
        note = " (generated and dagger pairs are simulator data, not your demonstrations)"
        note += f", started from {shared.prior}" if shared.prior else ""
    elif shared.prior:
        note = f" (yours; the prior it started from, {shared.prior}, is simulator data)"
    else:
        note = " (your demonstrations only)"
    if shared.kept_prior:  # 0 without a prior
        note += f", {shared.kept_prior:.0%} of the weights written the prior's"
    return (f"shared model: {sum(shared.pairs.values())} pairs: {sources}{note}{held}, "
            f"{shared.seconds:.1f} s -> {shared.model}, serving {plural(served, 'transition')}")


def report_line(item) -> str:
    """One transition's outcome; "100 of 367 pairs" when --max-pairs thinned the data."""
    name = "->".join(item.transition)
    if item.skipped:
        return f"{name}: {item.skipped}" + (f" ({item.model})" if item.model else "")
    pairs = f"{item.pairs} of {item.available}" if item.available else f"{item.pairs}"
    return (f"{name}: {pairs} pairs, {item.epochs} epochs, validation loss "
            f"{item.val_loss:.4f}, {item.seconds:.1f} s -> {item.model}")


def _check_train_flags(args) -> None:
    """Reject out-of-range numbers before any work, naming the flag and its allowed range
    (the ranges are TrainConfig's: ``control.train.check_settings``)."""
    from inspectlang.control.train import check_settings

    check_settings(vars(args), name=_flag, example=_flag_example)


def _flag(field: str) -> str:
    """The command-line flag of a config field: ``batch_size`` -> ``--batch-size``."""
    return "--" + field.replace("_", "-")


def _flag_example(field: str, value: str) -> str:
    return f"{_flag(field)} {value}"


def _transition(text: str) -> tuple[str, str]:
    from inspectlang.errors import UsageError

    parts = text.split("-")
    if len(parts) != 2 or not all(parts):
        raise UsageError(f"--transition {text!r} is not of the form A-B", hint="e.g. --transition 1-2")
    return parts[0], parts[1]


def _run(args) -> int:
    import dataclasses

    from inspectlang.interpreter import Limits, run
    from inspectlang.language.parser import parse

    _check_run_flags(args)
    program = parse(_read(args.file), filename=args.file)
    limits = Limits()
    if args.collision_budget is not None:
        limits = dataclasses.replace(limits, collision_budget=args.collision_budget)
    if args.limit_factor is not None:
        limits = dataclasses.replace(limits, limit_factor=args.limit_factor)
    result = run(program, args.library, args.rig, controller=args.controller, seed=args.seed,
                 unchecked=args.unchecked, trace=args.trace, limits=limits,
                 actuation_noise=args.noise, explain_fault=not args.no_explain_fault,
                 on_event=None if args.no_stages or args.quiet else _print_stage)
    _pictures(args, result)
    status = "completed" if result.completed else f"stopped ({result.fault.reason})"
    from inspectlang.words import plural

    print(f"{status}: {plural(len(result.arrivals), 'goal')} reached in {result.time:.1f} s "
          f"simulated, {plural(result.collisions, 'collision')}")
    if result.fault_explanation is not None:
        print(result.fault_explanation.describe())
    if result.fault is not None:
        print(result.fault, file=sys.stderr)
        return 130 if result.fault.reason == "interrupted" else result.fault.exit_code
    return 0


def _check_run_flags(args) -> None:
    """Reject limits that make no sense before the run starts (a negative time limit, say);
    the limits' own ranges are ``interpreter.Limits.check``."""
    import math

    from inspectlang.errors import UsageError
    from inspectlang.interpreter import Limits

    Limits.check({"limit_factor": args.limit_factor, "collision_budget": args.collision_budget},
                 name=_flag, example=_flag_example)
    if args.seed < 0:
        raise UsageError(f"--seed must be 0 or more, not {args.seed}", hint="e.g. --seed 0")
    if not (math.isfinite(args.noise) and 0 <= args.noise < 1):
        raise UsageError(f"--noise must be in [0, 1), not {args.noise:g}", hint="e.g. --noise 0.1")
    for flag, path, suffix in (("--plot", args.plot, ".png"), ("--gif", args.gif, ".gif")):
        if path is not None and not path.lower().endswith(suffix):
            raise UsageError(f"{flag} {path}: the picture is written as {suffix[1:].upper()}, so "
                             f"the name must end in {suffix}",
                             hint=f"e.g. {flag} run{suffix}")


def _read(path: str) -> bytes:
    from inspectlang.errors import UsageError

    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as err:
        raise UsageError(f"cannot read {path}: {err.strerror}") from None


def _print_stage(event: dict) -> None:
    if event["event"] == "controller_started":
        line = f" (line {event['line']})" if event.get("line") else ""
        print(f"[{event['time']:8.1f} s] {event['from']} -> {event['to']}{line} [{event['kind']}]",
              file=sys.stderr)


def _pictures(args, result) -> None:
    if not (args.plot or args.gif):
        return
    from inspectlang.plots.control import animate_run, plot_run
    from inspectlang.sim.rig import Rig

    rig = Rig.load(args.rig)
    if args.plot:
        plot_run(result, rig, args.plot, controller=args.controller)
    if args.gif:
        animate_run(result, rig, args.gif)
