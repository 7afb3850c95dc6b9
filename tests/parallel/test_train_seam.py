"""`train --model transition` through the execution seam: one task per transition, the same
weights bit for bit whatever the worker count, and library.toml updated under its lock so that
writers side by side lose no entry."""

import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from inspectlang.cli import main
from inspectlang.library import Library
from tests.parallel.conftest import TINY_TRAINING, model_digests


def _train(labelled, folder, *more) -> dict[str, str]:
    """Train a copy of ``labelled`` in ``folder`` with the CLI; the models' sha256."""
    shutil.copytree(labelled, folder)
    assert main(["train", str(folder), *TINY_TRAINING, *more]) == 0
    models = {pair: c.model for pair, c in Library.load(folder).controllers.items()}
    assert models == {("origin", "1"): None, ("1", "2"): "models/1-2.pt",
                      ("2", "3"): "models/2-3.pt"}  # each task's model, none lost
    return model_digests(folder)


def test_the_same_weights_here_and_on_two_workers(labelled, tmp_path, capsys):
    here = _train(labelled, tmp_path / "here")
    assert "1->2: 32 of 40 pairs" in capsys.readouterr().out
    assert _train(labelled, tmp_path / "two", "--workers", "2") == here


@pytest.mark.skipif(not os.environ.get("INSPECTLANG_SLOW_TESTS"),
                    reason="about 8 s more (a worker process imports torch): set "
                           "INSPECTLANG_SLOW_TESTS=1; two workers are compared in every run")
def test_the_same_weights_on_one_worker(labelled, tmp_path):
    assert _train(labelled, tmp_path / "one", "--workers", "1") == \
        _train(labelled, tmp_path / "here")


@pytest.mark.parametrize("flags, says, hint", [
    (["--workers", "2"], "the shared model is one training", "add --model transition"),
    (["--backend", "ray"], "the shared model is one training", "add --model transition"),
    (["--model", "transition", "--workers", "0"], "--workers must be at least 1", "leave it out"),
    (["--model", "transition", "--address", "auto"], "--address names a Ray cluster",
     "add --backend ray"),
])
def test_train_refuses_workers_it_cannot_use_before_any_work(tmp_path, capsys, flags, says, hint):
    if "ray" in flags:
        pytest.importorskip("ray")  # without it, --backend ray says to install it first
    assert main(["train", str(tmp_path / "nowhere"), *flags]) == 2
    err = capsys.readouterr().err
    assert says in err and hint in err and "Traceback" not in err


_WRITER = textwrap.dedent("""
    import dataclasses, sys
    from inspectlang.library import ControllerSpec, update_library
    folder, first = sys.argv[1], int(sys.argv[2])

    def add(pair):
        def change(library):
            return dataclasses.replace(library, controllers={**library.controllers,
                                                             pair: ControllerSpec(*pair)})
        return change

    for i in range(first, 24, 2):  # this process's new controllers, one update at a time
        update_library(folder, add((str(i), str(i + 2))))
""")


def test_two_processes_adding_controllers_at_once_lose_none(tmp_path):
    pairs = [("origin", "1")] + [(str(i), str(i + 1)) for i in range(1, 26)]
    Library.from_transitions(pairs).save(tmp_path)
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path), str(first)])
               for first in (1, 2)]
    assert [w.wait(timeout=120) for w in writers] == [0, 0]
    added = {(str(i), str(i + 2)) for i in range(1, 24)}
    assert set(Library.load(tmp_path).controllers) == set(pairs) | added
