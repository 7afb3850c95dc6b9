"""Synthetic traces from known proportional controllers (no simulator needed)."""

from __future__ import annotations

import numpy as np


def drive(goals, start=(10.0, 3.0), kp=0.8, vmax=1.0, dwell=20, dt=0.1, noise=0.03,
          seed=0, reach=0.2):
    """A point robot driven by ``u = kp (g - x)`` (speed-capped) to each goal in turn.

    Returns positions (T, 2), velocities (T, 2) and the step each goal was reached.
    """
    rng = np.random.default_rng(seed)
    x = np.asarray(start, float)
    xy, vel, arrivals = [], [], []
    for g in goals:
        g = np.asarray(g, float)
        while np.linalg.norm(g - x) > reach:
            u = kp * (g - x)
            speed = np.linalg.norm(u)
            if speed > vmax:
                u *= vmax / speed
            u = u + rng.normal(0, noise, 2)
            xy.append(x.copy())
            vel.append(u)
            x = x + u * dt
        arrivals.append(len(xy))
        for _ in range(dwell):
            u = rng.normal(0, noise, 2)
            xy.append(x.copy())
            vel.append(u)
            x = x + u * dt
    return np.array(xy), np.array(vel), arrivals


def single_controller(goal=(8.0, 5.0), start=(1.0, 1.0), kp=0.4, steps=150, noise=0.05, seed=0):
    """An uncapped proportional controller: the textbook case SIS must identify."""
    rng = np.random.default_rng(seed)
    x = np.asarray(start, float)
    goal = np.asarray(goal, float)
    xy, vel = [], []
    for _ in range(steps):
        u = kp * (goal - x) + rng.normal(0, noise, 2)
        xy.append(x.copy())
        vel.append(u)
        x = x + 0.1 * u
    return np.array(xy), np.array(vel)
