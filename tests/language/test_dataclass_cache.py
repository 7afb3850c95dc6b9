"""inspectlang._dataclasses: dataclasses whose generated code comes from the user's cache folder."""

import dataclasses
import os
import subprocess
import sys
import threading
from dataclasses import KW_ONLY, field
from pathlib import Path

import pytest

from inspectlang import _dataclasses, cachedir

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache in ``tmp_path`` for this test's classes."""
    fresh = _dataclasses._CodeCache(str(tmp_path / "code.marshal"))
    monkeypatch.setattr(_dataclasses, "_CACHE", fresh)
    monkeypatch.setattr(_dataclasses, "_CACHE_READY", True)
    return fresh


def _define(decorate):
    @decorate(frozen=True)
    class Point:
        """A point."""

        x: int
        y: "int" = 0
        _: KW_ONLY
        tags: tuple = field(default=(), compare=False)
        extra: list = field(default_factory=list)

        def __post_init__(self):
            object.__setattr__(self, "tags", tuple(self.tags))

    return Point


def test_a_class_is_what_the_stdlib_decorator_makes(cache):
    ours, theirs = _define(_dataclasses.dataclass), _define(dataclasses.dataclass)
    assert "exec" not in vars(dataclasses)  # put back
    assert cache.used  # the texts went through the cache
    for name in ("__init__", "__setattr__", "__delattr__", "__eq__", "__hash__", "__repr__"):
        mine, stdlib = getattr(ours, name), getattr(theirs, name)
        assert mine.__code__ == stdlib.__code__, name
        assert mine.__annotations__ == stdlib.__annotations__, name
        assert mine.__qualname__.rsplit(".", 1)[1] == stdlib.__qualname__.rsplit(".", 1)[1]
    assert repr(ours.__dataclass_params__) == repr(theirs.__dataclass_params__)
    assert [f.name for f in dataclasses.fields(ours)] == ["x", "y", "tags", "extra"]
    point = ours(1, tags=[2])
    assert point == ours(1, tags=[3]) and point.tags == (2,)
    assert repr(point) == repr(theirs(1, tags=[2]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        point.x = 2
    assert dataclasses.replace(point, y=5) == ours(1, 5)


def test_the_plain_decorator_form_works(cache):
    @_dataclasses.dataclass
    class Plain:
        """Not frozen."""

        a: int = 1

    plain = Plain()
    plain.a = 2
    assert plain == Plain(2)


def test_the_code_is_saved_and_a_later_process_compiles_nothing(tmp_path):
    code = ("import inspectlang._dataclasses as d, inspectlang.language.ast, inspectlang.errors; "
            "print(d._CACHE.missed, len(d._CACHE.used))")
    env = {**os.environ, cachedir.ENV: str(tmp_path), "PYTHONPATH": str(REPO)}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, cwd=REPO) for _ in range(2)]
    first, second = (run.stdout.split() for run in runs)
    assert first[0] == "True" and second == ["False", first[1]], [r.stderr for r in runs]
    (saved,) = tmp_path.glob("dataclass-code-*.marshal")
    assert not list(tmp_path.glob("*.tmp"))


def test_a_damaged_or_foreign_file_only_means_compiling(cache):
    Path(cache.path).write_bytes(b"not marshal data")
    assert _define(_dataclasses.dataclass)(1).x == 1 and cache.missed
    cache.save()
    assert isinstance(_dataclasses._read(cache.path), dict) and _dataclasses._read(cache.path)
    Path(cache.path).write_bytes(__import__("marshal").dumps({"x": 1}))  # not a code object
    again = _dataclasses._CodeCache(cache.path)
    assert type(again.code("x = 1")).__name__ == "code"


def test_switched_off_it_is_the_stdlib_decorator(monkeypatch):
    monkeypatch.setattr(_dataclasses, "_CACHE", None)
    monkeypatch.setattr(_dataclasses, "_CACHE_READY", True)
    Point = _define(_dataclasses.dataclass)
    assert Point(1) == Point(1, 0) and "exec" not in vars(dataclasses)


def test_another_threads_exec_is_not_cached(cache):
    namespace = {}
    worker = threading.Thread(target=_dataclasses._exec, args=("y = 2", {}, namespace))
    worker.start()
    worker.join()
    assert namespace == {"y": 2} and not cache.used
