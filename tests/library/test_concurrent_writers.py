"""Two writers on one library (issue 18, item 12): no lost update. Saves take the folder's
lock and merge onto what another process wrote meanwhile; a command that wants the
library to itself gets a clear message naming the holder."""

import dataclasses
import subprocess
import sys
import textwrap
import time

import pytest

from inspectlang.errors import LibraryError
from inspectlang.library import Library, library_lock, update_library

PAIRS = [("origin", "1")] + [(str(i), str(i + 1)) for i in range(1, 25)]


@pytest.fixture
def folder(tmp_path):
    Library.from_transitions(PAIRS).save(tmp_path)
    return tmp_path


def _with_model(library, pair):
    """What `train` does after each model: point the controller at its file and save."""
    controllers = dict(library.controllers)
    controllers[pair] = dataclasses.replace(controllers[pair], model=f"models/{'-'.join(pair)}.pt")
    return dataclasses.replace(library, controllers=controllers)


def test_two_loaded_copies_keep_each_others_changes(folder):
    first, second = Library.load(folder), Library.load(folder)
    _with_model(first, ("1", "2")).save(folder)
    _with_model(second, ("2", "3")).save(folder)  # loaded before the first save
    models = {k: c.model for k, c in Library.load(folder).controllers.items() if c.model}
    assert models == {("1", "2"): "models/1-2.pt", ("2", "3"): "models/2-3.pt"}


def test_a_change_that_no_longer_fits_is_a_clear_error(folder):
    mine = Library.load(folder)
    theirs = Library.from_transitions([("origin", "1")])
    theirs.save(folder)  # another command rebuilt the library with fewer goals
    with pytest.raises(LibraryError, match="changed while this command ran"):
        _with_model(mine, ("7", "8")).save(folder)


_WRITER = textwrap.dedent("""
    import dataclasses, sys
    from inspectlang.library import Library
    folder, first = sys.argv[1], int(sys.argv[2])
    library = Library.load(folder)
    for i in range(first, 25, 2):  # this process's transitions, saved one at a time
        pair = (str(i), str(i + 1))
        controllers = dict(library.controllers)
        controllers[pair] = dataclasses.replace(controllers[pair], model=f"models/{i}.pt")
        library = dataclasses.replace(library, controllers=controllers)
        library.save(folder)
""")


def test_two_processes_saving_at_once_lose_nothing(folder):
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER, str(folder), str(first)])
               for first in (1, 2)]
    assert [w.wait(timeout=120) for w in writers] == [0, 0]
    models = {k for k, c in Library.load(folder).controllers.items() if c.model}
    assert models == set(PAIRS[1:])


_HOLDER = textwrap.dedent("""
    import sys, time
    from inspectlang.library import library_lock
    with library_lock(sys.argv[1], purpose="inspectlang train"):
        print("locked", flush=True)
        time.sleep(30)
""")


def test_a_held_lock_stops_a_second_command_with_the_holders_pid(folder):
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        began = time.monotonic()
        with pytest.raises(LibraryError) as caught:
            with library_lock(folder, wait=0.3):
                pass
        assert time.monotonic() - began < 5
        err = caught.value
        assert f"in use by pid {holder.pid} (inspectlang train)" in err.message
        assert err.file == str(folder.resolve()) and "waited 0.3 s" in err.hint
        assert Library.load(folder).controllers  # reading needs no lock
    finally:
        holder.kill()
        holder.wait()
    with library_lock(folder, wait=5):  # freed when its holder dies
        pass


def test_the_lock_is_reentrant_so_a_holder_can_save(folder):
    with library_lock(folder, wait=0, purpose="training"):
        with library_lock(folder, wait=0):
            _with_model(Library.load(folder), ("1", "2")).save(folder)
    assert Library.load(folder).controllers[("1", "2")].model == "models/1-2.pt"


def test_update_library_reads_changes_and_saves_under_the_lock(folder):
    updated = update_library(folder, lambda lib: _with_model(lib, ("3", "4")))
    assert updated.controllers[("3", "4")].model == "models/3-4.pt"
    assert Library.load(folder).controllers[("3", "4")].model == "models/3-4.pt"
