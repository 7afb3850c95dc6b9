"""Content-addressed pipeline stages: a stage reruns only when its inputs changed.

A stage writes its files into ``OUT/<name>/`` and, last of all, a manifest
holding its cache key, a JSON summary and the content hash of every file it
wrote. Its key hashes its parameters and the current content of the files of
the stages it depends on, so editing a demonstration reruns every stage after
the one that recorded it, while a stage interrupted half-way (no manifest)
simply runs again.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from inspectlang.fileio import write_atomic

MANIFEST = "manifest.json"


def file_digest(path: Path) -> str:
    """The SHA-256 hex digest of the file's contents."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass
class StageResult:
    name: str
    summary: dict[str, Any]
    folder: Path
    cached: bool
    files: dict[str, str] = field(default_factory=dict)  # relative path -> sha256
    # How long the stage took when it ran, and on what machine (see :func:`machine`): a
    # cached result keeps the measurement of the run that made it (None in old manifests).
    seconds: float | None = None
    machine: str | None = None


@dataclass
class Stage:
    name: str
    title: str
    run: Callable[["StageContext"], dict[str, Any]]
    after: tuple[str, ...] = ()
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class StageContext:
    folder: Path
    params: dict[str, Any]
    inputs: dict[str, StageResult]

    def input(self, name: str) -> StageResult:
        """The result of the earlier stage ``name``."""
        return self.inputs[name]


class Pipeline:
    """Runs stages in order, reusing a stage's outputs while its key is unchanged."""

    def __init__(self, out: Path, version: str):
        self.out = Path(out)
        self.version = version
        self.results: dict[str, StageResult] = {}

    def key(self, stage: Stage) -> str:
        """The stage's cache key: a hash of its name, the version, its params and the current files
        of the stages it comes after."""
        material = {
            "stage": stage.name,
            "version": self.version,
            "params": stage.params,
            "inputs": {name: self._current_files(self.results[name]) for name in stage.after},
        }
        text = json.dumps(material, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def _current_files(self, result: StageResult) -> dict[str, str]:
        return {rel: file_digest(result.folder / rel) for rel in sorted(result.files)
                if (result.folder / rel).is_file()}

    def run(self, stage: Stage, *, force: bool = False) -> StageResult:
        """Run ``stage``, or reuse its outputs when its manifest holds the same key (unless
        ``force``); returns its result (files, digests and the seconds it took)."""
        folder = self.out / stage.name
        key = self.key(stage)
        cached = None if force else self._load_manifest(folder, key)
        if cached is not None:
            self.results[stage.name] = cached
            return cached
        folder.mkdir(parents=True, exist_ok=True)
        (folder / MANIFEST).unlink(missing_ok=True)
        context = StageContext(folder, stage.params, {n: self.results[n] for n in stage.after})
        started = time.perf_counter()
        summary = stage.run(context)
        seconds = round(time.perf_counter() - started, 2)
        files = {str(p.relative_to(folder)): file_digest(p) for p in sorted(folder.rglob("*"))
                 if p.is_file() and p.name != MANIFEST}
        manifest = {"key": key, "summary": summary, "files": files, "seconds": seconds,
                    "machine": machine()}
        write_atomic(folder / MANIFEST, json.dumps(manifest, indent=2, default=str))
        result = StageResult(stage.name, summary, folder, cached=False, files=files,
                             seconds=seconds, machine=machine())
        self.results[stage.name] = result
        return result

    def _load_manifest(self, folder: Path, key: str) -> StageResult | None:
        try:
            manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if manifest.get("key") != key:
            return None
        files = manifest.get("files", {})
        if not all((folder / rel).is_file() for rel in files):
            return None
        return StageResult(folder.name, manifest.get("summary", {}), folder, cached=True, files=files,
                           seconds=manifest.get("seconds"), machine=manifest.get("machine"))


def machine() -> str:
    """The machine timings come from, in one line: system, processor, CPUs this process may
    use, and the Python version."""
    import os
    import platform

    from inspectlang.words import plural

    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return (f"{platform.system()} {platform.release()} {platform.machine()}, {_processor()}, "
            f"{plural(cpus, 'CPU')}, Python {platform.python_version()}")


def _processor() -> str:
    import platform

    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    return " ".join(line.split(":", 1)[1].split())
    except OSError:
        pass
    return platform.processor() or "unknown processor"
