"""Arm motions: IK against forward kinematics, splines, collision checks, action scripts."""

import itertools

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from rockgrasp_drake.description.scenario import default_scenario_path, load_scenario
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.robot.execution.arm_motion import (
    ORIENTATION_TOL,
    POSITION_TOL,
    ArmMotionPlanner,
    MotionError,
    path_samples,
    spline_through,
)
from rockgrasp_drake.robot.execution.script import plan_action


@pytest.fixture(scope="module")
def motion():
    return ArmMotionPlanner(load_scenario(default_scenario_path()), seed=3)


def _homes(motion):
    return [motion.home(i) for i in range(motion.num_arms)]


@pytest.mark.parametrize("arm", [0, 1])
def test_ik_reaches_palm_poses_above_the_tray(motion, arm):
    rng = np.random.default_rng(arm)
    for _ in range(4):
        p = [rng.uniform(0.62, 0.88), rng.uniform(-0.15, 0.15), 1.0]
        R = RotationMatrix(
            RollPitchYaw(np.pi + rng.normal(0, 0.15), rng.normal(0, 0.15), rng.uniform(-3, 3))
        )
        X = RigidTransform(R, p)
        q = motion.solve_ik(arm, X, [motion.home(arm)], _homes(motion))
        X_fk = motion.X_WP(arm, q)  # the second method: forward kinematics of the answer
        assert np.linalg.norm(X_fk.translation() - p) <= POSITION_TOL * np.sqrt(3) + 1e-6
        angle = (X_fk.rotation().inverse() @ R).ToAngleAxis().angle()
        assert angle <= ORIENTATION_TOL + 1e-6


def test_unreachable_pose_is_no_ik(motion):
    X = RigidTransform(RotationMatrix(RollPitchYaw(np.pi, 0, 0)), [2.0, 0.0, 0.9])
    with pytest.raises(MotionError) as err:
        motion.solve_ik(0, X, [motion.home(0)], _homes(motion))
    assert err.value.reason == "no_ik"


def test_spline_passes_waypoints_and_stops_at_the_ends():
    q0, q1, q2 = np.zeros(7), np.full(7, 0.5), np.linspace(0, 1, 7)
    path = spline_through([q0, q1, q2], None, 2.0, speed=1.0)
    assert path.start_time == 2.0
    np.testing.assert_allclose(path.q(2.0), q0, atol=1e-12)
    np.testing.assert_allclose(path.q(path.end_time), q2, atol=1e-12)
    breaks = path.trajectory.get_segment_times()
    np.testing.assert_allclose(path.q(breaks[1]), q1, atol=1e-12)
    np.testing.assert_allclose(path.v(2.0 + 1e-9), 0.0, atol=1e-6)
    # The peak joint speed stays near the requested one (1.5 x the mean of a cubic).
    speeds = [np.max(np.abs(path.v(t))) for t in np.linspace(2.0, path.end_time, 400)]
    assert max(speeds) < 1.3
    samples = path_samples(path)
    gaps = [np.max(np.abs(b - a)) for a, b in itertools.pairwise(samples)]
    assert max(gaps) <= 0.02


def test_path_through_the_table_is_not_free(motion):
    homes = _homes(motion)
    down = RotationMatrix(RollPitchYaw(np.pi, 0, 0))
    q_high = motion.solve_ik(0, RigidTransform(down, [0.75, -0.05, 1.0]), [homes[0]], homes)
    free = spline_through([homes[0], q_high], None, 0.0, speed=1.5)
    assert motion.path_is_free(0, free, homes)
    # Reached only by pushing the palm 5 cm into the table top (0.78 m): the IK finds the pose
    # when the hand may touch the fixed world, and the ordinary check refuses the path.
    q_low = motion.solve_ik(
        0, RigidTransform(down, [0.75, -0.05, 0.73]), [q_high], homes, touching=True
    )
    assert not motion.path_is_free(0, spline_through([q_high, q_low], None, 0.0, speed=1.5), homes)


def test_action_script_segments_are_in_order_and_continuous(motion):
    homes = _homes(motion)
    grasp = Grasp((0.0, 0.0, -1.0), 0.3, 0.12, (0.72, -0.05, 0.86))
    bin_W = np.array([0.75, -0.45, 0.78])
    script = plan_action(motion, 0, grasp, None, homes, bin_W, 5.0)
    names = [s.name for s in script.segments]
    assert names == [
        "to_pregrasp",
        "approach",
        "close",
        "lift",
        "hold",
        "to_bin",
        "release",
        "home",
    ]
    assert script.start_time == 5.0
    for a, b in zip(script.segments[:-1], script.segments[1:], strict=True):
        assert b.path.start_time == pytest.approx(a.end_time)
        np.testing.assert_allclose(b.path.q(b.path.start_time), a.path.q(a.end_time), atol=1e-9)
    np.testing.assert_allclose(script.segments[-1].path.q(script.end_time), homes[0], atol=1e-9)
    # The approach ends with the palm 1 cm short of c (no planner ran), the lift 20 cm higher.
    X_end = motion.X_WP(0, script.segment("approach").path.q(script.segment("approach").end_time))
    np.testing.assert_allclose(X_end.translation(), [0.72, -0.05, 0.87], atol=3e-3)
    X_lift = motion.X_WP(0, script.segment("lift").path.q(script.segment("lift").end_time))
    assert X_lift.translation()[2] == pytest.approx(0.87 + 0.20, abs=3e-3)
