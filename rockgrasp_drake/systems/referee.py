"""``Referee``: the episode's score from the physics' ground truth, beside the robot's own.

The robot (:class:`~rockgrasp_drake.systems.grasp_executor.GraspExecutor`) judges its grasps
from what it can sense: its hand's joint angles. A real experiment has an experimenter who
watches and writes down what really happened; this system is that experimenter. It reads the
plant's ``body_poses`` (which no system of the robot reads) and the executor's ``action`` port
(the action in progress and its script), and keeps, per executed action:

- ``lifted``: the objects raised by at least :data:`LIFT_CLEAR` and within :data:`NEAR_PALM` of
  the palm at the end of ``hold``: the paper's success (paper, *Autonomous clearing*);
- ``reason`` of a failure: ``empty_grasp`` (nothing raised), ``slipped`` (raised at the end of
  ``lift``, not after ``hold``), ``dropped`` (lifted, no longer near the palm at the end of
  ``to_bin``);
- ``delivered``: the lifted objects inside a bin when the action is over.

At the end it scores the episode (:meth:`Referee.score`): the objects in the bins and those
left in the pile area. State (in the Context): one immutable :class:`RefereeState`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from rockgrasp_drake.systems.records import RefereeRecord

#: An object counts as lifted when its centre rose this much [m] and is this near the palm.
LIFT_CLEAR = 0.08
NEAR_PALM = 0.20
#: Inside half-extent and wall height of a bin (models/station/bin.sdf) [m].
BIN_HALF_INSIDE = 0.125
BIN_WALL_HEIGHT = 0.12


@dataclass(frozen=True)
class PileArea:
    """The square (world frame) the pile occupies and the robot clears [m]."""

    center: tuple[float, float, float]
    half_extent: float
    height: float = 0.35

    def contains(self, p_W: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(p_W)
        c = np.asarray(self.center)
        inside = np.all(np.abs(p[:, :2] - c[:2]) < self.half_extent, axis=1)
        return inside & (p[:, 2] > c[2] - 0.05) & (p[:, 2] < c[2] + self.height)


def in_bin(p_W: np.ndarray, p_W_bin: np.ndarray) -> np.ndarray:
    """Whether points are inside a bin whose floor centre is ``p_W_bin``."""
    p = np.atleast_2d(p_W)
    inside = np.all(np.abs(p[:, :2] - np.asarray(p_W_bin)[:2]) < BIN_HALF_INSIDE, axis=1)
    return inside & (p[:, 2] > p_W_bin[2] - 0.02) & (p[:, 2] < p_W_bin[2] + BIN_WALL_HEIGHT + 0.05)


@dataclass(frozen=True)
class ActionInProgress:
    """What the executor's ``action`` port shows: the action's number and its script."""

    number: int
    script: object  # an ActionScript


@dataclass(frozen=True)
class RefereeState:
    """The referee's notes, immutable (a change makes a new one)."""

    #: The action being watched (its number and original script), and the next segment to judge.
    number: int | None = None
    script: object = None
    checkpoint: int = 0
    z_start: np.ndarray | None = None
    lifted_after_lift: tuple = ()
    record: RefereeRecord | None = None
    records: tuple[RefereeRecord, ...] = ()

    def __deepcopy__(self, memo) -> RefereeState:  # immutable: a Context clone may share it
        return self


class Referee(LeafSystem):
    """Judges each action from the ground truth (see the module docstring)."""

    def __init__(
        self,
        object_body_indices: list[int],
        pile_area: PileArea,
        bins_W: list[np.ndarray],
        *,
        period: float = 0.02,
    ) -> None:
        super().__init__()
        self._objects = list(object_body_indices)
        self._area = pile_area
        self._bins = [np.asarray(b, dtype=float) for b in bins_W]
        self._body_poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._action = self.DeclareAbstractInputPort("action", Value[object](None))
        self._state = self.DeclareAbstractState(Value[object](RefereeState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def state(self, context) -> RefereeState:
        return context.get_abstract_state(self._state).get_value()

    def positions(self, context) -> np.ndarray:
        poses = self._body_poses.Eval(context)
        return np.array([poses[i].translation() for i in self._objects])

    def in_hand(self, context) -> set[int]:
        """The objects lifted in the action in progress (the physics keeps them awake)."""
        action = self._action.Eval(context)
        st = self.state(context)
        if action is None or action.number != st.number:
            return set()
        return set(st.lifted_after_lift)

    def records(self, context) -> list[RefereeRecord]:
        """One record per executed action (the last action's delivery counted now)."""
        st = self.state(context)
        records = list(st.records)
        if st.record is not None:
            records.append(self._finished(st.record, self.positions(context)))
        return records

    def score(self, context) -> dict:
        """The objects in the bins and those left in the pile area, now."""
        p = self.positions(context)
        in_bins = np.any([in_bin(p, b) for b in self._bins], axis=0)
        return {
            "in_bins": int(np.count_nonzero(in_bins)),
            "in_pile_area": int(np.count_nonzero(self._area.contains(p))),
        }

    def _finished(self, record: RefereeRecord, p: np.ndarray) -> RefereeRecord:
        held = record.held
        in_bins = np.any([in_bin(p[list(held)], b) for b in self._bins], axis=0)
        delivered = int(np.count_nonzero(in_bins)) if held else 0
        return dataclasses.replace(record, held=(), delivered=delivered)

    def _update(self, context, state) -> None:
        st = self.state(context)
        action: ActionInProgress | None = self._action.Eval(context)
        new = st
        if action is not None and action.number != st.number:
            records = st.records
            if st.record is not None:
                records = (*records, self._finished(st.record, self.positions(context)))
            new = RefereeState(
                number=action.number,
                script=action.script,
                z_start=self.positions(context)[:, 2].copy(),
                record=RefereeRecord(action.number),
                records=records,
            )
        new = self._judge(context, new)
        if new is not st:
            state.get_mutable_abstract_state(self._state).set_value(new)

    def _raised_near(self, p: np.ndarray, st: RefereeState, X_WP: RigidTransform) -> tuple:
        raised = p[:, 2] - st.z_start > LIFT_CLEAR
        near = np.linalg.norm(p - X_WP.translation(), axis=1) < NEAR_PALM
        return tuple(int(i) for i in np.flatnonzero(raised & near))

    def _judge(self, context, st: RefereeState) -> RefereeState:
        script = st.script
        if script is None or st.checkpoint >= len(script.segments):
            return st
        segment = script.segments[st.checkpoint]
        if context.get_time() < segment.end_time - 1e-9:
            return st
        p = self.positions(context)
        record = st.record
        new = dataclasses.replace(st, checkpoint=st.checkpoint + 1)
        if segment.name == "lift":
            return dataclasses.replace(
                new, lifted_after_lift=self._raised_near(p, st, script.X_WP_lift)
            )
        if segment.name == "hold":
            held = self._raised_near(p, st, script.X_WP_lift)
            record = dataclasses.replace(record, success=bool(held), lifted=len(held), held=held)
            if not held:
                reason = "slipped" if st.lifted_after_lift else "empty_grasp"
                record = dataclasses.replace(record, reason=reason)
                # The robot retreats; nothing more of this script is judged.
                return dataclasses.replace(
                    new, record=record, checkpoint=len(script.segments), lifted_after_lift=()
                )
            return dataclasses.replace(new, record=record, lifted_after_lift=held)
        if segment.name == "to_bin" and record.held:
            near = np.linalg.norm(p - script.X_WP_release.translation(), axis=1) < NEAR_PALM
            if not np.any(near[list(record.held)]):
                record = dataclasses.replace(record, reason="dropped")
            return dataclasses.replace(new, record=record)
        return new
