"""The ray backend on a local Ray with 2 CPUs: the same results as local, bit for bit, and a
worker killed mid-task loses and duplicates nothing (Ray runs its task again)."""

import logging
import math
import os
import signal
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the ray backend needs Ray: pip install 'inspectlang[ray]'")

from inspectlang import parallel  # noqa: E402
from inspectlang.cli import main  # noqa: E402

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray (2 CPUs) for the whole file; the seam reuses it and leaves it running."""
    os.environ.pop("RAY_ADDRESS", None)
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    yield
    ray.shutdown()


def test_ray_yields_every_index_once_and_raises_a_task_error_as_itself():
    assert dict(parallel.imap(math.factorial, range(6), backend="ray")) == {
        n: math.factorial(n) for n in range(6)}
    with pytest.raises(ValueError):
        list(parallel.imap(math.factorial, [3, -1], backend="ray", workers=1))
    assert ray.is_initialized()  # not the seam's to shut down: it did not start it


def test_ray_chunks_give_the_same_results_per_input():
    one = dict(parallel.imap(math.factorial, range(7), backend="ray", chunk=1))
    assert dict(parallel.imap(math.factorial, range(7), backend="ray", chunk=3)) == one
    assert sorted(one) == list(range(7))


def test_evaluate_control_gives_the_same_files_on_both_backends(tiny, tmp_path):
    library, program = tiny
    outputs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        assert main(["evaluate", "control", "--library", str(library), "--programs", str(program),
                     "--rigs", "default", "--seeds", "2", "--controllers", "proportional",
                     "--workers", "2", "--backend", backend, "--out", str(out),
                     "--no-progress"]) == 0
        outputs[backend] = {name: (out / name).read_bytes() for name in ("runs.jsonl", "control.md")}
    assert outputs["local"] == outputs["ray"]
    assert outputs["ray"]["runs.jsonl"].count(b"\n") == 2


def _task_workers() -> list[int]:
    """Ray worker processes running one of the seam's tasks (titled ray::_call)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "cmdline").read_bytes().startswith(b"ray::_call"):
                    pids.append(int(entry.name))
            except OSError:
                pass
    return pids


def test_a_worker_killed_mid_task_loses_and_duplicates_nothing():
    killed = []

    def kill_one():
        deadline = time.monotonic() + 20
        while not killed and time.monotonic() < deadline:
            pids = _task_workers()
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.1)

    killer = threading.Thread(target=kill_one)
    killer.start()
    indexes = [i for i, _ in parallel.imap(time.sleep, [1.5] * 4, backend="ray", workers=2)]
    killer.join()
    assert killed, "no task worker was found to kill"
    assert sorted(indexes) == [0, 1, 2, 3]


def test_demo_batch_records_the_same_demonstrations_on_ray(tmp_path):
    import numpy as np

    from inspectlang.sim.demo import Demonstration

    args = ["demo", "batch", "--rigs", "default", "--route", "1 2", "--count", "2", "--no-progress"]
    assert main(args + ["--jobs", "1", "-o", str(tmp_path / "local")]) == 0
    assert main(args + ["--backend", "ray", "-o", str(tmp_path / "ray")]) == 0
    for name in ("default-s0.npz", "default-s1.npz"):
        here, there = (Demonstration.load(tmp_path / side / name) for side in ("local", "ray"))
        assert np.array_equal(here.pose, there.pose) and np.array_equal(here.t, there.t)


def test_train_gives_the_same_weights_on_ray(labelled, tmp_path):
    import shutil

    from tests.parallel.conftest import TINY_TRAINING, model_digests

    digests = {}
    for backend in ("local", "ray"):  # local: here, one transition after another
        library = tmp_path / backend
        shutil.copytree(labelled, library)
        assert main(["train", str(library), *TINY_TRAINING, "--backend", backend]) == 0
        digests[backend] = model_digests(library)
    assert digests["local"] == digests["ray"]


@pytest.mark.skipif(not os.environ.get("INSPECTLANG_SLOW_TESTS"),
                    reason="about 100 s (a cold Ray worker imports torch and compiles SIS): "
                           "set INSPECTLANG_SLOW_TESTS=1; the seam's backend independence is "
                           "tested on evaluate control and demo batch in every run")
def test_evaluate_inference_scores_the_same_on_ray(tmp_path):
    import json

    outputs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        assert main(["evaluate", "inference", "--rigs", "default", "--seeds", "1", "--particles",
                     "100", "--route-length", "2", "--backend", backend, "--out", str(out),
                     "--no-progress"]) == 0
        scores = json.loads((out / "scores.json").read_text())
        outputs[backend] = [{k: v for k, v in s.items() if k != "seconds"} for s in scores]
    assert outputs["local"] == outputs["ray"] and len(outputs["ray"]) == 3
