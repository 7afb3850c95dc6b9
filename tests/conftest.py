"""Shared test settings: hypothesis profiles and single-threaded numeric libraries."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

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
