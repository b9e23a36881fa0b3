"""The TorqueSwitch LeafSystem alone: its latch and targets from fixed inputs (no physics)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from rockgrasp_drake.description import models
from rockgrasp_drake.station.torque_switch import TorqueSwitch

PERIOD = 0.002


@pytest.fixture(scope="module")
def hand_plant():
    plant = MultibodyPlant(PERIOD)
    hand = models.add_bh8(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(models.HAND_BASE_BODY, hand))
    plant.Finalize()
    return plant, hand


def hand_state(plant, hand, q_prox, v_prox) -> np.ndarray:
    """The hand instance's state with the proximal joints at ``q_prox``, moving at ``v_prox``."""
    context = plant.CreateDefaultContext()
    for name, q, v in zip(models.HAND_PROXIMAL_JOINTS, q_prox, v_prox, strict=True):
        joint = plant.GetJointByName(name, hand)
        joint.set_angle(context, q)
        joint.set_angular_rate(context, v)
    return plant.GetPositionsAndVelocities(context, hand)


def test_latch_and_targets(hand_plant) -> None:
    plant, hand = hand_plant
    switch = TorqueSwitch(plant, hand, PERIOD, stall_time=0.04)
    simulator = Simulator(switch)
    context = simulator.get_mutable_context()
    closing = np.concatenate([models.HAND_CLOSED_Q, np.zeros(4)])
    switch.GetInputPort("command").FixValue(context, closing)
    # F1 moving freely, F2 stalled short of its target, F3 at its proximal limit.
    q_prox, v_prox = np.array([0.8, 1.1, 2.44]), np.array([1.5, 0.0, 0.0])
    x = hand_state(plant, hand, q_prox, v_prox)
    switch.GetInputPort("hand_state").FixValue(context, x)

    def targets():
        xd = switch.GetOutputPort("desired_state").Eval(context)
        slots = [models.HAND_ACTUATORS.index(n) for n in models.HAND_DISTAL_JOINTS]
        n = len(models.HAND_ACTUATORS)
        return xd[slots], xd[[n + s for s in slots]], xd

    simulator.AdvanceTo(0.02)  # half the stall time: only the finger at its limit broke away
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 0, 1])
    q_d, v_d, xd = targets()
    np.testing.assert_allclose(q_d, [0.8 / 3, 1.1 / 3, models.HAND_DISTAL_LIMITS[1]])
    np.testing.assert_allclose(v_d, [0.5, 0.0, 0.0])
    # Spread and proximal targets are the command itself.
    for i, name in enumerate(models.HAND_COMMANDED):
        assert xd[models.HAND_ACTUATORS.index(name)] == closing[i]

    simulator.AdvanceTo(0.05)  # past the stall time: the stalled F2 broke away too
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 1, 1])
    q_d, _, _ = targets()
    np.testing.assert_allclose(q_d, [0.8 / 3, *[models.HAND_DISTAL_LIMITS[1]] * 2])

    # Commanding the hand open re-engages every clutch: the distal joints follow again.
    switch.GetInputPort("command").FixValue(context, np.zeros(8))
    simulator.AdvanceTo(0.06)
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 0, 0])
    q_d, _, _ = targets()
    np.testing.assert_allclose(q_d, q_prox / 3)


def test_a_moving_finger_does_not_break_away(hand_plant) -> None:
    """The start of a close (full error, still slow) must not count as a stall for long."""
    plant, hand = hand_plant
    switch = TorqueSwitch(plant, hand, PERIOD, stall_time=0.04)
    simulator = Simulator(switch)
    context = simulator.get_mutable_context()
    switch.GetInputPort("command").FixValue(
        context, np.concatenate([models.HAND_CLOSED_Q, np.zeros(4)])
    )
    x = hand_state(plant, hand, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    switch.GetInputPort("hand_state").FixValue(context, x)
    simulator.AdvanceTo(0.03)  # stalled, but not yet for stall_time
    x = hand_state(plant, hand, [0.1, 0.1, 0.1], [2.0, 2.0, 2.0])
    switch.GetInputPort("hand_state").FixValue(context, x)
    simulator.AdvanceTo(0.06)  # moving: the timers restart
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 0, 0])


def test_refuses_a_hand_without_distal_actuators() -> None:
    plant = MultibodyPlant(PERIOD)
    instance = plant.AddModelInstance("not_a_hand")
    plant.Finalize()
    with pytest.raises(ValueError, match="expected the BH8"):
        TorqueSwitch(plant, instance, PERIOD)
    with pytest.raises(ValueError, match="positive step"):
        TorqueSwitch(plant, instance, 0.0)
