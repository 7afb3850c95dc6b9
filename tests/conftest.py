"""Shared test settings: hypothesis profiles and single-threaded numeric libraries."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("default")


# Tests that run long on a 2-core machine by design (training, whole tours, recorded
# demonstrations) get an explicit longer timeout than the 240 s of pyproject.toml.
# Keys are node-id prefixes; a @pytest.mark.timeout(N) on the test itself wins.
SLOW_TESTS = {
    "tests/tour/": 900,
    "tests/control/test_train.py": 900,
    "tests/control/test_end_to_end.py": 900,
    "tests/control/test_evaluate.py": 900,
    "tests/explain/test_evaluate.py": 900,
    "tests/inference/test_real_demos.py": 900,
    "tests/inference/test_pipeline_synthetic.py": 900,
    "tests/inference/test_attribution.py": 900,
}


def pytest_collection_modifyitems(config, items):
    import pytest

    for item in items:
        seconds = next((s for prefix, s in SLOW_TESTS.items() if item.nodeid.startswith(prefix)), None)
        if seconds is not None:
            item.add_marker(pytest.mark.timeout(seconds))


@pytest.fixture(autouse=True)
def _ctrl_c_handler_kept():
    """Each test leaves Ctrl-C's handler as it found it. One left ignored or replaced takes
    KeyboardInterrupt away from every later test in the same process (an xdist worker runs
    many files), which then fail far from the cause; this fails the test that left it, and
    puts the handler back. (A suite started with SIGINT already ignored, as a shell without
    job control starts `cmd &`, is the launcher's doing and passes: tests that need Ctrl-C
    install Python's own handler for their duration.)"""
    import signal
    import threading

    before = signal.getsignal(signal.SIGINT)
    yield
    after = signal.getsignal(signal.SIGINT)
    if after is not before and threading.current_thread() is threading.main_thread():
        if before is not None:  # None: a handler set outside Python, which cannot be put back
            signal.signal(signal.SIGINT, before)
        pytest.fail(f"the test left SIGINT's handler {after!r}; it was {before!r}", pytrace=False)
