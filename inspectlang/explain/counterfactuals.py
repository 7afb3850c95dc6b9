"""Counterfactual scenes: remove, add or move objects on a copy of the rig, render the crop
again and compare the model's two predictions horizon by horizon.

Edits are spelt as the CLI takes them (``parse_edit``): ``remove ID``,
``add CLASS@X,Y[,θ]`` and ``move ID@X,Y[,θ]``; ``apply_edits`` checks each one
against the scene (known ids and classes, positions on the deck) before any work.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from inspectlang.errors import ExplainError
from inspectlang.explain.explanation import (
    CONTROL_DT, _outputs_to_world, _points_json, _state, display_frame, render_crop,
)
from inspectlang.explain.objects import CropFrame
from inspectlang.explain.occlusion import model_input


@dataclass(frozen=True)
class Remove:
    """Take an object out of the scene."""

    id: str

    def describe(self) -> str:
        """The edit in words, as explanations and pictures name it."""
        return f"remove {self.id}"


@dataclass(frozen=True)
class Add:
    """Put a new object of a known class at (x, y), turned by ``theta`` rad."""

    cls: str
    x: float
    y: float
    theta: float = 0.0
    id: str | None = None

    def describe(self) -> str:
        """The edit in words, as explanations and pictures name it."""
        return f"add {self.cls} at ({self.x:g}, {self.y:g})" + (
            f" turned {self.theta:g} rad" if self.theta else "")


@dataclass(frozen=True)
class Move:
    """Move an object to (x, y), optionally turning it to ``theta``."""

    id: str
    x: float
    y: float
    theta: float | None = None

    def describe(self) -> str:
        """The edit in words, as explanations and pictures name it."""
        return f"move {self.id} to ({self.x:g}, {self.y:g})"


Edit = Union[Remove, Add, Move]
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_AT = re.compile(rf"\s*([A-Za-z0-9_.\-]+)\s*@\s*({_NUMBER})\s*,\s*({_NUMBER})\s*(?:,\s*({_NUMBER}))?\s*\Z")


def parse_edit(kind: str, text: str) -> Edit:
    """``remove ID``, ``add CLASS@X,Y[,θ]`` or ``move ID@X,Y[,θ]`` as the CLI spells them."""
    if kind == "remove":
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", text.strip()):
            raise ExplainError(f"--remove takes an object id, not {text!r}",
                               hint="e.g. --remove barrier-1 (ids are listed in explanation.json)")
        return Remove(text.strip())
    match = _AT.match(text)
    if kind not in ("add", "move") or match is None:
        what = "CLASS@X,Y[,THETA]" if kind == "add" else "ID@X,Y[,THETA]"
        raise ExplainError(f"--{kind} takes {what}, not {text!r}",
                           hint=f"e.g. --{kind} {'barrel' if kind == 'add' else 'barrel-1'}@4.5,10"
                                " (metres on the deck, angle in radians)")
    name, x, y, theta = match.groups()
    theta_value = None if theta is None else float(theta)
    if kind == "add":
        return Add(name, float(x), float(y), theta_value or 0.0)
    return Move(name, float(x), float(y), theta_value)


def apply_edits(rig, edits: Sequence[Edit]):
    """A copy of ``rig`` with the edits applied in order; the rig itself is untouched."""
    for edit in edits:
        rig = _apply(rig, edit)
    return rig


def _apply(rig, edit: Edit):
    from inspectlang.sim.rig import OBSTACLE_CLASSES, Obstacle

    if isinstance(edit, Add):
        if edit.cls not in OBSTACLE_CLASSES:
            article = "an" if edit.cls[:1].lower() in "aeiou" else "a"
            raise ExplainError(f"cannot add {article} {edit.cls!r}: no such object class",
                               hint=f"classes: {', '.join(OBSTACLE_CLASSES)}")
        _inside_deck(rig, edit.x, edit.y, edit.describe())
        ident = edit.id or rig.fresh_obstacle_id(f"added-{edit.cls}-")
        if any(o.id == ident for o in rig.obstacles):
            raise ExplainError(f"cannot add object {ident!r}: the scene already has one",
                               hint="pick another id, or use move")
        added = Obstacle.make(ident, edit.cls, edit.x, edit.y, edit.theta)
        return dataclasses.replace(rig, obstacles=rig.obstacles + (added,))
    obstacle = _existing(rig, edit.id, edit.describe())
    if isinstance(edit, Remove):
        return dataclasses.replace(rig, obstacles=tuple(o for o in rig.obstacles if o.id != edit.id))
    _inside_deck(rig, edit.x, edit.y, edit.describe())
    moved = obstacle.moved(edit.x, edit.y, edit.theta)
    return dataclasses.replace(rig, obstacles=tuple(moved if o.id == edit.id else o
                                                    for o in rig.obstacles))


def _existing(rig, ident: str, action: str):
    for obstacle in rig.obstacles:
        if obstacle.id == ident:
            return obstacle
    known = ", ".join(o.id for o in rig.obstacles) or "none"
    raise ExplainError(f"cannot {action}: the scene has no object {ident!r}",
                       hint=f"objects in rig {rig.name!r}: {known}")


def _inside_deck(rig, x: float, y: float, action: str) -> None:
    if not (0.0 <= x <= rig.width and 0.0 <= y <= rig.height and math.isfinite(x + y)):
        raise ExplainError(f"cannot {action}: ({x:g}, {y:g}) is off the {rig.width:g} m x "
                           f"{rig.height:g} m deck", hint="give deck coordinates in metres")


@dataclass(frozen=True, eq=False)
class Counterfactual:
    """The prediction in the scene as it was and in the edited copy, compared per horizon."""

    edits: tuple[Edit, ...]
    transition: tuple[str, str] | None
    time: float | None
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    horizons: tuple[int, ...]
    rig: object
    edited_rig: object
    original: np.ndarray  # (len(horizons), 2) world positions
    edited: np.ndarray
    original_crop: np.ndarray
    edited_crop: np.ndarray
    frame: CropFrame

    @property
    def divergence(self) -> np.ndarray:
        """Metres between the two predicted positions at each horizon."""
        return np.linalg.norm(self.edited - self.original, axis=1)

    @property
    def changed_pixels(self) -> int:
        """Crop pixels the edits changed (0: the model cannot see them from here)."""
        return int(np.any(self.original_crop != self.edited_crop, axis=-1).sum())

    def to_json(self) -> dict:
        """The comparison as counterfactual.json holds it."""
        return {
            "edits": [{"edit": type(e).__name__.lower(), "description": e.describe(),
                       **{k: v for k, v in dataclasses.asdict(e).items() if v is not None}}
                      for e in self.edits],
            "transition": list(self.transition) if self.transition else None,
            "time": None if self.time is None else round(self.time, 3),
            "pose": [round(v, 4) for v in self.pose],
            "original": _points_json(self.horizons, self.original),
            "edited": _points_json(self.horizons, self.edited),
            "divergence_m": [{"steps": int(h), "seconds": round(h * CONTROL_DT, 2),
                              "metres": round(float(d), 3)}
                             for h, d in zip(self.horizons, self.divergence)],
            "max_divergence_m": round(float(self.divergence.max(initial=0.0)), 3),
            "changed_crop_pixels": self.changed_pixels,
        }


def counterfactual(model, rig, pose, velocity, edits: Sequence[Edit], *,
                   time: float | None = None, goal=None,
                   transition: tuple[str, str] | None = None) -> Counterfactual:
    """What the model would predict at the same pose and velocity in the edited scene."""
    edits = tuple(edits)
    if not edits:
        raise ExplainError("a counterfactual needs at least one edit",
                           hint="use --remove ID, --add CLASS@X,Y or --move ID@X,Y")
    pose = tuple(float(v) for v in pose[:3])
    velocity = tuple(float(v) for v in velocity[:3])
    edited_rig = apply_edits(rig, edits)
    state = _state(pose, velocity, model, goal)[None]
    crops = np.stack([render_crop(model, rig, pose), render_crop(model, edited_rig, pose)])
    offsets = model.predict(model_input(model, crops), np.repeat(state, 2, 0))
    before, frame = display_frame(model, rig, pose)
    after, _ = display_frame(model, edited_rig, pose)
    return Counterfactual(edits, tuple(transition or model.spec.transition), time, pose, velocity,
                          tuple(model.spec.horizons), rig, edited_rig,
                          _outputs_to_world(model, pose, offsets[0]),
                          _outputs_to_world(model, pose, offsets[1]), before, after, frame)

