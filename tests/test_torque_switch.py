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


def hand_state(plant, hand, q_prox, v_prox, q_dist=None) -> np.ndarray:
    """The hand instance's state with the proximal joints at ``q_prox``, moving at ``v_prox``,
    and the distal joints at ``q_dist`` (default: coupled, a third of ``q_prox``), at rest."""
    context = plant.CreateDefaultContext()
    q_dist = np.asarray(q_prox) / 3.0 if q_dist is None else q_dist
    for name, q, v in zip(models.HAND_PROXIMAL_JOINTS, q_prox, v_prox, strict=True):
        joint = plant.GetJointByName(name, hand)
        joint.set_angle(context, q)
        joint.set_angular_rate(context, v)
    for name, q in zip(models.HAND_DISTAL_JOINTS, q_dist, strict=True):
        plant.GetJointByName(name, hand).set_angle(context, q)
    return plant.GetPositionsAndVelocities(context, hand)


def leads(plant, hand):
    """Each flexion joint's worm lead [rad]: its motor torque over its PD stiffness."""
    by_name = {
        plant.get_joint_actuator(a).joint().name(): plant.get_joint_actuator(a)
        for a in plant.GetJointActuatorIndices(hand)
    }

    def lead(names, torques):
        return np.array(
            [
                tau / by_name[n].get_controller_gains().p
                for n, tau in zip(names, torques, strict=True)
            ]
        )

    return (
        lead(models.HAND_PROXIMAL_JOINTS, models.HAND_PROXIMAL_MOTOR_TORQUES),
        lead(models.HAND_DISTAL_JOINTS, models.HAND_DISTAL_MOTOR_TORQUES),
    )


def slots(names):
    return [models.HAND_ACTUATORS.index(n) for n in names]


def test_latch_and_targets(hand_plant) -> None:
    plant, hand = hand_plant
    prox_lead, dist_lead = leads(plant, hand)
    switch = TorqueSwitch(plant, hand, PERIOD, stall_time=0.04)
    simulator = Simulator(switch)
    context = simulator.get_mutable_context()
    closing = np.concatenate([models.HAND_CLOSED_Q, np.zeros(4)])
    switch.GetInputPort("command").FixValue(context, closing)
    # F1 moving freely, F2 stalled short of its target, F3 at its limits; each distal joint
    # where its target will be (coupled, or F3's limit), so its target is given unchanged.
    q_prox, v_prox = np.array([0.8, 1.1, 2.44]), np.array([1.5, 0.0, 0.0])
    q_dist = np.array([0.8 / 3, 1.1 / 3, models.HAND_DISTAL_LIMITS[1]])
    x = hand_state(plant, hand, q_prox, v_prox, q_dist)
    switch.GetInputPort("hand_state").FixValue(context, x)
    n = len(models.HAND_ACTUATORS)

    def targets():
        xd = switch.GetOutputPort("desired_state").Eval(context)
        distal = slots(models.HAND_DISTAL_JOINTS)
        return xd[distal], xd[[n + s for s in distal]], xd

    simulator.AdvanceTo(0.02)  # half the stall time: only the finger at its limit broke away
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 0, 1])
    q_d, v_d, xd = targets()
    np.testing.assert_allclose(q_d, q_dist)
    np.testing.assert_allclose(v_d, [0.5, 0.0, 0.0])
    # The spread is the command; each proximal joint is led from where it is by its motor
    # torque's worth of stiffness plus a step at its speed, up to the command.
    assert xd[models.HAND_ACTUATORS.index("bh_f1_spread")] == closing[0]
    proximal = slots(models.HAND_PROXIMAL_JOINTS)
    reach = np.minimum(q_prox + prox_lead + v_prox * PERIOD, models.HAND_CLOSED_Q[1:])
    np.testing.assert_allclose(xd[proximal], reach)
    np.testing.assert_allclose(xd[[n + s for s in proximal]], [1.5, 0.0, 0.0])

    simulator.AdvanceTo(0.05)  # past the stall time: the stalled F2 broke away too
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 1, 1])
    q_d, _, _ = targets()
    # F2's distal joint now closes on alone toward its limit, led by its own motor torque.
    np.testing.assert_allclose(q_d, [0.8 / 3, 1.1 / 3 + dist_lead[1], q_dist[2]])

    # Commanding the hand open re-engages every clutch: the distal joints follow again.
    switch.GetInputPort("command").FixValue(context, np.zeros(8))
    simulator.AdvanceTo(0.06)
    np.testing.assert_array_equal(switch.GetOutputPort("breakaway").Eval(context), [0, 0, 0])
    q_d, _, _ = targets()
    np.testing.assert_allclose(q_d, np.maximum(q_prox / 3, q_dist - dist_lead))


def test_a_finger_pushed_back_is_pulled_to_where_it_stopped(hand_plant) -> None:
    """The worm is non-backdrivable: a finger that closed to 1.2 rad and was pushed back to 1.0
    is aimed at 1.2 plus its lead (held, with up to its holding strength), not at 1.0 plus its
    lead; commanded open, the ratchet lets go and the finger is led open from where it is."""
    plant, hand = hand_plant
    prox_lead, _ = leads(plant, hand)
    switch = TorqueSwitch(plant, hand, PERIOD)
    simulator = Simulator(switch)
    context = simulator.get_mutable_context()
    switch.GetInputPort("command").FixValue(
        context, np.concatenate([models.HAND_CLOSED_Q, np.zeros(4)])
    )
    proximal = slots(models.HAND_PROXIMAL_JOINTS)
    still = np.zeros(3)
    switch.GetInputPort("hand_state").FixValue(context, hand_state(plant, hand, [1.2] * 3, still))
    simulator.AdvanceTo(0.01)
    pushed = np.array([1.0, 1.2, 1.0])
    switch.GetInputPort("hand_state").FixValue(context, hand_state(plant, hand, pushed, still))
    simulator.AdvanceTo(0.02)
    xd = switch.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_allclose(xd[proximal], 1.2 + prox_lead)
    # Opening: led down from where each finger is, by the same lead.
    switch.GetInputPort("command").FixValue(context, np.zeros(8))
    simulator.AdvanceTo(0.03)
    xd = switch.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_allclose(xd[proximal], pushed - prox_lead)
    # Closed again from there, the ratchet starts where the fingers are now.
    switch.GetInputPort("command").FixValue(
        context, np.concatenate([models.HAND_CLOSED_Q, np.zeros(4)])
    )
    simulator.AdvanceTo(0.04)
    xd = switch.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_allclose(xd[proximal], pushed + prox_lead)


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
