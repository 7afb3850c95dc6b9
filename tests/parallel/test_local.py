"""The execution seam's local backend, and resumable evaluations (no Ray needed)."""

import json
import math
from dataclasses import asdict

import pytest

from inspectlang import parallel
from inspectlang.cli import main
from inspectlang.errors import UsageError
from inspectlang.evaluate.control import evaluate


def _text(records):  # deviation is NaN without demonstrations, and NaN != NaN
    return [json.dumps(asdict(r)) for r in records]


def test_in_process_map_runs_in_order():
    assert list(parallel.imap(math.factorial, [3, 4, 5])) == [(0, 6), (1, 24), (2, 120)]


def test_process_pool_yields_every_index_once():
    results = dict(parallel.imap(math.factorial, range(6), workers=2))
    assert results == {n: math.factorial(n) for n in range(6)}


def test_a_task_error_is_raised_as_itself():
    with pytest.raises(ValueError):
        list(parallel.imap(math.factorial, [3, -1], workers=2))


def test_backend_and_address_are_checked():
    with pytest.raises(UsageError, match="unknown backend"):
        parallel.check_backend("dask")
    with pytest.raises(UsageError, match="--address names a Ray cluster"):
        parallel.check_backend("local", "auto")


def test_an_interrupted_evaluation_resumes_and_runs_only_the_rest(tiny, tmp_path):
    library, program = tiny
    runs = tmp_path / "runs.jsonl"
    first = evaluate(library, ["default"], [program], 2, ("proportional",), workers=1,
                     runs_file=runs, progress=False)
    assert [r.seed for r in first.records] == [0, 1] and first.resumed == 0
    lines = runs.read_text().splitlines()
    runs.write_text(lines[1] + "\n" + lines[0][:40])  # seed 1, then a line cut short by a kill
    again = evaluate(library, ["default"], [program], 3, ("proportional",), workers=1,
                     runs_file=runs, progress=False)
    assert again.resumed == 1 and [r.seed for r in again.records] == [0, 1, 2]
    assert _text(again.records[:2]) == _text(first.records)  # seed 0 ran again, seed 1 kept
    assert [json.loads(line)["seed"] for line in runs.read_text().splitlines()] == [0, 1, 2]
    other = evaluate(library, ["default"], [program], 1, ("proportional",), workers=1,
                     runs_file=runs, progress=False, noise=0.2)  # other settings: afresh
    assert other.resumed == 0 and len(runs.read_text().splitlines()) == 1


def test_evaluate_control_refuses_an_address_without_ray(tiny, tmp_path, capsys):
    library, program = tiny
    assert main(["evaluate", "control", "--library", str(library), "--programs", str(program),
                 "--rigs", "default", "--seeds", "1", "--address", "auto",
                 "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert "add --backend ray" in capsys.readouterr().err


def test_ctrl_c_stops_the_worker_processes_at_once():
    import os
    import signal
    import threading
    import time

    started = time.monotonic()
    threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        list(parallel.imap(time.sleep, [60, 60, 60], workers=2))
    assert time.monotonic() - started < 30  # not after the running tasks' 60 s
