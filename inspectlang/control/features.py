"""The state row a behaviour model reads: what the training-set builder and the run-time
controllers both compute from a pose and a velocity (numpy only)."""

from __future__ import annotations

import numpy as np


def state_features(pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """(T, 3) poses and (T, 3) world-frame velocities -> (T, 7) state features.

    The columns are ``models.STATE_FEATURES``: x, y, cos θ, sin θ, vx, vy, ω (float32).
    """
    pose = np.atleast_2d(np.asarray(pose, dtype=np.float64))
    velocity = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    theta = pose[:, 2]
    return np.column_stack([pose[:, 0], pose[:, 1], np.cos(theta), np.sin(theta),
                            velocity[:, 0], velocity[:, 1], velocity[:, 2]]).astype(np.float32)
