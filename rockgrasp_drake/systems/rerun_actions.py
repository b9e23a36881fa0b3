"""What the :class:`~rockgrasp_drake.systems.grasp_executor.GraspExecutor` logs of an action:
its events (``log/executor``), its planned palm path and grasp pose, and its outcome, with the
episode's success so far (``episode/*``). Every function does nothing without a recording."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import rerun as rr
from pydrake.math import RigidTransform

from rockgrasp_drake.robot.execution.script import ActionScript
from rockgrasp_drake.systems.records import ActionRecord

#: The recording's entity with one text event per action: its outcome.
OUTCOME_ENTITY = "episode/outcomes"


def log_event(rec: rr.RecordingStream | None, text: str, t: float, level: str = "INFO") -> None:
    """One line of the executor's log at simulated time ``t``."""
    if rec is not None:
        rec.set_time("sim_time", duration=t)
        rec.log("log/executor", rr.TextLog(text, level=level))


def log_outcome(
    rec: rr.RecordingStream | None, record: ActionRecord, text: str, t: float, earlier: tuple
) -> None:
    """An action's outcome, and the episode's success rate with it (``earlier``: the records of
    the actions before this one)."""
    if rec is None:
        return
    level = "INFO" if record.outcome == "success" else "WARN"
    log_event(rec, text, t, level)
    rec.log(OUTCOME_ENTITY, rr.TextLog(text, level=level))
    rec.log("episode/success", rr.Scalars(float(record.outcome == "success")))
    rec.log("episode/actions", rr.Scalars(float(record.action)))
    outcomes = [r.outcome for r in (*earlier, record)]
    rec.log("episode/success_rate", rr.Scalars(outcomes.count("success") / len(outcomes)))


def log_plan(
    rec: rr.RecordingStream | None,
    script: ActionScript,
    record: ActionRecord,
    t: float,
    X_WP: Callable[[str, np.ndarray], RigidTransform],
) -> None:
    """The action's planned palm path (``X_WP(arm, q)``: the palm's pose at the arm's joints) and
    its grasp pose, when it starts."""
    if rec is None:
        return
    rec.set_time("sim_time", duration=t)
    palm = np.array([X_WP(script.arm, q).translation() for q in script.trajectory_samples()])
    rec.log("world/execution/palm_path", rr.LineStrips3D([palm], colors=[[255, 200, 0]]))
    X = script.X_WP_grasp
    rec.log(
        "world/execution/planned_palm",
        rr.Transform3D(translation=X.translation(), mat3x3=X.rotation().matrix()),
    )
    rec.log(
        "world/execution/planned_palm/axes",
        rr.Arrows3D(
            origins=[[0, 0, 0]] * 3,
            vectors=np.eye(3) * 0.08,
            colors=[[255, 0, 0], [0, 255, 0], [0, 0, 255]],
        ),
    )
    log_event(
        rec, f"action {record.action}: {record.arm} executes ({record.planning_s:.2f} s to plan)", t
    )
