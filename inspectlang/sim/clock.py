"""The control clock: the robot is commanded once per control step (10 Hz).

Its own module so that code counting in control steps (explanations, horizons, the
planner) need not load the pymunk world; ``sim.physics`` re-exports it.
"""

CONTROL_DT = 0.1  # seconds per control step (10 Hz)

__all__ = ["CONTROL_DT"]
