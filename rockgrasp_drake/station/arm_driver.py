"""A WAM's joint driver: inverse dynamics on a control plant of the arm, tracking a desired
state with PD (PID) feedback, the way the real WAM's computed-torque controller does.

Drake's ``InverseDynamicsController`` holds an integral of the position error as continuous
state, whatever its integral gains. With the scenario's default gains (``ki`` all zero, the
driver a PD) that state never reaches the torque, yet it makes the whole diagram continuous:
the simulator then integrates 7 states an arm with an error-controlled integrator between the
plant's discrete steps. :func:`arm_driver` builds the same torque without that state when
``ki`` is all zero: ``u = B⁺ ID(q, v, kp (q_d − q) + kd (v_d − v))``, from Drake primitives
(no Python in the loop), its value the controller's bit for bit (``tests/test_arm_driver.py``),
so a diagram of discrete systems steps as a discrete system. Any non-zero ``ki`` keeps Drake's
controller.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics, InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Gain, MatrixGain, PassThrough


class PdInverseDynamics(Diagram):
    """The stateless PD computed-torque driver of ``control_plant``: input ports
    ``estimated_state`` and ``desired_state`` (q, v), output port ``actuation``. It holds the
    control plant, which its inverse dynamics only points to."""

    def __init__(self, control_plant: MultibodyPlant, kp: np.ndarray, kd: np.ndarray) -> None:
        super().__init__()
        n = control_plant.num_positions()
        kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        if kp.shape != (n,) or kd.shape != (n,) or control_plant.num_velocities() != n:
            raise ValueError(f"PdInverseDynamics: gains of {n} joints were expected")
        self.control_plant = control_plant
        builder = DiagramBuilder()
        state = builder.AddNamedSystem("estimated_state", PassThrough(2 * n))
        negated = builder.AddNamedSystem("negated_state", Gain(-1.0, 2 * n))
        error = builder.AddNamedSystem("state_error", Adder(2, 2 * n))
        gains = np.hstack([np.diag(kp), np.diag(kd)])
        feedback = builder.AddNamedSystem("pd", MatrixGain(gains))
        dynamics = builder.AddNamedSystem("inverse_dynamics", InverseDynamics(control_plant))
        B_pinv = np.linalg.pinv(control_plant.MakeActuationMatrix())
        actuation = builder.AddNamedSystem("actuation", MatrixGain(B_pinv))
        builder.ExportInput(state.get_input_port(), "estimated_state")
        builder.ExportInput(error.get_input_port(0), "desired_state")
        builder.Connect(state.get_output_port(), negated.get_input_port())
        builder.Connect(negated.get_output_port(), error.get_input_port(1))
        builder.Connect(error.get_output_port(), feedback.get_input_port())
        builder.Connect(state.get_output_port(), dynamics.get_input_port_estimated_state())
        builder.Connect(feedback.get_output_port(), dynamics.get_input_port_desired_acceleration())
        builder.Connect(dynamics.get_output_port_generalized_force(), actuation.get_input_port())
        builder.ExportOutput(actuation.get_output_port(), "actuation")
        builder.BuildInto(self)


def arm_driver(
    control_plant: MultibodyPlant, kp: np.ndarray, ki: np.ndarray, kd: np.ndarray
) -> PdInverseDynamics | InverseDynamicsController:
    """The arm's driver: :class:`PdInverseDynamics` when ``ki`` is all zero, else Drake's
    ``InverseDynamicsController``; either has the input ports ``estimated_state`` and
    ``desired_state`` and the output port ``actuation``."""
    if not np.any(np.asarray(ki, dtype=float)):
        return PdInverseDynamics(control_plant, kp, kd)
    return InverseDynamicsController(control_plant, kp, ki, kd, False)


__all__ = ["PdInverseDynamics", "arm_driver"]
