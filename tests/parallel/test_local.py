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

    # Python's own Ctrl-C handler for the test, whatever this process was started with: a shell
    # without job control starts `cmd &` with SIGINT ignored, and so every process below it,
    # xdist's workers too (then no KeyboardInterrupt came). No test leaves it changed any more
    # (tests/conftest.py checks), and interrupts_ignored puts it back even when that raises.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    press = threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGINT))
    try:
        started = time.monotonic()
        press.start()
        with pytest.raises(KeyboardInterrupt):
            list(parallel.imap(time.sleep, [60, 60, 60], workers=2))
        assert time.monotonic() - started < 30  # not after the running tasks' 60 s
    finally:
        press.cancel()  # a test that failed early must not leave a Ctrl-C to a later test
        signal.signal(signal.SIGINT, previous)


# --- Ctrl-C at the worst moments: no worker may outlive it --------------------------------

_SCENARIO = """\
import multiprocessing, signal, sys, time
from inspectlang import parallel
import multiprocessing.popen_spawn_posix as popen
import multiprocessing.process as process

if __name__ == "__mp_main__" and {slow_worker}:  # a worker importing this file: a slow start
    time.sleep(1.5)


def delay():  # where the parent is told to press Ctrl-C (once the worker has started up)
    print("now", flush=True)
    time.sleep(2.5)


if __name__ == "__main__":
    # Python's own Ctrl-C, as from a terminal, whatever the suite's launcher left (a shell
    # without job control starts `cmd &` with SIGINT ignored, and so every process below it)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if {slow_worker}:  # the workers have time to die of Ctrl-C before they are stopped
        terminate = process.BaseProcess.terminate
        process.BaseProcess.terminate = lambda self: (time.sleep(0.5), terminate(self))
    if {where!r} == "start":  # the worker started, not yet in the pool's books
        start = process.BaseProcess.start
        process.BaseProcess.start = lambda self: (start(self), delay())
    elif {where!r} == "launch":  # the child launched, not yet in multiprocessing's books
        launch = popen.Popen._launch
        popen.Popen._launch = lambda self, obj: (launch(self, obj), delay())
    print("started", flush=True)
    try:
        for _ in parallel.imap(time.sleep, [60, 60, 60], workers=2):
            pass
    except KeyboardInterrupt:
        print("interrupted", len(multiprocessing.active_children()), flush=True)
        sys.exit(130)
"""


def _interrupted_scenario(tmp_path, where: str, slow_worker: bool = False):
    """Run the scenario in a session of its own and Ctrl-C it 1.5 s after it says "now"
    (``where`` names the moment), or else (``slow_worker``) 0.8 s in, while the workers are
    still starting up, to the whole process group, as a terminal does. Returns (returncode,
    stdout, stderr, seconds from Ctrl-C to exit, processes of the session still running)."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = tmp_path / "interrupted.py"
    script.write_text(_SCENARIO.format(where=where, slow_worker=slow_worker), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "started"
        if slow_worker:
            time.sleep(0.8)
            started = time.monotonic()
            os.killpg(proc.pid, signal.SIGINT)
        else:
            assert proc.stdout.readline().strip() == "now"
            time.sleep(1.5)  # the worker is waiting for a task by now
            started = time.monotonic()
            proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:  # it hung, or a worker holds its output open
            out, err = "(hung)", ""
        took = time.monotonic() - started
        return proc.returncode, out, err, took, _left_running(proc.pid)
    finally:
        _kill_session(proc)


def _left_running(session: int) -> list[str]:
    """The session's processes still running 5 s on (multiprocessing's resource tracker ends
    once every process using it has, a moment after them)."""
    import time

    deadline = time.monotonic() + 5
    while _session_processes(session) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _session_processes(session)


def _kill_session(proc) -> None:
    """Whatever of the test's process session is left, killed and reaped."""
    import os
    import signal

    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


def _session_processes(session: int) -> list[str]:
    """The processes of a session still running (zombies, which its parent no longer reaps
    once it has exited, are not running)."""
    from pathlib import Path

    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) == session and fields[0] != "Z":  # fields: state, ppid, pgrp, sid
                found.append(f"{entry.name} {(entry / 'cmdline').read_bytes()[:80]!r}")
        except (OSError, IndexError, ValueError):
            pass
    return found


LINUX = pytest.mark.skipif(__import__("sys").platform != "linux",
                           reason="process groups, SIGINT, /proc")


@LINUX
@pytest.mark.parametrize("where", ["start", "launch"])
def test_ctrl_c_while_a_worker_is_being_started_leaves_no_worker(tmp_path, where):
    """Ctrl-C cut the pool's start of a worker in two: the worker ran on, in nobody's books,
    and either Python waited for it at exit for ever ("start") or it outlived the command
    ("launch"). Ctrl-C is now held back until the worker is in the pool's books."""
    rc, out, err, took, left = _interrupted_scenario(tmp_path, where)
    assert (rc, out.split()) == (130, ["interrupted", "0"]) and "Traceback" not in err, err
    assert took < 15 and left == [], (took, left)


@LINUX
def test_a_terminals_ctrl_c_while_workers_start_up_stops_them_quietly(tmp_path):
    """A terminal's Ctrl-C reaches the workers too; one still starting up (before its init
    ignores Ctrl-C) died of it with a traceback. Workers now start with SIGINT blocked."""
    rc, out, err, took, left = _interrupted_scenario(tmp_path, "none", slow_worker=True)
    assert (rc, out.split()) == (130, ["interrupted", "0"]) and "Traceback" not in err, err
    assert took < 15 and left == [], (took, left)


def ignore_sigterm(folder):
    """A worker's init that ignores SIGTERM (as code with a handler of its own may), then says
    it is ready."""
    import os
    import signal
    from pathlib import Path

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    (Path(folder) / str(os.getpid())).touch()


@pytest.mark.timeout(60)
def test_ctrl_c_kills_a_worker_that_ignores_sigterm(tmp_path):
    """_stop waited for ever for a worker that ignores SIGTERM; it is now killed."""
    import functools
    import multiprocessing
    import os
    import signal
    import threading
    import time

    done = threading.Event()

    def press_when_ready():  # Ctrl-C once both workers ignore SIGTERM
        deadline = time.monotonic() + 30
        while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < deadline:
            if done.wait(0.05):
                return  # the test is over: no Ctrl-C for a later one
        os.kill(os.getpid(), signal.SIGINT)

    before = set(multiprocessing.active_children())
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    presser = threading.Thread(target=press_when_ready, daemon=True)
    try:
        presser.start()
        with pytest.raises(KeyboardInterrupt):
            list(parallel.imap(time.sleep, [60, 60], workers=2,
                               worker_init=functools.partial(ignore_sigterm, str(tmp_path))))
        stopped = time.monotonic()
    finally:
        done.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    pids = [int(p.name) for p in tmp_path.iterdir()]
    assert len(pids) == 2
    assert set(multiprocessing.active_children()) - before == set()
    for pid in pids:  # reaped: not even a zombie of this process is left
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)
    assert time.monotonic() - stopped < 5


def test_a_ctrl_c_pressed_again_before_it_is_held_off_still_stops_the_workers(monkeypatch):
    """Pressed twice, Ctrl-C once came again while the first unwound, before _stop held it
    off: _stop never ran and the workers were left running. It runs (again) to the end, and
    the second Ctrl-C is raised after."""
    calls = []

    def stop(pool, context):
        calls.append(pool)
        if len(calls) == 1:
            raise KeyboardInterrupt  # as a Ctrl-C pending when it began

    monkeypatch.setattr(parallel, "_stop", stop)
    with pytest.raises(KeyboardInterrupt):
        parallel._stop_surely("pool", "context")
    assert calls == ["pool", "pool"]


def test_ctrl_c_is_not_left_ignored_when_putting_its_handler_back_raises():
    """``signal.signal`` first runs the handlers of signals pending; when one raises (a test's
    timeout, say), it sets nothing, and Ctrl-C stayed ignored for the rest of the process."""
    import signal

    real, calls = signal.signal, []

    def signal_with_a_pending_handler_raising(signum, handler):
        calls.append(handler)
        if len(calls) == 2:  # putting the handler back
            raise RuntimeError("a pending signal's handler raised")
        return real(signum, handler)

    before = signal.getsignal(signal.SIGINT)
    signal.signal = signal_with_a_pending_handler_raising
    try:
        with pytest.raises(RuntimeError, match="pending"):
            with parallel.interrupts_ignored():
                assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal = real
    assert signal.getsignal(signal.SIGINT) is before and len(calls) == 3


@LINUX
@pytest.mark.timeout(120)
def test_sigterm_to_the_command_alone_stops_its_workers_and_keeps_what_finished(tiny, tmp_path):
    """`kill PID` (SIGTERM to the main process only, as a job scheduler sends) killed the command
    at once and left its worker processes running their tasks, orphaned. It now stops as
    Ctrl-C does: the finished runs are kept, the workers are stopped, and the status is 143."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    library, program = tiny
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "inspectlang", "evaluate", "control", "--library", str(library),
         "--programs", str(program), "--rigs", "default", "--seeds", "400",
         "--controllers", "proportional", "--workers", "2", "--no-progress", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        start_new_session=True)
    try:
        runs = out / "runs.jsonl"
        deadline = time.monotonic() + 60
        while not (runs.is_file() and runs.read_text().count("\n") >= 2):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 143 and "Traceback" not in err, err
        assert _left_running(proc.pid) == []
        kept = [json.loads(line) for line in runs.read_text().splitlines()]
        assert 2 <= len(kept) < 400 and len({r["seed"] for r in kept}) == len(kept)
    finally:
        _kill_session(proc)


_CUT_SHORT = """\
import multiprocessing, signal, sys, time
from concurrent.futures import _base
from inspectlang import parallel

if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)

    def terminated(signum, frame):  # as the command line's own handler does
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, terminated)
    enter, calls = _base._AcquireFutures.__enter__, []

    def enter_cut_short(self):  # the signal comes with one future's lock taken, the rest not
        calls.append(self)
        if len(calls) != 2:
            return enter(self)
        futures = iter(self.futures)
        next(futures)._condition.acquire()
        signal.raise_signal(signal.{signal_name})
        for future in futures:
            future._condition.acquire()

    _base._AcquireFutures.__enter__ = enter_cut_short
    try:
        for _ in parallel.imap(time.sleep, [0.3] * 12, workers=2):
            pass
    except KeyboardInterrupt:
        print("interrupted", len(multiprocessing.active_children()), flush=True)
        sys.exit(130)
"""


@LINUX
@pytest.mark.timeout(120)
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_the_pools_own_locking_is_taken_after_it(tmp_path, signal_name):
    """Ctrl-C or SIGTERM raised while the pool's wait held one future's lock and not yet the
    others left that lock held for good. The pool's manager thread then waited on it for ever,
    and so did Python's exit, which joins that thread: the command printed its table and hung
    (CI caught it, one run in about forty). Both signals are now held back inside the pool's
    code and taken as it returns."""
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = tmp_path / "cut_short.py"
    script.write_text(_CUT_SHORT.format(signal_name=signal_name), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    try:
        started = time.monotonic()
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            out, err = "(hung)", ""
        assert (proc.returncode, out.split()) == (130, ["interrupted", "0"]), (out, err)
        assert "Traceback" not in err and time.monotonic() - started < 20, err
        assert _left_running(proc.pid) == []
    finally:
        _kill_session(proc)


def test_a_signal_held_back_is_taken_as_the_block_ends_and_handlers_are_put_back():
    import signal

    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        reached = []
        with pytest.raises(KeyboardInterrupt):
            with parallel._interrupts_deferred():
                signal.raise_signal(signal.SIGINT)
                reached.append("the rest of the block")
        assert reached == ["the rest of the block"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        with parallel._interrupts_deferred():  # nothing came: nothing is raised
            pass
    finally:
        signal.signal(signal.SIGINT, before)


def test_every_held_back_signal_is_put_back_even_when_putting_one_back_raises():
    import signal

    real, calls = signal.signal, []

    def signal_with_a_pending_handler_raising(signum, handler):
        calls.append(signum)
        if len(calls) == 3:  # putting the first handler back
            raise RuntimeError("a pending signal's handler raised")
        return real(signum, handler)

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    mine = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: lambda *_: None}
    for signum, handler in mine.items():
        real(signum, handler)
    signal.signal = signal_with_a_pending_handler_raising
    try:
        with pytest.raises(RuntimeError, match="pending"):
            with parallel._interrupts_deferred():
                pass
        assert {s: signal.getsignal(s) for s in mine} == mine
    finally:
        signal.signal = real
        for signum, handler in before.items():
            signal.signal(signum, handler)
