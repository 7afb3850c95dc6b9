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


def pid_of(n):
    """(n squared, the process that computed it): which task ran which input."""
    import os

    return n * n, os.getpid()


def test_chunks_give_the_same_results_with_several_inputs_a_task():
    one = dict(parallel.imap(pid_of, range(7), workers=2, chunk=1))
    three = dict(parallel.imap(pid_of, range(7), workers=2, chunk=3))
    assert sorted(three) == list(range(7))  # every index once, results per input
    assert {i: r[0] for i, r in one.items()} == {i: r[0] for i, r in three.items()}
    assert all(three[i][1] == three[first][1] for first in (0, 3) for i in range(first, first + 3))
    assert [i for i, _ in parallel.imap(abs, [-1, -2, -3], chunk=3)] == [0, 1, 2]  # here, in order
    assert dict(parallel.imap(abs, range(-9, 0), workers=2, chunk="auto")) == {
        i: abs(n) for i, n in enumerate(range(-9, 0))}


def test_chunk_sizes_and_bad_values():
    assert parallel.chunks("abcdefg", 3) == [(0, ["a", "b", "c"]), (3, ["d", "e", "f"]), (6, ["g"])]
    assert parallel.auto_chunk(1000, 2) == 16 and parallel.auto_chunk(40, 2) == 5
    assert parallel.auto_chunk(3, 8) == 1
    with pytest.raises(ValueError, match="chunk must be at least 1"):
        list(parallel.imap(abs, [1], chunk=0))
    assert parallel.parse_chunk("auto") == "auto" and parallel.parse_chunk("4") == 4
    with pytest.raises(UsageError, match="--chunk must be a whole number from 1"):
        parallel.parse_chunk("0")


def test_evaluate_explain_refuses_a_bad_chunk(tmp_path, capsys):
    assert main(["evaluate", "explain", "--library", str(tmp_path), "--chunk", "many",
                 "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--chunk must be a whole number from 1, or auto, not 'many'" in err
    assert "Traceback" not in err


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


def test_a_run_without_resume_leaves_no_stale_settings_for_the_next(tiny, tmp_path):
    """``--no-resume`` with other settings rewrites the settings file, so a later run with the
    earlier settings does not take the --no-resume run's records for its own."""
    library, program = tiny
    runs = tmp_path / "runs.jsonl"
    evaluate(library, ["default"], [program], 1, ("proportional",), workers=1, runs_file=runs,
             progress=False)
    evaluate(library, ["default"], [program], 1, ("proportional",), workers=1, runs_file=runs,
             progress=False, noise=0.2, resume=False)
    again = evaluate(library, ["default"], [program], 1, ("proportional",), workers=1,
                     runs_file=runs, progress=False)
    assert again.resumed == 0  # the file held noise-0.2 records: run again, not kept


def test_evaluate_control_gives_the_same_runs_in_chunks(tiny, tmp_path):
    library, program = tiny
    one, three = (evaluate(library, ["default"], [program], 3, ("proportional",), workers=2,
                           runs_file=tmp_path / f"runs{chunk}.jsonl", progress=False, chunk=chunk)
                  for chunk in (1, 3))
    assert _text(one.records) == _text(three.records)
    assert (tmp_path / "runs1.jsonl").read_text() == (tmp_path / "runs3.jsonl").read_text()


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

    # Python's own Ctrl-C handler for the test, whatever an earlier test in this process left
    # (in the suite, one sometimes left Ctrl-C ignored, and no KeyboardInterrupt came).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        started = time.monotonic()
        threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            list(parallel.imap(time.sleep, [60, 60, 60], workers=2))
        assert time.monotonic() - started < 30  # not after the running tasks' 60 s
    finally:
        signal.signal(signal.SIGINT, previous)
