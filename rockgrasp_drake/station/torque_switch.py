"""The BarrettHand's finger drive: a non-backdrivable worm per finger, and the TorqueSwitch that
lets each distal link close on alone once its proximal link is stopped.

docs/robot_facts.md §2.3: one motor drives each finger through a worm gear and a Belleville-spring
clutch. With the clutch engaged the distal joint turns a third of the proximal angle (125/93.75 −
1); when the proximal link meets enough resistance its gear free-wheels, the proximal link stops
and the distal link keeps closing ("breakaway"). Opening against the stop resets the clutch. The
paper's planner assumes exactly this (*Planning*: a collision stops "the parts of the fingers
involved"), and so does :mod:`rockgrasp_drake.robot.planning.hand_closing`.

The worm gears are non-backdrivable (§2.3): a finger presses with its motor's torque, and what
pushes on it cannot turn it back open. Two fingers pressing a rock against the thumb F3 do not
open F3; the rock is squeezed between three fingers that each stay where they stopped.

In the plant every finger joint has its own SAP PD actuator (``models/bh8``) whose effort limit
is the joint's holding strength (``HAND_*_EFFORT_LIMITS``, far above what the motor presses
with). This system turns the hand's motor command (spread and the three proximal joints, as
``HAND_COMMANDED``) into the desired state of all of them:

* spread: the command as given;
* each flexion joint's *target*: the command for a proximal joint; for a distal joint with the
  clutch engaged, a third of its proximal joint's *measured* angle and velocity (the coupled
  motion); after breakaway, its upper limit;
* the worm: a joint closing toward its target is led from the farthest it has closed since the
  hand was last commanded open (its *ratchet*) by its motor torque's worth of the PD stiffness,
  plus one step's travel at its speed: it closes with its motor's torque
  (``HAND_*_MOTOR_TORQUES``), and pushed back it is pulled to the ratchet with up to its holding
  strength. Opening, it is led the same way from where it is, down to its target.

A finger breaks away when its proximal joint has been *stalled* for ``stall_time`` seconds (short
of its commanded angle by more than ``stall_gap`` while turning slower than ``stall_speed``), or
has reached its upper limit (the planner's distal phase also starts at the limit). It re-engages,
and its ratchets follow it open again, when the command opens it (a commanded angle ``reset_gap``
below the measured one). The latches, the stall timers and the ratchets are discrete state,
updated every ``period`` seconds (the plant's step).

Ports::

    command     (input)   [q; v] of HAND_COMMANDED (4 + 4)
    hand_state  (input)   the hand model instance's plant state
    desired_state (output) [q; v] of the hand's actuators in plant order, for the plant's
                           desired-state input port
    breakaway   (output)  per finger (F1, F2, F3) 1.0 after breakaway, else 0.0
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from rockgrasp_drake.description.models import (
    HAND_COMMANDED,
    HAND_COUPLER_RATIO,
    HAND_DISTAL_JOINTS,
    HAND_DISTAL_LIMITS,
    HAND_DISTAL_MOTOR_TORQUES,
    HAND_PROXIMAL_JOINTS,
    HAND_PROXIMAL_LIMITS,
    HAND_PROXIMAL_MOTOR_TORQUES,
)

_N_FINGERS = len(HAND_PROXIMAL_JOINTS)


def _instance_indices(plant: MultibodyPlant, hand: ModelInstanceIndex) -> tuple[dict, dict]:
    """Each hand joint's index in the instance's position and velocity vectors."""
    q_global = plant.GetPositionsFromArray(hand, np.arange(plant.num_positions(), dtype=float))
    v_global = plant.GetVelocitiesFromArray(hand, np.arange(plant.num_velocities(), dtype=float))
    q_index, v_index = {}, {}
    for j in plant.GetJointIndices(hand):
        joint = plant.get_joint(j)
        if joint.num_positions() == 1:
            q_index[joint.name()] = int(np.flatnonzero(q_global == joint.position_start())[0])
            v_index[joint.name()] = int(np.flatnonzero(v_global == joint.velocity_start())[0])
    return q_index, v_index


class TorqueSwitch(LeafSystem):
    """Worm-driven, coupled, then independent, closing of the BH8's three fingers (module
    docstring)."""

    def __init__(
        self,
        plant: MultibodyPlant,
        hand: ModelInstanceIndex,
        period: float,
        *,
        stall_speed: float = 0.05,
        stall_gap: float = 0.1,
        stall_time: float = 0.04,
        reset_gap: float = 0.05,
    ) -> None:
        super().__init__()
        if not period > 0:
            raise ValueError(f"TorqueSwitch period {period!r}: expected a positive step [s]")
        q_index, v_index = _instance_indices(plant, hand)
        actuated = [
            plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(hand)
        ]
        missing = [n for n in (*HAND_COMMANDED, *HAND_DISTAL_JOINTS) if n not in actuated]
        if missing:
            raise ValueError(
                f"TorqueSwitch: hand model {plant.GetModelInstanceName(hand)!r} has no actuators "
                f"on {missing}; expected the BH8 of models/bh8 with actuated distal joints"
            )
        self._period = period
        self._stall_speed = stall_speed
        self._stall_gap = stall_gap
        self._stall_time = stall_time
        self._reset_gap = reset_gap
        self._n_act = len(actuated)
        # Evaluated every plant step for each hand, so the index maps are plain ints and the
        # per-finger logic runs on Python floats (≈ 35 µs a call, against ≈ 70 µs with small
        # numpy operations; cProfile of the robot alone).
        # Every desired value is first taken from its command entry (distal slots: any entry,
        # overwritten), then each distal slot gets its finger's target.
        take_q = [HAND_COMMANDED.index(n) if n in HAND_COMMANDED else 0 for n in actuated]
        self._take = np.array(take_q + [len(HAND_COMMANDED) + i for i in take_q])
        self._distal_slot = [actuated.index(n) for n in HAND_DISTAL_JOINTS]
        self._prox_command = [HAND_COMMANDED.index(n) for n in HAND_PROXIMAL_JOINTS]
        self._prox_q = [q_index[n] for n in HAND_PROXIMAL_JOINTS]
        self._prox_v = [len(q_index) + v_index[n] for n in HAND_PROXIMAL_JOINTS]
        self._dist_q = [q_index[n] for n in HAND_DISTAL_JOINTS]
        self._dist_v = [len(q_index) + v_index[n] for n in HAND_DISTAL_JOINTS]
        self._prox_slot = [actuated.index(n) for n in HAND_PROXIMAL_JOINTS]
        # The worm's lead [rad]: the motor torque over the actuator's PD stiffness.
        actuator = {
            plant.get_joint_actuator(a).joint().name(): plant.get_joint_actuator(a)
            for a in plant.GetJointActuatorIndices(hand)
        }
        self._prox_lead, self._dist_lead = (
            [
                float(tau) / actuator[n].get_controller_gains().p
                for n, tau in zip(names, torques, strict=True)
            ]
            for names, torques in (
                (HAND_PROXIMAL_JOINTS, HAND_PROXIMAL_MOTOR_TORQUES),
                (HAND_DISTAL_JOINTS, HAND_DISTAL_MOTOR_TORQUES),
            )
        )
        n_state = plant.num_positions(hand) + plant.num_velocities(hand)
        n_cmd = len(HAND_COMMANDED)

        self._command = self.DeclareVectorInputPort("command", 2 * n_cmd)
        self._hand_state = self.DeclareVectorInputPort("hand_state", n_state)
        # State: [breakaway latch (0/1) × 3, stall timer [s] × 3, proximal ratchet [rad] × 3,
        # distal ratchet [rad] × 3].
        self._state = self.DeclareDiscreteState(4 * _N_FINGERS)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * self._n_act, self._calc_desired)
        self.DeclareVectorOutputPort(
            "breakaway",
            _N_FINGERS,
            self._calc_breakaway,
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._state).get_value()
        command = self._command.Eval(context)
        hand = self._hand_state.Eval(context)
        new = np.zeros(4 * _N_FINGERS)
        for i in range(_N_FINGERS):
            q_cmd = command[self._prox_command[i]]
            q, v = hand[self._prox_q[i]], hand[self._prox_v[i]]
            q_distal = hand[self._dist_q[i]]
            opening = q_cmd < q - self._reset_gap
            prox_ratchet, dist_ratchet = 2 * _N_FINGERS + i, 3 * _N_FINGERS + i
            new[prox_ratchet] = q if opening else max(x[prox_ratchet], q)
            new[dist_ratchet] = q_distal if opening else max(x[dist_ratchet], q_distal)
            stalled = q_cmd - q > self._stall_gap and abs(v) < self._stall_speed
            timer = x[_N_FINGERS + i] + self._period if stalled else 0.0
            at_limit = q >= HAND_PROXIMAL_LIMITS[1] - 0.02
            broken = x[i] > 0.5 or timer >= self._stall_time or at_limit
            new[i] = 1.0 if broken and not opening else 0.0
            new[_N_FINGERS + i] = timer
        discrete_state.set_value(self._state, new)

    def _worm(
        self, xd: np.ndarray, slot: int, q: float, v: float, ratchet: float, lead: float
    ) -> None:
        """Lead joint ``slot`` toward its target ``xd[slot]`` as its worm drive does (module
        docstring): from its ratchet when closing, from where it is when opening."""
        target = xd[slot]
        if target >= q:
            reach = max(ratchet, q) + lead + max(v, 0.0) * self._period
            if target > reach:
                xd[slot], xd[self._n_act + slot] = reach, max(v, 0.0)
        else:
            reach = q - lead + min(v, 0.0) * self._period
            if target < reach:
                xd[slot], xd[self._n_act + slot] = reach, min(v, 0.0)

    def _calc_desired(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        hand = self._hand_state.Eval(context)
        xd = self._command.Eval(context)[self._take]
        for i, slot in enumerate(self._distal_slot):
            if x[i] > 0.5:
                xd[slot], xd[self._n_act + slot] = HAND_DISTAL_LIMITS[1], 0.0
            else:
                xd[slot] = HAND_COUPLER_RATIO * hand[self._prox_q[i]]
                xd[self._n_act + slot] = HAND_COUPLER_RATIO * hand[self._prox_v[i]]
        for i in range(_N_FINGERS):
            q, v = hand[self._prox_q[i]], hand[self._prox_v[i]]
            self._worm(xd, self._prox_slot[i], q, v, x[2 * _N_FINGERS + i], self._prox_lead[i])
            q, v = hand[self._dist_q[i]], hand[self._dist_v[i]]
            self._worm(xd, self._distal_slot[i], q, v, x[3 * _N_FINGERS + i], self._dist_lead[i])
        output.SetFromVector(xd)

    def _calc_breakaway(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:_N_FINGERS])
