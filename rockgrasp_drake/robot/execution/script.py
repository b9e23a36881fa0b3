"""One grasp action as a timed script of arm and hand motions (paper, *Autonomous clearing*).

The executor turns a chosen grasp into these segments, each a joint path of the arm and a target
for the hand's four actuators (spread, the three proximal joints)::

    to_pregrasp  home → the palm ``PREGRASP_DISTANCE`` back along ``a`` (transit, collision-checked)
    approach     a straight line along ``a`` to the palm pose where the planner's palm stopped
    close        the fingers close compliantly: aimed past contact, torque-limited (TorqueSwitch)
    lift         a straight line ``LIFT_HEIGHT`` up, fingers still pressing
    hold         held still: what is in the hand now counts as lifted (the paper's success)
    to_bin       transit over the arm's bin, palm down
    release      the hand opens
    home         transit back home

The hand approaches preshaped to the opening's start angle, as the planner simulated it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from rockgrasp_drake.description.models import HAND_CLOSED_Q, HAND_OPEN_Q
from rockgrasp_drake.numerics.grasp import Grasp
from rockgrasp_drake.robot.execution.arm_motion import (
    ArmMotionPlanner,
    JointPath,
    MotionError,
    spline_through,
)
from rockgrasp_drake.robot.planning.hand_closing import GraspPlan, preshape_angle

#: Pre-grasp stand-off along ``-a`` from the grasp's palm pose [m].
PREGRASP_DISTANCE = 0.10
#: Height of the lift above the grasp pose [m] (clear of an 11-rock pile).
LIFT_HEIGHT = 0.20
#: Palm height above a bin's floor when releasing [m].
RELEASE_HEIGHT = 0.30
#: How far the executed approach goes past the planner's palm stop along ``a`` [m]: the
#: planner stops at the first touch of the perceived height field (solid down to the table
#: under every overhang), which leaves the fingers wrapped high on a rock; pressing on lets
#: them slide down its sides (they are torque-limited, so the table only bends them open).
APPROACH_OVERSHOOT = 0.02
#: Where the palm stops when no planner ran (``knn`` selector): this far short of ``c`` [m].
KNN_STANDOFF = 0.01
#: Palm speed along the straight lines [m/s], and joint speed of transit moves [rad/s].
LINE_SPEED = 0.15
TRANSIT_SPEED = 1.5
#: Joint speed of the transit to the bin with an object in the hand [rad/s] (gentler: a fast
#: swing shakes a rock out of the fingers).
LOADED_SPEED = 0.8
#: Durations of the hand-only segments [s].
CLOSE_S = 0.8
HOLD_S = 0.5
RELEASE_S = 0.6
#: Height of the via-point of a transit whose direct path collides [m].
SAFE_HEIGHT = 1.02

#: Palm facing down (z = −world z), thumb along world x.
_DOWN = RotationMatrix(np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]))


@dataclass(frozen=True)
class Segment:
    """A named piece of an action: the arm's path and the hand's actuator target over it."""

    name: str
    path: JointPath
    hand_q: np.ndarray

    @property
    def end_time(self) -> float:
        return self.path.end_time


@dataclass(frozen=True)
class ActionScript:
    """The timed segments of one action by arm ``arm`` (absolute simulated times)."""

    arm: int
    segments: tuple[Segment, ...]
    X_WP_grasp: RigidTransform
    X_WP_lift: RigidTransform
    X_WP_release: RigidTransform

    @property
    def start_time(self) -> float:
        return self.segments[0].path.start_time

    @property
    def end_time(self) -> float:
        return self.segments[-1].end_time

    def index_at(self, t: float) -> int:
        """The segment running at time ``t`` (the last one after the end)."""
        for i, segment in enumerate(self.segments):
            if t < segment.end_time:
                return i
        return len(self.segments) - 1

    def segment(self, name: str) -> Segment:
        return next(s for s in self.segments if s.name == name)

    def trajectory_samples(self, n_per_segment: int = 10) -> np.ndarray:
        """(N, 7) arm configurations along the whole script (for the recording)."""
        rows = []
        for segment in self.segments:
            rows += [
                segment.path.q(t)
                for t in np.linspace(segment.path.start_time, segment.end_time, n_per_segment)
            ]
        return np.array(rows)


def _hand(proximal: float) -> np.ndarray:
    return np.array([0.0, proximal, proximal, proximal])


def _hold(q: np.ndarray, t0: float, duration: float) -> JointPath:
    return spline_through([q, q], [duration], t0)


def _transit(
    motion: ArmMotionPlanner,
    arm: int,
    q_from: np.ndarray,
    q_to: np.ndarray,
    arms_q: list[np.ndarray],
    hand: np.ndarray | None,
    t0: float,
    speed: float = TRANSIT_SPEED,
) -> JointPath:
    """A collision-free joint move: direct, or through the first via-point that makes it free
    (palm down, any yaw): between the ends at :data:`SAFE_HEIGHT`, or 10 cm above either end."""
    direct = spline_through([q_from, q_to], None, t0, speed=speed)
    if motion.path_is_free(arm, direct, arms_q, hand):
        return direct
    p_from = motion.X_WP(arm, q_from).translation()
    p_to = motion.X_WP(arm, q_to).translation()
    mid = (p_from + p_to) / 2
    mid[2] = max(SAFE_HEIGHT, p_from[2], p_to[2])
    lift = np.array([0.0, 0.0, 0.10])
    for p_via in (mid, p_to + lift, p_from + lift):
        try:
            q_via = motion.solve_ik(
                arm, RigidTransform(_DOWN, p_via), [q_from, q_to], arms_q, hand, yaw_free=True
            )
        except MotionError:
            continue
        via = spline_through([q_from, q_via, q_to], None, t0, speed=speed)
        if motion.path_is_free(arm, via, arms_q, hand):
            return via
    raise MotionError("collision", "no collision-free transit (direct or through a via-point)")


def _line(  # the hand may touch the fixed world along it (the grasp is at its end or start)
    motion: ArmMotionPlanner,
    arm: int,
    q_from: np.ndarray,
    X_to: RigidTransform,
    arms_q: list[np.ndarray],
    hand: np.ndarray | None,
    t0: float,
) -> JointPath:
    distance = float(np.linalg.norm(X_to.translation() - motion.X_WP(arm, q_from).translation()))
    waypoints = motion.cartesian_line(arm, q_from, X_to, arms_q, hand, touching=True)
    n = len(waypoints) - 1
    path = spline_through(waypoints, [max(distance / LINE_SPEED, 0.3) / n] * n, t0)
    if not motion.path_is_free(arm, path, arms_q, hand, touching=True):
        raise MotionError("collision", "the straight line meets the table, tray or other arm")
    return path


def grasp_palm_pose(grasp: Grasp, plan: GraspPlan | None) -> RigidTransform:
    """Where the palm-surface frame goes: :data:`APPROACH_OVERSHOOT` past the planner's palm
    stop, or (no plan) just short of the contact point ``c``."""
    if plan is not None:
        return plan.X_WP @ RigidTransform([0.0, 0.0, APPROACH_OVERSHOOT])
    return grasp.X_WH() @ RigidTransform([0.0, 0.0, -KNN_STANDOFF])


def plan_action(
    motion: ArmMotionPlanner,
    arm: int,
    grasp: Grasp,
    plan: GraspPlan | None,
    arms_q: list[np.ndarray],
    p_W_bin: np.ndarray,
    t0: float,
) -> ActionScript:
    """The whole script of one grasp by arm ``arm`` from its configuration ``arms_q[arm]``,
    starting at ``t0``. Raises :class:`MotionError` (``no_ik``/``collision``) when a pose is out
    of reach or a path collides."""
    preshape = preshape_angle(grasp.opening)
    hand_pre = motion.hand_joint_values(arm, preshape)
    X_grasp = grasp_palm_pose(grasp, plan)
    X_pre = X_grasp @ RigidTransform([0.0, 0.0, -PREGRASP_DISTANCE])
    q_start = np.asarray(arms_q[arm], dtype=float)
    try:
        q_pre = motion.solve_ik(arm, X_pre, [q_start, motion.home(arm)], arms_q, hand_pre)
    except MotionError as err:
        raise MotionError(err.reason, f"pre-grasp: {err}") from None
    segments = []
    t = t0

    def add(name: str, path: JointPath, hand_q: np.ndarray) -> None:
        nonlocal t
        segments.append(Segment(name, path, hand_q))
        t = path.end_time

    add("to_pregrasp", _transit(motion, arm, q_start, q_pre, arms_q, hand_pre, t), _hand(preshape))
    add("approach", _line(motion, arm, q_pre, X_grasp, arms_q, hand_pre, t), _hand(preshape))
    q_grasp = segments[-1].path.q(t)
    add("close", _hold(q_grasp, t, CLOSE_S), HAND_CLOSED_Q)
    X_lift = RigidTransform(
        X_grasp.rotation(), X_grasp.translation() + np.array([0.0, 0.0, LIFT_HEIGHT])
    )
    add("lift", _line(motion, arm, q_grasp, X_lift, arms_q, hand_pre, t), HAND_CLOSED_Q)
    q_lift = segments[-1].path.q(t)
    add("hold", _hold(q_lift, t, HOLD_S), HAND_CLOSED_Q)
    X_release = RigidTransform(_DOWN, np.asarray(p_W_bin) + np.array([0.0, 0.0, RELEASE_HEIGHT]))
    q_release = motion.solve_ik(
        arm, X_release, [q_lift, motion.home(arm)], arms_q, hand_pre, yaw_free=True
    )
    to_bin = _transit(motion, arm, q_lift, q_release, arms_q, hand_pre, t, LOADED_SPEED)
    add("to_bin", to_bin, HAND_CLOSED_Q)
    add("release", _hold(q_release, t, RELEASE_S), HAND_OPEN_Q)
    home = motion.home(arm)
    add("home", _transit(motion, arm, q_release, home, arms_q, None, t), HAND_OPEN_Q)
    return ActionScript(arm, tuple(segments), X_grasp, X_lift, X_release)


def plan_retreat(
    motion: ArmMotionPlanner, arm: int, q_from: np.ndarray, arms_q: list[np.ndarray], t0: float
) -> ActionScript:
    """Open the hand and go home from ``q_from`` (after an empty or slipped grasp)."""
    X_here = motion.X_WP(arm, q_from)
    release = Segment("release", _hold(q_from, t0, RELEASE_S), HAND_OPEN_Q)
    t = release.end_time
    try:
        path = _transit(motion, arm, q_from, motion.home(arm), arms_q, None, t)
    except MotionError:  # going home is the only way out: take the direct path
        path = spline_through([q_from, motion.home(arm)], None, t, speed=TRANSIT_SPEED)
    return ActionScript(arm, (release, Segment("home", path, HAND_OPEN_Q)), X_here, X_here, X_here)
