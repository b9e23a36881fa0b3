"""The WAM's driver without Drake's controller's idle integral: the same torque, bit for bit,
and a station with no continuous state when the integral gains are zero."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.controllers import InverseDynamicsController

from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.station.arm_driver import PdInverseDynamics, arm_driver
from rockgrasp_drake.station.build import _make_arm_control_plant


def _torque(system, x, x_d) -> np.ndarray:
    context = system.CreateDefaultContext()
    system.GetInputPort("estimated_state").FixValue(context, x)
    system.GetInputPort("desired_state").FixValue(context, x_d)
    port = system.GetOutputPort("actuation")
    return port.Eval(context)


def test_the_pd_driver_gives_drakes_controllers_torque_bit_for_bit() -> None:
    plant = _make_arm_control_plant(
        RigidTransform([0.1, -0.2, 0.3]), 1.3, np.array([0.0, 0.01, 0.12])
    )
    rng = np.random.default_rng(7)
    kp, kd = rng.uniform(50, 500, 7), rng.uniform(5, 50, 7)
    reference = InverseDynamicsController(plant, kp, np.zeros(7), kd, False)
    ours = PdInverseDynamics(plant, kp, kd)
    assert reference.num_continuous_states() == 7 and ours.num_continuous_states() == 0
    for _ in range(50):
        x, x_d = rng.normal(0, 1.5, 14), rng.normal(0, 1.5, 14)
        np.testing.assert_array_equal(_torque(ours, x, x_d), _torque(reference, x, x_d))


def test_a_nonzero_integral_gain_keeps_drakes_controller_and_bad_gains_are_refused() -> None:
    plant = _make_arm_control_plant(RigidTransform(), 1.0, np.zeros(3))
    ones = np.ones(7)
    assert isinstance(arm_driver(plant, ones, 0.1 * ones, ones), InverseDynamicsController)
    assert arm_driver(plant, ones, np.zeros(7), ones).num_continuous_states() == 0
    with pytest.raises(ValueError, match="gains of 7 joints"):
        PdInverseDynamics(plant, np.ones(6), ones)


def test_the_default_station_is_a_discrete_system() -> None:
    from rockgrasp_drake.jobs.scene import build_scene_diagram

    scenario = load_scenario(default_scenario_path(), text="{pile: {count: 1}}")
    diagram, _, _ = build_scene_diagram(scenario)
    assert diagram.CreateDefaultContext().num_continuous_states() == 0


@pytest.mark.slow
def test_a_trial_ends_the_same_under_either_driver(small_scenario, small_examples) -> None:
    """``bench driver``'s known answer: the same grasps from the same settled pile end with
    the same outcome, hand joints and simulated time, bit for bit, under Drake's controller."""
    from rockgrasp_drake.benchmarks.driver import bench_driver
    from rockgrasp_drake.robot.detector import GraspDetector

    result = bench_driver(small_scenario, GraspDetector.from_file(small_examples), trials=3)
    assert result["trials"] == 3 and result["identical"] == 3
    assert result["trial_s"] > 0 and result["reference_trial_s"] > 0
