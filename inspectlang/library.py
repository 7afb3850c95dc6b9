"""The controller library (library.toml): goals, controllers seen in demonstrations, load/validate/save."""

from __future__ import annotations

import functools
import math
import os
import re
from contextlib import contextmanager
from dataclasses import field
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any, Iterable, Iterator

from inspectlang import tomlfile
from inspectlang._dataclasses import dataclass
from inspectlang.errors import LibraryError
from inspectlang.words import natural_key

FILENAME = "library.toml"
SCHEMA_VERSION = 1  # of library.toml (docs/files.md); the file itself carries no version key
ORIGIN = "origin"  # the pseudo-goal "wherever the robot stands"; needs no declaration
GOAL_KINDS = ("visiting", "transit")
DEFAULT_RADIUS = 1.0
_LABEL = re.compile(r"[A-Za-z0-9_]+\Z")

_TOP_KEYS = ("start", "rig", "goals", "controllers")
_GOAL_KEYS = ("x", "y", "kind", "radius")
_CONTROLLER_KEYS = ("from", "to", "model", "duration")


@dataclass(frozen=True)
class Goal:
    """A named place on the deck: an inspection area ("visiting") or a waypoint ("transit")."""

    name: str
    x: float
    y: float
    kind: str = "visiting"
    radius: float = DEFAULT_RADIUS


@dataclass(frozen=True)
class ControllerSpec:
    """A controller switch a->b seen in the demonstrations; ``model`` is relative to the library folder."""

    from_: str
    to: str
    model: str | None = None
    duration: float | None = None


@dataclass(frozen=True)
class Library:
    """Goals and controllers taught by the demonstrations (docs/checker.md, "The library").

    Construct directly (nothing is validated) or through ``Library.load`` /
    ``Library.from_dict`` (everything is). ``transitions`` is derived from
    ``controllers``.
    """

    goals: dict[str, Goal]
    controllers: dict[tuple[str, str], ControllerSpec]
    start: str = ORIGIN
    rig: str | None = None
    root: Path | None = None
    transitions: frozenset[tuple[str, str]] = field(init=False, repr=False, compare=False)
    # (file, text) this library was loaded from: save() merges onto a file changed since.
    # An init field, so that dataclasses.replace() carries it to the edited copies.
    loaded_from: tuple[Path, str] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "transitions", frozenset(self.controllers))

    # --- constructing ------------------------------------------------------------

    @classmethod
    def load(cls, path: str | os.PathLike) -> Library:
        """Read and validate ``path`` (a library.toml, or a folder holding one)."""
        path = Path(path)
        file = path / FILENAME if path.is_dir() else path
        if not file.is_file():
            where = f"{path} holds no {FILENAME}" if path.is_dir() else f"{file} does not exist"
            raise LibraryError(
                f"no library here: {where}", file=str(file),
                hint="pass a library.toml or the folder holding one (build one with `inspectlang library build`)",
            )
        raw = file.read_bytes()
        try:
            # An editor's byte-order mark is not TOML. Removed as the "utf-8-sig" codec removes
            # it (a bad byte's offset counts from after it), without importing that codec.
            text = (raw[3:] if raw.startswith(b"\xef\xbb\xbf") else raw).decode("utf-8")
        except UnicodeDecodeError as err:
            raise LibraryError(f"not UTF-8 text (byte {err.start})", file=str(file),
                               hint="save the library as UTF-8 TOML") from None
        data = tomlfile.loads(text, lambda problem: _toml_syntax_error(problem, file))
        library = cls.from_dict(data, file=str(file), root=file.parent.resolve(), text=text)
        object.__setattr__(library, "loaded_from", (file.resolve(), text))
        return library

    @classmethod
    def from_dict(cls, data: dict, *, file: str | None = None, root: Path | None = None,
                  text: str | None = None) -> Library:
        """Validate a parsed library.toml (``text``, when given, lets errors point at lines)."""
        return _Validator(file, text, root).library(data)

    @classmethod
    def from_transitions(cls, transitions: Iterable[tuple[str, str]], *, start: str = ORIGIN,
                         goals: dict[str, Goal] | None = None) -> Library:
        """A library for the given a->b pairs; undeclared goals are placed round a circle."""
        pairs = list(dict.fromkeys((str(a), str(b)) for a, b in transitions))
        names = sorted(({n for pair in pairs for n in pair} | {start}) - {ORIGIN}, key=_natural)
        goals = dict(goals or {})
        for i, name in enumerate(names):
            if name not in goals:
                angle = 2 * math.pi * i / max(len(names), 1)
                goals[name] = Goal(name, round(10 + 8 * math.cos(angle), 3),
                                   round(10 + 8 * math.sin(angle), 3))
        controllers = {(a, b): ControllerSpec(a, b) for a, b in pairs}
        library = cls(goals=goals, controllers=controllers, start=start)
        return cls.from_dict(library.to_dict())

    # --- reading -----------------------------------------------------------------

    @property
    def goal_names(self) -> tuple[str, ...]:
        """Every goal a program may name: the declared ones, and origin."""
        return tuple(self.goals) + (() if ORIGIN in self.goals else (ORIGIN,))

    def successors(self, goal: str) -> tuple[str, ...]:
        """Goals with a controller from ``goal``, in declaration order."""
        return tuple(b for a, b in self.controllers if a == goal)

    def predecessors(self, goal: str) -> tuple[str, ...]:
        """Goals with a controller to ``goal``, in declaration order."""
        return tuple(a for a, b in self.controllers if b == goal)

    def durations(self) -> dict[tuple[str, str], float]:
        """Mean demonstrated seconds per transition, for the dry-run clock of ``expand``."""
        return {k: c.duration for k, c in self.controllers.items() if c.duration is not None}

    def model_path(self, a: str, b: str) -> Path | None:
        """The resolved model file of controller a->b, or None when it has none (or is unknown)."""
        spec = self.controllers.get((a, b))
        if spec is None or spec.model is None:
            return None
        root = (self.root or Path.cwd()).resolve()
        path = (root / spec.model).resolve()
        if not path.is_relative_to(root):
            raise LibraryError(
                f"model of controller {a} -> {b} ({spec.model!r}) resolves outside the library folder {root}",
                hint="keep model files inside the library folder and give their paths relative to it",
            )
        return path

    # --- writing -----------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The library as TOML-ready data (defaults left out), goals and controllers in
        natural order, so that the same library always writes the same file."""
        data: dict[str, Any] = {"start": self.start}
        if self.rig is not None:
            data["rig"] = self.rig
        goals = {}
        for name in sorted(self.goals, key=natural_key):
            goal = self.goals[name]
            entry = {"x": float(goal.x), "y": float(goal.y), "kind": goal.kind}
            if goal.radius != DEFAULT_RADIUS:
                entry["radius"] = float(goal.radius)
            goals[name] = entry
        data["goals"] = goals
        controllers = []
        for pair in sorted(self.controllers, key=lambda p: (natural_key(p[0]), natural_key(p[1]))):
            spec = self.controllers[pair]
            entry = {"from": spec.from_, "to": spec.to}
            if spec.model is not None:
                entry["model"] = spec.model
            if spec.duration is not None:
                entry["duration"] = float(spec.duration)
            controllers.append(entry)
        data["controllers"] = controllers
        return data

    def to_toml(self) -> str:
        """The library.toml text: a comment line, then ``to_dict`` written by the shared TOML
        writer (each goal its own ``[goals.NAME]`` table, each controller its own
        ``[[controllers]]`` table; empty sections left out)."""
        data = {key: value for key, value in self.to_dict().items() if value not in ({}, [])}
        return "# inspectlang controller library: goals and every controller switch seen.\n" + \
            tomlfile.dumps(data)

    def save(self, folder: str | os.PathLike) -> Path:
        """Write ``folder/library.toml`` atomically (temp file + rename); returns its path.

        Under the folder's lock (:func:`library_lock`). When this library was loaded from
        that file and another process has changed the file since, the changes made here
        are merged onto the file as it is now (a three-way merge against what was
        loaded), so two ``train`` runs on one library keep each other's models.
        """
        from inspectlang.fileio import write_atomic  # only for writing: start-up time

        target = Path(folder) / FILENAME
        with library_lock(folder, purpose="saving library.toml"):
            write_atomic(target, self._merged_onto(target).to_toml())
        return target

    def _merged_onto(self, target: Path) -> Library:
        """This library, or its changes applied to ``target`` when that changed meanwhile."""
        if self.loaded_from is None or self.loaded_from[0] != target.resolve() \
                or not target.is_file():
            return self
        base_text = self.loaded_from[1]
        if target.read_bytes().decode("utf-8-sig", errors="replace") == base_text:
            return self  # nobody else wrote it
        theirs = Library.load(target)
        base = Library.from_dict(tomlfile.loads(base_text, lambda p: _toml_syntax_error(p, target)),
                                 root=self.root)
        data = {
            "start": self.start if self.start != base.start else theirs.start,
            "goals": _merge(base.goals, self.goals, theirs.goals),
            "controllers": _merge(base.controllers, self.controllers, theirs.controllers),
        }
        rig = self.rig if self.rig != base.rig else theirs.rig
        merged = Library(data["goals"], data["controllers"], data["start"], rig, self.root)
        try:
            return Library.from_dict(merged.to_dict(), root=self.root)
        except LibraryError as err:
            raise LibraryError(
                f"library.toml changed while this command ran, and its changes conflict with "
                f"this one's: {err.message}", file=str(target),
                hint="run the command again on the library as it is now") from None


def _merge(base: dict, mine: dict, theirs: dict) -> dict:
    """``theirs`` with every entry ``mine`` added, changed or removed relative to ``base``."""
    merged = dict(theirs)
    for key in base.keys() | mine.keys():
        if base.get(key) == mine.get(key):
            continue
        if key in mine:
            merged[key] = mine[key]
        else:
            merged.pop(key, None)
    return merged


@contextmanager
def library_lock(folder: str | os.PathLike, *, wait: float = 60.0,
                 purpose: str = "writing the library") -> Iterator[Path]:
    """Hold the library folder's lock while writing to it (reentrant within a process).

    Every ``Library.save`` takes it. A long command that must not run beside another on
    the same library (``train``) holds it throughout with ``wait=0``: a second one then
    stops at once with a LibraryError naming the process in the way. ``purpose`` is what
    that message says the holder is doing.
    """
    from inspectlang.fileio import folder_lock  # only for writing: start-up time

    with folder_lock(folder, wait=wait, purpose=purpose, error=LibraryError) as locked:
        yield locked


def update_library(folder: str | os.PathLike, change) -> Library:
    """Re-read ``folder``'s library under its lock, apply ``change(library) -> library``,
    save and return the result: the read-modify-write no other writer can interleave."""
    with library_lock(folder, purpose="updating library.toml"):
        updated = change(Library.load(folder))
        updated.save(folder)
    return updated


def nearest_library(folder: str | os.PathLike) -> Path | None:
    """The library.toml in ``folder`` or the closest folder above it; None when there is none
    (how `check` without --library and the language server find a program's library)."""
    folder = Path(folder).resolve()
    for candidate in (folder, *folder.parents):
        if (candidate / FILENAME).is_file():
            return candidate / FILENAME
    return None


def _natural(name: str):
    return natural_key(name)


def _toml_syntax_error(problem: tomlfile.SyntaxProblem, file: Path) -> LibraryError:
    return LibraryError(f"not valid TOML: {problem.message}", file=str(file), line=problem.line,
                        column=problem.column, source_line=problem.source_line,
                        hint="fix the TOML syntax at the marked place")


def _describe(path: tuple) -> str:
    if not path:
        return "the top level"
    if path[0] == "controllers" and len(path) >= 2:
        text = f"controllers[{path[1] + 1}]"
        return text + (f".{path[2]}" if len(path) > 2 else "")
    return ".".join(str(p) for p in path)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_name(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


class _Validator:
    """Turns parsed TOML into a Library, raising LibraryError (file, key, fix) on the first problem."""

    def __init__(self, file: str | None, text: str | None, root: Path | None):
        self.file = file
        self.root = root
        self.text = text

    @functools.cached_property
    def locator(self) -> tomlfile.Locator:
        """Lines of the keys, found when a message needs one (a valid library needs none)."""
        return tomlfile.Locator(self.text)

    def fail(self, path: tuple, message: str, fix: str) -> LibraryError:
        """The LibraryError for the key at ``path``: the message, the fix and where it is in the
        file."""
        line, column, source = self.locator.find(path)
        return LibraryError(f"{_describe(path)}: {message}", file=self.file or "library.toml",
                            line=line, column=column, source_line=source, hint=fix)

    def check_keys(self, table: dict, path: tuple, allowed: tuple[str, ...], what: str) -> None:
        """Raise for the first key of ``table`` that is not ``allowed``."""
        for key in table:
            if key not in allowed:
                raise self.fail(path + (key,), f"unknown key {key!r} in {what}",
                                f"the keys of {what} are {', '.join(allowed)}; remove or rename {key!r}")

    def library(self, data: dict) -> Library:
        """The Library that ``data`` describes: goals, start, rig and controllers, validated."""
        if not isinstance(data, dict):
            raise self.fail((), "a library must be a TOML table", "start from the example in docs/checker.md")
        self.check_keys(data, (), _TOP_KEYS, "a library")
        goals = self.goals(data.get("goals", {}))
        start = data.get("start", ORIGIN)
        if not isinstance(start, str):
            raise self.fail(("start",), f"must be a goal name (a string), not {_type_name(start)}",
                            'write for example start = "origin"')
        if start != ORIGIN and start not in goals:
            raise self.fail(("start",), f"start goal {start!r} is not declared",
                            f'declare [goals.{start}] or use start = "origin"')
        rig = data.get("rig")
        if rig is not None and not isinstance(rig, str):
            raise self.fail(("rig",), f"must be a rig name or path (a string), not {_type_name(rig)}",
                            'write for example rig = "default"')
        controllers = self.controllers(data.get("controllers", []), goals)
        return Library(goals=goals, controllers=controllers, start=start, rig=rig, root=self.root)

    def goals(self, table) -> dict[str, Goal]:
        """The [goals.NAME] tables as Goals by name, validated."""
        if not isinstance(table, dict):
            raise self.fail(("goals",), f"must be a table of goals, not {_type_name(table)}",
                            "declare each goal as its own [goals.NAME] table")
        goals = {}
        for name, entry in table.items():
            path = ("goals", name)
            if not _LABEL.match(name):
                raise self.fail(path, f"goal name {name!r} is not a label",
                                "goal names use only letters, digits and _ (for example 1, 2N, dock)")
            if not isinstance(entry, dict):
                raise self.fail(path, f"must be a table, not {_type_name(entry)}",
                                f"write [goals.{name}] with x, y and kind")
            self.check_keys(entry, path, _GOAL_KEYS, "a goal")
            for key in ("x", "y"):
                if key not in entry:
                    raise self.fail(path, f"missing {key!r}", f"give goal {name} its position: x = ..., y = ... (metres)")
                self.finite(entry[key], path + (key,), "a number of metres")
            kind = entry.get("kind", "visiting")
            if kind not in GOAL_KINDS:
                raise self.fail(path + ("kind",), f"kind must be \"visiting\" or \"transit\", not {kind!r}",
                                'write kind = "visiting" (an inspection area) or kind = "transit" (a waypoint)')
            radius = entry.get("radius", DEFAULT_RADIUS)
            self.finite(radius, path + ("radius",), "a positive number of metres")
            if radius <= 0:
                raise self.fail(path + ("radius",), f"radius must be positive, not {radius}",
                                f"leave radius out (default {DEFAULT_RADIUS} m) or give a positive number")
            goals[name] = Goal(name, float(entry["x"]), float(entry["y"]), kind, float(radius))
        return goals

    def finite(self, value, path: tuple, what: str) -> None:
        """Raise unless ``value`` is a finite number."""
        if not _is_number(value) or not math.isfinite(value):
            shown = _type_name(value) if not _is_number(value) else repr(value)
            raise self.fail(path, f"must be {what}, not {shown}", f"write {path[-1]} = 2.5 (a finite number)")

    def controllers(self, entries, goals: dict[str, Goal]) -> dict[tuple[str, str], ControllerSpec]:
        """The [[controllers]] tables as ControllerSpecs by (from, to): declared ends, one entry per
        transition, a valid model path and duration."""
        if not isinstance(entries, list):
            raise self.fail(("controllers",), f"must be an array of tables, not {_type_name(entries)}",
                            "write each controller as its own [[controllers]] table")
        known = set(goals) | {ORIGIN}
        controllers: dict[tuple[str, str], ControllerSpec] = {}
        first_seen: dict[tuple[str, str], int] = {}
        for i, entry in enumerate(entries):
            path = ("controllers", i)
            if not isinstance(entry, dict):
                raise self.fail(path, f"must be a table, not {_type_name(entry)}",
                                "write each controller as [[controllers]] with from and to")
            self.check_keys(entry, path, _CONTROLLER_KEYS, "a controller")
            ends = []
            for key in ("from", "to"):
                if key not in entry:
                    raise self.fail(path, f"missing {key!r}", 'give both ends: from = "1" and to = "2"')
                value = entry[key]
                if not isinstance(value, str):
                    raise self.fail(path + (key,), f"must be a goal name (a string), not {_type_name(value)}",
                                    f'quote goal names: {key} = "{value}"')
                if value not in known or (key == "to" and value == ORIGIN and ORIGIN not in goals):
                    raise self.fail(path + (key,), f"goal {value!r} is not declared",
                                    f"declare [goals.{value}] with its position, or fix the name "
                                    f"(declared: {', '.join(sorted(goals, key=_natural)) or 'none'})")
                ends.append(value)
            pair = (ends[0], ends[1])
            if pair in controllers:
                raise self.fail(path, f"duplicate controller {pair[0]} -> {pair[1]} "
                                f"(already controllers[{first_seen[pair] + 1}])",
                                "keep one [[controllers]] entry per transition")
            model = self.model(entry.get("model"), path + ("model",))
            duration = entry.get("duration")
            if duration is not None:
                self.finite(duration, path + ("duration",), "a positive number of seconds")
                if duration <= 0:
                    raise self.fail(path + ("duration",), f"duration must be positive, not {duration}",
                                    "give the mean seconds the transition took, or leave duration out")
                duration = float(duration)
            controllers[pair] = ControllerSpec(pair[0], pair[1], model, duration)
            first_seen[pair] = i
        return controllers

    def model(self, value, path: tuple) -> str | None:
        """A controller's model path, checked to be relative and inside the library folder; None
        when it has none."""
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            what = "an empty string" if value == "" else _type_name(value)
            raise self.fail(path, f"must be a relative file path (a string), not {what}",
                            'write for example model = "models/1-2.pt", or leave model out '
                            "(a proportional controller)")
        posix, windows = PurePosixPath(value), PureWindowsPath(value)
        if posix.is_absolute() or windows.is_absolute() or windows.drive:
            raise self.fail(path, f"model path {value!r} is absolute",
                            "give the model path relative to the library folder, e.g. models/1-2.pt")
        depth = 0
        for part in PurePosixPath(value.replace("\\", "/")).parts:
            depth += -1 if part == ".." else (0 if part == "." else 1)
            if depth < 0:
                raise self.fail(path, f"model path {value!r} escapes the library folder",
                                "keep model files inside the library folder (no leading ..)")
        if self.root is not None:
            resolved = (self.root / value).resolve()
            if not resolved.is_relative_to(self.root.resolve()):
                raise self.fail(path, f"model path {value!r} leads outside the library folder (through a link)",
                                "copy the model file into the library folder")
        return value


__all__ = ["Library", "Goal", "ControllerSpec", "ORIGIN", "FILENAME", "GOAL_KINDS", "DEFAULT_RADIUS",
           "library_lock", "update_library"]
