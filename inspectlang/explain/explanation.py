"""One explanation: the model's prediction at one moment, its occlusion heat read on the
north-up crop round the robot, and the objects there that are salient and in view.

``explain`` renders the crop the model sees (as the controllers and training render
it), runs :func:`~inspectlang.explain.occlusion.occlusion_heat` on it and reads the
heat with :func:`~inspectlang.explain.objects.detect_objects`. A robot-centred model
is occluded in its own heading-up crop; its heat is then resampled north up.

Which objects are salient follows one of two rules (``saliency``):

* ``"objects"`` (the default): each object in the crop is taken out of the scene in turn
  and the crop rendered again; its heat is how far that moves the prediction (metres,
  all horizons together, as occlusion measures it) over the most that taking out any one
  object does. This is the question the operator's own counterfactual answers
  (``evaluate explain --oracle``), asked of the model in the same form. A change under
  ``MIN_CHANGE`` is no change, so a model blind to every object has none salient.
* ``"pixels"`` (the paper's): an object's heat is the highest occlusion heat over its
  footprint, on a map normalised over the whole crop. Where the model depends most on
  a wall (which no counterfactual can take away), no object reaches the threshold.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from inspectlang.errors import ExplainError
from inspectlang.explain.objects import (
    CropFrame, SceneObject, detect_objects, hottest_first, robot_mask,
)
from inspectlang.explain.occlusion import (
    DEFAULT_BATCH, DEFAULT_RESOLUTION, MIN_CHANGE, HeatMap, model_input, occlusion_heat,
)
from inspectlang.sim.clock import CONTROL_DT  # horizons are counted in control steps

DEFAULT_THRESHOLD = 0.8  # the paper's binary decision on the normalised heat
SALIENCY_RULES = ("objects", "pixels")  # see the module's docstring
DEFAULT_SALIENCY = "objects"


@dataclass(frozen=True, eq=False)
class Explanation:
    """Why the model predicted what it did at one moment.

    ``predicted`` (len(horizons), 2) world positions; ``objects`` everything in the
    crop; ``salient`` those with heat ≥ ``threshold``; ``explained`` the salient ones
    the on-board camera sees (the answer); ``hidden`` salient but unseen. ``saliency``
    names the rule that gave the objects their heat (``SALIENCY_RULES``).
    """

    transition: tuple[str, str] | None
    time: float | None
    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    horizons: tuple[int, ...]
    predicted: np.ndarray
    crop: np.ndarray
    frame: CropFrame
    heat: HeatMap
    threshold: float
    objects: tuple[SceneObject, ...]
    seen: tuple  # sensors.Seen, everything the on-board camera sees
    rig: object = None  # the scene explained (for pictures)
    saliency: str = "pixels"

    @property
    def salient(self) -> tuple[SceneObject, ...]:
        """The objects whose heat reaches the threshold."""
        return tuple(o for o in self.objects if o.heat >= self.threshold)

    @property
    def explained(self) -> tuple[SceneObject, ...]:
        """The salient objects the on-board camera sees: the answer."""
        return tuple(o for o in self.salient if o.seen)

    @property
    def hidden(self) -> tuple[SceneObject, ...]:
        """The salient objects the on-board camera does not see."""
        return tuple(o for o in self.salient if not o.seen)

    def to_json(self) -> dict:
        """The explanation as explanation.json holds it."""
        return {
            "time": None if self.time is None else round(self.time, 3),
            "transition": list(self.transition) if self.transition else None,
            "pose": [round(v, 4) for v in self.pose],
            "velocity": [round(v, 4) for v in self.velocity],
            "threshold": self.threshold,
            "saliency": self.saliency,
            "predicted": _points_json(self.horizons, self.predicted),
            "heat": {"patch": list(self.heat.patch), "stride": list(self.heat.stride),
                     "placements": int(self.heat.change.size), "peak_change_m": round(self.heat.peak, 4),
                     "forward_passes": self.heat.passes},
            "crop_extent": [round(v, 3) for v in self.frame.extent],
            "explained": [o.to_json() for o in self.explained],
            "salient_not_seen": [o.to_json() for o in self.hidden],
            "objects": [o.to_json() for o in self.objects],
            "seen": [{"id": s.id, "class": s.cls, "distance": round(s.distance, 3),
                      "bearing": round(s.bearing, 4)} for s in self.seen],
        }


def _points_json(horizons, points) -> list[dict]:
    return [{"steps": int(h), "seconds": round(h * CONTROL_DT, 2), "x": round(float(p[0]), 3),
             "y": round(float(p[1]), 3)} for h, p in zip(horizons, points)]


def _state(pose, velocity, model=None, goal=None) -> np.ndarray:
    """The model's state row: the world-frame pose and velocity, or for a robot-centred model
    the speed, turn rate and the goal in the robot's frame (which needs ``goal``)."""
    pose = np.asarray(pose, float)[None, :3]
    velocity = np.asarray(velocity, float)[None, :3]
    if _robot_frame(model):
        from inspectlang.control.ego import ego_features

        if goal is None:
            raise ExplainError("this behaviour model is conditioned on the goal, so explaining it "
                               "needs the goal the robot was driving to",
                               hint="pass goal=(x, y), or explain a moment of a recording whose "
                                    "transition the library knows")
        return ego_features(pose, velocity, np.asarray(goal, float)[None, :2])[0]
    from inspectlang.control.features import state_features

    return state_features(pose, velocity)[0]


def _robot_frame(model) -> bool:
    return getattr(getattr(model, "spec", None), "frame", "world") == "robot"


def _outputs_to_world(model, pose, offsets: np.ndarray) -> np.ndarray:
    """(H, 2) model outputs -> world positions (a robot-centred model's are ahead/left)."""
    if _robot_frame(model):
        from inspectlang.control.ego import to_world

        offsets = to_world(np.asarray(offsets, float), float(pose[2]))
    return np.asarray(pose[:2], float) + offsets


def _north_up_heat(model, pose, heat: np.ndarray, frame: "CropFrame") -> np.ndarray:
    """A robot-centred model's heat (its heading-up crop) resampled onto the north-up ``frame``,
    so that objects, pictures and ground truth all read it in world coordinates."""
    X, Y = frame.centres()
    dx, dy = X - float(pose[0]), Y - float(pose[1])
    c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
    res, half = _resolution(model), heat.shape[0] // 2
    rows = np.floor(half - (c * dx + s * dy - model.spec.crop_shift) / res + 0.5).astype(int)
    cols = np.floor(half - (-s * dx + c * dy) / res + 0.5).astype(int)
    inside = (rows >= 0) & (rows < heat.shape[0]) & (cols >= 0) & (cols < heat.shape[1])
    out = np.zeros(X.shape)
    out[inside] = heat[rows[inside], cols[inside]]
    return out


def _resolution(model) -> float:
    return float(model.spec.crop_resolution or DEFAULT_RESOLUTION)


def render_crop(model, rig, pose) -> np.ndarray:
    """The crop the model sees at ``pose`` on ``rig`` (as the controllers and training render it):
    (H, W, 3) class colours, or (H, W, 1) occupancy in [0, 1] for a robot-centred model."""
    if _robot_frame(model):
        from inspectlang.control.ego import EgoView

        occupancy = EgoView.of(model.spec).crops(rig, [pose])[0]
        return np.moveaxis(occupancy, 0, -1).astype(np.float32) / 255.0
    from inspectlang.sim.sensors import crop

    return crop(rig, pose, size=model.spec.crop_size, resolution=_resolution(model))


DISPLAY_SIZE = 100  # px of the north-up crop a robot-centred model's explanation is shown on


def display_frame(model, rig, pose) -> tuple[np.ndarray, "CropFrame"]:
    """The north-up crop and frame an explanation is read and drawn in."""
    from inspectlang.sim.sensors import crop

    if not _robot_frame(model):
        return (render_crop(model, rig, pose),
                CropFrame.of(rig, pose, model.spec.crop_size, _resolution(model)))
    from inspectlang.control.ego import EgoView

    ahead, _ = EgoView.of(model.spec).reach  # wide enough to hold all a shifted crop sees ahead
    size = max(DISPLAY_SIZE, 2 * math.ceil(ahead / DEFAULT_RESOLUTION - 1e-9))
    return (crop(rig, pose, size=size, resolution=DEFAULT_RESOLUTION),
            CropFrame.of(rig, pose, size, DEFAULT_RESOLUTION))


def predict(model, rig, pose, velocity, goal=None) -> np.ndarray:
    """World positions the model predicts at each horizon, (len(horizons), 2)."""
    image = render_crop(model, rig, pose)
    offsets = model.predict(model_input(model, image[None]), _state(pose, velocity, model, goal)[None])[0]
    return _outputs_to_world(model, pose, offsets)


def explain(model, rig, pose, velocity, *, time: float | None = None,
            threshold: float = DEFAULT_THRESHOLD, patch: tuple[int, int] | None = None,
            stride: tuple[int, int] | None = None, batch_size: int = DEFAULT_BATCH,
            areas: bool = True, camera: dict | None = None, goal=None,
            transition: tuple[str, str] | None = None,
            saliency: str = DEFAULT_SALIENCY) -> Explanation:
    """Explain ``model``'s prediction for a robot at ``pose`` (x, y, θ) moving at ``velocity``
    (vx, vy, ω, world frame) on ``rig``; ``goal`` (x, y) for a goal-conditioned model.
    Deterministic: the model runs in eval mode. A robot-centred model is occluded in its own
    heading-up crop; its heat is then read on the north-up crop round the robot. ``saliency``
    picks the rule that makes an object salient (see the module's docstring)."""
    from inspectlang.sim.sensors import CAMERA, onboard

    _require_model(model)
    if not 0.0 <= threshold <= 1.0:
        raise ExplainError(f"threshold must lie in [0, 1], not {threshold}",
                           hint="heat is normalised; the paper uses 0.8")
    if saliency not in SALIENCY_RULES:
        raise ExplainError(f"no saliency rule {saliency!r}",
                           hint=f"use one of: {', '.join(SALIENCY_RULES)}")
    pose = tuple(float(v) for v in pose[:3])
    velocity = tuple(float(v) for v in velocity[:3])
    resolution = _resolution(model)
    image = render_crop(model, rig, pose)
    state = _state(pose, velocity, model, goal)
    ego = _robot_frame(model)
    keep = None if ego else robot_mask(CropFrame.of(rig, pose, model.spec.crop_size, resolution), pose)
    heat = occlusion_heat(model, image, state, patch=patch, stride=stride, batch_size=batch_size,
                          keep=keep, resolution=resolution, incremental=not ego)
    shown, frame = display_frame(model, rig, pose)
    if ego:
        heat = dataclasses.replace(heat, heat=_north_up_heat(model, pose, heat.heat, frame))
    seen = tuple(onboard(rig, pose, **(camera or CAMERA)))
    objects = detect_objects(rig, pose, heat.heat, frame, {s.id for s in seen}, areas=areas)
    if saliency == "objects":
        objects = by_removal(model, rig, pose, state, objects, image)
    offsets = model.predict(model_input(model, image[None]), state[None])[0]
    return Explanation(tuple(transition or model.spec.transition), time, pose, velocity,
                       tuple(model.spec.horizons), _outputs_to_world(model, pose, offsets), shown,
                       frame, heat, float(threshold), objects, seen, rig, saliency)


def by_removal(model, rig, pose, state: np.ndarray, objects, crop: np.ndarray | None = None
               ) -> tuple[SceneObject, ...]:
    """``objects`` with the heat of the "objects" rule: the change of the prediction with each
    one taken out of the scene, over the largest such change (0 for all when none reaches
    ``MIN_CHANGE``), hottest first. ``change`` keeps the metres. ``crop`` is the scene's own
    crop when the caller has rendered it already."""
    if not objects:
        return tuple(objects)
    crop = render_crop(model, rig, pose) if crop is None else crop
    crops = np.stack([crop] + [render_crop(model, _without(rig, o), pose) for o in objects])
    offsets = model.predict(model_input(model, crops), np.repeat(np.asarray(state)[None], len(crops), 0))
    changes = np.linalg.norm((offsets[1:] - offsets[:1]).reshape(len(objects), -1), axis=1)
    peak = float(changes.max())
    heats = changes / peak if peak >= MIN_CHANGE else np.zeros_like(changes)
    return hottest_first(dataclasses.replace(o, heat=float(h), change=float(c))
                         for o, h, c in zip(objects, heats, changes))


def _without(rig, obj: SceneObject):
    """The scene with one object out of it: an obstacle removed, or an area's marking no longer
    drawn (the goal itself stays where the model is told it is)."""
    if obj.cls == "area":
        name = obj.id.removeprefix("area-")
        return dataclasses.replace(rig, areas={k: v for k, v in rig.areas.items() if k != name})
    return rig.without_obstacle(obj.id)


def _require_model(model) -> None:
    """A Library (or anything else) in the model's place is the caller's mistake, not a crash:
    the README lists ``explain`` beside ``Library``, so say how to get the model from one."""
    if hasattr(model, "spec") and hasattr(model, "predict"):
        return
    from inspectlang.library import Library

    if isinstance(model, Library):
        raise ExplainError("explain() takes a behaviour model, not a Library",
                           hint="load the model of one transition first: "
                                "from inspectlang.explain import load_model; "
                                "explain(load_model(library, ('1', '2')), rig, pose, velocity)")
    raise ExplainError(f"explain() takes a behaviour model, not {type(model).__name__}",
                       hint="load one with load_model(library, (A, B)) from inspectlang.explain "
                            "or BehaviourModel.load(PATH)")

