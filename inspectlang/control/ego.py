"""The robot-centred, goal-conditioned behaviour model shared by every transition, and its data.

One network sees a heading-up crop (``sim.sensors.crop(aligned=True)``, 40 x 40 px at 0.2 m,
so 4 m ahead and either side, or further ahead than behind with a shift: ``EgoView``), reduced
to one channel of what is solid (walls and obstacles alike: a barrel and a wall corner block
the same way), and the goal in the robot's frame, and predicts where the robot will be 1-5 s
later, ahead/left of it. An obstacle ahead looks the same in every hall, and every obstacle
encounter of every transition teaches the same skill. The per-transition labels still choose
the goal, so the ambiguity the paper warns of (the same crop, different ways) stays resolved.

Its training data has three sources, always reported apart (``SOURCES``):

* ``demonstrations``: the user's own, labelled by ``library build`` (segments.json);
* ``generated``: the scripted operator driving the library's transitions on copies of the
  demonstrations' own layouts with obstacles scattered on the route (``sim.scatter``),
  labelled the same way;
* ``dagger``: states the learned policy itself reaches when it drives those layouts (Ross et
  al. 2011), labelled by the scripted operator asked from there (``sim.expert.Expert``).
  This is what keeps small errors from compounding into states no demonstration showed.

Only the demonstrations' layouts and layouts generated from them are ever used: never a
held-out rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from inspectlang.control.models import EGO_FEATURES, HORIZONS, one_thread

SOURCES = ("demonstrations", "generated", "dagger")
CROP_SIZE = 40
CROP_RESOLUTION = 0.2  # m per pixel
# Points per pixel side a new model's crop averages (ModelSpec.crop_samples). 1: each pixel's
# centre. 5 (5 x 5 points of a 0.04 m raster per 0.2 m pixel) shows an edge to 0.04 m; the
# prior continued on it did no better than on plain crops (docs/benchmarks.md, thirteenth
# session), so it is an option.
CROP_SAMPLES = 1
GOAL_SCALE = 10.0  # m: goal distances are read as min(d, 10 m) / 10 m


def ego_features(pose, velocity, goal) -> np.ndarray:
    """(N, 5) rows of ``EGO_FEATURES`` for (N, 3) poses, (N, 3) world velocities, (N, 2) goals."""
    pose = np.atleast_2d(np.asarray(pose, dtype=np.float64))
    velocity = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    goal = np.broadcast_to(np.asarray(goal, dtype=np.float64), (len(pose), 2))
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    speed = velocity[:, 0] * c + velocity[:, 1] * s
    gx, gy = goal[:, 0] - pose[:, 0], goal[:, 1] - pose[:, 1]
    distance = np.maximum(np.hypot(gx, gy), 1e-6)
    ahead, left = (c * gx + s * gy) / distance, (-s * gx + c * gy) / distance
    near = np.minimum(distance, GOAL_SCALE) / GOAL_SCALE
    return np.column_stack([speed, velocity[:, 2], ahead, left, near]).astype(np.float32)


def ego_feature_row(pose, velocity, goal) -> np.ndarray:
    """``ego_features`` of one robot, (5,), in scalar arithmetic: once per control step, where
    numpy's per-call cost on one row was most of the work."""
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(theta), math.sin(theta)
    gx, gy = float(goal[0]) - x, float(goal[1]) - y
    distance = max(math.hypot(gx, gy), 1e-6)
    return np.array([float(velocity[0]) * c + float(velocity[1]) * s, float(velocity[2]),
                     (c * gx + s * gy) / distance, (-s * gx + c * gy) / distance,
                     min(distance, GOAL_SCALE) / GOAL_SCALE], np.float32)


def to_robot(offsets: np.ndarray, theta) -> np.ndarray:
    """World-frame displacements (N, H, 2) -> (ahead, left) of robots heading ``theta`` (N,)."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    dx, dy = offsets[..., 0], offsets[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1).astype(np.float32)


def to_world(offsets: np.ndarray, theta: float) -> np.ndarray:
    """(..., 2) (ahead, left) displacements of a robot heading ``theta`` -> world frame."""
    c, s = math.cos(theta), math.sin(theta)
    return offsets @ np.array([[c, s], [-s, c]])


@dataclass(frozen=True)
class EgoView:
    """How a robot-centred model's crop is rendered: ``size`` px a side at ``resolution`` m per
    pixel, ``samples`` points per pixel side averaged (``ModelSpec.crop_samples``), its centre
    ``shift`` m ahead of the robot (``ModelSpec.crop_shift``). Training renders its pairs and
    the controllers and explanations render what the model sees through the same view."""

    size: int = CROP_SIZE
    resolution: float = CROP_RESOLUTION
    samples: int = 1
    shift: float = 0.0

    @classmethod
    def of(cls, spec) -> "EgoView":
        """The view a robot-centred model's spec reads."""
        return cls(spec.crop_size, spec.crop_resolution or CROP_RESOLUTION, spec.crop_samples,
                   spec.crop_shift)

    def crops(self, scene, poses) -> np.ndarray:
        """``ego_crops`` of ``poses`` through this view."""
        return ego_crops(scene, poses, self.size, self.resolution, self.samples, self.shift)

    @property
    def reach(self) -> tuple[float, float]:
        """(metres the crop shows ahead of the robot, metres behind it)."""
        half = self.size * self.resolution / 2
        return half + self.shift, half - self.shift


def ego_crops(scene, poses, size: int = CROP_SIZE, resolution: float = CROP_RESOLUTION,
              samples: int = 1, shift: float = 0.0) -> np.ndarray:
    """Heading-up occupancy crops (N, 1, size, size), uint8 from 0 (free) to 255 (solid).

    Each pixel is the share of the pixel-sized square round its centre that is solid, counted
    on ``samples`` x ``samples`` points of a raster ``samples`` times finer
    (``sim.sensors.coverage_view``; the square is the deck's, north-up). With ``samples`` 1 that
    is what is solid at the pixel's centre, 0 or 255: the solid pixels of ``sim.sensors.crop(
    aligned=True, draw_robot=False)``. With an odd ``samples`` > 1 the crop carries an edge's
    position within a pixel. ``shift`` puts the crop's centre that many metres ahead of the
    robot. The raster is made once per scene; a crop is one gather.
    """
    from inspectlang.sim.sensors import aligned_index, coverage_view

    view = coverage_view(scene, resolution, samples)
    share = view.padded.reshape(-1)
    out = np.empty((len(poses), 1, size, size), np.uint8)
    for i, pose in enumerate(poses):
        flat = aligned_index(view, float(pose[0]), float(pose[1]), float(pose[2]), size, resolution,
                             shift)
        out[i, 0] = share.take(flat).reshape(size, size)
    return out


def predict_world(model, scene, pose, velocity, goal) -> np.ndarray:
    """A robot-centred model's predicted positions (H, 2) in the world frame (with several
    hypotheses, the most probable one's)."""
    offsets = model.predict_one(*_ego_input(model, scene, pose, velocity, goal))
    return np.asarray(pose[:2]) + to_world(offsets, float(pose[2]))


def predict_world_hypotheses(model, scene, pose, velocity, goal) -> tuple[np.ndarray, np.ndarray]:
    """Every hypothesis of a robot-centred model: world positions (K, H, 2), probabilities (K,)."""
    offsets, probabilities = model.predict_one_hypotheses(*_ego_input(model, scene, pose, velocity, goal))
    return np.asarray(pose[:2]) + to_world(offsets, float(pose[2])), probabilities


def predict_world_facing(model, scene, pose, velocity, goal, headings) -> np.ndarray:
    """What a robot-centred model predicts (K, H, 2 world positions) had the robot at ``pose``
    faced each of ``headings`` (K,) instead: its crop turned with it, the goal and velocity
    read in the turned frame (with several hypotheses, each heading's most probable path)."""
    headings = np.asarray(headings, dtype=np.float64)
    poses = np.column_stack([np.full(len(headings), float(pose[0])),
                             np.full(len(headings), float(pose[1])), headings])
    crops = EgoView.of(model.spec).crops(scene, poses).astype(np.float32) / 255.0
    velocities = np.broadcast_to(np.asarray(velocity, np.float64), (len(poses), 3))
    states = ego_features(poses, velocities, goal)
    with one_thread():  # the same run on any machine (models.one_thread)
        offsets = model.predict(crops, states)  # (K, H, 2) ahead/left of each turned robot
    # ``to_world`` for each heading at once (to_world takes one heading, for the control loop).
    c, s = np.cos(headings)[:, None], np.sin(headings)[:, None]
    ahead, left = offsets[..., 0], offsets[..., 1]
    world = np.stack([c * ahead - s * left, s * ahead + c * left], -1)
    return np.asarray(pose[:2], np.float64) + world


def _ego_input(model, scene, pose, velocity, goal):
    crop = EgoView.of(model.spec).crops(scene, [pose])
    return crop[0].astype(np.float32) / 255.0, ego_feature_row(pose, velocity, goal)


MOVING = 0.05  # m/s or rad/s: slower than this the robot is standing


def first_motion(velocity: np.ndarray, start: int, end: int) -> int:
    """The first step of [start, end) at which the robot moves (``end - 1`` if it never does)."""
    window = np.asarray(velocity)[start:end]
    moving = (np.hypot(window[:, 0], window[:, 1]) > MOVING) | (np.abs(window[:, 2]) > MOVING)
    return start + int(np.argmax(moving)) if moving.any() else max(start, end - 1)


@dataclass
class EgoPairs:
    """Training pairs of the shared model: inputs, robot-frame targets, where each came from."""

    crops: np.ndarray  # (N, 1, S, S) uint8 occupancy
    states: np.ndarray  # (N, 5) float32, EGO_FEATURES
    targets: np.ndarray  # (N, H, 2) float32 m, ahead/left of the robot
    source: np.ndarray  # (N,) index into SOURCES
    group: np.ndarray  # (N,) demonstration or layout number: validation holds out whole groups

    def __len__(self) -> int:
        return len(self.states)

    @classmethod
    def empty(cls, size: int = CROP_SIZE, horizons: int = len(HORIZONS)) -> "EgoPairs":
        """No pairs, with the array shapes of ``size`` crops and ``horizons`` targets."""
        return cls(np.zeros((0, 1, size, size), np.uint8), np.zeros((0, len(EGO_FEATURES)), np.float32),
                   np.zeros((0, horizons, 2), np.float32), np.zeros(0, np.int8), np.zeros(0, np.int32))

    def extend(self, other: "EgoPairs") -> "EgoPairs":
        """These pairs followed by ``other``'s, as new EgoPairs."""
        return EgoPairs(*(np.concatenate([a, b]) for a, b in
                          zip((self.crops, self.states, self.targets, self.source, self.group),
                              (other.crops, other.states, other.targets, other.source, other.group))))

    def subset(self, mask) -> "EgoPairs":
        """The pairs ``mask`` selects (a boolean mask or indices)."""
        return EgoPairs(self.crops[mask], self.states[mask], self.targets[mask], self.source[mask],
                        self.group[mask])

    def counts(self) -> dict[str, int]:
        """How many pairs came from each source, by name."""
        return {name: int((self.source == i).sum()) for i, name in enumerate(SOURCES)}


def stretch_pairs(scene, pose, velocity, start: int, end: int, goal, source: str, group: int,
                  every: int = 1, horizons=HORIZONS, view: EgoView = EgoView()) -> EgoPairs:
    """Pairs from steps [start, end) of a recorded path driving to ``goal``; horizons past the
    end take the position at the end (once at the goal the next controller takes over).

    The stretch starts where the robot first moves: a stretch begins on arrival at the
    previous goal, where the operator stood to inspect it, and that pause belongs to the
    inspection, not to driving to the next goal (a controller that learnt it would stand still).
    """
    from inspectlang.control.dataset import future_offsets

    pose, velocity = np.asarray(pose), np.asarray(velocity)
    start = first_motion(velocity, start, end)
    offsets = future_offsets(pose[:, :2], start, end, tuple(horizons))[::every]
    steps = np.arange(start, end)[::every]
    return EgoPairs(view.crops(scene, pose[steps]),
                    ego_features(pose[steps], velocity[steps], goal),
                    to_robot(offsets, pose[steps, 2]),
                    np.full(len(steps), SOURCES.index(source), np.int8),
                    np.full(len(steps), group, np.int32))
