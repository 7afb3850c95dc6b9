"""Mutation testing of the core modules with mutmut 3, each against its own fast test subset.

Safe beside people editing the checkout: every module is mutated in a snapshot of
the committed tree (``git archive HEAD``) under ``--workdir``; mutmut 3 itself works on
a ``mutants/`` copy inside that snapshot. Nothing under the repository is written.
The snapshot imports its own ``inspectlang`` (the script checks this before running),
with ``grammar/`` and ``stdlib/`` copied in as ``inspectlang.grammar`` and
``inspectlang.stdlib``, so the editable install of the checkout is never reached.

mutmut 3 mutates code inside functions (not module constants, not decorated functions
such as the numba kernels of ``inference/sis.py``). ``--sample N`` runs a seeded random
sample of N mutants per module instead of all of them, to keep the run within a time
budget; the summary says which.

Not part of ``make test``. Run: ``make mutate`` or
``.venv/bin/python benchmarks/mutate.py [--modules checker,inducer] [--sample 150] [--jobs 2]``
Writes ``WORKDIR/summary.json`` and ``WORKDIR/survivors.md`` (every survivor's diff).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tarfile
import time
from dataclasses import asdict, dataclass
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Module:
    """A unit of the core: the files mutmut may mutate and the fast tests that guard them."""

    name: str
    files: tuple[str, ...]  # globs relative to the repository root
    tests: tuple[str, ...]  # pytest paths (files or node ids)
    max_sample: int = 0  # cap on --sample where each mutant's tests are slow (0: none)


MODULES = (
    Module("language", ("inspectlang/language/*.py",), ("tests/language",)),
    Module("checker", ("inspectlang/checker.py",), ("tests/checker",)),
    Module("inducer", ("inspectlang/inducer/*.py",), ("tests/inducer",)),
    Module("segment", ("inspectlang/inference/segment.py",),
           ("tests/inference/test_segment.py", "tests/inference/test_segment_settings.py")),
    Module("sis", ("inspectlang/inference/sis.py",),
           ("tests/inference/test_sis.py", "tests/inference/test_sis_settings.py")),
    Module("physics", ("inspectlang/sim/physics.py",),
           ("tests/sim/test_physics.py", "tests/sim/test_collision_counting.py",
            "tests/sim/test_driving.py")),
    Module("interpreter", ("inspectlang/interpreter.py",), ("tests/interpreter",)),
    # test_mppi.py drives MPPIController (and the occupied and distance windows it reads);
    # only the tests that reach a mutated function run for its mutants.
    Module("controllers", ("inspectlang/control/controllers.py",),
           ("tests/control/test_controllers.py", "tests/control/test_mppi.py",
            "tests/control/test_mut_controllers.py")),
    # The numba kernels are decorated, so not mutated: the field, the footprint, the cost's
    # and the sampler's plain-Python parts are.
    Module("mppi", ("inspectlang/control/mppi.py",),
           ("tests/control/test_mppi.py", "tests/control/test_mut_mppi.py")),
    # Every mutant's tests train the scene's model again (about 20 s), hence the cap.
    Module("explain", ("inspectlang/explain/occlusion.py", "inspectlang/explain/objects.py",
                       "inspectlang/explain/explanation.py", "inspectlang/explain/counterfactuals.py"),
           ("tests/explain/test_explain.py", "tests/explain/test_edit_spelling.py",
            "tests/explain/test_mut_explain.py"), max_sample=40),
)
BY_NAME = {m.name: m for m in MODULES}

KILLED = ("killed", "timeout", "caught by type check", "segfault")


def present_tests(module: Module, root: Path) -> tuple[str, ...]:
    """The module's test paths that exist under ``root``: a test file added to the subset after
    the commit mutated (a first pass before the new tests) is left out, not an error."""
    present = tuple(t for t in module.tests if (root / t.split("::")[0]).exists())
    if not present:
        raise SystemExit(f"none of {module.name}'s tests {list(module.tests)} exist in {root}")
    return present


def mutmut_config(module: Module, root: Path) -> str:
    files = ", ".join(json.dumps(f) for f in module.files)
    tests = ", ".join(json.dumps(t) for t in present_tests(module, root))
    return f"""

[tool.mutmut]
source_paths = ["inspectlang"]
only_mutate = [{files}]
also_copy = ["grammar", "stdlib"]
pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]
pytest_add_cli_args_test_selection = [{tests}]
use_git_change_detection = false
"""


def snapshot(module: Module, workdir: Path, ref: str) -> Path:
    """The committed tree at ``ref`` under ``workdir/module``, set up to import itself."""
    root = workdir / module.name
    if root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", ref],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(root, filter="data")
    for package in ("grammar", "stdlib"):  # what the editable install maps into inspectlang.*
        shutil.copytree(root / package, root / "inspectlang" / package)
    with open(root / "pyproject.toml", "a", encoding="utf-8") as f:
        f.write(mutmut_config(module, root))
    return root


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    return env


def check_isolation(root: Path) -> None:
    """Refuse to run if the snapshot would import the checkout's inspectlang."""
    probe = ("import inspectlang, inspectlang.grammar, inspectlang.stdlib as s; "
             "print(inspectlang.__file__); print(inspectlang.grammar.__file__); print(s.__file__)")
    out = subprocess.run([sys.executable, "-c", probe], cwd=root, env=environment(), check=True,
                         capture_output=True, text=True).stdout.split()
    outside = [p for p in out if not Path(p).resolve().is_relative_to(root.resolve())]
    if outside:
        raise SystemExit(f"refusing to mutate: the snapshot imports {outside} from outside {root}")


def mutmut(root: Path, *args: str, log=None) -> str:
    exe = Path(sys.executable).with_name("mutmut")
    done = subprocess.run([str(exe), *args], cwd=root, env=environment(), text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if log is not None:
        log.write(f"$ mutmut {' '.join(args[:4])}{' ...' if len(args) > 4 else ''}\n{done.stdout}\n")
    if done.returncode != 0:
        raise SystemExit(f"mutmut {args[0]} failed in {root}:\n{done.stdout[-3000:]}")
    return done.stdout


# mutmut has no command that only generates mutants; these are the first steps of its
# `run` (mutmut 3.10), after which `print-time-estimates` lists every mutant by name.
GENERATE = """
import os
from mutmut.__main__ import create_mutants, store_lines_covered_by_tests
from mutmut.configuration import config, get_mutants_dir
from mutmut.mutation.trampoline import set_mutant_under_test
from mutmut.utils.file_utils import copy_also_copy_files, copy_src_dir, setup_source_paths

set_mutant_under_test("mutant_generation")
config()
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir()
copy_also_copy_files()
setup_source_paths()
store_lines_covered_by_tests()
stats = create_mutants(1)
print("generated:", stats.mutated, "files mutated,", stats.unmodified, "unmodified")
"""


def generate(root: Path, log) -> None:
    done = subprocess.run([sys.executable, "-c", GENERATE], cwd=root, env=environment(), text=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    log.write(f"$ generate mutants\n{done.stdout}\n")
    if done.returncode != 0:
        raise SystemExit(f"mutant generation failed in {root}:\n{done.stdout[-3000:]}")


def mutant_names(estimates: str) -> list[str]:
    """Mutant names from ``mutmut print-time-estimates`` (lines "<ms>ms NAME" or "<no tests> NAME")."""
    return [line.split()[-1] for line in estimates.splitlines()
            if re.match(r"^(\d+ms|<no tests>) \S+__mutmut_\d+$", line.strip())]


def statuses(root: Path) -> dict[str, str]:
    out = mutmut(root, "results", "--all", "true")
    found = {}
    for line in out.splitlines():
        m = re.match(r"^\s+(\S+__mutmut_\d+): (.+)$", line)
        if m:
            found[m.group(1)] = m.group(2).strip()
    return found


def run_module(module: Module, args, log) -> dict:
    started = time.time()
    root = snapshot(module, args.workdir, args.ref)
    check_isolation(root)
    generate(root, log)
    names = mutant_names(mutmut(root, "print-time-estimates", log=log))
    if not names:
        raise SystemExit(f"mutmut generated no mutants for {module.name}")
    chosen = names
    size = min(filter(None, (args.sample, module.max_sample)), default=0)
    if size and len(names) > size:
        chosen = sorted(random.Random(f"{args.seed}:{module.name}").sample(names, size))
    run_mutants(root, chosen, args, log)
    return tally(module, root, names, chosen, started)


def run_mutants(root: Path, names: list[str], args, log) -> None:
    for i in range(0, len(names), 200):  # keep the command line short
        mutmut(root, "run", "--max-children", str(args.jobs), *names[i:i + 200], log=log)


def tally(module: Module, root: Path, names: list[str], chosen: list[str], started: float) -> dict:
    status = statuses(root)
    counts: dict[str, int] = {}
    for name in chosen:
        counts[status.get(name, "not checked")] = counts.get(status.get(name, "not checked"), 0) + 1
    killed = sum(counts.get(s, 0) for s in KILLED)
    checked = len(chosen) - counts.get("not checked", 0) - counts.get("skipped", 0)
    survivors = [n for n in chosen if status.get(n) not in KILLED + ("not checked", "skipped")]
    diffs = {n: mutmut(root, "show", n) for n in survivors}
    return {
        "module": module.name, "files": list(module.files), "tests": list(present_tests(module, root)),
        "generated": len(names), "run": len(chosen), "sampled": len(chosen) < len(names),
        "counts": counts, "killed": killed, "checked": checked,
        "score": round(killed / checked, 4) if checked else None,
        "survivors": survivors, "diffs": diffs, "chosen": chosen, "all": names,
        "seconds": round(time.time() - started, 1),
    }


def rerun_survivors(previous: dict, args, log) -> dict:
    """The survivors of an earlier run again, against the tests of ``--ref`` (after new tests)."""
    module = BY_NAME[previous["module"]]
    started = time.time()
    root = args.workdir / module.name
    # Only --new-tests (when given) come from --ref: other tests there may already test
    # source changes the snapshot does not have.
    paths = args.new_tests or ["tests"]
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", args.ref,
                              *paths, "pyproject.toml"], check=True, capture_output=True).stdout
    if not args.new_tests:
        shutil.rmtree(root / "tests")
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(root, filter="data")
    with open(root / "pyproject.toml", "a", encoding="utf-8") as f:
        f.write(mutmut_config(module, root))  # the module's test subset as it is now
    # New tests: map them to functions again. (Without the old stats mutmut keeps every
    # recorded verdict; only the survivors named below run again.)
    (root / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)
    if previous["survivors"]:
        run_mutants(root, previous["survivors"], args, log)
    result = tally(module, root, previous["all"], previous["chosen"], started)
    result["seconds"] = round(previous["seconds"] + result["seconds"], 1)
    return result


def write_reports(results: list[dict], args) -> None:
    summary = {"ref": args.ref, "commit": args.commit,
        "sample": args.sample, "seed": args.seed, "jobs": args.jobs,
        "modules": [{k: v for k, v in r.items() if k != "diffs"} for r in results]}
    if getattr(args, "rerun_of", None):
        summary["survivors_rerun_against"] = args.rerun_of
    (args.workdir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = ["# Surviving mutants", ""]
    for r in results:
        if "error" in r:
            lines += [f"## {r['module']}: failed", "", r["error"], ""]
            continue
        lines += [f"## {r['module']}: {r['killed']}/{r['checked']} killed", ""]
        for name, diff in r["diffs"].items():
            lines += [f"### {name}", "", "```diff", diff.strip(), "```", ""]
    (args.workdir / "survivors.md").write_text("\n".join(lines))


def table(results: list[dict]) -> str:
    rows = ["| module | mutants | run | killed | survived | no tests | timeout | score | time |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        if "error" in r:
            rows.append(f"| {r['module']} | failed: {r['error'][:60]} | | | | | | | |")
            continue
        c = r["counts"]
        score = "n/a" if r["score"] is None else f"{100 * r['score']:.1f} %"
        rows.append(f"| {r['module']} | {r['generated']} | {r['run']}{' (sample)' if r['sampled'] else ''}"
                    f" | {r['killed']} | {c.get('survived', 0)} | {c.get('no tests', 0)}"
                    f" | {c.get('timeout', 0)} | {score} | {r['seconds'] / 60:.1f} min |")
    done = [r for r in results if "error" not in r]
    killed = sum(r["killed"] for r in done)
    checked = sum(r["checked"] for r in done)
    if checked:
        rows.append(f"| **all** | | {sum(r['run'] for r in done)} | {killed} | | | | "
                    f"**{100 * killed / checked:.1f} %** | |")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modules", default=",".join(m.name for m in MODULES),
                        help=f"comma-separated, from: {', '.join(BY_NAME)}")
    parser.add_argument("--sample", type=int, default=0,
                        help="run a seeded random sample of N mutants per module (0: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="mutants run at once (mutmut --max-children)")
    parser.add_argument("--ref", default="HEAD", help="the commit to snapshot (default HEAD)")
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/inspectlang-mutate"))
    parser.add_argument("--rerun-survivors", action="store_true",
                        help="run the survivors of the last run in --workdir again, with the tests "
                             "of --ref (the same mutants: the score stays comparable)")
    parser.add_argument("--new-tests", nargs="*", default=[],
                        help="with --rerun-survivors: take only these test paths from --ref")
    args = parser.parse_args(argv)
    args.workdir = args.workdir.resolve()
    if args.workdir.is_relative_to(REPO):
        parser.error("--workdir must lie outside the repository")
    unknown = [n for n in args.modules.split(",") if n not in BY_NAME]
    if unknown:
        parser.error(f"unknown module(s) {', '.join(unknown)}; choose from {', '.join(BY_NAME)}")
    try:
        os.nice(19)
    except OSError:
        pass
    # One commit for every module, resolved now: HEAD moves while the run goes on.
    args.commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", args.ref + "^{commit}"],
                                 check=True, capture_output=True, text=True).stdout.strip()
    args.ref = args.commit
    args.workdir.mkdir(parents=True, exist_ok=True)
    results = []
    previous = {}
    if args.rerun_survivors:
        summary = json.loads((args.workdir / "summary.json").read_text())
        previous = {m["module"]: m for m in summary["modules"] if "error" not in m}
        args.rerun_of = summary["commit"]
    with open(args.workdir / "mutmut.log", "a", encoding="utf-8") as log:
        for name in args.modules.split(","):
            if args.rerun_survivors and name not in previous:
                continue
            print(f"mutating {name} ...", flush=True)
            try:
                if args.rerun_survivors:
                    results.append(rerun_survivors(previous[name], args, log))
                else:
                    results.append(run_module(BY_NAME[name], args, log))
            except SystemExit as failed:  # one module's failure does not lose the others
                print(f"  {name} failed: {failed}", flush=True)
                results.append({"module": name, "error": str(failed)})
                continue
            finally:
                write_reports(results, args)
            print(table(results[-1:]).splitlines()[-1], flush=True)
    print()
    print(table(results))
    print(f"\nsurvivors: {args.workdir / 'survivors.md'}; summary: {args.workdir / 'summary.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
