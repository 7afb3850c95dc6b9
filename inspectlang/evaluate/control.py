"""MPC against the proportional baseline: same programs, same seeds, same run; training vs held-out layouts.

Each run is one (rig, program, controller, seed). Figures per split and
controller: completion rate, collisions (mean per run and share of runs with
none), simulated time of completed runs, and path deviation (mean distance
from each position of the run to the nearest demonstrated position).
Runs go to worker processes or Ray tasks (``inspectlang.parallel``); results stream to a
JSON Lines file, so an interrupted evaluation keeps every finished run and the next one
with the same settings runs only the rest (``evaluate.jobs``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inspectlang.evaluate.jobs import run_jobs

CONTROLLERS = ("mpc", "mpc-raw", "proportional")  # the default set
ORDER = ("mpc", "mpc-raw", "mpc-strict", "mpc-goal", "mpc-probe", "mpc-veto", "pursuit-raw",
         "proportional", "proportional-clear", "proportional-mppi", "operator")  # how tables list them
OPERATOR = "operator"  # the scripted operator driving the dry run's goals: the reference row
DEFAULT_NOISE = 0.1  # wheel-speed noise so that seeds differ (the simulator is exact without it)
START_OFFSET = 0.5  # m: how far from the rig's start a jittered run may begin (inside area 1)


@dataclass(frozen=True)
class Job:
    library: str
    rig: str
    program: str  # path of the .insp file
    controller: str
    seed: int
    noise: float = 0.0
    jitter: bool = False  # start pose drawn from the seed around the rig's start


@dataclass(frozen=True)
class RunRecord:
    rig: str
    split: str
    program: str
    controller: str
    seed: int
    completed: bool
    fault: str | None
    time: float
    collisions: int
    deviation: float  # m, mean distance to the nearest demonstrated position
    arrivals: int
    expected: int  # goals the dry run of the program reaches


@dataclass(frozen=True)
class ControlEvaluation:
    records: tuple[RunRecord, ...]
    interrupted: bool = False
    resumed: int = 0  # runs kept from an earlier, interrupted evaluation (not run again)

    def summary(self) -> list[dict]:
        """One row per (split, controller): the figures of the table."""
        rows = []
        keys = sorted({(r.split, r.controller) for r in self.records},
                      key=lambda k: (k[0] != "train", k[0], ORDER.index(k[1])
                                     if k[1] in ORDER else 9))
        for split, controller in keys:
            rows.append(_row(split, controller,
                             [r for r in self.records if (r.split, r.controller) == (split, controller)]))
        return rows

    def by_rig(self) -> list[dict]:
        """One row per (split, rig, controller), as in :meth:`summary` with a ``rig`` key."""
        keys = sorted({(r.split, r.rig, r.controller) for r in self.records})
        return [_row(split, controller, [r for r in self.records
                                         if (r.split, r.rig, r.controller) == (split, rig, controller)],
                     rig=rig) for split, rig, controller in keys]


def _row(split, controller, records, rig=None) -> dict:
    completed = [r for r in records if r.completed]
    row = {"split": split, "controller": controller, "runs": len(records),
           "completion": len(completed) / len(records) if records else float("nan"),
           "collisions": float(np.mean([r.collisions for r in records])) if records else float("nan"),
           "collision_free": float(np.mean([r.collisions == 0 for r in records])) if records else float("nan"),
           "time": float(np.mean([r.time for r in completed])) if completed else float("nan"),
           "deviation": float(np.mean([r.deviation for r in records])) if records else float("nan"),
           "faults": _fault_counts(records)}
    if rig is not None:
        row["rig"] = rig
    return row


def _fault_counts(records) -> str:
    counts: dict[str, int] = {}
    for r in records:
        if r.fault:
            counts[r.fault] = counts.get(r.fault, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "-"


# --- running ------------------------------------------------------------------------------


def evaluate(library: str | Path, rigs: list[str], programs: list[str | Path], seeds: int,
             controllers=CONTROLLERS, workers: int | None = None, runs_file: Path | None = None,
             progress: bool = True, noise: float = DEFAULT_NOISE,
             jitter: bool = True, backend: str = "local", address: str | None = None,
             resume: bool = True, chunk: int | str = 1) -> ControlEvaluation:
    """Run every program on every rig with every controller for seeds 0..seeds-1.

    The same seed gives every controller the same wheel-speed noise draws and,
    with ``jitter``, the same start pose: up to ``START_OFFSET`` m from the
    rig's start and any heading. Runs go to ``workers`` processes (``backend="local"``)
    or Ray tasks (``"ray"``, on the cluster at ``address``); the figures do not depend on
    which. Each finished run is appended to ``runs_file``; with ``resume``, the runs an
    earlier, interrupted evaluation of the same settings left there are kept and not run
    again. At the end the file is rewritten in job order, so it is the same whatever the
    backend and the order the runs finished in. ``chunk`` runs go to one task (short runs,
    such as the proportional baseline's, then do not pay a task each; the results are the same).
    """
    from inspectlang.evaluate.jobs import resume as previous_runs
    from inspectlang.evaluate.jobs import write_records
    from inspectlang.progress import bar

    check_programs(library, programs)
    jobs = [Job(str(library), rig, str(program), controller, seed, noise, jitter)
            for rig in rigs for program in programs for seed in range(seeds)
            for controller in controllers]
    key = _job_keys(rigs)
    order = {key(job): i for i, job in enumerate(jobs)}
    done: list = []
    if runs_file is not None:  # without resume too: the settings file must match the records
        done = previous_runs(runs_file, sweep_settings(library, rigs, programs, noise, jitter),
                             RunRecord, record_key, wanted=order, keep=resume)
    finished = {record_key(r) for r in done}
    todo = [job for job in jobs if key(job) not in finished]
    if backend == "ray":  # workers elsewhere open the files by absolute path
        from dataclasses import replace

        from inspectlang.parallel import shared_path, shared_rig

        todo = [replace(job, library=shared_path(job.library), rig=shared_rig(job.rig),
                        program=shared_path(job.program)) for job in todo]
    if backend == "local":
        workers = workers or max(1, min(len(todo), os.cpu_count() or 1))
    records, interrupted = run_jobs(
        todo, run_job, lambda: bar(total=len(jobs), enabled=progress, desc="evaluate control",
                                   unit="run"),
        records_file=runs_file, workers=workers, worker_init=_worker_init, backend=backend,
        address=address, done=done, chunk=chunk)
    records.sort(key=lambda r: order.get(record_key(r), len(order)))
    if runs_file is not None:
        write_records(runs_file, records)
    return ControlEvaluation(tuple(records), interrupted, len(done))


def record_key(record: RunRecord) -> tuple:
    """What identifies a run among a sweep's: (rig, program file name, controller, seed)."""
    return (record.rig, record.program, record.controller, record.seed)


def _job_keys(rigs):
    """``key(job)``: the :func:`record_key` its record will have (rigs named as they load)."""
    from inspectlang.sim.rig import Rig

    names = {rig: Rig.load(rig).name for rig in dict.fromkeys(rigs)}
    return lambda job: (names[job.rig], Path(job.program).name, job.controller, job.seed)


def sweep_settings(library, rigs, programs, noise: float, jitter: bool) -> dict:
    """Everything besides the jobs that decides a run: the library (its files and models),
    the programs, rig files, noise and start. A resumed evaluation must match it; more seeds
    or controllers may be added."""
    from inspectlang.evaluate.jobs import digest
    from inspectlang.library import Library

    loaded = Library.load(library)
    root = Path(loaded.root)
    models = sorted({str(p) for a, b in loaded.controllers if (p := loaded.model_path(a, b))})
    return {"library": str(root.resolve()),
            "library_files": digest(root / "library.toml", root / "segments.json", *models),
            "programs": {Path(p).name: digest(p) for p in programs},
            "rig_files": {str(r): digest(r) for r in rigs if Path(r).is_file()},
            "noise": noise, "jitter": jitter}


def check_programs(library, programs) -> None:
    """Parse and check every program before any run, so a bad one stops the evaluation at once."""
    from inspectlang.errors import UsageError
    from inspectlang.interpreter import refuse_if_rejected
    from inspectlang.language.parser import parse
    from inspectlang.library import Library

    shown = library.root if isinstance(library, Library) else library  # as the user wrote it
    library = library if isinstance(library, Library) else Library.load(library)
    for program in programs:
        try:
            text = Path(program).read_bytes()
        except OSError as err:
            raise UsageError(f"cannot read program {program}: {err.strerror}",
                             hint="pass existing .insp files to --programs") from None
        refuse_if_rejected(parse(text, filename=str(program)), library,
                           hint=f"fix the program; `inspectlang check {program} --library "
                                f"{shown}` lists what the checker rejects")


def _worker_init() -> None:
    import signal

    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    torch.set_num_threads(1)


_CACHE: dict = {}


def run_job(job: Job) -> RunRecord:
    """One run; every fault is a figure, not an error."""
    from inspectlang.interpreter import run
    from inspectlang.language.expand import expand
    from inspectlang.language.parser import parse
    from inspectlang.library import Library
    from inspectlang.sim.rig import Rig

    library = _cached(("library", job.library), lambda: Library.load(job.library))
    rig = _cached(("rig", job.rig), lambda: Rig.load(job.rig))
    program = _cached(("program", job.program),
                      lambda: parse(Path(job.program).read_bytes(), filename=job.program))
    demos_xy = _cached(("demos", job.library), lambda: demonstrated_positions(library))
    if job.controller == OPERATOR:
        return operator_record(job, library, rig, program, demos_xy)
    result = run(program, library, rig, controller=job.controller, seed=job.seed,
                 actuation_noise=job.noise, start=start_pose(rig, job.seed) if job.jitter else None,
                 explain_fault=False)  # figures only: re-simulating each fault would slow it down
    expected = len(expand(program, library.durations(), start=library.start))
    return RunRecord(rig=rig.name, split=rig.split, program=Path(job.program).name,
                     controller=job.controller, seed=job.seed, completed=result.completed,
                     fault=result.fault.reason if result.fault else None,
                     time=round(result.time, 2), collisions=result.collisions,
                     deviation=round(path_deviation(result.path[:, :2], demos_xy), 4),
                     arrivals=len(result.arrivals), expected=expected)


def operator_record(job: Job, library, rig, program, demos_xy) -> RunRecord:
    """The scripted operator driving the goals of ``program``'s dry run on ``rig`` from the same
    start, with no inspection stop (a program run does not stop either): the time and path the
    controllers are measured against. Each library goal is driven to as the rig's nearest area
    or lane waypoint; the operator stops within 0.3 m of an area's centre, where a controller
    is done on entering its radius, so its time is, if anything, a little long."""
    from inspectlang.errors import SimulationError
    from inspectlang.language.expand import expand
    from inspectlang.sim.operator import OperatorStyle, record_demo

    goals = expand(program, library.durations(), start=library.start)
    route = [_rig_goal(rig, library.goals[g]) for g in [library.start, *goals] if g in library.goals]
    route = [g for k, g in enumerate(route) if k == 0 or g != route[k - 1]]
    base = dict(rig=rig.name, split=rig.split, program=Path(job.program).name,
                controller=OPERATOR, seed=job.seed, expected=len(goals))
    try:
        demo = record_demo(rig, route, seed=job.seed, style=OperatorStyle(pause=(0.0, 0.0)),
                           start=start_pose(rig, job.seed) if job.jitter else None)
    except SimulationError:
        return RunRecord(**base, completed=False, fault="unreachable", time=0.0, collisions=0,
                         deviation=float("nan"), arrivals=0)
    return RunRecord(**base, completed=True, fault=None, time=round(float(demo.t[-1]), 2),
                     collisions=demo.truth.collisions,
                     deviation=round(path_deviation(demo.pose[:, :2], demos_xy), 4),
                     arrivals=len(goals))


def _rig_goal(rig, goal) -> str:
    """The rig's area or lane waypoint nearest a library goal."""
    names = list(rig.goal_names)
    positions = np.array([rig.goal_position(n) for n in names])
    return names[int(np.argmin(np.hypot(*(positions - (goal.x, goal.y)).T)))]


def start_pose(rig, seed: int) -> tuple[float, float, float]:
    """The rig's start moved by up to START_OFFSET m and turned to any heading, drawn from ``seed``."""
    import math

    rng = np.random.default_rng([seed, 7])  # a stream of its own, apart from the wheel noise
    radius, angle = START_OFFSET * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
    x, y, _ = rig.start
    return (x + radius * math.cos(angle), y + radius * math.sin(angle), rng.uniform(-math.pi, math.pi))


def _cached(key, make):
    if key not in _CACHE:
        _CACHE[key] = make()
    return _CACHE[key]


def demonstrated_positions(library) -> np.ndarray:
    """Every (x, y) of the library's labelled demonstrations (empty when it has none)."""
    from inspectlang.artefacts.segments import load_segments
    from inspectlang.errors import ModelError
    from inspectlang.sim.demo import Demonstration

    try:
        segments = load_segments(library.root)
    except ModelError:
        return np.zeros((0, 2))
    names = dict.fromkeys(s.demo for s in segments)
    return np.concatenate([Demonstration.load(Path(library.root) / n).pose[:, :2] for n in names])


def path_deviation(xy: np.ndarray, demonstrated: np.ndarray) -> float:
    """Mean distance from each point of ``xy`` to the nearest demonstrated position."""
    if len(demonstrated) == 0 or len(xy) == 0:
        return float("nan")
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(demonstrated).query(xy)
    return float(distance.mean())


# --- reporting -------------------------------------------------------------------------------


def markdown(evaluation: ControlEvaluation, seeds: int | None = None) -> str:
    """The summary table (per split and controller), then the per-rig breakdown."""
    head = ("| split | controller | runs | completed | collisions / run | collision-free runs "
            "| time (s, completed) | path deviation (m) | faults |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---|\n")
    lines = [head + "".join(_table_line(r) for r in evaluation.summary())]
    lines.append("\nPer rig:\n\n| split | rig | controller | runs | completed | collisions / run "
                 "| collision-free runs | time (s, completed) | path deviation (m) | faults |\n"
                 "|---|---|---|---:|---:|---:|---:|---:|---:|---|\n"
                 + "".join(_table_line(r, rig=True) for r in evaluation.by_rig()))
    if evaluation.interrupted:
        lines.append("\n(interrupted: the table covers the runs that finished)\n")
    return "".join(lines)


def _table_line(row: dict, rig: bool = False) -> str:
    cells = [row["split"]] + ([row["rig"]] if rig else []) + [
        row["controller"], str(row["runs"]), f"{100 * row['completion']:.0f} %",
        f"{row['collisions']:.2f}", f"{100 * row['collision_free']:.0f} %",
        "-" if np.isnan(row["time"]) else f"{row['time']:.1f}",
        "-" if np.isnan(row["deviation"]) else f"{row['deviation']:.2f}", row["faults"]]
    return "| " + " | ".join(cells) + " |\n"
