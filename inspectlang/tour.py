"""The end-to-end story behind `make tour`: demonstrations to a checked program running on an unseen deck.

Each stage is a content-addressed step (see ``inspectlang.stages``): a second
run reuses everything, and a changed input reruns only what depends on it.
Every figure in the report is measured in the run that wrote it.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from inspectlang import __version__
from inspectlang.control.sizes import (DAGGER_EPISODES, DAGGER_EPOCHS, DAGGER_ROUNDS, GENERATED,
                                       SHARED_BATCH, SHARED_EPOCHS)
from inspectlang.errors import InspectError, UsageError
from inspectlang.fileio import write_atomic
from inspectlang.progress import showing
from inspectlang.stages import Pipeline, Stage, StageContext, machine
from inspectlang.words import plural

PAPER_ROUTE = "1 2 3 4 1 4 3 2 1 2 3 4 1 4 3 2 1"  # the paper's patrol, twice round
# The paper's Listing 2, written by hand from the program induced from the patrol; shipped in
# stdlib/programs. Its summary keys still say "synthesised".
SYNTHESISED_PROGRAM = "timer_patrol.insp"


@dataclass(frozen=True)
class TourConfig:
    """Sizes of one tour; ``quick()`` is what CI runs."""

    route: str = PAPER_ROUTE
    demo_rigs: tuple[str, ...] = ("default", "west_barrels", "south_barrels", "north_crates", "east_barrier")
    heldout_rig: str = "heldout_clutter"
    particles: int = 2000
    # The shared behaviour model (docs/control.md), as `train` makes it with its default flags:
    # fine-tuned from the shipped prior on the demonstrations, layouts generated from theirs and
    # DAgger rounds, so that the tour's models are the default path's, byte for byte. Smaller
    # settings (3 epochs, 6 layouts, one round of 24 episodes) halved the training time but
    # agreed with the operator's counterfactual on 84.8 % of the explained frames, against
    # 85.4 % (docs/benchmarks.md, twenty-third and twenty-fourth sessions).
    epochs: int = SHARED_EPOCHS
    generated: int = GENERATED
    dagger_rounds: int = DAGGER_ROUNDS
    dagger_episodes: int = DAGGER_EPISODES
    dagger_epochs: int = DAGGER_EPOCHS
    prior: str | None = "shipped"
    seed: int = 0

    @classmethod
    def quick(cls) -> "TourConfig":
        """Tiny sizes (two demonstrations, few particles and epochs): what CI runs."""
        return cls(route="1 2 3 4 1 4 3 2 1", demo_rigs=("default", "west_barrels"),
                   particles=500, epochs=1, generated=1, dagger_rounds=1, dagger_episodes=2,
                   dagger_epochs=1)


# ---- stages ------------------------------------------------------------------------------


def _record(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.plots.deck import demo_picture
    from inspectlang.sim.operator import record_demo

    p = ctx.params
    demos = []
    for index, rig in enumerate(p["demo_rigs"]):
        demo = record_demo(rig, p["route"], seed=p["seed"] + index, keep_left=True)
        name = f"demo{index + 1}_{rig}"
        demo.save(ctx.folder / f"{name}.npz")
        demos.append({"file": f"{name}.npz", "rig": rig, "seconds": round(float(demo.t[-1]), 1),
                      "steps": int(len(demo.t)), "collisions": int(demo.truth.collisions)})
    demo_picture(_load_demo(ctx.folder / demos[0]["file"]), ctx.folder / "demo1.png")
    return {"route": p["route"], "demos": demos, "picture": "demo1.png"}


def _infer(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.evaluate.inference import expected_sequence
    from inspectlang.inference.build import InferenceConfig, build_library, infer, trace_of
    from inspectlang.plots.inference import goals_figure

    demos_stage = ctx.input("demos")
    paths = [demos_stage.folder / d["file"] for d in demos_stage.summary["demos"]]
    demos = [_load_demo(path) for path in paths]
    traces = [trace_of(demo, path.stem) for demo, path in zip(demos, paths)]
    routes = [list(expected_sequence(demo)) for demo in demos]  # ground truth, for scoring only
    summary: dict[str, Any] = {}
    for method in ("ours", "baseline"):
        config = InferenceConfig(seed=ctx.params["seed"])
        config = replace(config, sis=replace(config.sis, n_particles=ctx.params["particles"]))
        result = infer(demos, baseline=method == "baseline", config=config,
                       names=[p.stem for p in paths])
        write_atomic(ctx.folder / f"goals_{method}.json", json.dumps(result.to_json(), indent=1))
        goals_figure(result, traces, ctx.folder / f"inference_{method}.png",
                     title=f"goal inference ({method})")
        summary[method] = _sequence_scores([list(d.sequence) for d in result.demos], routes, result)
        if method == "ours":
            build_library(demos, ctx.folder / "library", sources=paths, result=result)
    return summary


def _induce(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.inducer import induce_report
    from inspectlang.language.printer import pretty

    sequences = ctx.input("infer").summary["ours"]["sequences"]
    report = induce_report(sequences, tolerance=1 if len(sequences) > 1 else 0)
    text = pretty(report.program)
    write_atomic(ctx.folder / "induced.insp", text)
    return {"program": text, "size": report.size, "flat_size": report.flat_size,
            "noise": [edit.describe() for edit in report.edits]}


def _check(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.checker import check
    from inspectlang.language.parser import parse
    from inspectlang.library import Library

    library = Library.load(ctx.input("infer").folder / "library")
    source = _stdlib_program(SYNTHESISED_PROGRAM)
    program = parse(source, filename=SYNTHESISED_PROGRAM)
    broken_text = _break_program(source, program, library)
    broken = parse(broken_text, filename="broken.insp")  # so diagnostics point at its own lines
    write_atomic(ctx.folder / "broken.insp", broken_text)
    report = {}
    for name, filename, text, prog in (("synthesised", SYNTHESISED_PROGRAM, source, program),
                                       ("broken", "broken.insp", broken_text, broken)):
        found = check(prog, library)
        report[name] = {"program": text, "errors": sum(d.severity == "error" for d in found),
                        "diagnostics": [d.format(filename, text) for d in found]}
    from inspectlang.checker import classify_moves
    from inspectlang.plots.graph import plot_transition_graph

    plot_transition_graph(library, ctx.folder / "graph.png", classify_moves(program, library),
                          title=f"library transitions, Listing 2 ({SYNTHESISED_PROGRAM}) overlaid")
    return report


def _train(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.control.train import FINE_TUNE_RATE, TrainConfig, train_library

    library_dir = ctx.folder / "library"
    if library_dir.exists():
        shutil.rmtree(library_dir)
    shutil.copytree(ctx.input("infer").folder / "library", library_dir)
    p = ctx.params
    config = replace(TrainConfig(), epochs=p["epochs"], seed=p["seed"], generated=p["generated"],
                     dagger_rounds=p["dagger_rounds"], dagger_episodes=p["dagger_episodes"],
                     dagger_epochs=p["dagger_epochs"], prior=p["prior"], batch_size=SHARED_BATCH,
                     learning_rate=FINE_TUNE_RATE if p["prior"] else 2e-3)
    started = time.perf_counter()
    report = train_library(library_dir, config, progress=showing())
    return {"seconds": round(time.perf_counter() - started, 1),
            "transitions": [asdict(t) for t in report.transitions],
            "shared": None if report.shared is None else asdict(report.shared)}


def _run(ctx: StageContext) -> dict[str, Any]:
    from inspectlang.interpreter import run
    from inspectlang.library import Library
    from inspectlang.plots.control import plot_comparison
    from inspectlang.sim.rig import Rig

    library = Library.load(ctx.input("train").folder / "library")
    rig = Rig.load(ctx.params["heldout_rig"])
    program = _stdlib_program(SYNTHESISED_PROGRAM)
    results, summary = {}, {"rig": rig.name}
    for controller in ("mpc", "proportional"):
        result = run(program, library, rig, controller=controller, seed=ctx.params["seed"],
                     trace=ctx.folder / f"trace_{controller}.jsonl", progress=showing())
        results[controller] = result
        summary[controller] = {
            "completed": bool(result.completed), "seconds": round(float(result.time), 1),
            "collisions": int(result.collisions), "arrivals": list(result.arrivals),
            "fault": None if result.fault is None else str(result.fault.message),
        }
    plot_comparison(results, rig, ctx.folder / "runs.png",
                    title=f"Listing 2 ({SYNTHESISED_PROGRAM}) on held-out {rig.name}: "
                          "MPC (red) vs the proportional baseline (blue)")
    from inspectlang.plots.control import plot_run

    plot_run(results["mpc"], rig, ctx.folder / "mpc.png", library=library, controller="mpc",
             title=f"mpc on {rig.name}: the path (red), the model's predictions (yellow), "
                   "sampled rollouts and the chosen plan every 5 s")
    return summary


def _explain(ctx: StageContext) -> dict[str, Any]:
    return explain_tour_frame(ctx.input("train").folder / "library", ctx.input("run").folder,
                              ctx.params["heldout_rig"], ctx.folder)


def explain_tour_frame(library_dir: str | Path, run_folder: str | Path, rig, out: str | Path,
                       candidates: int = 30) -> dict:
    """Explain one decision of the tour's MPC run, with a counterfactual removing the most
    salient obstacle. The moment: of up to ``candidates`` moments with an obstacle in the
    robot's way, the one where taking a salient one away moves the prediction most (else the
    middle of the first learned stage). Writes the pictures to ``out``; returns the summary the
    report shows."""
    from inspectlang.explain import CONTROL_DT, Remove, counterfactual, goal_of, load_model
    from inspectlang.library import Library
    from inspectlang.plots.explain import plot_counterfactual, plot_explanation
    from inspectlang.sim.rig import Rig

    library = Library.load(library_dir)
    trace = Path(run_folder) / "trace_mpc.jsonl"
    scene = rig if isinstance(rig, Rig) else Rig.load(rig)
    times, fallback = _tour_moments(trace, library, scene, candidates)
    if not times and fallback is None:
        return {"text": "no learned controller ran in the tour's run, so there is nothing to explain",
                "salient": [], "figures": [], "time": None}
    moment, explanation = _most_telling(trace, times or [fallback], library, scene)
    out = Path(out)
    plot_explanation(explanation, out / "explanation.png")
    figures = [("explanation.png", "(a) occlusion heat map, (b) objects in the crop, (c) objects "
                "whose removal from the scene moves the prediction at least 0.8 of the most any "
                "one object's does, (d) on-board camera, (e) salient objects in view and the "
                "predicted positions.")]
    summary = {"time": round(moment.time, 1), "transition": list(explanation.transition),
               "salient": [{"id": o.id, "cls": o.cls, "heat": round(o.heat, 3),
                            "change": None if o.change is None else round(o.change, 3),
                            "distance": round(o.distance, 2),
                            "bearing": round(math.degrees(o.bearing), 1)} for o in explanation.explained]}
    chosen = (f"the moment, of {len(times)} with an obstacle in the robot's way, where taking a "
              "salient one out of the scene moves the model's prediction most" if times
              else "no obstacle stood in the robot's way; the middle of the first learned stage")
    text = (f"At t = {moment.time:.1f} s ({chosen}), driving {explanation.transition[0]} → "
            f"{explanation.transition[1]}, the salient objects in view were "
            + (", ".join(f"{o.id} ({o.cls}, {o.distance:.1f} m away, heat {o.heat:.2f}: taking it "
                         f"out moves the predicted positions by {o.change:.2f} m, the five "
                         "horizons together)"
                         for o in explanation.explained) or "none") + ".")
    removable = [o for o in explanation.objects if o.cls != "area" and o.seen]
    if removable:
        target = removable[0]  # objects come hottest first
        edited = counterfactual(load_model(library, explanation.transition), moment.rig, moment.pose,
                                moment.velocity, [Remove(target.id)], time=moment.time,
                                goal=goal_of(library, explanation.transition),
                                transition=explanation.transition)
        plot_counterfactual(edited, out / "counterfactual.png")
        figures.append(("counterfactual.png", f"Counterfactual: the prediction with "
                        f"{target.id} removed from the scene."))
        summary["counterfactual"] = edited.to_json()
        text += (f" Without {target.id} the predicted position {edited.horizons[-1] * CONTROL_DT:g} s "
                 f"ahead moves by {edited.divergence[-1]:.2f} m.")
    summary.update(text=text, figures=figures)
    return summary


def _most_telling(trace: Path, times: list[float], library, rig):
    """The moment where taking a salient obstacle ahead out of the scene moves the prediction
    most (in metres: the objects rule's heat is relative, 1 for the top object of every frame)."""
    from inspectlang.explain import explain_moment
    from inspectlang.sim.sensors import obstacles_ahead

    best = None
    for at in times:
        moment, explanation, _ = explain_moment(trace, at, library, rig=rig)
        ahead = set(obstacles_ahead(rig, moment.pose))
        score = max((o.change for o in explanation.explained if o.id in ahead), default=-1.0)
        if best is None or score > best[0]:
            best = (score, moment, explanation)
    return best[1], best[2]


def _tour_moments(trace: Path, library, rig, candidates: int) -> tuple[list[float], float | None]:
    """Times a learned controller runs with an obstacle ahead (evenly thinned to ``candidates``),
    and the middle of the first learned stage as a fallback."""
    import numpy as np

    from inspectlang.artefacts.trace import arrays_path, read_arrays, read_events, running_controller
    from inspectlang.sim.sensors import obstacles_ahead

    events = read_events(trace)
    t, pose = read_arrays(arrays_path(trace), validate=False)
    rel = t - t[0]
    learned = [(float(e["time"]), (str(e.get("from")), str(e.get("to")))) for e in events
               if e.get("event") == "controller_started"
               and library.model_path(str(e.get("from")), str(e.get("to"))) is not None]
    if not learned:
        return [], None
    ahead = []
    for index in range(0, len(rel), 5):
        pair = running_controller(events, rel[index])
        if pair and library.model_path(*pair) is not None and obstacles_ahead(rig, pose[index]):
            ahead.append(float(rel[index]))
    if len(ahead) > candidates:
        ahead = [ahead[i] for i in np.linspace(0, len(ahead) - 1, candidates).round().astype(int)]
    start = learned[0][0]
    ends = [float(e["time"]) for e in events if e.get("event") in ("controller_ended", "fault")
            and float(e["time"]) > start]
    return ahead, (start + (ends[0] if ends else rel[-1])) / 2



# ---- the tour ---------------------------------------------------------------------------


STAGE_NAMES = ("demos", "infer", "induce", "check", "train", "run", "explain")


def tour(out: str | Path = "tour-out", config: TourConfig = TourConfig(), *, force: bool = False,
         until: str | None = None, echo=print) -> dict[str, Any]:
    """Run every stage (reusing cached ones), write report.html and summary.json, return the summary.

    ``until`` stops after the named stage (the report then covers the stages that ran).
    """
    if until is not None and until not in STAGE_NAMES:
        raise UsageError(f"unknown stage '{until}'", hint=f"use one of {', '.join(STAGE_NAMES)}")
    out = _output_folder(Path(out))
    pipeline = Pipeline(out, f"{__version__}+{_code_digest()}")
    params = asdict(config)
    stages = [
        Stage("demos", "Record demonstrations", _record,
              params={k: params[k] for k in ("route", "demo_rigs", "seed")}),
        Stage("infer", "Infer goals (ours and the Burke 2019 baseline)", _infer, ("demos",),
              params={k: params[k] for k in ("particles", "seed")}),
        Stage("induce", "Induce the program", _induce, ("infer",)),
        Stage("check", "Check Listing 2 and a broken variant", _check, ("infer",)),
        Stage("train", "Train behaviour models", _train, ("infer",),
              params={k: params[k] for k in ("epochs", "generated", "dagger_rounds",
                                             "dagger_episodes", "dagger_epochs", "prior", "seed")}),
        Stage("run", "Run Listing 2 on a held-out deck", _run, ("train",),
              params={k: params[k] for k in ("heldout_rig", "seed")}),
        Stage("explain", "Explain one decision", _explain, ("train", "run"),
              params={k: params[k] for k in ("heldout_rig",)}),
    ]
    timings, here = {}, machine()
    for number, stage in enumerate(stages, start=1):
        result = pipeline.run(stage, force=force)
        # A cached stage keeps the time measured when it ran (None if its manifest predates that).
        timings[stage.name] = seconds = result.seconds
        state = "" if seconds is None else f"{seconds:.1f} s"
        if result.cached:
            state = "cached" + (f", measured {state}" if state else "")
        echo(f"[{number}/{len(stages) + 1}] {stage.title}: {_one_line(stage.name, result.summary)} ({state})")
        if stage.name == until:
            break
    summary = {
        "version": __version__,
        "config": params,
        "stages": {name: r.summary for name, r in pipeline.results.items()},
        "cached": {name: r.cached for name, r in pipeline.results.items()},
        "seconds": timings,
        "machine": here,  # where the stages that ran were timed
        # cached stages whose times were measured on another machine
        "measured_on": {name: r.machine for name, r in pipeline.results.items()
                        if r.cached and r.machine != here},
    }
    from inspectlang.report import write_report

    write_atomic(out / "summary.json", json.dumps(summary, indent=2, default=str))
    report = write_report(out, summary)
    echo(f"[{len(stages) + 1}/{len(stages) + 1}] Report: {report}")
    return summary


def _one_line(name: str, s: dict[str, Any]) -> str:
    if name == "demos":
        total = sum(d["seconds"] for d in s["demos"])
        return f"{len(s['demos'])} demonstrations, {total:.0f} s of driving"
    if name == "infer":
        return (f"sequence exact match ours {s['ours']['exact_match']:.0%} vs baseline "
                f"{s['baseline']['exact_match']:.0%}")
    if name == "induce":
        return f"program of size {s['size']} (flat: {s['flat_size']})"
    if name == "check":
        return (f"Listing 2: {plural(s['synthesised']['errors'], 'error')}, "
                f"broken variant: {plural(s['broken']['errors'], 'error')}")
    if name == "train":
        shared = s.get("shared")
        if shared:
            pairs = shared["pairs"]
            return (f"one shared behaviour model for {len(s['transitions'])} transitions in "
                    f"{s['seconds']} s: {pairs['demonstrations']} pairs from the demonstrations, "
                    f"{pairs['generated'] + pairs['dagger']} simulator-generated"
                    + (f", fine-tuned from {shared['prior']}" if shared.get("prior") else "")
                    + (f" and {shared['kept_prior']:.0%} of its weights kept"
                       if shared.get("kept_prior") else ""))  # 0 without a prior
        return f"{plural(len(s['transitions']), 'behaviour model')} in {s['seconds']} s"
    if name == "run":
        return " / ".join(f"{c}: {'completed' if s[c]['completed'] else 'failed'}, "
                          f"{plural(s[c]['collisions'], 'collision')}, {s[c]['seconds']} s"
                          for c in ("mpc", "proportional"))
    if name == "explain":
        if s.get("time") is None:
            return s.get("text", "nothing to explain")
        return f"{plural(len(s.get('salient', [])), 'salient object')} at t = {s['time']} s"
    return ""


# ---- helpers ------------------------------------------------------------------------------


def _output_folder(out: Path) -> Path:
    """``out`` as a folder the tour can write into, or a usage error saying why not."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} exists and is not a folder",
                         hint="pass --out with a folder name (it is created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise UsageError(f"cannot write the tour's outputs to {out}: {err.strerror or err}",
                         hint="pass --out with a folder you can write to") from None
    return out


def _code_digest() -> str:
    """A hash of the package's code and shipped data: a changed method reruns the stages."""
    import hashlib

    import inspectlang

    roots = [Path(inspectlang.__file__).parent]
    from importlib.resources import files

    roots += [Path(str(files("inspectlang.stdlib"))), Path(str(files("inspectlang.grammar")))]
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*")):
            if path.is_file() and path.suffix in {".py", ".lark", ".toml", ".insp", ".pt"}:
                digest.update(str(path.relative_to(root)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _load_demo(path: Path):
    from inspectlang.sim.demo import Demonstration

    return Demonstration.load(path)


def _stdlib_program(name: str) -> str:
    from importlib.resources import files

    return files("inspectlang.stdlib").joinpath("programs", name).read_text(encoding="utf-8")


def _sequence_scores(sequences, routes, result) -> dict[str, Any]:
    """How the inferred sequences compare with the routes driven (ground truth: evaluation only)."""
    from inspectlang.evaluate.inference import edit_distance

    pairs = list(zip(sequences, routes))
    return {
        "sequences": sequences,
        "exact_match": sum(seq == route for seq, route in pairs) / len(pairs),
        "mean_edit_distance": sum(edit_distance(seq, route) for seq, route in pairs) / len(pairs),
        "goals": {n: {"x": round(g.x, 2), "y": round(g.y, 2), "kind": g.kind}
                  for n, g in result.goals.items()},
    }


def _break_program(source: str, program, library) -> str:
    """Listing 2's text with one execute the demonstrations never showed, put right after its
    first execute, for the checker to reject. Edited as text, so that every diagnostic points at
    the broken file's own lines; its header comment says what it is (Listing 2's "Expands to"
    line would no longer be true)."""
    from inspectlang.language.ast import Execute
    from inspectlang.library import ORIGIN

    goals = [g for g in library.goal_names if g != ORIGIN]
    first = next(s for s in program.body if isinstance(s, Execute))
    unseen = [g for g in goals if g != first.goal and (first.goal, g) not in library.transitions]
    if not unseen:
        raise InspectError("every goal is reachable from every other: no broken variant to show")
    lines = source.splitlines()
    row = first.pos.line  # the line after the first execute (0-based index of the next line)
    indent = lines[row - 1][: len(lines[row - 1]) - len(lines[row - 1].lstrip())]
    lines.insert(row, f"{indent}execute({unseen[0]})  # {first.goal} -> {unseen[0]} was never demonstrated")
    body = lines[next(i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")):]
    header = [f"# {SYNTHESISED_PROGRAM} (the paper's Listing 2) with one execute added that no",
              "# demonstration showed: the checker must reject it before it runs.", ""]
    return "\n".join(header + body) + "\n"
