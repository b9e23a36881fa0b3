"""Arm motions for executing a grasp: inverse kinematics and collision-checked joint paths.

The paper's robot planned its arm motions with CHOMP (paper, *Autonomous clearing of rock
clutters*). Here the analogue is built from Drake's own pieces:

* :class:`~pydrake.multibody.inverse_kinematics.InverseKinematics` puts the hand's palm-surface
  frame P (``bh_palm_surface``: +z out of the palm = the approach ``a``, +x toward the thumb) at a
  target pose, from several seeds (docs/drake_notes.md, "IK seeds": one seed converges
  60–90 % of the time), with the
  other arm and the fingers held where they are.
* A :class:`~pydrake.planning.SceneGraphCollisionChecker` over the station's fixed world (table,
  tray, bins, torso) and both arms checks every configuration of every path (the arm's own links
  and its hand are filtered against each other, as in the station). Paths are cubic splines with
  zero end velocities through IK waypoints: straight Cartesian lines for the approach and the lift,
  joint-space moves through a waypoint above the pile for transit. When a direct transit collides,
  a waypoint at a safe height is tried; a path that still collides is refused (``collision``).
* The pile itself is not in the checker: the robot only knows it from the depth image, and the
  approach line from the pre-grasp pose is the one the grasp planner already simulated against the
  perceived pile; the pre-grasp pose is above it.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.parsing import ModelDirectives, ProcessModelDirectives
from pydrake.multibody.plant import DiscreteContactApproximation
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePolynomial

from rockgrasp_drake.core.seeding import rng_for
from rockgrasp_drake.description.models import (
    HAND_PALM_FRAME,
    MODELS_PACKAGE_NAME,
    MODELS_PACKAGE_XML,
    WAM_JOINTS,
)
from rockgrasp_drake.description.scenario import Scenario

#: IK tolerances on the palm-surface frame: position [m] and orientation [rad].
POSITION_TOL = 0.002
ORIENTATION_TOL = 0.02
#: Random IK seeds tried after the given ones.
N_RANDOM_SEEDS = 10
#: Shortest duration of any path segment [s].
MIN_SEGMENT_S = 0.3
#: Step of the collision check along a path, in joint space [rad].
CHECK_STEP = 0.02
#: Largest joint change between two waypoints of a straight line [rad] (a larger one is a
#: change of IK branch, not a line).
MAX_LINE_JUMP = 0.5


class MotionError(RuntimeError):
    """A motion that cannot be planned; ``reason`` is the failure name of the action record
    (``no_ik`` or ``collision``)."""

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


@dataclass(frozen=True)
class JointPath:
    """A joint trajectory of one arm (7 joints) with zero velocity at both ends.

    The executor evaluates it (and finds the running segment by its end time) every plant step,
    so the start and end times are kept as Python floats rather than asked of the trajectory."""

    trajectory: PiecewisePolynomial
    start_time: float = field(init=False)
    end_time: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_time", float(self.trajectory.start_time()))
        object.__setattr__(self, "end_time", float(self.trajectory.end_time()))

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    def q(self, t: float) -> np.ndarray:
        return self.trajectory.value(min(max(float(t), self.start_time), self.end_time)).ravel()

    def v(self, t: float) -> np.ndarray:
        if t <= self.start_time or t >= self.end_time:
            return np.zeros(self.trajectory.rows())
        return self.trajectory.EvalDerivative(float(t), 1).ravel()

    def shifted(self, t0: float) -> JointPath:
        """The same path starting at ``t0``."""
        traj = PiecewisePolynomial(self.trajectory)
        traj.shiftRight(t0 - self.start_time)
        return JointPath(traj)


def spline_through(
    waypoints: list[np.ndarray],
    durations: list[float] | None,
    t0: float = 0.0,
    *,
    speed: float | None = None,
) -> JointPath:
    """A cubic spline with zero end velocities through joint ``waypoints`` from time ``t0``.

    Each segment lasts ``durations[i]``, or (``durations=None``) long enough that its largest
    joint move peaks near ``speed`` rad/s (1.5 × the mean speed of a cubic), at least
    :data:`MIN_SEGMENT_S`.
    """
    Q = np.column_stack([np.asarray(q, dtype=float) for q in waypoints])
    if durations is None:
        durations = [
            max(MIN_SEGMENT_S, 1.5 * float(np.max(np.abs(Q[:, i + 1] - Q[:, i]))) / speed)
            for i in range(Q.shape[1] - 1)
        ]
    times = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    zero = np.zeros((Q.shape[0], 1))
    return JointPath(PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, Q, zero, zero))


@contextlib.contextmanager
def _quiet_drake():
    """Drake's log messages below warnings are dropped inside the block."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        drake_log.setLevel(level)


def _filter_pairs(matrix: np.ndarray, pairs) -> None:
    """Mark the body ``pairs`` filtered in a collision checker's filter ``matrix`` (1), leaving
    the pairs it always filters (-1) as they are."""
    for a, b in pairs:
        if a != b and matrix[a, b] == 0:
            matrix[a, b] = matrix[b, a] = 1


class ArmMotionPlanner:
    """IK and collision-checked paths for the scenario's arms (see the module docstring)."""

    def __init__(self, scenario: Scenario, *, seed: int = 0) -> None:
        builder = RobotDiagramBuilder(time_step=0.002)
        plant = builder.plant()
        plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
        parser = builder.parser()
        if not parser.package_map().Contains(MODELS_PACKAGE_NAME):
            parser.package_map().AddPackageXml(str(MODELS_PACKAGE_XML))
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
        plant.Finalize()
        self._arms = list(scenario.arms)
        robot: list[ModelInstanceIndex] = []
        for arm in self._arms:
            robot += [plant.GetModelInstanceByName(arm.wam), plant.GetModelInstanceByName(arm.hand)]
        diagram = builder.Build()
        with _quiet_drake():  # the checker announces its context allocation at info level
            self._checker = SceneGraphCollisionChecker(
                model=diagram,
                robot_model_instances=robot,
                edge_step_size=CHECK_STEP,
                env_collision_padding=0.0,
                implicit_context_parallelism=False,
            )
        plant = self._checker.plant()
        self._plant = plant
        # Filters are set as one matrix each (one call to SetCollisionFilteredBetween per pair
        # costs 3.7 ms: 1.6 s of an episode's set-up for 446 pairs).
        matrix = self._checker.GetFilteredCollisionMatrix().copy()
        for i in range(0, len(robot), 2):  # an arm and its own hand never collide (the station)
            bodies = [int(b) for inst in robot[i : i + 2] for b in plant.GetBodyIndices(inst)]
            _filter_pairs(matrix, itertools.combinations(bodies, 2))
        self._checker.SetCollisionFilterMatrix(matrix)
        # A second checker for poses where the hand may touch the fixed world (the grasp, the
        # approach's last millimetres, the start of the lift): the hand is meant to touch there,
        # and a few millimetres of ToF noise in the perceived table must not veto a grasp. The
        # arm's links are still checked against everything.
        with _quiet_drake():
            self._touching_checker = self._checker.Clone()
        fixed = [
            b
            for b in range(plant.num_bodies())
            if not self._checker.IsPartOfRobot(plant.get_body(BodyIndex(b)))
        ]
        hands = [int(h) for i in range(1, len(robot), 2) for h in plant.GetBodyIndices(robot[i])]
        _filter_pairs(matrix, itertools.product(hands, fixed))
        self._touching_checker.SetCollisionFilterMatrix(matrix)
        self._diagram_context = self._checker.model().CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._diagram_context)
        self._joint_index = [
            np.array(
                [
                    plant.GetJointByName(j, plant.GetModelInstanceByName(arm.wam)).position_start()
                    for j in WAM_JOINTS
                ]
            )
            for arm in self._arms
        ]
        self._hand_index = [
            np.array(
                [
                    plant.get_joint(j).position_start()
                    for j in plant.GetJointIndices(plant.GetModelInstanceByName(arm.hand))
                    if plant.get_joint(j).num_positions() == 1
                ]
            )
            for arm in self._arms
        ]
        self._palm = [
            plant.GetFrameByName(HAND_PALM_FRAME, plant.GetModelInstanceByName(arm.hand))
            for arm in self._arms
        ]
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        self._seed = seed
        self._calls = 0
        q = plant.GetPositions(self._plant_context)
        for i, arm in enumerate(self._arms):
            q[self._joint_index[i]] = arm.home
        self._q_nominal = q

    def restart_draws(self) -> None:
        """Draw the inverse kinematics' random starts afresh from the seed, as at construction:
        a grasp trial restores its pile and starts here too, so its paths do not depend on the
        trials before it."""
        self._calls = 0

    @property
    def num_arms(self) -> int:
        return len(self._arms)

    def home(self, arm: int) -> np.ndarray:
        return self._q_nominal[self._joint_index[arm]].copy()

    def hand_joint_values(self, arm: int, proximal: float) -> np.ndarray:
        """This hand's joint positions (plant order) with every finger's proximal joint at
        ``proximal``, its distal joint coupled at a third of it, and the spread at zero."""
        plant = self._plant
        values = []
        for j in plant.GetJointIndices(plant.GetModelInstanceByName(self._arms[arm].hand)):
            joint = plant.get_joint(j)
            if joint.num_positions() != 1:
                continue
            name = joint.name()
            values.append(
                proximal if "proximal" in name else proximal / 3 if "distal" in name else 0.0
            )
        return np.array(values)

    def _config(
        self, arm: int, q_arm: np.ndarray, arms_q: list[np.ndarray], hand: np.ndarray | None
    ) -> np.ndarray:
        """The checker plant's configuration: arm ``arm`` at ``q_arm``, the others at
        ``arms_q`` (every arm's joints), this hand at ``hand`` (default open)."""
        q = self._q_nominal.copy()
        for i, qi in enumerate(arms_q):
            q[self._joint_index[i]] = qi
        q[self._joint_index[arm]] = q_arm
        if hand is not None:
            q[self._hand_index[arm]] = hand
        return q

    def X_WP(self, arm: int, q_arm: np.ndarray) -> RigidTransform:
        """The palm-surface frame's pose at the arm configuration ``q_arm``."""
        self._plant.SetPositions(
            self._plant_context,
            self._config(arm, q_arm, [self.home(i) for i in range(self.num_arms)], None),
        )
        return self._palm[arm].CalcPoseInWorld(self._plant_context)

    def solve_ik(
        self,
        arm: int,
        X_WP: RigidTransform,
        seeds: list[np.ndarray],
        arms_q: list[np.ndarray],
        hand: np.ndarray | None = None,
        *,
        yaw_free: bool = False,
        touching: bool = False,
    ) -> np.ndarray:
        """Joint angles putting arm ``arm``'s palm frame at ``X_WP``, collision-free.

        ``arms_q`` holds every arm's current joints (the other arms stay there) and ``hand`` this
        hand's joints (default: open). With ``yaw_free`` only the palm's z-axis direction is
        constrained (e.g. facing down over a bin). With ``touching`` the hand may touch the fixed
        world (not the other arm). Tries the ``seeds``, then seeded random
        configurations; raises :class:`MotionError` ``no_ik`` when none converges, ``collision``
        when every solution collides.
        """
        self._calls += 1
        rng = rng_for(self._seed, "ik", self._calls)
        idx = self._joint_index[arm]
        q_fixed = self._config(arm, arms_q[arm], arms_q, hand)
        lo, hi = self._lower[idx], self._upper[idx]
        candidates = [np.clip(np.asarray(s, dtype=float), lo, hi) for s in seeds]
        candidates += [rng.uniform(lo, hi) for _ in range(N_RANDOM_SEEDS)]
        p = X_WP.translation()
        found_any = False
        checker = self._touching_checker if touching else self._checker

        def attempt(seed: np.ndarray, yaw_free_: bool) -> np.ndarray | None:
            nonlocal found_any
            q_sol = self._ik_solution(arm, X_WP, seed, q_fixed, yaw_free_)
            if q_sol is None:
                return None
            if not checker.CheckConfigCollisionFree(q_sol):
                found_any = True
                return None
            return q_sol[idx]

        for seed in candidates[: len(seeds)]:
            if (q := attempt(seed, yaw_free)) is not None:
                return q
        # The palm's z-axis is joint 7's axis: solve for the direction alone (easy), then turn
        # joint 7 to the wanted yaw and polish the full pose from there.
        for seed in candidates:
            q_dir = attempt(seed, True)
            if q_dir is None:
                continue
            if yaw_free:
                return q_dir
            for q7 in self._yaw_corrections(arm, q_dir, X_WP.rotation()):
                polished = q_dir.copy()
                polished[6] = q7
                if (q := attempt(polished, False)) is not None:
                    return q
        raise MotionError(
            "collision" if found_any else "no_ik",
            f"palm at {np.round(p, 3).tolist()} "
            + ("only in collision" if found_any else "unreachable"),
        )

    def _ik_solution(
        self,
        arm: int,
        X_WP: RigidTransform,
        seed: np.ndarray,
        q_fixed: np.ndarray,
        yaw_free: bool,
    ) -> np.ndarray | None:
        """One IK solve from ``seed`` for arm ``arm`` (the other joints held at ``q_fixed``):
        the full configuration, or None when the solver fails. With ``yaw_free`` only the palm's
        z-axis direction is constrained."""
        plant = self._plant
        idx = self._joint_index[arm]
        fixed = np.setdiff1d(np.arange(len(q_fixed)), idx)
        p = X_WP.translation()
        ik = InverseKinematics(plant, self._plant_context, with_joint_limits=True)
        q = ik.q()
        ik.prog().AddBoundingBoxConstraint(q_fixed[fixed], q_fixed[fixed], q[fixed])
        ik.AddPositionConstraint(
            self._palm[arm], np.zeros(3), plant.world_frame(), p - POSITION_TOL, p + POSITION_TOL
        )
        if yaw_free:
            ik.AddAngleBetweenVectorsConstraint(
                self._palm[arm],
                [0, 0, 1],
                plant.world_frame(),
                X_WP.rotation().col(2),
                0.0,
                ORIENTATION_TOL,
            )
        else:
            ik.AddOrientationConstraint(
                self._palm[arm],
                RotationMatrix(),
                plant.world_frame(),
                X_WP.rotation(),
                ORIENTATION_TOL,
            )
        ik.prog().AddQuadraticErrorCost(np.eye(len(idx)) * 0.01, seed, q[idx])
        q0 = q_fixed.copy()
        q0[idx] = seed
        result = Solve(ik.prog(), q0)
        return result.GetSolution(q) if result.is_success() else None

    def _yaw_corrections(self, arm: int, q_arm: np.ndarray, R_WP: RotationMatrix) -> list[float]:
        """Joint-7 angles (within limits, nearest first) that turn the palm at ``q_arm`` about
        its z-axis onto the yaw of ``R_WP``."""
        R_now = self.X_WP(arm, q_arm).rotation()
        R_err = (R_now.inverse() @ R_WP).matrix()
        delta = float(np.arctan2(R_err[1, 0], R_err[0, 0]))
        lo, hi = self._lower[self._joint_index[arm][6]], self._upper[self._joint_index[arm][6]]
        options = [q_arm[6] + sign * delta + k * 2 * np.pi for sign in (1, -1) for k in (-1, 0, 1)]
        options = [q for q in options if lo <= q <= hi]
        return sorted(options, key=lambda q: abs(q - q_arm[6]))[:3]

    def path_is_free(
        self,
        arm: int,
        path: JointPath,
        arms_q: list[np.ndarray],
        hand: np.ndarray | None = None,
        *,
        touching: bool = False,
    ) -> bool:
        """Whether every configuration along ``path`` (sampled every :data:`CHECK_STEP` rad or
        closer) is collision-free, the other arms at ``arms_q`` and this hand at ``hand``
        (``touching``: see :meth:`solve_ik`)."""
        checker = self._touching_checker if touching else self._checker
        configs = [self._config(arm, q, arms_q, hand) for q in path_samples(path)]
        return all(checker.CheckConfigsCollisionFree(configs, parallelize=False))

    def cartesian_line(
        self,
        arm: int,
        q_start: np.ndarray,
        X_WP_end: RigidTransform,
        arms_q: list[np.ndarray],
        hand: np.ndarray | None,
        *,
        steps: int = 6,
        touching: bool = False,
    ) -> list[np.ndarray]:
        """IK waypoints moving the palm in a straight line (orientation of ``X_WP_end``) from its
        pose at ``q_start`` to ``X_WP_end``, each seeded by the one before."""
        p0 = self.X_WP(arm, q_start).translation()
        p1 = X_WP_end.translation()
        waypoints = [np.asarray(q_start, dtype=float)]
        for s in np.linspace(0, 1, steps + 1)[1:]:
            X = RigidTransform(X_WP_end.rotation(), (1 - s) * p0 + s * p1)
            waypoints.append(
                self.solve_ik(arm, X, [waypoints[-1]], arms_q, hand, touching=touching)
            )
            if np.max(np.abs(waypoints[-1] - waypoints[-2])) > MAX_LINE_JUMP:
                raise MotionError("no_ik", "the straight line needs a large joint jump")
        return waypoints


def path_samples(path: JointPath) -> list[np.ndarray]:
    """Configurations along ``path``, at most :data:`CHECK_STEP` / 2 apart per segment."""
    times = path.trajectory.get_segment_times()
    samples = []
    for t0, t1 in itertools.pairwise(times):
        move = float(np.max(np.abs(path.q(t1) - path.q(t0))))
        n = max(2, int(np.ceil(move / CHECK_STEP)) * 2)
        samples += [path.q(t) for t in np.linspace(t0, t1, n)]
    return samples
