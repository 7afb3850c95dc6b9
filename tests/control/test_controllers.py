"""Controllers: the baseline steers at the goal, MPC at the model's predicted point, both stop inside b."""

import math

import numpy as np
import pytest
import torch

from inspectlang.control.controllers import (
    MPCController, Observation, ProportionalController, Target,
)
from inspectlang.control.models import BehaviourModel, ModelSpec

GOAL = Target("2", 10.0, 0.0, radius=1.0)


def _obs(x, y, theta, crop=None):
    return Observation(0.0, (x, y, theta), (0.0, 0.0, 0.0), crop)


def test_baseline_turns_in_place_when_facing_away():
    v, omega = ProportionalController(GOAL).act(_obs(0, 0, math.pi))
    assert v == 0.0 and omega != 0.0


def test_baseline_drives_at_full_speed_when_facing_the_goal():
    controller = ProportionalController(GOAL)
    v, omega = controller.act(_obs(0, 0, 0.0))
    assert v == pytest.approx(1.0) and omega == pytest.approx(0.0)
    assert controller.aim == (10.0, 0.0) and not controller.done


def test_inside_the_goal_radius_is_done_and_still():
    controller = ProportionalController(GOAL)
    assert controller.act(_obs(9.3, 0.5, 1.0)) == (0.0, 0.0)
    assert controller.done


def _constant_model(offsets):
    """A real model whose output ignores its input: zero weights, the offsets as bias."""
    model = BehaviourModel.new(ModelSpec(transition=("1", "2"), channels=3))
    with torch.no_grad():
        model.net.head.weight.zero_()
        model.net.head.bias.copy_(torch.tensor(np.ravel(offsets), dtype=torch.float32))
    return model


def test_mpc_aims_at_the_first_prediction_beyond_the_lookahead():
    north = [(0.0, 0.5 * k) for k in range(1, 6)]  # 0.5 .. 2.5 m north of the robot
    controller = MPCController(GOAL, _constant_model(north), lookahead=1.2)
    crop = np.zeros((100, 100, 3), np.float32)
    v, omega = controller.act(_obs(0, 0, math.pi / 2, crop))
    assert controller.aim == pytest.approx((0.0, 1.5))
    assert controller.predicted.shape == (5, 2) and controller.predicted[-1] == pytest.approx([0, 2.5])
    assert v > 0.9 and abs(omega) < 1e-6  # heading north already; the goal east is ignored


def test_mpc_captures_the_goal_when_close():
    controller = MPCController(GOAL, _constant_model([(0.0, 1.0)] * 5), capture=1.5)
    controller.act(_obs(8.8, 0.0, 0.0, np.zeros((100, 100, 3), np.float32)))
    assert controller.aim == (10.0, 0.0)


def test_mpc_without_a_crop_is_a_programming_error():
    controller = MPCController(GOAL, _constant_model([(1.0, 0.0)] * 5))
    with pytest.raises(ValueError, match="crop"):
        controller.act(_obs(0, 0, 0))


def _crop_with_box(rows, cols, colour=(0.9, 0.2, 0.1)):
    crop = np.zeros((100, 100, 3), np.float32)
    crop[rows, cols] = colour
    return crop


def test_clearance_sees_obstacles_ahead_but_not_free_colours():
    from inspectlang.control.controllers import Clearance

    # A barrel 1.5 m east of the robot at (5, 5): crop columns 65.., rows around 50.
    crop = _crop_with_box(slice(47, 54), slice(63, 70))
    crop[30:40, 30:40] = (0.15, 0.3, 0.8)  # an inspection area is not an obstacle
    clearance = Clearance(crop, (5.0, 5.0, 0.0))
    assert not clearance.clear((5, 5), (8, 5))  # straight through the barrel
    assert clearance.clear((5, 5), (5, 8))  # north is free
    assert clearance.clear((5, 5), (3, 7))  # through the area


def test_the_veto_swings_its_aim_around_an_obstacle_the_model_ignores():
    east = [(0.5 * k, 0.0) for k in range(1, 6)]
    crop = _crop_with_box(slice(44, 57), slice(62, 68))  # a crate 1.2-1.8 m ahead
    raw = MPCController(GOAL, _constant_model(east), avoid=False)
    raw.act(_obs(0, 0, 0.0, crop))
    assert raw.aim == pytest.approx((1.5, 0.0)) and raw.kind == "pursuit-raw"
    safe = MPCController(GOAL, _constant_model(east))
    assert safe.kind == "mpc-veto"
    safe.act(_obs(0, 0, 0.0, crop))
    assert safe.deflected and abs(safe.aim[1]) > 0.3
    from inspectlang.control.controllers import Clearance

    assert Clearance(crop, (0, 0, 0)).clear((0, 0), safe.aim)


def test_baseline_with_clearance_swings_round_what_blocks_the_goal():
    crop = _crop_with_box(slice(44, 57), slice(62, 68))
    plain = ProportionalController(GOAL)
    plain.act(_obs(0, 0, 0.0, crop))
    assert plain.aim == (10.0, 0.0) and not plain.needs_crop
    clear = ProportionalController(GOAL, avoid=True)
    assert clear.needs_crop and clear.kind == "proportional-clear"
    clear.act(_obs(0, 0, 0.0, crop))
    assert clear.avoidance.deflected and clear.aim[1] != 0.0


def test_cli_offers_every_controller_kind():
    from inspectlang.cli import _eval_control, control
    from inspectlang.interpreter import CONTROLLER_KINDS

    assert control.CONTROLLER_CHOICES == _eval_control.CONTROLLER_CHOICES == CONTROLLER_KINDS


def test_cli_offers_every_standstill_rule_for_dagger():
    from inspectlang.cli import control
    from inspectlang.control.controllers import STANDSTILL_RULES
    from inspectlang.control.train import DAGGER_STANDSTILLS

    assert control.DAGGER_STANDSTILLS == DAGGER_STANDSTILLS
    assert set(DAGGER_STANDSTILLS) == set(STANDSTILL_RULES)
