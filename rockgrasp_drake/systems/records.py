"""What a clearing episode writes down about each action, and what the runner may read.

* :class:`ActionRecord` — the robot's own account of one action (the
  :class:`~rockgrasp_drake.systems.grasp_executor.GraspExecutor`'s): the grasp, how it was
  chosen, and the outcome the robot sensed.
* :class:`RefereeRecord` — the referee's account of the same action, from the ground truth
  (:class:`~rockgrasp_drake.systems.referee.Referee`).
* :class:`ExecutorStatus` — the executor's ``status`` output: the one window the episode's
  runner has on the executor (whether it is done, whether the hand is at the pile, the records).

All are immutable dataclasses, held in the systems' Contexts; they become JSON only at the edge
(:meth:`ActionRecord.to_json`, :meth:`RefereeRecord.to_json`), with the keys the episode's JSON
has always had.
"""

from __future__ import annotations

from dataclasses import dataclass

from rockgrasp_drake.numerics.grasp import Grasp


@dataclass(frozen=True)
class ActionRecord:
    """One action as the robot saw it; ``outcome`` is None until it is judged."""

    action: int
    grasp: Grasp
    predicted_quality: float
    planned_quality: float | None
    selection_s: float
    evaluations: int
    stop_reason: str
    t_start: float
    #: The WAM that executed it (None when no arm could reach the grasp).
    arm: str | None = None
    #: ``success`` or ``failure``, and the failure's class (``empty_grasp``, ``no_ik``, …).
    outcome: str | None = None
    reason: str | None = None
    detail: str | None = None
    planning_s: float | None = None
    t_end: float | None = None

    def to_json(self) -> dict:
        g = self.grasp
        return {
            "action": self.action,
            "arm": self.arm,
            "grasp": {
                "approach": list(g.approach),
                "rotation": g.rotation,
                "opening": g.opening,
                "contact": list(g.contact),
            },
            "predicted_quality": self.predicted_quality,
            "planned_quality": self.planned_quality,
            "outcome": self.outcome,
            "reason": self.reason,
            "detail": self.detail,
            "selection_s": self.selection_s,
            "evaluations": self.evaluations,
            "stop_reason": self.stop_reason,
            "planning_s": self.planning_s,
            "t_start": self.t_start,
            "t_end": self.t_end,
        }


@dataclass(frozen=True)
class RefereeRecord:
    """One action as the referee judged it from the plant's ground truth: ``success`` (None
    until the end of ``hold``), the number of objects ``lifted``, the failure ``reason``, and
    once the action is over the objects ``delivered`` to a bin."""

    action: int
    success: bool | None = None
    lifted: int = 0
    reason: str | None = None
    #: The indices of the objects held after ``hold`` (the referee's own bookkeeping).
    held: tuple[int, ...] = ()
    delivered: int | None = None

    def to_json(self) -> dict:
        out = {
            "action": self.action,
            "success": self.success,
            "lifted": self.lifted,
            "reason": self.reason,
        }
        if self.delivered is not None:
            out["delivered"] = self.delivered
        return out


@dataclass(frozen=True)
class ExecutorStatus:
    """The executor's ``status`` output port (see the module docstring).

    It depends on the executor's state alone, not on the time, so Drake computes it once per
    change of state and a Simulator monitor that reads it at every step costs a cache lookup;
    what depends on the time is asked with :meth:`segment_at` and :meth:`next_boundary`."""

    #: The episode is over (``end_reason`` says why, ``end_detail`` in words).
    done: bool
    #: The number of the action in progress (None when idle) and its grasp's palm point.
    action_number: int | None
    grasp_point_W: tuple[float, float, float] | None
    #: The running script's segments as (name, end time [s]) in order (empty when idle).
    segments: tuple[tuple[str, float], ...]
    #: The action in progress (None when idle) and the finished ones.
    action: ActionRecord | None
    records: tuple[ActionRecord, ...]
    end_reason: str | None
    end_detail: str | None

    def segment_at(self, t: float) -> str | None:
        """The name of the script's segment running at ``t`` (the last one after its end; None
        when idle)."""
        for name, end in self.segments:
            if t < end:
                return name
        return self.segments[-1][0] if self.segments else None

    def next_boundary(self, t: float) -> float | None:
        """The next end of a running script's segment after ``t`` [s] (None when idle)."""
        return next((end for _, end in self.segments if end > t + 1e-9), None)
