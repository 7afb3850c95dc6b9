"""`inspectlang explain`: salient objects and counterfactual scenes for one moment of a recording,
or (``--fault``) why a run's trace ended in a fault."""

from __future__ import annotations

import argparse
import re

_TRANSITION = re.compile(r"([A-Za-z0-9_]+)-([A-Za-z0-9_]+)\Z")


class _EditAction(argparse.Action):
    """Collects --remove/--add/--move into one list, in the order given (edits apply in order)."""

    def __call__(self, parser, namespace, values, option_string=None):
        edits = list(getattr(namespace, self.dest, None) or [])
        edits.append((option_string.lstrip("-"), values))
        setattr(namespace, self.dest, edits)


def register(sub) -> None:
    """Add `inspectlang explain` to the CLI's subcommands."""
    parser = sub.add_parser(
        "explain", help="what made the robot do that? salient objects and what-if scenes",
        description="Explain the behaviour model's prediction at one moment of a demonstration "
                    "or an interpreter trace: an occlusion heat map, the objects responsible "
                    "(only those the on-board camera sees) and the predicted path; with "
                    "--remove/--add/--move, the prediction in an edited copy of the scene. "
                    "Writes explanation.png, counterfactual.png (with edits) and "
                    "explanation.json to DIR. With --fault, says why a trace's run ended "
                    "stuck, over its collision budget or out of time, and which obstacle's "
                    "removal would have let it go on.")
    parser.add_argument("recording", metavar="DEMO_OR_TRACE",
                        help="a demonstration (.npz) or a trace written by `run --trace` (.jsonl)")
    parser.add_argument("--at", type=float, metavar="SECONDS",
                        help="the moment, in seconds since the recording began (required "
                             "unless --fault)")
    parser.add_argument("--fault", action="store_true",
                        help="explain how a trace's run ended: the fault, the obstacles near the "
                             "robot and which removal lets it reach its goal (what `run` "
                             "recorded; worked out again with --library when it recorded none)")
    parser.add_argument("--library", metavar="LIB",
                        help="library with behaviour models (required unless --fault)")
    parser.add_argument("--transition", metavar="A-B",
                        help="the controller to explain (default: the one active at that moment)")
    parser.add_argument("--remove", action=_EditAction, dest="edits", metavar="ID",
                        help="counterfactual: take object ID out of the scene (repeatable)")
    parser.add_argument("--add", action=_EditAction, dest="edits", metavar="CLASS@X,Y[,THETA]",
                        help="counterfactual: add a barrel, barrier or crate (repeatable)")
    parser.add_argument("--move", action=_EditAction, dest="edits", metavar="ID@X,Y[,THETA]",
                        help="counterfactual: move object ID (repeatable)")
    parser.add_argument("--rig", metavar="RIG", help="rig name or file (default: the recording's)")
    parser.add_argument("--threshold", type=float, default=0.8,
                        help="heat at which an object is salient (default 0.8, the paper's)")
    parser.add_argument("--saliency", choices=("objects", "pixels"), default="objects",
                        help="what an object's heat is: how far taking it out of the scene moves "
                             "the prediction, over the most any one object does (objects, the "
                             "default), or the heat map's highest value on it (pixels, the "
                             "paper's rule)")
    parser.add_argument("-o", "--out", metavar="DIR",
                        help="folder for the results (required unless --fault; with --fault, "
                             "receives fault.json)")
    parser.set_defaults(func=_explain, edits=[])


def _explain(args) -> int:
    import json

    from inspectlang.cli._output import output_folder
    from inspectlang.errors import UsageError
    from inspectlang.explain import explain_moment
    from inspectlang.fileio import write_atomic
    from inspectlang.library import Library

    if args.fault:
        return _explain_fault(args)
    for flag, value in (("--at SECONDS", args.at), ("--library LIB", args.library),
                        ("-o DIR", args.out)):
        if value is None:
            raise UsageError(f"explain needs {flag} to explain a moment",
                             hint="or pass --fault to explain how a trace's run ended")
    transition = None
    if args.transition is not None:
        match = _TRANSITION.match(args.transition)
        if match is None:
            raise UsageError(f"--transition takes A-B (two goal labels), not {args.transition!r}",
                             hint="e.g. --transition 3-4")
        transition = match.groups()
    edits = [_edit(kind, text) for kind, text in args.edits]
    out = output_folder(args.out, "-o/--out")
    library = Library.load(args.library)
    moment, explanation, edited = explain_moment(args.recording, args.at, library,
                                                 transition=transition, edits=edits, rig=args.rig,
                                                 threshold=args.threshold,
                                                 saliency=args.saliency)
    from inspectlang.plots.explain import plot_counterfactual, plot_explanation

    plot_explanation(explanation, out / "explanation.png")
    if edited is not None:
        plot_counterfactual(edited, out / "counterfactual.png")
    record = {"version": 1, "source": moment.source, "kind": moment.kind, "rig": moment.rig.name,
              "explanation": explanation.to_json(),
              "counterfactual": edited.to_json() if edited is not None else None}
    write_atomic(out / "explanation.json", json.dumps(record, indent=1) + "\n")
    print(_summary(explanation, edited))
    return 0


def _explain_fault(args) -> int:
    """``explain TRACE --fault``: the finding the run recorded, else worked out from the trace."""
    import json
    from pathlib import Path

    from inspectlang.artefacts.trace import trace_file
    from inspectlang.cli._output import output_folder
    from inspectlang.errors import ExplainError, UsageError
    from inspectlang.faults import explain_trace, recorded_explanation
    from inspectlang.fileio import write_atomic

    if args.at is not None or args.edits or args.transition:
        raise UsageError("--fault explains how the run ended, so it takes no --at, --transition, "
                         "--remove, --add or --move", hint="drop them, or drop --fault")
    trace = trace_file(Path(args.recording))
    if trace is None:
        raise ExplainError("--fault needs an interpreter trace, not a demonstration",
                           file=args.recording,
                           hint="pass the .jsonl written by `inspectlang run --trace`")
    out = output_folder(args.out, "-o/--out") if args.out else None
    found = recorded_explanation(trace)
    if found is None:
        if args.library is None:
            raise ExplainError("the trace records no fault explanation (the run was made with "
                               "--no-explain-fault)", file=str(trace),
                               hint="pass --library LIB to work it out from the trace")
        from inspectlang.library import Library

        found = explain_trace(trace, Library.load(args.library), rig=args.rig)
    if out is not None:
        write_atomic(out / "fault.json", json.dumps(found.to_json(), indent=1) + "\n")
    print(found.describe())
    return 0


def _edit(kind: str, text: str):
    """One --remove/--add/--move flag; a malformed one is a usage error (exit 2), like --transition."""
    from inspectlang.errors import ExplainError, UsageError
    from inspectlang.explain import parse_edit

    try:
        return parse_edit(kind, text)
    except ExplainError as err:
        raise UsageError(err.message, hint=err.hint) from None


def _summary(explanation, edited) -> str:
    import math

    from inspectlang.sim.clock import CONTROL_DT

    a, b = explanation.transition
    lines = [f"t = {explanation.time:.1f} s, controller {a} -> {b}, robot at "
             f"({explanation.pose[0]:.2f}, {explanation.pose[1]:.2f})"]
    if explanation.explained:
        lines.append("salient and in view:")
        lines += [f"  {o.id} ({o.cls}): heat {o.heat:.2f}"
                  + ("" if o.change is None else f" (the prediction moves {o.change:.2f} m without it)")
                  + f", {o.distance:.1f} m, "
                  f"{abs(math.degrees(o.bearing)):.0f} deg {'left' if o.bearing >= 0 else 'right'}"
                  for o in explanation.explained]
    else:
        lines.append("no salient object in view")
    if explanation.hidden:
        lines.append("salient but not seen by the camera (left out): "
                     + ", ".join(o.id for o in explanation.hidden))
    final = explanation.predicted[-1]
    seconds = explanation.horizons[-1] * CONTROL_DT
    lines.append(f"predicted in {seconds:g} s: ({final[0]:.2f}, {final[1]:.2f})")
    if edited is not None:
        apart = ", ".join(f"{h * CONTROL_DT:g}s {d:.2f} m"
                          for h, d in zip(edited.horizons, edited.divergence))
        lines.append(f"counterfactual ({'; '.join(e.describe() for e in edited.edits)}): {apart}")
        if not edited.changed_pixels:
            lines.append("  (the edits lie outside the robot's view, so the model cannot see them)")
    return "\n".join(lines)
