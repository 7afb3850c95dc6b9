"""Demonstration files: 10 Hz arrays plus JSON metadata (rig, seed, operator, ground truth) in one .npz.

This module owns the format (``FORMAT``, ``VERSION``, the arrays ``ARRAYS`` and the metadata):
``Demonstration.save`` writes it, ``Demonstration.load`` / ``from_bytes`` read and validate
it, ``copy_file`` copies one; nothing else opens a demonstration file.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from inspectlang.errors import DemoError, RigError
from inspectlang.fileio import atomic_path
from inspectlang.sim.physics import Action
from inspectlang.sim.rig import Rig

FORMAT = "inspectlang-demo"
VERSION = 1
ARRAYS = ("t", "pose", "velocity", "action")
_ACTION_CODES = {int(a) for a in Action}


@dataclass(frozen=True)
class Truth:
    """What the simulator knows and inference must not read: for evaluation and tests only."""

    route: tuple[str, ...] = ()
    arrivals: tuple[tuple[str, float], ...] = ()  # (goal, time first inside it), in route order
    collisions: int = 0
    collision_events: tuple[tuple[float, str], ...] = ()  # (time, what was hit)

    def to_json(self) -> dict[str, Any]:
        """The truth as the demonstration's metadata stores it."""
        return {"route": list(self.route), "arrivals": [list(a) for a in self.arrivals],
                "collisions": self.collisions,
                "collision_events": [list(e) for e in self.collision_events]}

    @classmethod
    def from_json(cls, data: Any) -> "Truth":
        """The truth stored in a demonstration's metadata (``to_json``'s inverse)."""
        return cls(tuple(str(g) for g in data.get("route", ())),
                   tuple((str(g), float(t)) for g, t in data.get("arrivals", ())),
                   int(data.get("collisions", 0)),
                   tuple((float(t), str(w)) for t, w in data.get("collision_events", ())))


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One recorded run at 10 Hz.

    Sample i holds the time ``t[i]`` (s, from 0), the pose ``pose[i]`` = (x, y, theta) with
    theta continuous (unwrapped, radians), the world-frame velocity ``velocity[i]`` =
    (vx, vy, omega), and the operator's ``action[i]`` (an :class:`Action` code, -1 for a
    continuous command) applied from t[i] to t[i+1]. Arrays are read-only.
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    action: np.ndarray
    rig: Rig
    seed: int | None = None
    operator: str = "scripted"
    truth: Truth = Truth()
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        arrays = _validated({"t": self.t, "pose": self.pose, "velocity": self.velocity,
                             "action": self.action}, "<demonstration>")
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.t[-1] - self.t[0])

    @property
    def xy(self) -> np.ndarray:
        """(T, 2) positions."""
        return self.pose[:, :2]

    @property
    def interrupted(self) -> bool:
        """True for a recording stopped part-way (Ctrl-C): it is not the whole route."""
        return bool(self.options.get("interrupted", False))

    def metadata(self) -> dict[str, Any]:
        """The JSON metadata saved beside the arrays (format tag, version, rig, seed, truth)."""
        return {"format": FORMAT, "version": VERSION, "operator": self.operator,
                "seed": self.seed, "rig_name": self.rig.name, "rig": self.rig.to_toml(),
                "truth": self.truth.to_json(), "options": self.options}

    def save(self, path: str | Path) -> Path:
        """Write the demonstration atomically (a temporary file, then a rename)."""
        path = Path(path)
        meta = np.frombuffer(json.dumps(self.metadata()).encode("utf-8"), dtype=np.uint8)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as handle:
                np.savez_compressed(handle, t=self.t, pose=self.pose, velocity=self.velocity,
                                    action=self.action, meta=meta)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Demonstration":
        """Read and validate a demonstration; any problem raises DemoError naming the file."""
        where = str(path)
        try:
            raw = Path(path).read_bytes()
        except FileNotFoundError:
            raise DemoError("demonstration file not found", file=where,
                            hint="check the path; record one with `inspectlang demo record`") from None
        except IsADirectoryError:
            raise DemoError("a folder, not a demonstration file", file=where,
                            hint="give the path of a .npz demonstration") from None
        except OSError as err:
            raise DemoError(f"cannot read demonstration: {err.strerror or err}", file=where,
                            hint="check the path and its permissions") from None
        return cls.from_bytes(raw, where)

    @classmethod
    def from_bytes(cls, raw: bytes, where: str = "<demonstration>") -> "Demonstration":
        """Parse and validate the bytes of a .npz demonstration (errors name ``where``)."""
        try:
            return cls._from_bytes(raw, where)
        except DemoError as err:
            if err.hint is None:  # every rejection says what to do
                err.hint = ("record it again (`inspectlang demo record`): the file was edited, "
                            "damaged or written by another tool")
            raise

    @classmethod
    def _from_bytes(cls, raw: bytes, where: str) -> "Demonstration":
        try:
            _check_array_sizes(raw, where)  # before numpy allocates what a header claims
            with np.load(io.BytesIO(raw), allow_pickle=False) as archive:
                contents = {name: archive[name] for name in archive.files}
        except MemoryError:
            raise DemoError("the demonstration's arrays do not fit in memory", file=where,
                            hint="record a shorter demonstration, or load it on a machine "
                                 "with more memory") from None
        except ValueError as err:
            if "pickle" not in str(err):
                raise _unreadable(err, where) from None
            # numpy's own text suggests loading unsafely: never do that with a data file
            raise DemoError("not a readable demonstration: not a .npz archive (a truncated or "
                            "corrupted file, or another kind; data files are never unpickled)",
                            file=where, hint="give a .npz written by `inspectlang demo record`; "
                            "a partial file comes from copying or downloading") from None
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, KeyError) as err:
            raise _unreadable(err, where) from None
        meta = _metadata(contents, where)
        arrays = _validated({k: contents.get(k) for k in ARRAYS}, where)
        try:
            rig = Rig.from_toml(meta["rig"], file=f"{where} (embedded rig)",
                                default_name=str(meta.get("rig_name", "rig")))
        except RigError as err:
            raise DemoError(f"the embedded rig is invalid: {err.message}", file=where) from None
        try:
            truth = Truth.from_json(meta.get("truth", {}))
            seed = meta.get("seed")
            seed = None if seed is None else int(seed)
            options = meta.get("options") or {}
            if not isinstance(options, dict):
                raise TypeError(f"'options' must be a table, not {type(options).__name__}")
        except (TypeError, ValueError, AttributeError, OverflowError) as err:
            raise DemoError(f"malformed metadata: {err}", file=where) from None
        return cls(arrays["t"], arrays["pose"], arrays["velocity"], arrays["action"], rig, seed,
                   str(meta.get("operator", "unknown")), truth, dict(options))


def _unreadable(err: Exception, where: str) -> DemoError:
    return DemoError(f"not a readable demonstration (truncated or corrupted file: {err})",
                     file=where, hint="record it again; saving is atomic, so a partial "
                                      "file comes from copying or downloading")


# Deflate expands at most 1032:1, so a member claiming more was made to lie; numpy would
# allocate what its header claims before reading a byte.
_DEFLATE_RATIO = 1032
_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0,
                   (2, 0): np.lib.format.read_array_header_2_0}


def _check_array_sizes(raw: bytes, where: str) -> None:
    """Refuse an archive whose array headers claim more data than the archive holds (a
    pose.npy claiming shape (10**12, 3) would make numpy try to allocate 24 TB)."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile:
        return  # not an archive at all: numpy's own reading says so
    with archive:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            name = info.filename[:-4]
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise DemoError(f"array '{name}' uses an unsupported compression", file=where)
            bound = info.compress_size * (_DEFLATE_RATIO if info.compress_type else 1)
            if info.file_size > bound + 1024:
                raise DemoError(f"array '{name}' claims {info.file_size:,} bytes, more than "
                                f"its {info.compress_size:,} compressed bytes can hold", file=where)
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                reader = _HEADER_READERS.get(version)
                if reader is None:
                    raise DemoError(f"array '{name}' has an unsupported .npy version {version}",
                                    file=where)
                shape, _, dtype = reader(member)
                needed = math.prod(shape) * dtype.itemsize
                held = info.file_size - member.tell()
            if needed > held:
                raise DemoError(f"array '{name}' claims shape {shape} ({needed:,} bytes) but the "
                                f"archive holds {max(held, 0):,} bytes of it", file=where)


def _metadata(contents: dict, where: str) -> dict[str, Any]:
    if "meta" not in contents:
        raise DemoError("not a demonstration: a .npz archive without inspectlang's metadata",
                        file=where, hint="give a .npz written by `inspectlang demo record`")
    try:
        meta = json.loads(np.asarray(contents["meta"], dtype=np.uint8).tobytes().decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise DemoError(f"corrupted metadata: {err}", file=where) from None
    except RecursionError:  # the JSON decoder recurses once per level of nesting
        raise DemoError("corrupted metadata: nested too deeply to read", file=where) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise DemoError("not an inspectlang demonstration (wrong format tag)", file=where)
    version = meta.get("version")
    if not isinstance(version, int) or version < 1:
        raise DemoError(f"unknown demonstration format version {version!r}", file=where)
    if version > VERSION:
        raise DemoError(f"demonstration format version {version} is newer than this "
                        f"inspectlang reads ({VERSION})", file=where, hint="upgrade inspectlang")
    if not isinstance(meta.get("rig"), str):
        raise DemoError("metadata lacks the embedded rig", file=where)
    return meta


def _validated(arrays: dict[str, Any], where: str) -> dict[str, np.ndarray]:
    """Check names, shapes, dtypes, finiteness and time order; return read-only copies."""
    def fail(message: str):
        raise DemoError(message, file=where)

    out = {}
    for name in ARRAYS:
        value = arrays.get(name)
        if value is None:
            fail(f"missing array '{name}'")
        value = np.asarray(value)
        wanted = "i" if name == "action" else "f"
        if value.dtype.kind not in (wanted + ("u" if wanted == "i" else "")):
            fail(f"array '{name}' has dtype {value.dtype}, expected "
                 f"{'integers' if wanted == 'i' else 'floats'}")
        out[name] = value
    n = len(out["t"]) if out["t"].ndim == 1 else -1
    if n < 1:
        fail(f"array 't' must be 1-D and non-empty, not shape {out['t'].shape}")
    for name, shape in (("pose", (n, 3)), ("velocity", (n, 3)), ("action", (n,))):
        if out[name].shape != shape:
            fail(f"array '{name}' has shape {out[name].shape}, expected {shape}")
    for name in ("t", "pose", "velocity"):
        if not np.isfinite(out[name]).all():
            bad = int(np.argwhere(~np.isfinite(out[name].reshape(n, -1)))[0][0])
            fail(f"array '{name}' holds a non-finite value at step {bad}")
    steps = np.diff(out["t"])
    if (steps <= 0).any():
        fail(f"time is not strictly increasing at step {int(np.argmax(steps <= 0)) + 1}")
    unknown = set(np.unique(out["action"]).tolist()) - _ACTION_CODES
    if unknown:
        fail(f"unknown action codes {sorted(unknown)}")
    result = {"t": out["t"].astype(np.float64), "pose": out["pose"].astype(np.float64),
              "velocity": out["velocity"].astype(np.float64), "action": out["action"].astype(np.int8)}
    for value in result.values():
        value.flags.writeable = False
    return result


def partial_path(path: str | Path) -> Path:
    """Where an interrupted recording meant for ``path`` is saved: ``d1.npz`` ->
    ``d1.partial.npz``, so that no command takes it for the whole demonstration."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix or '.npz'}")


def copy_file(source: str | Path, target: str | Path) -> Path:
    """Copy a demonstration file byte for byte to ``target``, atomically (how ``library
    build`` keeps the recordings it was given); returns ``target``."""
    import shutil

    with atomic_path(target) as tmp:
        shutil.copyfile(source, tmp)
    return Path(target)


def area_visits(rig: Rig, t: np.ndarray, xy: np.ndarray) -> tuple[tuple[str, float], ...]:
    """(area, time) each time the path enters an area other than the one it last visited."""
    if not rig.areas:
        return ()
    names = list(rig.areas)
    centres = np.array([(rig.areas[n].x, rig.areas[n].y) for n in names])
    radii = np.array([rig.areas[n].radius for n in names])
    inside = np.hypot(*(xy[:, None, :] - centres[None]).transpose(2, 0, 1)) <= radii
    visits, last = [], None
    for i in np.flatnonzero(inside.any(axis=1)):
        area = names[int(np.argmax(inside[i]))]
        if area != last:
            visits.append((area, float(t[i])))
            last = area
    return tuple(visits)
