"""Keyboard teleoperation: drive the robot with the arrow keys in a pygame window and record it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from inspectlang.errors import SimulationError
from inspectlang.sim.demo import Demonstration, Truth, area_visits
from inspectlang.sim.physics import CONTROL_DT, Action, Simulator
from inspectlang.sim.rig import Rig

PIXELS_PER_METRE = 32
PANEL_WIDTH = 260  # px: the on-board camera list to the right of the deck


class Session:
    """A recording in progress: one ``step(action)`` per control tick, whatever drives it."""

    def __init__(self, rig: Rig, seed: int = 0):
        self.rig = rig
        self.seed = seed
        self.sim = Simulator(rig, seed=seed)
        self.samples: list[tuple] = []

    def step(self, action: Action) -> None:
        """Record the time, pose, velocity and ``action``, then drive one control step under it."""
        self.samples.append((self.sim.time, *self.sim.pose, *self.sim.velocity, int(action)))
        self.sim.step(action)

    def demonstration(self) -> Demonstration:
        """What was driven so far; the ground-truth route is the areas entered, in order."""
        final = (self.sim.time, *self.sim.pose, *self.sim.velocity, int(Action.IDLE))
        data = np.array(self.samples + [final], dtype=np.float64)
        visits = area_visits(self.rig, data[:, 0], data[:, 1:3])
        truth = Truth(tuple(a for a, _ in visits), visits, self.sim.collisions,
                      tuple(self.sim.collision_events))
        return Demonstration(data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7].astype(np.int8),
                             self.rig, self.seed, "keyboard", truth, {})


def action_for_keys(up: bool, down: bool, left: bool, right: bool) -> Action:
    """The operator's action for the arrow keys held (one action at a time, forward first)."""
    if up and not down:
        return Action.FORWARD
    if down and not up:
        return Action.BACKWARD
    if left and not right:
        return Action.LEFT
    if right and not left:
        return Action.RIGHT
    return Action.IDLE


def _import_pygame():
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise SimulationError(
            "keyboard teleoperation needs a display, and this machine has none "
            "(DISPLAY and WAYLAND_DISPLAY are unset)",
            hint="run it on a desktop session, or record with the scripted operator: "
                 "inspectlang demo record")
    try:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame
    except ImportError:
        raise SimulationError("keyboard teleoperation needs pygame, which is not installed",
                              hint="pip install 'inspectlang[viewer]'") from None
    return pygame


def teleop(rig: Rig | str, out: str | Path, *, seed: int = 0) -> Demonstration:
    """Open a window, drive with the arrow keys (Esc or closing the window ends), save to ``out``.

    The recording is saved when the window closes or on Ctrl-C.
    """
    rig = rig if isinstance(rig, Rig) else Rig.load(rig)
    pygame = _import_pygame()
    session = Session(rig, seed)
    pygame.init()
    try:
        _drive(pygame, session)
    except KeyboardInterrupt:
        pass
    finally:
        pygame.quit()
    demo = session.demonstration()
    demo.save(out)
    return demo


def _drive(pygame, session: Session) -> None:
    from inspectlang.sim.sensors import render_top_view

    rig = session.rig
    size = (int(rig.width * PIXELS_PER_METRE) + PANEL_WIDTH, int(rig.height * PIXELS_PER_METRE))
    screen = pygame.display.set_mode(size)
    pygame.display.set_caption(f"inspectlang teleop: {rig.name} (arrows drive, Esc ends)")
    deck = pygame.surfarray.make_surface(
        (np.asarray(render_top_view(rig, 1.0 / PIXELS_PER_METRE)) * 255).astype(np.uint8)
        .transpose(1, 0, 2))
    font = pygame.font.Font(None, 22)
    clock = pygame.time.Clock()
    while True:
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN
                                             and event.key == pygame.K_ESCAPE):
                return
        keys = pygame.key.get_pressed()
        session.step(action_for_keys(keys[pygame.K_UP], keys[pygame.K_DOWN], keys[pygame.K_LEFT],
                                     keys[pygame.K_RIGHT]))
        _draw(pygame, screen, deck, font, session)
        pygame.display.flip()
        clock.tick(round(1.0 / CONTROL_DT))


def _draw(pygame, screen, deck, font, session: Session) -> None:
    from inspectlang.sim.rig import robot_polygon

    rig, sim = session.rig, session.sim
    screen.fill((30, 30, 30))
    screen.blit(deck, (0, 0))

    def px(x, y):
        return (x * PIXELS_PER_METRE, (rig.height - y) * PIXELS_PER_METRE)

    pygame.draw.polygon(screen, (255, 230, 0), [px(*p) for p in robot_polygon(*sim.pose)])
    x, y, theta = sim.pose
    pygame.draw.line(screen, (255, 120, 0), px(x, y),
                     px(x + 0.7 * np.cos(theta), y + 0.7 * np.sin(theta)), 3)
    lines = [f"t = {sim.time:6.1f} s   collisions {sim.collisions}", "on-board camera:"]
    lines += [f"  {s.id:<12} {np.degrees(s.bearing):+5.0f} deg {s.distance:4.1f} m"
              for s in sim.onboard()] or ["  (nothing in view)"]
    for i, text in enumerate(lines):
        screen.blit(font.render(text, True, (230, 230, 230)),
                    (rig.width * PIXELS_PER_METRE + 10, 10 + 22 * i))
